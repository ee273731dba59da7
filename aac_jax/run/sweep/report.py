"""RESULTS.md, results.json and curves.png of a sweep, computed from its metrics only.

A *strategy* is a (training adviser, evaluation adviser) pair; with the paper's two
advisers they are its four: no adviser, evaluate adviser, train adviser, train +
evaluate adviser.  The *algorithm* is the agent without HER (SAC, TD3) or with it (SAC+HER,
TD3+HER).  The claim
checked per env and algorithm is the paper's: some adviser strategy cuts the final
steady-state error (the sound metric) by at least half against no adviser, without
a lower return.

The rule (:mod:`aac_jax.run.stats`; each RESULTS.md says whether it was fixed before or after
the runs it judges, from the sweep's ``finished_at``):

* a run's final metric is the mean over its last K evaluations (the spec's ``final_evaluations``,
  by default ``FINAL_EVALUATIONS``; the last snapshot alone stays as a column);
* per strategy, the paired bootstrap interval over seeds of the reduction ``1 - mean(advised)
  / mean(no adviser)`` of the steady-state error, and of the mean per-seed return change, at
  level ``1 - 0.05 / m`` for the ``m`` strategies judged against one baseline (Bonferroni);
* the error half holds when that interval lies above ``CLAIM_REDUCTION``, fails below it, and
  is inconclusive across it; the return half likewise against ``-RETURN_MARGIN`` x |the
  baseline's mean return| (a lower return only by more than 5 % counts as lower);
* a strategy holds when both halves hold, fails when either fails; the claim holds when some
  strategy holds, fails when every one fails, and is inconclusive otherwise;
* a diverged seed (a non-finite metric) is counted, shown as "k diverged", and leaves its
  strategy's intervals NaN, so its verdict is inconclusive, never held.

Beside the ratio of means that the verdict uses, each row gives the per-seed picture: the
median over seeds of the per-seed reduction, with its 95 % interval.
"""

from __future__ import annotations

import json
import os

import numpy as np

from aac_jax.advising.specs import Gains, spec_of
from aac_jax.core import config as config_lib
from aac_jax.errors import BadInput
from aac_jax.files import field, read_json, save_figure
from aac_jax.run import stats
from aac_jax.run.sweep import spec as sweep_lib


def algorithm(algo: str, her: str) -> str:
    """The table's name of an agent with a HER setting: SAC, SAC+HER, TD3, TD3+HER, ... (the
    agent's registered label)."""
    from aac_jax import agents

    return agents.label(algo) + ("+HER" if her == "future" else "")


CLAIM_REDUCTION = 0.5
"""The paper's claim: the steady-state error at least halved."""
RETURN_MARGIN = 0.05
"""The return half: no lower return than the baseline's by more than this fraction of its magnitude."""
FINAL_EVALUATIONS = sweep_lib.FINAL_EVALUATIONS
RULE_COMMITTED = "2026-12-16T14:38:27Z"
"""When the verdict rule above was committed (7e99f3e): a sweep that finished earlier was judged
by a rule written after its outcomes were seen, and its RESULTS.md says so."""


def strategy_name(train_gains, eval_gains) -> str:
    trained, evaluated = not spec_of(train_gains).is_identity, not spec_of(eval_gains).is_identity
    name = {
        (False, False): "no adviser",
        (False, True): "evaluate adviser",
        (True, False): "train adviser",
        (True, True): "train + evaluate adviser",
    }[(trained, evaluated)]
    return f"{name} [train {spec_of(train_gains).label}, eval {spec_of(eval_gains).label}]"


HALVED = 0.5
"""A seed counts as helped when a strategy leaves at most this fraction of no adviser's error."""


def same_adviser(a, b) -> bool:
    """One training strategy: PIDs of equal (Kp, Ki, Kd) (T aside), or equal specs of another kind."""
    a, b = spec_of(a), spec_of(b)
    if isinstance(a, Gains) and isinstance(b, Gains):
        return tuple(a[:3]) == tuple(b[:3])
    return a == b


def _stats(values) -> dict:
    values = np.asarray(values, np.float64)
    out = {"mean": float(np.mean(values)), "std": float(np.std(values)), "median": float(np.median(values))}
    for name, statistic in (("mean", stats.mean), ("median", stats.median), ("iqm", stats.iqm)):
        interval = stats.bootstrap(statistic, values)
        out[name + "_ci"] = [interval.low, interval.high]
    out["iqm"] = float(stats.iqm(values))
    out["per_seed"] = values.tolist()
    out["diverged"] = stats.diverged(values)
    return out


