"""The measured figures quoted in the README and the docs, rendered from committed files.

A quoted figure sits in a span ``<!-- fig:NAME -->...<!-- /fig -->`` (inline or over several
lines); :data:`FIGURES` maps each NAME to the function that renders it from the files under
``results/``.  Nothing inside a span is typed by hand.

    python experiments/doc_figures.py           # rewrite every span of README.md and docs/
    python experiments/doc_figures.py --check   # exit 1, naming each span that is not what its files give

``tests/test_doc_figures.py`` runs the check, refuses a span of an unknown name, and looks
for measured-looking figures (times, percentages, ratios) outside spans and marked blocks.
"""

from __future__ import annotations

import dataclasses
import glob
import os
import re
import sys
from typing import Callable

import numpy as np

from aac_jax.cli import parse_script
from aac_jax.files import read_json, write_text
from aac_jax.reports import stats

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPAN = re.compile(r"<!-- fig:([a-z0-9_]+) -->(.*?)<!-- /fig -->", re.S)


def _json(*parts: str) -> dict:
    return read_json(os.path.join(ROOT, "results", *parts))


def _pct(x: float, digits: int = 0) -> str:
    return f"{x:+.{digits}%}".replace("%", " %")


def _interval(i: dict) -> str:
    return stats.interval_text(i).replace("%", " %")


def _minutes(seconds: float) -> str:
    return f"about {seconds / 60:.0f} min"


def td3_msd_time() -> str:
    """The TD3 grid's wall time, from its sweep record."""
    meta = _json("td3_msd", "config.json")
    where = "the 2-core CPU machine" if meta["device"] == "cpu" else meta["device"]
    return f"{_minutes(meta['wall_time_s'])} on {where}"


def flights() -> str:
    """What make fly-report flies, from its report."""
    r = _json("beyond", "flights", "like_for_like", "flight_report.json")
    goals, n = len(r["goals_ned"]), r["repeats"]
    each = "one flight" if n == 1 else f"{n} flights"
    took = f", {_minutes(r['flights_wall_s'])} of flying on {r['jobs']} at once" if "flights_wall_s" in r else ""
    return f"{goals} goals, {each} of {r['duration_s']:g} s per goal and controller{took}"


def _verdict(i: dict) -> str:
    return stats.verdict(stats.Interval.of(i), 0.0)


def sound_protocol_time() -> str:
    r = _json("pretrained", "sound_protocol.json")
    return f"{r['wall_s']:.0f} s on {r['jobs']} processes"


def sound_protocol_findings() -> str:
    """The held-out verdict per task and horizon, from the sound protocol's record."""
    report = _json("pretrained", "sound_protocol.json")
    parts = []
    for r in report["results"]:
        horizon = "trained horizon" if r["horizon"] == r["trained_horizon"] else f"{r['horizon']} steps"
        if r["chosen"] is None:
            parts.append(f"{r['task']} at the {horizon}: no candidate beat no adviser on the tuning episodes")
            continue
        chosen = next(s for s in r["validation"] if s["adviser"] == r["chosen"])
        parts.append(f"{r['task']} at the {horizon}: {_interval(chosen['steady_state_reduction'])}, {r['verdict']}")
    return "; ".join(parts)


def authors_push_grid() -> str:
    """How their protocol judges FetchPush's grid points, from its record."""
    entries = _json("pretrained", "authors_protocol.json")["summary"]["FetchPush-v4 | theirs"]
    verdicts = [_verdict(e["final_distance_reduction"]) for e in entries.values() if "final_distance_reduction" in e]
    worse = sum(e["final_distance_reduction"]["point"] < 0 for e in entries.values() if "final_distance_reduction" in e)
    return (
        f"makes FetchPush worse at {worse} of its {len(verdicts)} grid points "
        f"({verdicts.count('did not hold')} of them with the whole interval below zero)"
    )


def pointmaze() -> str:
    """The PointMaze policy behind the paper's PID, paired over the committed episodes."""
    from aac_jax.reports import stats

    env = _json("compat", "compat.json")["envs"]["PointMaze_Open-v3"]
    none, advised = np.asarray(env["none"]), np.asarray(env["PID(1.3,0.1,0.1)"])
    cut = stats.bootstrap(stats.reduction, none, advised).as_dict()
    return (
        f"changes its error by {_interval(cut)} (paired 95 % interval over {len(none)} episodes: "
        f"{'inconclusive' if _verdict(cut) == stats.INCONCLUSIVE else _verdict(cut)})"
    )


