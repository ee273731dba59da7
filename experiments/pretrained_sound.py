"""The authors' pretrained actors under a sound protocol: advisers chosen on tuning episodes and
quoted on held-out ones, at the horizon each policy was trained on and at a longer one.

    python experiments/pretrained_sound.py --out results/pretrained

Against the authors' protocol (``authors_protocol.py``: one 1,000-step horizon, the final step,
the same episodes for choosing and reporting), per task and horizon:

* the horizons: the one the policy was trained on (its checkpoint's ``max_episode_steps``: 50
  for Fetch, 100 for the Hand) and ``--longer`` times it;
* the steady-state error: the mean distance to the real goal over the last 10 % of the steps,
  beside the final step's distance;
* held-out tuning: the authors' (ki, sigma) grid is ranked on ``--tune-episodes`` episodes
  (reset seeds 1000..), and only the chosen adviser is quoted, on ``--validation-episodes``
  others (seeds 2000..; neither set meets the authors' 100..);
* the adviser is reset with every episode (``Advised`` does it at each reset);
* 95 % intervals: bootstrap over episodes, reductions paired by episode against no adviser,
  Wilson intervals for success; the verdict of "the chosen adviser lowers the steady-state
  error" is held (interval above 0), did not hold (below) or inconclusive (straddles 0);
* beside it, on the same validation episodes, the adviser the authors' protocol would pick
  (the lowest final distance in ``authors_protocol.json``, chosen on its own test episodes).

Writes ``<out>/sound_protocol.json``, ``<out>/SOUND_PROTOCOL.md`` and one figure per task,
``<out>/sound_<task>.png``.  All runs go through :mod:`aac_jax.outside.pretrained`, as
``aac-jax tune-policy`` does.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from typing import Optional

from aac_jax.cli import parse_script, script_error
from aac_jax.files import read_json, write_json, write_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKPOINTS = {
    "FetchReach-v4": "FetchReach",
    "FetchPush-v4": "FetchPush",
    "FetchPickAndPlace-v4": "FetchPick",
    "HandManipulateBlockRotateParallel-v1": "HandManipulateBlockRotateParallel",
}
THEIRS, SOUND = "theirs", "sound adviser"  # the arms of authors_protocol.json


def verdict(interval: dict, threshold: float = 0.0) -> str:
    """held / did not hold / inconclusive for "the reduction exceeds ``threshold``" (the project's
    one rule, ``aac_jax.reports.stats.verdict``, on an interval as the JSON stores it)."""
    from aac_jax.reports import stats

    point = interval.get("point", (interval["low"] + interval["high"]) / 2)
    return stats.verdict(
        stats.Interval(point, interval["low"], interval["high"], interval.get("level", 1 - stats.ALPHA)), threshold
    )


def _arm(summary: dict, task: str, arm: str) -> dict:
    """One arm's grid of ``authors_protocol.json`` (Fetch has only theirs, which is also the sound one)."""
    return summary.get(f"{task} | {arm}") or summary[f"{task} | {THEIRS}"]


def _pick(entries: dict) -> str:
    grid = {spec: e for spec, e in entries.items() if "final_distance_reduction" in e}
    return min(grid, key=lambda spec: grid[spec]["final_distance"]["point"])


def authors_pick(task: str, path: str):
    """The adviser the authors' protocol picks for ``task`` with the sound adviser (the grid point
    of lowest mean final distance): the reference quoted beside the held-out choice."""
    from aac_jax.advising.specs import parse_spec

    summary = read_json(path)["summary"]
    return parse_spec(_pick(_arm(summary, task, SOUND)))