def seeds_halved(row: dict, baseline: dict) -> int:
    """Seeds on which ``row``'s steady-state error is at most half of ``baseline``'s on the same seed."""
    base = dict(zip(baseline["seeds"], baseline["steady_state_error"]["per_seed"]))
    return int(sum(v <= HALVED * base[s] for s, v in zip(row["seeds"], row["steady_state_error"]["per_seed"])))


def _judge(row: dict, baseline: dict, strategies: int) -> None:
    """The row's paired intervals against ``baseline`` and its verdict (the module's rule)."""
    if row["seeds"] != baseline["seeds"]:
        raise BadInput(f"{row['strategy']}: its seeds {row['seeds']} are not the baseline's {baseline['seeds']}")
    level = 1 - stats.ALPHA / max(strategies, 1)
    base, advised = (np.asarray(r["steady_state_error"]["per_seed"]) for r in (baseline, row))
    base_return, advised_return = (np.asarray(r["episode_return"]["per_seed"]) for r in (baseline, row))
    cut = stats.bootstrap(stats.reduction, base, advised, level=level)
    change = stats.bootstrap(stats.mean_difference, base_return, advised_return, level=level)
    row["median_reduction_interval"] = stats.bootstrap(stats.median_reduction, base, advised).as_dict()
    margin = -RETURN_MARGIN * abs(baseline["episode_return"]["mean"])
    error_half, return_half = stats.verdict(cut, CLAIM_REDUCTION), stats.verdict(change, margin)
    row["reduction_interval"] = cut.as_dict()
    row["return_change_interval"] = change.as_dict()
    row["return_margin"] = margin
    row["probability_of_improvement"] = stats.probability_of_improvement(advised, base)
    row["verdict"] = {"error": error_half, "return": return_half, "both": stats.combine(error_half, return_half)}


def table(spec, cells, arrays: dict, k: int = FINAL_EVALUATIONS) -> list[dict]:
    """One row per env x algorithm x strategy: the mean of the last ``k`` evaluations per seed
    (and the last one alone), with intervals over seeds, reductions and verdicts."""
    rows = []
    for program in sweep_lib.groups(spec):
        a, env = arrays[program.name], program.env
        for her in spec.her:
            group, baseline = [], None
            for train_gains in spec.train_advisers:
                index = [i for i, c in enumerate(cells) if c.her == her and same_adviser(c.train_adviser, train_gains)]
                for e, eval_gains in enumerate(spec.eval_advisers):
                    final = lambda m: np.mean(stats.last_k_mean(a["eval_" + m][index, :, e], k), axis=-1)  # noqa: E731
                    row = {
                        "env": env,
                        "algorithm": algorithm(program.algo, her),
                        "strategy": strategy_name(train_gains, eval_gains),
                        "train_adviser": list(train_gains),
                        "eval_adviser": list(eval_gains),
                        "seeds": [cells[i].seed for i in index],
                        "final_evaluations": int(min(k, a["eval_steady_state_error"].shape[1])),
                        "steady_state_error": _stats(final("steady_state_error")),
                        "steady_state_error_snapshot": _stats(
                            np.mean(a["eval_steady_state_error"][index, -1, e], axis=-1)
                        ),
                        "final_error": _stats(final("final_error")),
                        "success_rate": _stats(final("success_rate")),
                        "episode_return": _stats(final("episode_return")),
                    }
                    if spec_of(train_gains).is_identity and spec_of(eval_gains).is_identity:
                        baseline = row
                    group.append(row)
            if baseline is not None:
                advised = [r for r in group if r is not baseline]
                for row in group:
                    for m in ("steady_state_error", "final_error", "steady_state_error_snapshot"):
                        row[m + "_reduction"] = 1.0 - row[m]["mean"] / max(baseline[m]["mean"], 1e-12)
                for row in advised:
                    row["seeds_halved"] = seeds_halved(row, baseline)
                    _judge(row, baseline, len(advised))
            rows += group
    return rows