def bumpless() -> str:
    """The bumpless start against the paper's, per env, from its record."""
    envs = _json("beyond", "bumpless.json")["envs"]
    parts = []
    for env, e in envs.items():
        paper = np.asarray(e["paper_start"]["steady_state_error"])
        smooth = np.asarray(e["bumpless"]["steady_state_error"])
        change = float(np.mean(smooth) / np.mean(paper) - 1)
        better = int(np.sum(smooth < paper))
        parts.append(f"{env} {_pct(change, 1)} ({better} of {len(paper)} actors better)")
    return "the mean steady-state error changes by " + ", ".join(parts)


def fetch_validation() -> str:
    """The paired Fetch episodes against Gymnasium-Robotics, from experiments/fetch_validation.py."""
    runs = {(r["env"], r["policy"]): r for r in _json("fetch", "validation.json")["runs"]}
    reach = runs["fetch_reach", "random"]
    parts = [
        f"reach under the same random actions stays within {reach['gap_after_one_step_m'] * 1e3:.1f} mm of "
        f"Gymnasium-Robotics' gripper after one step and {reach['gap_max_m'] * 100:.1f} cm over 50 "
        f"({reach['episodes']} episodes)"
    ]
    for (env, policy), r in runs.items():
        if env == "fetch_reach":
            continue
        parts.append(
            f"{env.removeprefix('fetch_').replace('_', '-')} under {policy} actions succeeds in "
            f"{r['success_ours']:.0%} of {r['episodes']} episodes here and {r['success_theirs']:.0%} there, "
            f"mean return {r['return_ours']:.1f} here and {r['return_theirs']:.1f} there, the blocks at most "
            f"{r['gap_max_m'] * 100:.0f} cm apart"
        )
    return "; ".join(parts).replace("%", " %")


def _paired_text(r: dict) -> str:
    """One row of paired Fetch statistics (experiments/fetch_validation.py) in words."""
    diff, ok = r["return_difference"], r["success_difference"]
    return (
        f"success {r['success_ours']['point']:.0%} here and {r['success_theirs']['point']:.0%} there (difference "
        f"{ok['point']:+.0%}, 95% interval {ok['low']:+.0%} to {ok['high']:+.0%}), return {r['return_ours']:.2f} "
        f"here and {r['return_theirs']:.2f} there (difference {diff['point']:+.2f}, {diff['low']:+.2f} to "
        f"{diff['high']:+.2f}), over {r['episodes']} episodes"
    )


def fetch_statistics() -> str:
    """100 paired episodes of push and pick-and-place, with intervals, from experiments/fetch_validation.py."""
    rows = _json("fetch", "validation.json").get("batched", [])
    return "; ".join(
        f"{r['env'].removeprefix('fetch_').replace('_', '-')} under {r['policy']} actions: {_paired_text(r)}"
        for r in rows
    ).replace("%", " %")


def fetch_solver_checks() -> str:
    """The scripted pushes under the env's other solver settings, from experiments/fetch_validation.py."""
    rows = _json("fetch", "validation.json")["solver_checks"]
    return "; ".join(
        f"with {', '.join(f'{k}={v}' for k, v in r['overrides'].items())}: {_paired_text(r)}" for r in rows
    ).replace("%", " %")


def fetch_dynamics() -> str:
    """The reach residual taken apart, from experiments/fetch_dynamics.py."""
    r = _json("fetch", "dynamics.json")
    gaps, moved = r["gaps_m"], r["one_state"][1]
    return (
        f"over {r['steps']} random steps ({r['episodes']} episodes, MJX in {r['mjx_precision']}), MJX is at most "
        f"{gaps['mjx_vs_gymnasium']['max'] * 1e3:.1f} mm from Gymnasium-Robotics, MuJoCo's C solver on this "
        f"project's model at most {gaps['c_ours_vs_gymnasium']['max'] * 1e3:.1f} mm, and MJX at most "
        f"{gaps['mjx_vs_c_ours']['max'] * 1e3:.1f} mm from that C run; one physics step after an identical state, "
        f"positions and velocities agree to {max(moved['efc_pos']['rel'], moved['efc_vel']['rel']):.0e}, MJX's weld "
        f"reference acceleration is MuJoCo's documented formula to {moved['weld_aref_mjx_vs_documented']['rel']:.0e}, "
        f"and C's departs from it by {moved['weld_aref_c_vs_documented']['rel']:.1e} (relative), moving the "
        f"accelerations {moved['qacc']['rel']:.1e} apart"
    )


