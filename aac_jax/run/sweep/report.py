"""RESULTS.md, results.json and curves.png of a sweep, computed from its metrics only.

A *strategy* is a (training adviser, evaluation adviser) pair; with the paper's two
advisers they are its four: no adviser, evaluate adviser, train adviser, train +
evaluate adviser.  The *algorithm* is the agent without HER (SAC, TD3) or with it (SAC+HER,
TD3+HER).  The questions asked per env and algorithm are the spec's own claims
(:mod:`aac_jax.run.sweep.claims`: a metric, a threshold on its reduction against no adviser, a
return margin, and where they come from); a spec that declares none is asked this tool's
default question, whether some strategy reduces the steady-state error at no lower return.

The rule (:mod:`aac_jax.reports.stats`; where a claim records when it was fixed, each RESULTS.md
says whether that was before or after the runs it judges, from the sweep's ``finished_at``):

* a run's final metric is the mean over its last K evaluations (the spec's ``final_evaluations``,
  by default ``FINAL_EVALUATIONS``; the last snapshot alone stays as a column);
* per strategy, the paired bootstrap interval over seeds of the reduction ``1 - mean(advised)
  / mean(no adviser)`` of the steady-state error, and of the mean per-seed return change, at
  level ``1 - 0.05 / m`` for the ``m`` strategies judged against one baseline (Bonferroni);
* the error half holds when that interval lies above the claim's threshold, fails below it, and
  is inconclusive across it; the return half likewise against ``-return_margin`` x |the
  baseline's mean return| (by default a lower return only by more than 5 % counts as lower);
* a strategy holds when both halves hold, fails when either fails; the claim holds when some
  strategy holds, fails when every one fails, and is inconclusive otherwise;
* the strategy quoted beside a verdict is the one that decides it (:data:`DECIDING_RULE`);
* a diverged seed (a non-finite metric) is counted, shown as "k diverged", and leaves its
  strategy's intervals NaN, so its verdict is inconclusive, never held.

Beside the ratio of means that the verdict uses, each row gives the per-seed picture: the
median over seeds of the per-seed reduction, with its 95 % interval.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.errors import BadInput
from aac_jax.files import field, read_json, save_figure
from aac_jax.reports import stats
from aac_jax.run.sweep import claims as claims_lib
from aac_jax.run.sweep import spec as sweep_lib
from aac_jax.run.sweep.verdicts import (
    DECIDING_RULE,
    DECIDING_RULE_FIXED,
    FINAL_EVALUATIONS,
    algorithm,
    all_claims,
    claims,
    pick_text,
    strategy_name,
    table,
    verdict_text,
)


def deciding_rule_timing(meta: dict) -> str:
    """Whether :data:`DECIDING_RULE` was written before or after this sweep's runs."""
    fixed, commit = DECIDING_RULE_FIXED.split()
    finished = meta.get("finished_at")
    if finished and finished < fixed:
        return (
            f"The rule that picks which strategy is quoted beside a verdict was written after these runs (on "
            f"{fixed[:10]}, {commit}; they had finished by {finished[:10]}): it picks the figure quoted, not the "
            "verdict, and every strategy's figure stands beside it."
        )
    if finished:
        return f"The rule that picks which strategy is quoted was written before these runs ({fixed[:10]}, {commit})."
    return f"The rule that picks which strategy is quoted was written on {fixed[:10]} ({commit})."


def diverged_cells(meta: dict) -> dict:
    """Per env (group) of a sweep, the runs its timing record says diverged; envs without the record left out."""
    return {e: d["diverged"] for e, d in meta.get("per_env", {}).items() if "diverged" in d}


def _diverged_lines(meta: dict) -> list[str]:
    recorded = diverged_cells(meta)
    if not recorded:
        return []
    runs = [f"{e}: {r['run']} (from step {r['step']:,})" for e, rs in recorded.items() for r in rs]
    return [f"- Diverged runs (non-finite losses or metrics): {len(runs)}" + (f": {'; '.join(runs)}" if runs else "")]


