"""One sweep spec run on disjoint seed sets, side by side: every row's interval and three-valued
verdict in each set, whether the sets agree, the verdict on all seeds pooled, and, with
``--baseline``, the verdict a smaller sweep of the same spec gave.

    python experiments/seed_sets_report.py --set a=results/paper32/paper32_a \\
        --set b=results/paper32/paper32_b --out results/paper32

Reads each sweep's ``results.json`` (its rows and claims, as ``aac-jax sweep`` wrote them under
the verdict rule of ``aac_jax.run.sweep.report``) and ``config.json``; refuses sets that share a
seed or differ in anything but their seeds. The pooled rows are that same rule (``table`` and
``claims`` of ``aac_jax.run.sweep.report``) on every set's per-seed metrics together, so a pooled
verdict is held or did not hold only where its own interval clears the threshold: where the sets
disagree, no vote between them decides it. Writes ``<out>/RESULTS.md`` and
``<out>/seed_sets.json``. ``--check`` only says whether RESULTS.md is current.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from typing import Annotated, Optional

import numpy as np
import tyro

from aac_jax.cli import parse_script
from aac_jax.files import check_page, write_text
from aac_jax.run.stats import interval_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class SetError(ValueError):
    pass


def load_set(directory: str) -> dict:
    from aac_jax.files import read_json

    results = read_json(os.path.join(directory, "results.json"), "sweep results")
    config = read_json(os.path.join(directory, "config.json"), "sweep config")
    return {"dir": directory, "results": results, "config": config}


def check_sets(sets: dict) -> None:
    """Disjoint seeds, and the same spec otherwise (envs, cells, training settings)."""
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


def _ci(row: dict, key: str = "steady_state_error") -> str:
    m = row[key]
    return interval_text((m["mean"], *m["mean_ci"]), ".4f")


def _reduction(row: dict) -> str:
    i = row.get("reduction_interval")
    return interval_text(i) if i else "baseline"


def _key(row: dict) -> tuple:
    return row["env"], row["algorithm"], row["strategy"]


def pooled(sets: dict) -> dict:
    """The sweep rule's rows and claims on the seeds of every set together (checked disjoint and of
    one spec): each set's per-seed evaluation arrays are stacked, cell by cell."""
    from aac_jax.run.sweep import report as sweep_report

    loaded = [sweep_report.load(s["dir"]) for s in sets.values()]
    spec = loaded[0][0]
    cells = [c for _, set_cells, _, _ in loaded for c in set_cells]
    arrays = {
        group: {key: np.concatenate([a[group][key] for _, _, a, _ in loaded]) for key in loaded[0][2][group]}
        for group in loaded[0][2]
    }
    rows = sweep_report.table(spec, cells, arrays, spec.final_evaluations)
    return {"rows": rows, "claims": sweep_report.claims(rows)}


def report(sets: dict, baseline: dict | None = None) -> dict:
    """Rows and claims of every set, matched by (env, algorithm, strategy), with agreement, the
    pooled rows and claims, and the baseline sweep's verdicts where it has the row."""
    names = list(sets)
    together = pooled(sets)
    no_base = {"rows": [], "claims": []}

    def match(kind: str, key_of, verdict_of) -> list[dict]:
        """Each set's entries of one kind (rows or claims), the pooled one and the baseline's verdict, by key."""
        per_set = {n: {key_of(e): e for e in sets[n]["results"][kind]} for n in names}
        pooled_by_key = {key_of(e): e for e in together[kind]}
        base_by_key = {key_of(e): e for e in (baseline["results"] if baseline else no_base)[kind]}
        matched = []
        for key in per_set[names[0]]:
            entries = {n: per_set[n][key] for n in names}
            base = base_by_key.get(key)
            matched.append(
                {
                    "key": list(key),
                    "sets": entries,
                    "agree": len({verdict_of(e) for e in entries.values()}) == 1,
                    "pooled": pooled_by_key[key],
                    "baseline_verdict": None if base is None else verdict_of(base),
                }
            )
        return matched

    matched_rows = match("rows", _key, _verdict)
    matched_claims = match("claims", lambda c: (c["env"], c["algorithm"]), lambda c: c["verdict"])
    judged = [r for r in matched_rows if "verdict" in next(iter(r["sets"].values()))]
    return {
        "sets": {
            n: {"dir": os.path.relpath(sets[n]["dir"], ROOT), "seeds": sets[n]["config"]["spec"]["seeds"]}
            for n in names
        },
        "spec": " and ".join(dict.fromkeys(sets[n]["config"]["spec"]["name"] for n in names)),
        "rows": matched_rows,
        "claims": matched_claims,
        "rows_agree": sum(r["agree"] for r in judged),
        "rows_judged": len(judged),
        "claims_agree": sum(c["agree"] for c in matched_claims),
        "claims_judged": len(matched_claims),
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
    }


def _seeds(seeds: list) -> str:
    return f"{seeds[0]}..{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))


PAPER_CLAIM = (
    "The paper's claim (section 'Does the Adviser Improve Performance?' and its performance figure): an "
    "adviser reduces the steady-state error of both SAC and SAC+HER on all three environments, with higher "
    "cumulative reward. It gives no interval; the verdicts here test it as the sweep rule states it."
)
PAPER_READING = {"held": "reproduced", "did not hold": "not reproduced", "inconclusive": "undecided"}


def _claim_cell(c: dict) -> str:
    return f"{c['verdict']} ({c['best'].split(' [')[0]}, {interval_text(c['reduction_interval'])})"


def _verdict(row: dict) -> str:
    return row["verdict"]["both"] if "verdict" in row else "baseline"