def fetch_speed() -> str:
    """One and 1,024 MJX Fetch envs stepping on CPU, from results/bench_envs.json."""
    rows = [r for r in _json("bench_envs.json")["runs"] if r["env"].startswith("fetch_")]

    def settings(row) -> str:
        if "overrides" not in row:  # measured before the env had solver settings: the originals then
            return "with Gymnasium-Robotics' solver and contacts (measured before the env had these settings)"
        given = row["overrides"]
        return "with " + ", ".join(f"{k}={v}" for k, v in given.items()) if given else "with the defaults"

    groups: dict = {}
    for r in rows:
        groups.setdefault(settings(r), []).append(
            f"{r['env']} {r['env_steps_per_s']:,.0f} env steps/s at {r['parallel_envs']:,} env"
            f"{'' if r['parallel_envs'] == 1 else 's'}"
        )
    return "; ".join(f"{label}: {', '.join(parts)}" for label, parts in groups.items()) + (
        f" ({_json('bench_envs.json')['device']})"
    )


def fetch_solver_speedup() -> str:
    """How much faster the CPU FetchPush step is at the env's solver cap (10 and 10) than at
    Gymnasium-Robotics' (100 and 50, every contact), from the paired rows of results/bench_envs.json."""
    rows = [r for r in _json("bench_envs.json")["runs"] if r["env"] == "fetch_push" and "overrides" in r]
    original = {"solver_iterations": 100, "ls_iterations": 50, "task_contacts": False}
    capped = {r["parallel_envs"]: r["env_steps_per_s"] for r in rows if not r["overrides"]}
    ratios = {
        r["parallel_envs"]: capped[r["parallel_envs"]] / r["env_steps_per_s"]
        for r in rows
        if r["overrides"] == original and r["parallel_envs"] in capped
    }
    low, high = min(ratios.values()), max(ratios.values())
    sizes = " and ".join(f"{n:,}" for n in sorted(ratios))
    return f"{low:.1f} to {high:.1f} times as many env steps per second at {sizes} envs"


def realtime_load() -> str:
    """The realtime pass under load, from results/deploy/realtime_under_load.json."""
    r = _json("deploy", "realtime_under_load.json")
    lags = [p["worst_lag_offboard_ms"] for p in r["passes"] if p["worst_lag_offboard_ms"] is not None]
    worst = f"; the load test's vehicle at most {max(lags):.1f} ms behind the wall clock" if lags else ""
    return f"{r['green']} of {r['of']} passes green on {r['cpu_count']} cores at commit {r['commit'][:7]}{worst}"


def _claim_text(c: dict) -> str:
    """A claim verdict as the pages quote it: the verdict (and borderline), its deciding strategy and interval."""
    if c["verdict"] == stats.TOO_FEW:
        return f"{stats.TOO_FEW} ({c['seeds']})"
    flips = round(c.get("flip_rate", 0.0) * stats.RESEEDS)
    verdict = c["verdict"] + (
        f" (borderline: another under {flips} of {stats.RESEEDS} bootstrap seeds)" if flips else ""
    )
    from aac_jax.run.sweep import verdicts as sweep_verdicts

    pick = sweep_verdicts.pick_text(c, short=True)
    return f"**{verdict}**: {c['best'].split(' [')[0]}{pick}, {_interval(c['reduction_interval'])}"


def _question_name(claim: dict) -> str:
    threshold = "any reduction" if claim["threshold"] == 0 else f"at least {100 * claim['threshold']:g} % less error"
    owner = "the paper's claim" if claim["name"] == "reduces" else "this project's stricter test"
    return f"{owner} ({threshold})"


def paper_runs_agreement() -> str:
    """On which env x algorithm pairs the two 5-seed runs of the paper's sweep give the same verdict,
    per question, from results/paper/results.json and results/beyond/sweeps/paper/results.json."""
    first, second = (_json(*where, "results.json")["claims"] for where in (("paper",), ("beyond", "sweeps", "paper")))
    names = {
        "reduces": "the paper's question (any reduction)",
        "halves": "this project's stricter one (at least 50 % less error)",
    }
    parts = []
    for question in dict.fromkeys(c["claim"] for c in first):
        a = {(c["env"], c["algorithm"]): c["verdict"] for c in first if c["claim"] == question}
        b = {(c["env"], c["algorithm"]): c["verdict"] for c in second if c["claim"] == question}
        same = [k for k in a if b.get(k) == a[k]]
        differ = [f"{env} under {algo} ({a[(env, algo)]} in one, {b.get((env, algo))} in the other)" for env, algo in a
                  if (env, algo) not in same]  # fmt: skip
        parts.append(
            f"on {names.get(question, question)} they agree on {len(same)} of the {len(a)} env x algorithm pairs"
            + (f" and differ on {', '.join(differ)}" if differ else "")
        )
    return "; ".join(parts)