def rule_timing(meta: dict, claim) -> str:
    """Whether ``claim``'s rule was fixed before or after this sweep's runs, from its ``fixed`` and the
    sweep's ``finished_at``; empty when the claim records no time."""
    if not claim.fixed_at:
        return ""
    fixed = claim.fixed_at
    commit = claim.fixed.split()[1] if len(claim.fixed.split()) > 1 else ""
    where = f" ({commit})" if commit else ""
    finished = meta.get("finished_at")
    if not finished:
        return f"When the rule was fixed: {fixed[:10]}{where}; these runs' finishing time was not recorded."
    source = f" ({meta['finished_at_source']})" if meta.get("finished_at_source") else ""
    if finished < fixed:
        return (
            f"When the rule was fixed: **after these runs**. It was committed on {fixed[:10]}{where}; the runs "
            f"had finished by {finished[:10]}{source}. Their outcomes were known when it was written: read its "
            "verdicts as post hoc."
        )
    return f"When the rule was fixed: before these runs (committed {fixed[:10]}{where}; the runs finished {finished[:10]})."


def _pm(stat, digits=4) -> str:
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _wall_time_line(meta) -> str:
    per_env = ", ".join(
        f"{e} {d['wall_s']:.1f} s ("
        + (
            f"compiled while the env before it trained, then init {d['compile_s']:.1f} s"
            if d.get("compiled_ahead")
            else f"compile {d['compile_s']:.1f} s"
        )
        + (f", on {d['device']}" if d.get("device") else "")
        + ")"
        for e, d in meta.get("per_env", {}).items()
    )
    wall = meta.get("wall_time_s", float("nan"))
    if meta.get("resumed"):
        return (
            f"- Wall time: {wall:.1f} s in the invocation that finished it (a resumed one: envs finished "
            f"before the interruption are not in it), compile included; per env: {per_env}"
        )
    return f"- Wall time: {wall:.1f} s in all, compile included; per env: {per_env}"


def _ci(stat, name="mean", digits=4) -> str:
    text = stats.interval_text((stat[name], *stat[name + "_ci"]), f".{digits}f", "{point} [no interval]")
    return text + (f" ({stat['diverged']} diverged)" if stat.get("diverged") else "")


def _interval(interval, percent=True) -> str:
    return stats.interval_text(interval, "+.0%" if percent else "+.1f", "no interval (diverged seeds)")


def scope_text(rows) -> str:
    """What every interval of a report covers: training seeds, on each env's fixed evaluation episodes."""
    goals = ", ".join(f"{env} {n}" for env, n in dict.fromkeys((r["env"], r.get("eval_episodes")) for r in rows) if n)
    return (
        "**What the intervals cover:** every interval is over training seeds, each seed's policy evaluated on "
        f"its env's fixed evaluation episodes (goals: {goals or 'not recorded'}), the same episodes for every "
        "cell: the intervals are conditional on those goals, and say nothing of goals outside them."
    )


def _header(spec, rows, meta) -> list[str]:
    """The report's title, what its intervals cover, its run's record, and how its figures were made."""
    k = rows[0]["final_evaluations"] if rows else FINAL_EVALUATIONS
    return [
        f"# Results of sweep `{spec.name}`",
        "",
        *([spec.description.strip(), ""] if spec.description.strip() else []),
        scope_text(rows),
        "",
        f"- Command: `{meta['command']}`" if meta.get("command") else "- Command: not recorded",
        f"- Device{' of the invocation that finished it' if meta.get('resumed') else ''}: "
        f"{meta.get('device')} ({meta.get('platform')}), jax {meta.get('jax_version')}",
        _wall_time_line(meta),
        *_diverged_lines(meta),
        *(
            [
                f"- Questions: asked of these results on {meta['claims_asked']['at'][:10]}, after the runs, from "
                f"`{meta['claims_asked']['from']}` (the metrics are the runs' own); each says below when its rule "
                "was fixed."
            ]
            if meta.get("claims_asked")
            else []
        ),
        f"- Seeds {', '.join(map(str, spec.seeds))} ({len(spec.seeds)} per cell). A run's final metric is "
        + (
            f"the mean over its **last {k} evaluations** (fixed horizon, deterministic policy); the last evaluation "
            "alone is the snapshot column. "
            if k > 1
            else "its **last evaluation** (fixed horizon, deterministic policy), as the snapshot column is. "
        )
        + "Steady-state error, sound: mean error over the last N steps of an evaluation episode; "
        "authors': the error at the step their episode would end. Brackets: percentile-bootstrap intervals over "
        f"seeds ({stats.REPS:,} resamples, bootstrap seed {stats.SEED}): 95 % for the mean, median and IQM "
        "(interquartile mean) over seeds and the median per-seed reduction; "
        f"{_table_level(rows)} for the reductions and return changes that decide a verdict. A verdict marked borderline is another under some of "
        f"{stats.RESEEDS} other bootstrap seeds (its rate beside it); under {stats.MIN_SEEDS} seeds there is no "
        "verdict (too few seeds). P(better): the probability that a random seed of the strategy leaves less error "
        "than a random seed of no adviser. Seeds halved: seeds on which it left at most half of no adviser's error "
        "on the same seed. With few seeds (under about 20) a percentile bootstrap is too narrow rather than too "
        "wide: read such intervals and verdicts as provisional.",
        "",
    ]


