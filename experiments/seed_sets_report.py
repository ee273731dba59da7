"""One sweep spec run on disjoint seed sets, side by side: each question the spec asks, each set's
verdict and whether the sets agree (the planned analysis), then the analyses added after the runs:
the verdicts on all seeds pooled and, with ``--baseline``, those a smaller sweep of the spec gave.

    python experiments/seed_sets_report.py --set a=results/paper32/paper32_a \\
        --set b=results/paper32/paper32_b --baseline results/beyond/sweeps/paper --out results/paper32

Reads each sweep's ``results.json`` and ``config.json`` (as ``aac-jax sweep`` wrote them under the
verdict rule of ``aac_jax.run.sweep.report``); refuses sets that share a seed or differ in anything
but their seeds. The pooled verdicts are that same rule on every set's per-seed metrics together,
so a pooled verdict is held or did not hold only where its own interval clears the threshold:
where the sets disagree, no vote between them decides it.

Which analyses were planned: :data:`ANALYSES` records the commit and time at which each was
written; the page sets each against when the runs finished, so an analysis written after them is
labelled as such and never leads the page. Writes ``<out>/RESULTS.md`` and ``<out>/seed_sets.json``.
``--check`` only says whether RESULTS.md is current.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from typing import Annotated, NamedTuple, Optional

import numpy as np
import tyro

from aac_jax.cli import parse_script
from aac_jax.files import check_page, write_text
from aac_jax.reports import stats
from aac_jax.reports.stats import interval_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Analysis(NamedTuple):
    """An analysis of this page, and when it was written."""

    name: str
    commit: str
    written: str
    """The commit's time (ISO, UTC)."""


ANALYSES = {
    "sets": Analysis("each set alone, and whether the sets agree", "8364676", "2026-12-16T17:08:13Z"),
    "pooled": Analysis("both sets pooled", "ce54d6e", "2026-12-23T13:52:53Z"),
    "baseline": Analysis("against the smaller sweep of the spec", "ce54d6e", "2026-12-23T13:52:53Z"),
}
"""When each analysis was committed (``git log`` of this file: 8364676 wrote the first, ce54d6e the others)."""


class SetError(ValueError):
    pass


def load_set(directory: str) -> dict:
    from aac_jax.files import read_json

    results = read_json(os.path.join(directory, "results.json"), "sweep results")
    config = read_json(os.path.join(directory, "config.json"), "sweep config")
    return {"dir": directory, "results": results, "config": config}