def claims(rows: list[dict]) -> list[dict]:
    verdicts = []
    for env in dict.fromkeys(r["env"] for r in rows):
        for algorithm in dict.fromkeys(r["algorithm"] for r in rows if r["env"] == env):
            group = [r for r in rows if r["env"] == env and r["algorithm"] == algorithm]
            base = next((r for r in group if r["strategy"].startswith("no adviser")), None)
            advised = [r for r in group if r is not base and "verdict" in r]
            if base is None or not advised:
                continue
            verdict = stats.any_held([r["verdict"]["both"] for r in advised])
            # the strategy quoted: one that held, else the one whose reduction interval reaches highest
            held = [r for r in advised if r["verdict"]["both"] == stats.HELD]
            best = max(held or advised, key=lambda r: _finite_or_lowest(r["reduction_interval"]))
            verdicts.append(
                {
                    "env": env,
                    "algorithm": algorithm,
                    "verdict": verdict,
                    "held": verdict == stats.HELD,
                    "best": best["strategy"],
                    "reduction": best["steady_state_error_reduction"],
                    "reduction_interval": best["reduction_interval"],
                    "return_change": best["episode_return"]["mean"] - base["episode_return"]["mean"],
                    "return_change_interval": best["return_change_interval"],
                    "strategies_judged": len(advised),
                }
            )
    return verdicts


def diverged_cells(meta: dict) -> dict:
    """Per env (group) of a sweep, the runs its timing record says diverged; envs without the record left out."""
    return {e: d["diverged"] for e, d in meta.get("per_env", {}).items() if "diverged" in d}


def _diverged_lines(meta: dict) -> list[str]:
    recorded = diverged_cells(meta)
    if not recorded:
        return []
    runs = [f"{e}: {r['run']} (from step {r['step']:,})" for e, rs in recorded.items() for r in rs]
    return [f"- Diverged runs (non-finite losses or metrics): {len(runs)}" + (f": {'; '.join(runs)}" if runs else "")]


def _finite_or_lowest(interval: dict) -> tuple:
    """Order intervals by their lower end then point; a NaN one (diverged seeds) comes last."""
    return tuple(v if np.isfinite(v) else -np.inf for v in (interval["low"], interval["point"]))


def rule_timing(meta: dict) -> str:
    """Whether the verdict rule was fixed before or after this sweep's runs, from its ``finished_at``."""
    finished = meta.get("finished_at")
    if not finished:
        return "When the rule was fixed: not recorded for these runs (their config.json has no finished_at)."
    source = f" ({meta['finished_at_source']})" if meta.get("finished_at_source") else ""
    if finished < RULE_COMMITTED:
        return (
            f"When the rule was fixed: **after these runs**. It was committed on {RULE_COMMITTED[:10]}; the runs "
            f"had finished by {finished[:10]}{source}. Their outcomes were known when it was written: read its "
            "verdicts as post hoc."
        )
    return f"When the rule was fixed: before these runs (committed {RULE_COMMITTED[:10]}; the runs finished {finished[:10]})."