def level_text(level: float, strategies: int) -> str:
    """How an interval's level is printed: "95 %", or "98.3 % (Bonferroni over 3)"."""
    if strategies <= 1 or abs(level - (1 - stats.ALPHA)) < 1e-9:
        return f"{100 * level:.0f} %"
    return f"{100 * level:.1f} % (Bonferroni over {strategies})"


def _rule_lines() -> list[str]:
    return [
        "The rule, for every question below: per strategy, the paired bootstrap interval over seeds of the "
        "reduction (1 - mean error / no adviser's: a ratio of means, the figure the verdict uses) and of the mean "
        "per-seed return change, at 1 - 0.05/m for the m strategies judged against one baseline (Bonferroni). The "
        "error half is **held** when the whole interval lies above the question's threshold, **did not hold** when "
        "below, **inconclusive** when it straddles it; the return half likewise against a fall of the question's "
        "margin of no adviser's mean return. A strategy holds when both halves hold and fails when either fails; "
        "the claim holds when some strategy holds, fails when every one fails, and is inconclusive otherwise. A "
        "diverged seed (a non-finite metric) is counted and shown as 'k diverged'; it leaves its strategy without "
        f"an interval, so inconclusive, never held. Beside each verdict, {DECIDING_RULE}. Beside the ratio of means, "
        "the per-seed picture: the median over seeds of each seed's own reduction (1 - its error / no adviser's on "
        "that seed), 95 % interval; it decides nothing.",
        "",
    ]


def _every_strategy(rows, v, claim_name: str) -> str:
    """Each strategy judged for one verdict: its reduction interval and its own verdict on the claim."""
    judged = [r for r in rows if (r["env"], r["algorithm"]) == (v["env"], v["algorithm"]) and "verdict" in r]
    return "; ".join(
        f"{r['strategy']}: {_interval(r['reduction_interval'])}, {r['claims'][claim_name]['verdict']['both']}"
        for r in judged
    )


def _claim_lines(claim, verdicts, meta, rows=()) -> list[str]:
    """One claim: its question, threshold and source, and each env and algorithm's verdict, with
    every strategy's figure beside the deciding one's."""
    metric = "steady-state error (sound)" if claim.metric == "steady_state_error" else "final error (the authors')"
    threshold = "any reduction" if claim.threshold == 0 else f"a reduction of at least {100 * claim.threshold:g} %"
    lines = [
        f"## {claim.question}",
        "",
        f"Source: {claim.source}. Tested as: {threshold} of the {metric} against no adviser, with a return no "
        f"lower than no adviser's by more than {100 * claim.return_margin:g} % of its magnitude.",
        "",
    ]
    timing = rule_timing(meta, claim)
    lines += [timing, ""] if timing else []
    for v in verdicts:
        level = level_text(v["reduction_interval"]["level"], v["strategies_judged"])
        halves = v["strategy_verdict"]
        if v["verdict"] == stats.TOO_FEW:
            lines.append(
                f"- **{v['env']}, {v['algorithm']}: no verdict, {stats.TOO_FEW}** ({v['seeds']}; a verdict needs "
                f"{stats.MIN_SEEDS}). The strategy with the highest interval: {v['best']}: reduction "
                f"{_interval(v['reduction_interval'])} ({level} interval over {v['seeds']} seeds: their spread, not an "
                "interval to judge by)."
            )
            continue
        every = _every_strategy(rows, v, claim.name)
        lines.append(
            f"- **{v['env']}, {v['algorithm']}: {verdict_text(v['verdict'], v['flip_rate'])}.** Decided by {v['best']}"
            f"{pick_text(v)}: "
            f"reduction {_interval(v['reduction_interval'])}, return change "
            f"{_interval(v['return_change_interval'], percent=False)} ({level} intervals; error half {halves['error']}, "
            f"return half {halves['return']})." + (f" Every strategy judged: {every}." if every else "")
        )
    return lines + [""]