def paper32_sets() -> str:
    """Each 32-seed set's verdict on each question, per env and algorithm, from results/paper32/seed_sets.json."""
    r = _json("paper32", "seed_sets.json")
    names = list(r["sets"])
    first = r["claims"][0]["verdicts"][0]["sets"][names[0]]
    level = f"{100 * first['reduction_interval']['level']:.1f} % (Bonferroni over {first['strategies_judged']})"
    lines = [
        "| question | env | algorithm | "
        + " | ".join(f"set {n} ({len(r['sets'][n]['seeds'])} seeds)" for n in names)
        + " | sets agree |",
        "|---|---|---|" + "---|" * len(names) + "---|",
    ]
    for c in r["claims"]:
        for v in c["verdicts"]:
            cells = [_claim_text(v["sets"][n]) for n in names] + ["yes" if v["agree"] else "**no**"]
            lines.append(
                f"| {_question_name(c['claim'])} | {v['key'][0]} | {v['key'][1]} | " + " | ".join(cells) + " |"
            )
    lines.append("")
    lines.append(
        f"Each cell: the verdict, the strategy that decides it, and its reduction of the steady-state error against no "
        f"adviser with its paired {level} interval over seeds (trained on "
        f"{' and '.join(sorted(set(map(str, r['devices'].values()))))})."
    )
    return "\n".join(lines)


def paper32_pooled() -> str:
    """The verdicts on both sets pooled, per question, from results/paper32/seed_sets.json."""
    r = _json("paper32", "seed_sets.json")
    parts = []
    for c in r["claims"]:
        by_verdict: dict[str, list[str]] = {}
        for v in c["verdicts"]:
            flips = round(v["pooled"].get("flip_rate", 0.0) * stats.RESEEDS)
            mark = f" (borderline: another under {flips} of {stats.RESEEDS} bootstrap seeds)" if flips else ""
            by_verdict.setdefault(v["pooled"]["verdict"], []).append(f"{v['key'][0]} under {v['key'][1]}{mark}")
        said = "; ".join(f"{verdict} on {', '.join(which)}" for verdict, which in by_verdict.items())
        parts.append(f"{_question_name(c['claim'])}: {said}")
    return f"on {r['pooled_seeds']} seeds, " + ". ".join(parts)


def prereg_outcome() -> str:
    """The pre-registered stability test's result per env, from its scored record."""
    r = _json("beyond", "stability_prereg", "prereg.json")
    parts = [f"{e['env']}: {e['result']} ({e['why']})" for e in r["results"] if e["group"] == "pooled"]
    return "; ".join(parts)


def prereg_arm_trusted() -> str:
    """The pre-registered test's arm actors with every fit trusted (the coupled verdict at R^2 >= 0),
    both seed sets pooled, from results/beyond/stability_prereg/prereg.json."""
    r = _json("beyond", "stability_prereg", "prereg.json")
    (t,) = [
        t
        for t in r["tables"]
        if (t["env"], t["seed_set"], t["verdict"]) == ("robot_arm", "pooled", "coupled, R^2 >= 0")
    ]
    sens = t["sensitivity"]
    return (
        f"it flags {t['tp']} of the {t['made_worse']} arm actors that PID(1.3, 0.1, 0.1) made worse, with "
        f"{t['fp']} false alarms (sensitivity {sens['point']:.2f} [{sens['low']:.2f}, {sens['high']:.2f}], 95 %)"
    )


