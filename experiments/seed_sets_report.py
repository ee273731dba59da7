"""One sweep spec run on disjoint seed sets, side by side: every row's interval and three-valued
verdict in each set, and whether the sets agree.

    python experiments/seed_sets_report.py --set a=results/paper32/paper32_a \\
        --set b=results/paper32/paper32_b --out results/paper32

Reads each sweep's ``results.json`` (its rows and claims, as ``aac-jax sweep`` wrote them under
the verdict rule of ``aac_jax.run.sweep.report``) and ``config.json``; refuses sets that share a
seed or differ in anything but their seeds. Writes ``<out>/RESULTS.md`` and
``<out>/seed_sets.json``. ``--check`` only says whether RESULTS.md is current.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from typing import Annotated, Optional

import tyro

from aac_jax.cli import parse_script
from aac_jax.files import write_text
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


def report(sets: dict, baseline: dict | None = None) -> dict:
    """Rows and claims of every set, matched by (env, algorithm, strategy), with agreement."""
    names = list(sets)
    rows = {n: {_key(r): r for r in sets[n]["results"]["rows"]} for n in names}
    claims = {n: {(c["env"], c["algorithm"]): c for c in sets[n]["results"]["claims"]} for n in names}
    keys = list(rows[names[0]])
    matched_rows = []
    for key in keys:
        per_set = {n: rows[n][key] for n in names}
        verdicts = [r["verdict"]["both"] if "verdict" in r else "baseline" for r in per_set.values()]
        matched_rows.append({"key": list(key), "sets": per_set, "agree": len(set(verdicts)) == 1})
    matched_claims = []
    for key in claims[names[0]]:
        per_set = {n: claims[n][key] for n in names}
        verdicts = [c["verdict"] for c in per_set.values()]
        matched_claims.append({"key": list(key), "sets": per_set, "agree": len(set(verdicts)) == 1})
    judged = [r for r in matched_rows if "verdict" in next(iter(r["sets"].values()))]
    return {
        "sets": {
            n: {"dir": os.path.relpath(sets[n]["dir"], ROOT), "seeds": sets[n]["config"]["spec"]["seeds"]}
            for n in names
        },
        "spec": sets[names[0]]["config"]["spec"]["name"],
        "rows": matched_rows,
        "claims": matched_claims,
        "rows_agree": sum(r["agree"] for r in judged),
        "rows_judged": len(judged),
        "claims_agree": sum(c["agree"] for c in matched_claims),
        "claims_judged": len(matched_claims),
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


def markdown(r: dict) -> str:
    names = list(r["sets"])
    sets_text = "; ".join(
        f"set {n}: `{s['dir']}`, seeds {_seeds(s['seeds'])} ({len(s['seeds'])})" for n, s in r["sets"].items()
    )
    devices = ", ".join(f"{n}: {r['devices'][n] or 'unknown'}" for n in names)
    cost = ", ".join(f"{n}: {r['wall_s'][n]:.0f} s" for n in names if r["wall_s"][n] is not None)
    if r["baseline"] and r["baseline"]["wall_s"]:
        b = r["baseline"]
        total = sum(w for w in r["wall_s"].values() if w is not None)
        cost += (
            f"; together {total:.0f} s, {total / b['wall_s']:.1f}x the {b['seeds']}-seed sweep `{b['dir']}` "
            f"({b['wall_s']:.0f} s on {b['device']})"
        )
    lines = [
        f"# {r['spec']}: the same sweep on disjoint seed sets\n",
        f"{sets_text}. Devices: {devices}. Wall time, compile included: {cost or 'not recorded'}.\n",
        "Each set's figures and verdicts are its own sweep's (`aac_jax.run.sweep.report`): the final metric is the "
        "mean over the last evaluations, intervals are 95 % percentile bootstraps over seeds (the reduction paired "
        "by seed, at the Bonferroni level of the claim's strategies), and a verdict is 'held' when the interval "
        "lies above the threshold, 'did not hold' below, 'inconclusive' when it straddles it. 'agree': the same "
        "verdict in every set.\n",
        f"**Agreement:** {r['claims_agree']} of {r['claims_judged']} claims and {r['rows_agree']} of "
        f"{r['rows_judged']} strategy verdicts are the same in every set.\n",
        "## Claims (per env and algorithm: some adviser strategy cuts the error, at no lower return)\n",
        "| env | algorithm | "
        + " | ".join(f"set {n}: verdict (best strategy, reduction [CI])" for n in names)
        + " | agree |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    for c in r["claims"]:
        cells = []
        for n in names:
            s = c["sets"][n]
            i = s["reduction_interval"]
            best = s["best"].split(" [")[0]
            cells.append(f"{s['verdict']} ({best}, {interval_text(i)})")
        lines.append(
            f"| {c['key'][0]} | {c['key'][1]} | " + " | ".join(cells) + f" | {'yes' if c['agree'] else '**no**'} |"
        )
    lines += [
        "",
        "## Every strategy\n",
        "| env | algorithm | strategy | "
        + " | ".join(
            f"set {n}: steady-state error, mean [95 % CI] | set {n}: reduction [CI] | set {n}: verdict" for n in names
        )
        + " | agree |",
        "|---|---|---|" + "---:|---:|---|" * len(names) + "---|",
    ]
    for row in r["rows"]:
        cells = []
        for n in names:
            s = row["sets"][n]
            cells += [_ci(s), _reduction(s), s["verdict"]["both"] if "verdict" in s else "baseline"]
        agree = "" if "verdict" not in row["sets"][names[0]] else ("yes" if row["agree"] else "**no**")
        lines.append(f"| {' | '.join(row['key'])} | " + " | ".join(cells) + f" | {agree} |")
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
        current = os.path.isfile(path) and open(path).read() == text
        print(f"{path} is current" if current else f"{path} differs from what the committed sweeps give")
        return 0 if current else 1
    os.makedirs(args.out, exist_ok=True)
    for name, content in (("seed_sets.json", json.dumps(r, indent=1)), ("RESULTS.md", text)):
        write_text(os.path.join(args.out, name), content)
    print(text)
    print(f"wrote {args.out}/RESULTS.md, seed_sets.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