def _claims(spec, rows, meta) -> list[str]:
    """Every claim the spec asks, with the rule that judges them."""
    lines = _rule_lines() + [deciding_rule_timing(meta), ""]
    for claim in claims_lib.declared(spec):
        lines += _claim_lines(claim, claims(rows, claim.name), meta, rows)
    return lines


def _row_cells(r, names: list) -> list[str]:
    """One strategy's cells of the final table (``names``: the claims, one verdict column each)."""
    if "verdict" in r:
        judged = [
            _interval(r["reduction_interval"]),
            _interval(r["median_reduction_interval"]),
            f"{r['probability_of_improvement']:.2f}",
            f"{r['seeds_halved']}/{len(r['seeds'])}",
            _interval(r["return_change_interval"], percent=False),
        ] + [f"{v['both']} ({v['error']}, {v['return']})" for v in (r["claims"][n]["verdict"] for n in names)]
    else:
        judged = ["", "", "", "", ""] + ["baseline"] * len(names)
    return [
        r["env"],
        r["algorithm"],
        r["strategy"],
        _ci(r["steady_state_error"]),
        _ci(r["steady_state_error"], "median"),
        _ci(r["steady_state_error"], "iqm"),
        _pm(r["steady_state_error_snapshot"]),
        *judged,
        _pm(r["final_error"]),
        _pm(r["success_rate"], 2),
        _pm(r["episode_return"], 1),
    ]


def _table_level(rows) -> str:
    """The level of the table's verdict intervals, named (one per table where every group judges as many strategies)."""
    judged = [r for r in rows if "reduction_interval" in r]
    counts = {sum(1 for x in judged if (x["env"], x["algorithm"]) == (r["env"], r["algorithm"])) for r in judged}
    if len(counts) != 1:
        return "Bonferroni over each group's strategies"
    return level_text(judged[0]["reduction_interval"]["level"], counts.pop())


def markdown(spec, rows, meta) -> str:
    names = [c.name for c in claims_lib.declared(spec)]
    lines = _header(spec, rows, meta) + _claims(spec, rows, meta)
    level = _table_level(rows)
    lines += [
        "## Final table",
        "",
        "| env | algorithm | strategy | steady-state error (sound), mean [95 %] | median [95 %] | IQM [95 %] | "
        f"snapshot (last evaluation) | reduction vs no adviser [{level}] | median per-seed reduction [95 %] | "
        f"P(better) | seeds halved | return change [{level}] | "
        + " | ".join(f"verdict, {n} (error, return)" for n in names)
        + " | final error (authors) | success | return |",
        "|---|---|---|---|---|---|---|---|---|---:|---:|---|" + "---|" * len(names) + "---|---|---|",
    ]
    for r in rows:
        lines.append("| " + " | ".join(_row_cells(r, names)) + " |")
    lines += [
        "",
        "Figures: `curves.png` (error and return against episode, per env and algorithm), "
        "`pid_response.png` (the second-order error model e'' = a0 e + a1 e' + B eps of docs/method.md under "
        "stable, marginal and unstable PID gains)"
        + (
            ", `fake_goals.png` (a trained actor's trajectory and the adviser's fake goals)"
            if "mass_spring_damper" in spec.envs
            else ""
        )
        + ".",
    ]
    return "\n".join(lines) + "\n"


def public(rows: list[dict]) -> list[dict]:
    """The rows as results.json keeps them: without what was kept in memory only (``_reseeded``)."""
    return [
        {**r, "claims": {n: {k: v for k, v in c.items() if not k.startswith("_")} for n, c in r["claims"].items()}}
        if "claims" in r
        else r
        for r in rows
    ]