def _pm(stat, digits=4) -> str:
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _wall_time_line(meta) -> str:
    per_env = ", ".join(
        f"{e} {d['wall_s']:.1f} s (compile {d['compile_s']:.1f} s"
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


def _header(spec, rows, meta) -> list[str]:
    """The report's title, its run's record, and how its figures were made."""
    k = rows[0]["final_evaluations"] if rows else FINAL_EVALUATIONS
    return [
        f"# Results of sweep `{spec.name}`",
        "",
        spec.description.strip(),
        "",
        f"- Command: `{meta.get('command') or 'aac-jax sweep'}`",
        f"- Device{' of the invocation that finished it' if meta.get('resumed') else ''}: "
        f"{meta.get('device')} ({meta.get('platform')}), jax {meta.get('jax_version')}",
        _wall_time_line(meta),
        *_diverged_lines(meta),
        f"- Seeds {', '.join(map(str, spec.seeds))} ({len(spec.seeds)} per cell). A run's final metric is "
        + (
            f"the mean over its **last {k} evaluations** (fixed horizon, deterministic policy); the last evaluation "
            "alone is the snapshot column. "
            if k > 1
            else "its **last evaluation** (fixed horizon, deterministic policy), as the snapshot column is. "
        )
        + "Steady-state error, sound: mean error over the last N steps of an evaluation episode; "
        "authors': the error at the step their episode would end. Brackets: 95 % percentile-bootstrap intervals "
        f"over seeds ({stats.REPS} resamples, seed {stats.SEED}); mean, median and IQM (interquartile mean) over "
        "seeds. P(better): the probability that a random seed of the strategy leaves less error than a random seed "
        "of no adviser. Seeds halved: seeds on which it left at most half of no adviser's error on the same seed. "
        "With few seeds (under about 20) a percentile bootstrap is too narrow rather than too wide: read such "
        "intervals and verdicts as provisional.",
        "",
    ]


def _claims(verdicts, meta) -> list[str]:
    """The claim, the rule that judges it, and each env and algorithm's verdict."""
    lines = [
        "## Did the paper's claim hold?",
        "",
        f"Claim: some adviser strategy cuts the sound steady-state error by at least {CLAIM_REDUCTION:.0%} "
        "against no adviser, without a lower return. The rule: per strategy, the paired "
        "bootstrap interval over seeds of the reduction (1 - mean error / no adviser's: a ratio of means, the "
        "figure the verdict uses) and of the mean per-seed "
        "return change, at 1 - 0.05/m for the m strategies judged against one baseline (Bonferroni). The error "
        f"half is **held** when the whole interval lies above {CLAIM_REDUCTION:.0%}, **did not hold** when below, "
        f"**inconclusive** when it straddles it; the return half likewise against a fall of {RETURN_MARGIN:.0%} of "
        "no adviser's mean return. A strategy holds when both halves hold and fails when either fails; the claim "
        "holds when some strategy holds, fails when every one fails, and is inconclusive otherwise. A diverged seed "
        "(a non-finite metric) is counted and shown as 'k diverged'; it leaves its strategy without an interval, "
        "so inconclusive, never held. Beside the ratio of means, the per-seed picture: the median over seeds of "
        "each seed's own reduction (1 - its error / no adviser's on that seed), 95 % interval; it decides nothing.",
        "",
        rule_timing(meta),
        "",
    ]
    for v in verdicts:
        level = v["reduction_interval"]["level"]
        lines.append(
            f"- **{v['env']}, {v['algorithm']}: {v['verdict']}.** {'Held by' if v['held'] else 'Closest'}: "
            f"{v['best']}: reduction {_interval(v['reduction_interval'])}, return change "
            f"{_interval(v['return_change_interval'], percent=False)} ({level:.1%} intervals, "
            f"{v['strategies_judged']} strategies judged)."
        )
    return lines


def _row_cells(r) -> list[str]:
    """One strategy's cells of the final table."""
    if "verdict" in r:
        v = r["verdict"]
        judged = [
            _interval(r["reduction_interval"]),
            _interval(r["median_reduction_interval"]),
            f"{r['probability_of_improvement']:.2f}",
            f"{r['seeds_halved']}/{len(r['seeds'])}",
            _interval(r["return_change_interval"], percent=False),
            f"{v['both']} ({v['error']}, {v['return']})",
        ]
    else:
        judged = ["", "", "", "", "", "baseline"]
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


def markdown(spec, rows, verdicts, meta) -> str:
    lines = _header(spec, rows, meta) + _claims(verdicts, meta)
    lines += [
        "",
        "## Final table",
        "",
        "| env | algorithm | strategy | steady-state error (sound), mean [95 %] | median [95 %] | IQM [95 %] | "
        "snapshot (last evaluation) | reduction vs no adviser [Bonferroni] | median per-seed reduction [95 %] | "
        "P(better) | seeds halved | return change [Bonferroni] | verdict (error, return) | final error (authors) | "
        "success | return |",
        "|---|---|---|---|---|---|---|---|---|---:|---:|---|---|---|---|---|",
    ]
    for r in rows:
        cells = _row_cells(r)
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Figures: `curves.png` (error and return against episode, per env and algorithm), "
        "`pid_response.png` (the paper's error model under stable, marginal and unstable PID gains)"
        + (
            ", `fake_goals.png` (a trained actor's trajectory and the adviser's fake goals)"
            if "mass_spring_damper" in spec.envs
            else ""
        )
        + ".",
    ]
    return "\n".join(lines) + "\n"


def write(directory: str, spec, cells, arrays: dict, meta: dict) -> str:
    rows = table(spec, cells, arrays, spec.final_evaluations)
    verdicts = claims(rows)
    with open(os.path.join(directory, "results.json"), "w") as f:
        json.dump({"rows": rows, "claims": verdicts}, f, indent=2)
    curves(os.path.join(directory, "curves.png"), spec, cells, arrays)
    from aac_jax.design import figures

    figures.pid_error_response(os.path.join(directory, "pid_response.png"))
    path = os.path.join(directory, "RESULTS.md")
    with open(path, "w") as f:
        f.write(markdown(spec, rows, verdicts, meta))
    return path


def regenerate(directory: str) -> str:
    """Rewrite RESULTS.md, results.json and curves.png of a finished sweep from its saved files alone."""
    return write(directory, *load(directory))


def load(directory: str) -> tuple:
    """A finished sweep's spec, cells, per-group evaluation arrays and config, from its saved files."""
    path = os.path.join(directory, "config.json")
    meta = read_json(path, "sweep config")
    try:
        spec = sweep_lib.SweepSpec(**{k: config_lib.tuplify(v) for k, v in field(meta, "spec", path).items()})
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