def held_out_replication() -> str:
    """The gains chosen on each 32-seed set and their gain over the paper's PID on the other set's actors."""
    parts = []
    for folder, way in (
        ("held_out", "chosen on set a, quoted on set b"),
        ("held_out_reverse", "chosen on set b, quoted on set a"),
    ):
        report = _json("beyond", folder, "advisers.json")
        cells = []
        for env in report["envs"]:
            sse = np.asarray(env["validation"]["steady_state_error"], np.float64)
            names = list(env["quoted"])
            paper, tuned = names.index("paper PID"), names.index("tuned PID")
            seeds = [int(label.rsplit("seed ", 1)[1]) for label in env["actors"]]  # a seed's actors go together
            cut = stats.bootstrap_by_seed(stats.reduction, seeds, sse[:, paper], sse[:, tuned]).as_dict()
            edge = (
                f", at the grid's edge ({'; '.join(env['tuned_pid_on_grid_edge'])})"
                if env["tuned_pid_on_grid_edge"]
                else ""
            )
            cells.append(f"{env['env']} {env['labels']['tuned PID']}{edge}, {_interval(cut)} against the paper's PID")
        parts.append(f"{way}: " + "; ".join(cells))
    return ". ".join(parts) + " (95 % intervals over seeds, paired by actor)"


def cpu_isa() -> str:
    """make demo's table under each instruction set, and what the pin costs, from results/demo/isa.json."""
    r = _json("demo", "isa.json")
    runs = {row["isa"]: row for row in r["runs"]}
    parts = []
    for isa, row in runs.items():
        none, pid = row["summary"][0]["steady_state_error"], row["summary"][1]["steady_state_error"]
        name = f"{isa} (the pin)" if isa == r["pinned"] else ("native (no pin)" if isa == "native" else isa)
        parts.append(
            f"{name}: {none['mean']:.4f} ± {none['std']:.4f} without an adviser, {pid['mean']:.4f} ± {pid['std']:.4f} "
            f"with PID(1.3,0.1,0.1)"
        )
    cpu = r["cpu"]
    cost = ""
    if r["pinned"] in runs and "native" in runs:
        ratio = runs[r["pinned"]]["process_wall_s"] / runs["native"]["process_wall_s"] - 1
        cost = f"; the pinned run's wall time was {_pct(ratio, 1)} against the native run's"
    return (
        f"on {cpu['model']} ({', '.join(cpu['vector_isa'])}; {r['cpu_count']} cores) the demo's steady-state error, "
        f"mean ± std over its 3 seeds, is {'; '.join(parts)}{cost}"
    )


FIGURES: dict[str, Callable[[], str]] = {
    "cpu_isa": cpu_isa,
    "paper32_sets": paper32_sets,
    "paper32_pooled": paper32_pooled,
    "paper_runs_agreement": paper_runs_agreement,
    "prereg_outcome": prereg_outcome,
    "prereg_arm_trusted": prereg_arm_trusted,
    "held_out_replication": held_out_replication,
    "realtime_load": realtime_load,
    "fetch_validation": fetch_validation,
    "fetch_speed": fetch_speed,
    "fetch_statistics": fetch_statistics,
    "fetch_dynamics": fetch_dynamics,
    "fetch_solver_checks": fetch_solver_checks,
    "fetch_solver_speedup": fetch_solver_speedup,
    "td3_msd_time": td3_msd_time,
    "flights": flights,
    "sound_protocol_time": sound_protocol_time,
    "sound_protocol_findings": sound_protocol_findings,
    "authors_push_grid": authors_push_grid,
    "pointmaze": pointmaze,
    "bumpless": bumpless,
}


def pages() -> list[str]:
    """README.md and every hand-written page of docs/ (docs/reference is generated)."""
    found = glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True)
    return [os.path.join(ROOT, "README.md")] + sorted(p for p in found if os.sep + "reference" + os.sep not in p)


def render(text: str) -> str:
    """``text`` with every span re-rendered; KeyError names an unknown span."""

    def one(match):
        name = match.group(1)
        if name not in FIGURES:
            raise KeyError(f"unknown figure {name!r}; known: {', '.join(FIGURES)}")
        return f"<!-- fig:{name} -->{FIGURES[name]()}<!-- /fig -->"

    return SPAN.sub(one, text)


@dataclasses.dataclass(frozen=True)
class Args:
    """Render the figures the README and the docs quote from committed files."""

    check: bool = False
    """Change nothing; exit 1 naming every page whose spans are stale."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    stale = []
    for path in pages():
        with open(path) as f:
            text = f.read()
        fresh = render(text)
        if fresh == text:
            continue
        stale.append(os.path.relpath(path, ROOT))
        if not args.check:
            write_text(path, fresh)
    if args.check and stale:
        print(f"stale figures in {', '.join(stale)}: run python experiments/doc_figures.py", file=sys.stderr)
        return 1
    print(("rewrote " + ", ".join(stale)) if stale and not args.check else "every figure is what its files give")
    return 0


if __name__ == "__main__":
    sys.exit(main())