def check_sets(sets: dict) -> None:
    """Disjoint seeds, and the same spec otherwise (envs, cells, training settings, questions)."""
    names = list(sets)
    seeds = {n: set(sets[n]["config"]["spec"]["seeds"]) for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            shared = seeds[a] & seeds[b]
            if shared:
                raise SetError(f"sets {a} and {b} share seeds {sorted(shared)[:5]}: they are not disjoint")

    def shape(s):
        spec = dict(s["config"]["spec"])
        for key in ("seeds", "name", "description"):
            spec.pop(key, None)
        return json.dumps(spec, sort_keys=True)

    first = shape(sets[names[0]])
    for n in names[1:]:
        if shape(sets[n]) != first:
            raise SetError(f"set {n} is not the spec of set {names[0]} on other seeds")


def _key(row: dict) -> tuple:
    return row["env"], row["algorithm"], row["strategy"]


def pooled(sets: dict) -> dict:
    """The sweep rule's rows and claims on the seeds of every set together (checked disjoint and of
    one spec): each set's per-seed evaluation arrays are stacked, cell by cell."""
    from aac_jax.run.sweep import report as sweep_report
    from aac_jax.run.sweep import verdicts as sweep_verdicts

    loaded = [sweep_report.load(s["dir"]) for s in sets.values()]
    spec = loaded[0][0]
    cells = [c for _, set_cells, _, _ in loaded for c in set_cells]
    arrays = {
        group: {key: np.concatenate([a[group][key] for _, _, a, _ in loaded]) for key in loaded[0][2][group]}
        for group in loaded[0][2]
    }
    rows = sweep_verdicts.table(spec, cells, arrays, spec.final_evaluations)
    return {"rows": sweep_report.public(rows), "claims": sweep_verdicts.all_claims(rows, spec), "spec": spec}


def _by(entries: list, *keys) -> dict:
    return {tuple(e[k] for k in keys): e for e in entries}


def _strategy_verdict(row: dict, claim: str) -> str:
    return row["claims"][claim]["verdict"]["both"] if "claims" in row else "baseline"


def report(sets: dict, baseline: dict | None = None) -> dict:
    """Per question, each set's verdicts matched by (env, algorithm), with agreement, the pooled
    verdict and the baseline sweep's; and every strategy row of every set and pooled."""
    from aac_jax.run.sweep import claims as claims_lib

    names = list(sets)
    together = pooled(sets)
    questions = claims_lib.declared(together["spec"])
    per_set = {n: _by(sets[n]["results"]["claims"], "claim", "env", "algorithm") for n in names}
    pooled_claims = _by(together["claims"], "claim", "env", "algorithm")
    base_claims = _by(baseline["results"]["claims"], "claim", "env", "algorithm") if baseline else {}
    claims = []
    for q in questions:
        verdicts = []
        for key in [k for k in per_set[names[0]] if k[0] == q.name]:
            entries = {n: per_set[n][key] for n in names}
            base = base_claims.get(key)
            verdicts.append(
                {
                    "key": list(key[1:]),
                    "sets": entries,
                    "agree": len({e["verdict"] for e in entries.values()}) == 1,
                    "pooled": pooled_claims[key],
                    "baseline_verdict": None if base is None else base["verdict"],
                }
            )
        claims.append({"claim": dataclasses.asdict(q), "verdicts": verdicts})
    rows_by_set = {n: _by(sets[n]["results"]["rows"], "env", "algorithm", "strategy") for n in names}
    pooled_rows = _by(together["rows"], "env", "algorithm", "strategy")
    base_rows = _by(baseline["results"]["rows"], "env", "algorithm", "strategy") if baseline else {}
    rows = []
    for key in rows_by_set[names[0]]:
        entries = {n: rows_by_set[n][key] for n in names}
        judged = "claims" in entries[names[0]]
        rows.append(
            {
                "key": list(key),
                "sets": entries,
                "pooled": pooled_rows[key],
                "agree": {q.name: len({_strategy_verdict(e, q.name) for e in entries.values()}) == 1 for q in questions}
                if judged
                else None,
                "baseline_verdict": {q.name: _strategy_verdict(base_rows[key], q.name) for q in questions}
                if key in base_rows and judged
                else None,
            }
        )
    judged = [r for r in rows if r["agree"] is not None]
    finished = {n: sets[n]["config"].get("finished_at") for n in names}
    return {
        "sets": {
            n: {"dir": os.path.relpath(sets[n]["dir"], ROOT), "seeds": sets[n]["config"]["spec"]["seeds"]}
            for n in names
        },
        "spec": " and ".join(dict.fromkeys(sets[n]["config"]["spec"]["name"] for n in names)),
        "claims": claims,
        "rows": rows,
        "agreement": {
            q.name: {
                "claims_agree": sum(v["agree"] for v in c["verdicts"]),
                "claims_judged": len(c["verdicts"]),
                "rows_agree": sum(r["agree"][q.name] for r in judged),
                "rows_judged": len(judged),
            }
            for q, c in zip(questions, claims)
        },
        "analyses": {
            name: {**a._asdict(), "planned": all(f and a.written < f for f in finished.values())}
            for name, a in ANALYSES.items()
            if name != "baseline" or baseline
        },
        "finished_at": finished,
        "pooled_seeds": sum(len(sets[n]["config"]["spec"]["seeds"]) for n in names),
        "devices": {n: sets[n]["config"].get("device") for n in names},
        "baseline": None
        if baseline is None
        else {
            "dir": os.path.relpath(baseline["dir"], ROOT),
            "seeds": len(baseline["config"]["spec"]["seeds"]),
            "wall_s": baseline["config"].get("wall_time_s"),
            "device": baseline["config"].get("device"),
        },
        "wall_s": {n: sets[n]["config"].get("wall_time_s") for n in names},
        "scope": _scope(together["rows"]),
    }


def _scope(rows: list) -> str:
    from aac_jax.run.sweep import report as sweep_report

    return sweep_report.scope_text(rows)


def _seeds(seeds: list) -> str:
    return f"{seeds[0]}..{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))


def _ci(row: dict, key: str = "steady_state_error") -> str:
    m = row[key]
    return interval_text((m["mean"], *m["mean_ci"]), ".4f")


def _reduction(row: dict, claim: str) -> str:
    return interval_text(row["claims"][claim]["reduction_interval"]) if "claims" in row else "baseline"


def _claim_cell(c: dict) -> str:
    """A claim's verdict with the strategy that decides it and that strategy's interval."""
    from aac_jax.run.sweep import verdicts as sweep_verdicts

    if c["verdict"] == stats.TOO_FEW:
        return f"{stats.TOO_FEW} ({c['seeds']})"
    verdict = sweep_verdicts.verdict_text(c["verdict"], c.get("flip_rate", 0.0))
    return f"{verdict}: {c['best'].split(' [')[0]}{sweep_verdicts.pick_text(c, short=True)}, {interval_text(c['reduction_interval'])}"


def _row_verdict(row: dict, claim: str) -> str:
    from aac_jax.run.sweep import verdicts as sweep_verdicts

    if "claims" not in row:
        return "baseline"
    c = row["claims"][claim]
    return sweep_verdicts.verdict_text(c["verdict"]["both"], c.get("flip_rate", 0.0))


def _when(r: dict, name: str) -> str:
    a = r["analyses"][name]
    last = max(f for f in r["finished_at"].values() if f) if any(r["finished_at"].values()) else None
    if a["planned"]:
        return f"planned before the runs: written in commit {a['commit']} ({a['written'][:10]}), the runs finished {last[:16]}Z"
    return (
        f"**added after the runs**: written in commit {a['commit']} at {a['written'][:16]}Z, the runs had finished "
        f"at {last[:16] if last else 'an unrecorded time'}Z; read it as post hoc"
    )


def _level(claim_entry: dict) -> str:
    from aac_jax.run.sweep import report as sweep_report

    return sweep_report.level_text(claim_entry["reduction_interval"]["level"], claim_entry["strategies_judged"])


def _header(r: dict) -> list[str]:
    names = list(r["sets"])
    sets_text = "; ".join(
        f"set {n}: `{s['dir']}`, seeds {_seeds(s['seeds'])} ({len(s['seeds'])})" for n, s in r["sets"].items()
    )
    devices = ", ".join(f"{n}: {r['devices'][n] or 'unknown'}" for n in names)
    cost = ", ".join(f"{n}: {r['wall_s'][n]:.0f} s" for n in names if r["wall_s"][n] is not None)
    b = r["baseline"]
    if b and b["wall_s"]:
        total = sum(w for w in r["wall_s"].values() if w is not None)
        same_card = {r["devices"][n] for n in names} == {b["device"]}
        cost += (
            f"; together {total:.0f} s, {total / b['wall_s']:.1f}x the {b['seeds']}-seed sweep `{b['dir']}` "
            f"({b['wall_s']:.0f} s on {b['device']})"
            if same_card  # a ratio of times holds only on one card
            else f"; together {total:.0f} s; the {b['seeds']}-seed sweep `{b['dir']}` took {b['wall_s']:.0f} s on "
            f"{b['device']}, another card, so the two times are not compared"
        )
    first = r["claims"][0]["verdicts"][0]["sets"][names[0]] if r["claims"] and r["claims"][0]["verdicts"] else None
    level = _level(first) if first else "the Bonferroni level"
    return [
        f"# {r['spec']}: one sweep on disjoint seed sets\n",
        f"{sets_text}. Devices: {devices}. Wall time, compile included: {cost or 'not recorded'}.\n",
        r["scope"] + "\n",
        "Each set's figures and verdicts are its own sweep's (`aac_jax.run.sweep.report`): the final metric is the "
        f"mean over the last evaluations; a verdict's interval is the reduction paired by seed, at {level} (the "
        f"m strategies judged against no adviser); error means are 95 %. Bootstraps: {stats.REPS:,} resamples, "
        f"bootstrap seed {stats.SEED}; a verdict marked borderline is another under some of {stats.RESEEDS} other "
        f"bootstrap seeds, and under {stats.MIN_SEEDS} seeds there is none. A verdict is 'held' when the interval lies "
        "above the question's threshold, 'did not hold' below, 'inconclusive' when it straddles it; beside each "
        "verdict is the strategy that decides it (the held one with the highest lower end; where inconclusive, the "
        "inconclusive one with the highest lower end; where it did not hold, the one that reaches highest).\n",
    ]


def _question(q: dict) -> list[str]:
    threshold = "any reduction" if q["threshold"] == 0 else f"a reduction of at least {100 * q['threshold']:g} %"
    return [f"### {q['question']}\n", f"Source: {q['source']}. Tested as {threshold}.\n"]


def markdown(r: dict) -> str:
    names = list(r["sets"])
    lines = _header(r)
    lines += [f"## Each set alone ({_when(r, 'sets')})\n"]
    for c in r["claims"]:
        q, agreement = c["claim"], r["agreement"][c["claim"]["name"]]
        lines += _question(q)
        lines += [
            f"**Agreement:** {agreement['claims_agree']} of {agreement['claims_judged']} claims and "
            f"{agreement['rows_agree']} of {agreement['rows_judged']} strategy verdicts are the same in every set.\n",
            "| env | algorithm | "
            + " | ".join(f"set {n}: verdict: deciding strategy, reduction [interval]" for n in names)
            + " | agree |",
            "|---|---|" + "---|" * len(names) + "---|",
        ]
        for v in c["verdicts"]:
            cells = [_claim_cell(v["sets"][n]) for n in names] + ["yes" if v["agree"] else "**no**"]
            lines.append(f"| {v['key'][0]} | {v['key'][1]} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += _after(r)
    lines += _every_strategy(r)
    return "\n".join(lines) + "\n"


def _after(r: dict) -> list[str]:
    """The analyses written after the runs: the pooled verdicts and the smaller sweep's."""
    b = r["baseline"]
    pooled_name = f"pooled ({r['pooled_seeds']} seeds)"
    lines = [
        f"## Both sets pooled ({_when(r, 'pooled')})\n",
        f"The same rule on every set's seeds together ({pooled_name})"
        + (
            f", beside the verdict of `{b['dir']}`, the same spec on {b['seeds']} seeds ({_when(r, 'baseline')})"
            if b
            else ""
        )
        + ".\n",
    ]
    for c in r["claims"]:
        lines += _question(c["claim"])
        moved = [v for v in c["verdicts"] if b and v["baseline_verdict"] not in (None, v["pooled"]["verdict"])]
        if b:
            lines.append(
                f"Against the {b['seeds']}-seed sweep: "
                + (
                    "; ".join(
                        f"{' '.join(v['key'])}: {v['baseline_verdict']} -> {v['pooled']['verdict']}" for v in moved
                    )
                    or "no verdict moved"
                )
                + f" ({len(moved)} of {len(c['verdicts'])}).\n"
            )
        lines += [
            f"| env | algorithm | {pooled_name}: verdict: deciding strategy, reduction [interval]"
            + (f" | {b['seeds']}-seed sweep" if b else "")
            + " |",
            "|---|---|---|" + ("---|" if b else ""),
        ]
        for v in c["verdicts"]:
            cells = [_claim_cell(v["pooled"])] + ([v["baseline_verdict"] or "not run"] if b else [])
            lines.append(f"| {v['key'][0]} | {v['key'][1]} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _every_strategy(r: dict) -> list[str]:
    names, questions = list(r["sets"]), [c["claim"]["name"] for c in r["claims"]]
    pooled_name = f"pooled ({r['pooled_seeds']} seeds)"
    head = "| env | algorithm | strategy | "
    head += " | ".join(f"set {n}: steady-state error, mean [95 %] | set {n}: reduction [interval]" for n in names)
    head += f" | {pooled_name}: reduction [interval] | "
    head += " | ".join(f"{q}: " + ", ".join(f"set {n}" for n in names) + ", pooled" for q in questions) + " |"
    lines = [
        "## Every strategy\n",
        "Each strategy's verdict under each question, set by set and pooled (the pooled ones added after the runs).\n",
        head,
        "|---|---|---|" + "---:|---:|" * len(names) + "---:|" + "---|" * len(questions),
    ]
    for row in r["rows"]:
        cells = []
        for n in names:
            cells += [_ci(row["sets"][n]), _reduction(row["sets"][n], questions[0])]
        cells.append(_reduction(row["pooled"], questions[0]))
        for q in questions:
            cells.append(
                "; ".join(_row_verdict(row["sets"][n], q) for n in names) + "; " + _row_verdict(row["pooled"], q)
            )
        lines.append(f"| {' | '.join(row['key'])} | " + " | ".join(cells) + " |")
    return lines


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """Two seed sets of one sweep side by side."""

    set: Annotated[tuple[str, ...], tyro.conf.UseAppendAction, tyro.conf.arg(metavar="NAME=DIR")]
    """A finished sweep, NAME=DIR (repeat)."""
    out: str
    """Folder of RESULTS.md and seed_sets.json."""
    baseline: Optional[str] = None
    """A smaller sweep of the spec, to compare the cost and the verdicts with."""
    check: bool = False
    """Only check that RESULTS.md is current."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    try:
        pairs = [s.split("=", 1) for s in args.set]
        if any(len(p) != 2 or not p[0] for p in pairs) or len(pairs) < 2:
            raise SetError("give two or more --set NAME=DIR")
        sets = {name: load_set(directory) for name, directory in pairs}
        check_sets(sets)
        baseline = load_set(args.baseline) if args.baseline else None
    except (SetError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    r = report(sets, baseline)
    text = markdown(r)
    path = os.path.join(args.out, "RESULTS.md")
    if args.check:
        return check_page(path, text, "the committed sweeps")
    os.makedirs(args.out, exist_ok=True)
    for name, content in (("seed_sets.json", json.dumps(r, indent=1)), ("RESULTS.md", text)):
        write_text(os.path.join(args.out, name), content)
    print(text)
    print(f"wrote {args.out}/RESULTS.md, seed_sets.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