def run_task(task: str, args) -> list[dict]:
    from aac_jax.advising.specs import format_spec
    from aac_jax.outside import policies, pretrained, summaries, tuning

    policy = policies.load_policy(
        os.path.join(ROOT, "examples", "authors_policies", f"{CHECKPOINTS[task]}_pqe_sd100.pt")
    )
    trained = int(policy.info["max_episode_steps"])
    reference = authors_pick(task, args.authors)
    tune_seeds = list(range(1000, 1000 + args.tune_episodes))
    validation_seeds = list(range(2000, 2000 + args.validation_episodes))
    baseline = format_spec(pretrained.NO_ADVISER)
    results = []
    for horizon in (trained, args.longer * trained):
        window = max(1, horizon // 10)
        start = time.perf_counter()
        tuned = tuning.tune(
            task,
            policy,
            pretrained.authors_grid(task),
            tune_seeds,
            validation_seeds,
            horizon,
            window,
            jobs=args.jobs,
            references=[reference],
            progress=not args.no_progress,
        )
        validation = summaries.summarise(tuned.validation, baseline)
        chosen = next((s for s in validation if s.adviser == tuned.chosen), None)
        results.append(
            {
                "task": task,
                "horizon": horizon,
                "trained_horizon": trained,
                "window": window,
                "chosen": tuned.chosen,
                "authors_pick": format_spec(reference),
                "verdict": verdict(chosen.steady_state_reduction) if chosen else "no candidate beat no adviser",
                "tuning": [s._asdict() for s in summaries.summarise(tuned.tuning, baseline)],
                "validation": [s._asdict() for s in validation],
                "episodes": {
                    "tuning": [r._asdict() for r in tuned.tuning],
                    "validation": [r._asdict() for r in tuned.validation],
                },
                "wall_s": time.perf_counter() - start,
            }
        )
        print(
            f"{task}, {horizon} steps: chosen {tuned.chosen}, {results[-1]['verdict']} ({results[-1]['wall_s']:.0f} s)",
            flush=True,
        )
    return results


def figures(report: dict, out: str) -> list[str]:
    """One figure per task: each horizon's held-out advisers, the chosen one highlighted."""
    from aac_jax.outside import summaries
    from aac_jax.reports import plotting

    paths = []
    for task in dict.fromkeys(r["task"] for r in report["results"]):
        panels = []
        for r in (r for r in report["results"] if r["task"] == task):
            what = (
                "trained"
                if r["horizon"] == r["trained_horizon"]
                else f"{r['horizon'] // r['trained_horizon']}x trained"
            )
            rows = [summaries.Summary(**s) for s in r["validation"]]
            panels.append((f"{r['horizon']} steps ({what}), held-out episodes", rows, r["chosen"]))
        paths.append(plotting.adviser_errors(os.path.join(out, f"sound_{task}.png"), panels, title=task))
    return paths


def authors_section(report: dict, authors: dict) -> list[str]:
    """Three things side by side per task: the authors' protocol as they ran it, the same with our
    sound adviser, and the sound protocol; then each grid point's verdict under their protocol."""
    from aac_jax.advising.specs import label_of
    from aac_jax.outside.summaries import reduction_text

    lines = [
        "\n## Their protocol, the same with our sound adviser, and the sound protocol\n",
        f"Their protocol: `{authors['command']}` ([AUTHORS_PROTOCOL.md](AUTHORS_PROTOCOL.md), where a table lists "
        f"every way that run differs from theirs): {authors['episodes']} episodes of {authors['steps']} steps per "
        "adviser (reset seeds 100..), the distance before the last step, the same episodes to choose and to "
        "report; its pick is the grid point of lowest mean final distance, quoted with its paired final-distance "
        "reduction on those same episodes. On Fetch their adviser and the sound one are one law. The sound "
        "protocol: the table above (chosen on tuning episodes, quoted on held-out ones, steady state over the "
        "last 10 % of the steps).\n",
        "| task | their protocol, their adviser: pick, reduction | their protocol, sound adviser: pick, reduction | "
        "sound protocol, trained horizon: chosen, held-out reduction, verdict | sound protocol, longer horizon |",
        "|---|---|---|---|---|",
    ]

    def quoted(r: dict) -> str:
        if r["chosen"] is None:
            return "none chosen (no candidate beat no adviser on the tuning episodes)"
        chosen = next(s for s in r["validation"] if s["adviser"] == r["chosen"])
        return f"{label_of(r['chosen'])}, {reduction_text(chosen['steady_state_reduction'])}, {r['verdict']}"

    for task in dict.fromkeys(r["task"] for r in report["results"]):
        cells = []
        for arm in (THEIRS, SOUND):
            entries = _arm(authors["summary"], task, arm)
            pick = _pick(entries)
            cells.append(f"{label_of(pick)}, {reduction_text(entries[pick]['final_distance_reduction'])}")
        trained, longer = [r for r in report["results"] if r["task"] == task][:2]
        lines.append(f"| {task} | {cells[0]} | {cells[1]} | {quoted(trained)} | {quoted(longer)} |")
    lines += [
        "\nUnder their protocol, each grid point's final-distance reduction against no adviser judged by the "
        "same three-valued rule (interval above 0: held; below: did not hold; else inconclusive):\n",
        "| task | arm | held / did not hold / inconclusive |",
        "|---|---|---|",
    ]
    for key, entries in authors["summary"].items():
        task, arm = key.split(" | ")
        verdicts = [verdict(e["final_distance_reduction"]) for e in entries.values() if "final_distance_reduction" in e]
        counts = f"{verdicts.count('held')} / {verdicts.count('did not hold')} / {verdicts.count('inconclusive')}"
        lines.append(f"| {task} | {arm} | {counts} |")
    return lines


def markdown(report: dict, authors: dict) -> str:
    from aac_jax.advising.specs import label_of
    from aac_jax.outside.summaries import interval_text, reduction_text

    lines = [
        "# The authors' pretrained actors: their protocol and a sound one\n",
        f"Command: `{report['command']}`. Per task and horizon: of the authors' grid (kp 1, ki 0.3/0.5/1 x sigma "
        "0.1/0.2/0.3, with our sound advisers), the candidate whose paired 95 % interval of steady-state reduction "
        "(the mean distance over the last 10 % of the steps, episodes held to the end) against no adviser lies "
        f"highest of those wholly above 0 on {report['tune_episodes']} tuning episodes (reset seeds 1000..); none if "
        f"none is. It is quoted on {report['validation_episodes']} held-out episodes (seeds 2000..) against no "
        "adviser and against the adviser the authors' protocol picks (lowest final distance at 1,000 steps on its "
        "own test episodes). Intervals: 95 % bootstrap over "
        'episodes, reductions paired by episode; success at the last step, Wilson 95 %. Verdict of "the '
        'chosen adviser lowers the steady-state error": held (interval above 0), did not hold (below), '
        f"inconclusive (straddles 0). Wall time {report['wall_s']:.0f} s on {report['jobs']} worker processes.\n",
        "| task | steps | chosen on tuning episodes | held-out steady-state error, no adviser | chosen | "
        "reduction (ratio of means) [95 % CI] | median per-episode reduction | verdict | the authors' pick | "
        "its reduction [95 % CI] | success: none / chosen / authors' pick |",
        "|---|---:|---|---:|---:|---:|---:|---|---|---:|---|",
    ]
    for r in report["results"]:
        v = {s["adviser"]: s for s in r["validation"]}
        none = v[r["validation"][0]["adviser"]]
        pick = v[r["authors_pick"]]
        chosen = v.get(r["chosen"]) if r["chosen"] else None
        quoted = (
            [label_of(r["chosen"]), interval_text(chosen["steady_state_error"])]
            + [
                reduction_text(chosen["steady_state_reduction"]),
                reduction_text(chosen["steady_state_median_reduction"]),
            ]
            if chosen
            else ["none beat no adviser", "", "", ""]
        )
        success = f"{none['success']['point']:.2f} / {chosen['success']['point']:.2f}" if chosen else "-"
        lines.append(
            f"| {r['task']} | {r['horizon']}{' (trained)' if r['horizon'] == r['trained_horizon'] else ''} | "
            f"{quoted[0]} | {interval_text(none['steady_state_error'])} | {quoted[1]} | {quoted[2]} | {quoted[3]} | "
            f"{r['verdict']} | {label_of(r['authors_pick'])} | {reduction_text(pick['steady_state_reduction'])} | "
            f"{success} / {pick['success']['point']:.2f} |"
        )
    lines.append(
        "\nEvery row's tuning and validation tables, and every episode, are in `sound_protocol.json`; "
        "the figures `sound_<task>.png` show each held-out adviser's steady-state error."
    )
    lines += authors_section(report, authors)
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    """The sound protocol on the authors' pretrained actors."""

    tasks: tuple[str, ...] = tuple(CHECKPOINTS)
    """Tasks to run (default: all)."""
    tune_episodes: int = 30
    """Tuning episodes; >= 2."""
    validation_episodes: int = 50
    """Held-out episodes; >= 2."""
    longer: int = 5
    """The longer horizon, in trained horizons; >= 2."""
    jobs: Optional[int] = None
    """Worker processes (default: one per core)."""
    authors: str = os.path.join(ROOT, "results", "pretrained", "authors_protocol.json")
    """The authors' protocol's results (experiments/authors_protocol.py)."""
    no_progress: bool = False
    """No progress bar."""
    redraw: bool = False
    """Only rewrite the table and figures from <out>/sound_protocol.json."""
    out: str = os.path.join(ROOT, "results", "pretrained")
    """Output folder."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if any(t not in CHECKPOINTS for t in args.tasks):
        script_error(f"--tasks: choose from {', '.join(CHECKPOINTS)}")
    if args.redraw:
        report = read_json(os.path.join(args.out, "sound_protocol.json"))
        write(report, args.out, args.authors)
        return 0
    if args.tune_episodes < 2 or args.validation_episodes < 2 or args.longer < 2:
        script_error("need --tune-episodes and --validation-episodes >= 2 and --longer >= 2")
    if not os.path.isfile(args.authors):
        script_error(f"{args.authors} is missing: run experiments/authors_protocol.py first")
    from aac_jax.outside import pretrained
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()
    args = dataclasses.replace(args, jobs=args.jobs or pretrained.cpu_jobs())
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()
    results = [r for task in args.tasks for r in run_task(task, args)]
    report = {
        "command": "python experiments/pretrained_sound.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "source": "github.com/PaoShou-China/Adviser-Actor-Critic@1f5048b (the checkpoints)",
        "tune_episodes": args.tune_episodes,
        "validation_episodes": args.validation_episodes,
        "jobs": args.jobs,
        "wall_s": time.perf_counter() - start,
        "results": results,
    }
    write_json(os.path.join(args.out, "sound_protocol.json"), report, indent=1)
    write(report, args.out, args.authors)
    return 0


def write(report: dict, out: str, authors_path: str) -> None:
    authors = read_json(authors_path)
    text = markdown(report, authors)
    write_text(os.path.join(out, "SOUND_PROTOCOL.md"), text)
    figures(report, out)
    print(text)
    print(f"wrote {out}/SOUND_PROTOCOL.md and the figures")


if __name__ == "__main__":
    sys.exit(main())