def markdown(r: dict) -> str:
    names = list(r["sets"])
    sets_text = "; ".join(
        f"set {n}: `{s['dir']}`, seeds {_seeds(s['seeds'])} ({len(s['seeds'])})" for n, s in r["sets"].items()
    )
    devices = ", ".join(f"{n}: {r['devices'][n] or 'unknown'}" for n in names)
    cost = ", ".join(f"{n}: {r['wall_s'][n]:.0f} s" for n in names if r["wall_s"][n] is not None)
    b = r["baseline"]
    if b and b["wall_s"]:
        total = sum(w for w in r["wall_s"].values() if w is not None)
        cost += (
            f"; together {total:.0f} s, {total / b['wall_s']:.1f}x the {b['seeds']}-seed sweep `{b['dir']}` "
            f"({b['wall_s']:.0f} s on {b['device']})"
        )
    pooled_name = f"pooled ({r['pooled_seeds']} seeds)"
    base_name = f"{b['seeds']}-seed sweep" if b else None
    lines = [
        f"# {r['spec']}: one sweep on disjoint seed sets, each alone and pooled\n",
        f"{sets_text}. Devices: {devices}. Wall time, compile included: {cost or 'not recorded'}.\n",
        "Each set's figures and verdicts are its own sweep's (`aac_jax.run.sweep.report`): the final metric is the "
        "mean over the last evaluations, intervals are 95 % percentile bootstraps over seeds (the reduction paired "
        "by seed, at the Bonferroni level of the claim's strategies), and a verdict is 'held' when the interval "
        "lies above the threshold, 'did not hold' below, 'inconclusive' when it straddles it. 'agree': the same "
        f"verdict in every set. {pooled_name}: the same rule on every set's seeds together; its verdict is held or "
        "did not hold only where its own interval clears the threshold, so where the sets disagree no vote "
        "between them decides it."
        + (f" {base_name}: the verdict of `{b['dir']}`, the same spec on {b['seeds']} seeds." if b else "")
        + "\n",
        f"**Agreement:** {r['claims_agree']} of {r['claims_judged']} claims and {r['rows_agree']} of "
        f"{r['rows_judged']} strategy verdicts are the same in every set.\n",
    ]
    counts = {v: sum(c["pooled"]["verdict"] == v for c in r["claims"]) for v in PAPER_READING}
    lines.append(
        f"**Pooled:** the claim held on {counts['held']} of {len(r['claims'])} env and algorithm pairs, did not "
        f"hold on {counts['did not hold']}, and was inconclusive on {counts['inconclusive']}.\n"
    )
    if b:
        moved = [
            c
            for c in r["claims"]
            if c["baseline_verdict"] is not None and c["baseline_verdict"] != c["pooled"]["verdict"]
        ]
        lines.append(
            f"**Against the {base_name}:** "
            + (
                "; ".join(f"{' '.join(c['key'])}: {c['baseline_verdict']} -> {c['pooled']['verdict']}" for c in moved)
                if moved
                else "no claim verdict moved"
            )
            + f" ({len(moved)} of {len(r['claims'])} claims moved).\n"
        )
    lines += [
        f"**Against the paper:** {PAPER_CLAIM} Pooled, it is "
        + "; ".join(f"{' '.join(c['key'])}: {PAPER_READING[c['pooled']['verdict']]}" for c in r["claims"])
        + ".\n",
        "## Claims (per env and algorithm: some adviser strategy cuts the error, at no lower return)\n",
        "| env | algorithm | "
        + " | ".join(f"set {n}: verdict (best strategy, reduction [CI])" for n in names)
        + f" | agree | {pooled_name}: verdict (best strategy, reduction [CI])"
        + (f" | {base_name}" if b else "")
        + " | the paper's claim |",
        "|---|---|" + "---|" * len(names) + "---|---|" + ("---|" if b else "") + "---|",
    ]
    for c in r["claims"]:
        cells = [_claim_cell(c["sets"][n]) for n in names]
        cells += ["yes" if c["agree"] else "**no**", _claim_cell(c["pooled"])]
        if b:
            cells.append(c["baseline_verdict"] or "not run")
        cells.append(PAPER_READING[c["pooled"]["verdict"]])
        lines.append(f"| {c['key'][0]} | {c['key'][1]} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Every strategy\n",
        "| env | algorithm | strategy | "
        + " | ".join(
            f"set {n}: steady-state error, mean [95 % CI] | set {n}: reduction [CI] | set {n}: verdict" for n in names
        )
        + f" | agree | {pooled_name}: steady-state error | {pooled_name}: reduction [CI] | {pooled_name}: verdict"
        + (f" | {base_name}: verdict" if b else "")
        + " |",
        "|---|---|---|" + "---:|---:|---|" * len(names) + "---|---:|---:|---|" + ("---|" if b else ""),
    ]
    for row in r["rows"]:
        cells = []
        for n in names:
            s = row["sets"][n]
            cells += [_ci(s), _reduction(s), _verdict(s)]
        judged = "verdict" in row["sets"][names[0]]
        cells.append("" if not judged else ("yes" if row["agree"] else "**no**"))
        p = row["pooled"]
        cells += [_ci(p), _reduction(p), _verdict(p)]
        if b:
            cells.append(row["baseline_verdict"] or "not run")
        lines.append(f"| {' | '.join(row['key'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """Two seed sets of one sweep side by side."""

    set: Annotated[tuple[str, ...], tyro.conf.UseAppendAction, tyro.conf.arg(metavar="NAME=DIR")]
    """A finished sweep, NAME=DIR (repeat)."""
    out: str
    """Folder of RESULTS.md and seed_sets.json."""
    baseline: Optional[str] = None
    """A smaller sweep of the spec, to compare the cost with."""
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