def write(directory: str, spec, cells, arrays: dict, meta: dict) -> str:
    rows = table(spec, cells, arrays, spec.final_evaluations)
    with open(os.path.join(directory, "results.json"), "w") as f:
        json.dump({"rows": public(rows), "claims": all_claims(rows, spec)}, f, indent=2)
    curves(os.path.join(directory, "curves.png"), spec, cells, arrays)
    from aac_jax.design import figures

    figures.pid_error_response(os.path.join(directory, "pid_response.png"))
    path = os.path.join(directory, "RESULTS.md")
    with open(path, "w") as f:
        f.write(markdown(spec, rows, meta))
    return path


def regenerate(directory: str) -> str:
    """Rewrite RESULTS.md, results.json and curves.png of a finished sweep from its saved files alone."""
    return write(directory, *load(directory))


def ask(directory: str, claims, source: str, when: str) -> str:
    """Give a finished sweep the questions ``claims`` (replacing the ones it had), recorded in its
    ``config.json`` as asked at ``when`` from ``source`` (so the report says they came after the
    runs), and regenerate its report.  The metrics are untouched."""
    from aac_jax import files

    path = os.path.join(directory, "config.json")
    meta = read_json(path, "sweep config")
    field(meta, "spec", path)["claims"] = [dataclasses.asdict(c) for c in claims]
    meta["claims_asked"] = {"at": when, "from": source}
    files.write_json(path, meta)
    return regenerate(directory)


def load(directory: str) -> tuple:
    """A finished sweep's spec, cells, per-group evaluation arrays and config, from its saved files."""
    path = os.path.join(directory, "config.json")
    meta = read_json(path, "sweep config")
    try:
        spec = sweep_lib.from_dict(field(meta, "spec", path), path)
        cells = [sweep_lib.Cell(c["her"], spec_of(c["train_adviser"]), c["seed"]) for c in field(meta, "cells", path)]
    except (TypeError, KeyError, AttributeError) as err:
        raise BadInput(f"{path}: this sweep config is damaged ({type(err).__name__}: {err})") from None
    arrays = {}
    for group in sweep_lib.groups(spec):
        metrics_path = os.path.join(directory, group.name, "metrics.json")
        per_episode = field(read_json(metrics_path, "metrics file"), "eval_per_episode", metrics_path, "metrics file")
        try:
            arrays[group.name] = {"eval_" + k: np.asarray(v, np.float64) for k, v in per_episode.items()}
        except (TypeError, ValueError, AttributeError) as err:
            raise BadInput(f"{metrics_path}: this metrics file is damaged ({type(err).__name__})") from None
    return spec, cells, arrays, meta


def curves(path: str, spec, cells, arrays: dict) -> str:
    """Figure (a): per env x algorithm, steady-state error (log) and return against episode, one line per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(group, her) for group in sweep_lib.groups(spec) for her in spec.her]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7), squeeze=False)
    for p, (group, her) in enumerate(panels):
        a = arrays[group.name]
        episodes = np.arange(1, a["eval_steady_state_error"].shape[1] + 1)
        for train_gains in spec.train_advisers:
            index = [
                i for i, c in enumerate(cells) if c.her == her and tuple(c.train_adviser[:3]) == tuple(train_gains[:3])
            ]
            for e, eval_gains in enumerate(spec.eval_advisers):
                label = strategy_name(train_gains, eval_gains).split(" [")[0]
                for row, key in ((0, "steady_state_error"), (1, "episode_return")):
                    per_seed = np.mean(a["eval_" + key][index, :, e], axis=-1)
                    mean, std = per_seed.mean(0), per_seed.std(0)
                    (line,) = axes[row, p].plot(episodes, mean, label=label)
                    low = np.maximum(mean - std, mean * 0.1) if row == 0 else mean - std
                    axes[row, p].fill_between(episodes, low, mean + std, color=line.get_color(), alpha=0.15)
        axes[0, p].set_title(f"{group.env}, {algorithm(group.algo, her)}", fontsize=10)
        if np.any(np.asarray(a["eval_steady_state_error"]) > 0):
            axes[0, p].set_yscale("log")
        axes[0, p].set_ylabel("steady-state error")
        axes[1, p].set_ylabel("return")
        axes[1, p].set_xlabel("episode")
        for ax in axes[:, p]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, path, dpi=90)
