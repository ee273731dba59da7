"""The authors' 2025 protocol for advisers in front of pretrained policies, on their committed
actors (``examples/authors_policies``), reproduced as they ran it and then with our sound adviser.

    python experiments/authors_protocol.py --episodes 50 --out results/pretrained

Their protocol (``main.py``, ``evaluate.py``, ``advisers.py`` of
github.com/PaoShou-China/Adviser-Actor-Critic at 1f5048b): 1,000-step episodes from
``reset(seed=100 + i)``, no adviser and their (ki, sigma) grid at kp = 1, the distance to the
real goal taken from the observation *before* each step (so the "final" one is the observation
after 999 steps), success from the last step's ``info``, the adviser's dt 0.04 (the envs' own).
Fetch tasks put their position PI on the 3-D goal (``antiwindup:1,KI,SIGMA``: the same law);
their Hand task, BlockRotateParallel-v1, puts their combined PI on the 7-D goal with the
position part left alone (``authors_pose:1,0,0.1/1,KI,SIGMA``).

Two arms per task, on the same episodes:

* ``theirs``: their advisers exactly (``authors_pose``: their attitude PI, whose "no adviser"
  shows a wrong goal whenever the error rotation's real part is negative);
* ``sound adviser``: the same protocol with our attitude PI (the short rotation;
  ``pose:1,0,0.1/1,KI,SIGMA``).  On Fetch the two arms are one (their position PI is ours), so
  it runs once.

Beside their final-step figures: the distance after the last step and the mean over the last
``--window`` steps.  Episodes run in ``--jobs`` processes.  Writes
``<out>/authors_protocol.json`` and ``<out>/AUTHORS_PROTOCOL.md`` (means with 95 % bootstrap
intervals over episodes, reductions against no adviser paired by episode, as a ratio of means
and as the median per-episode reduction, success rates with Wilson intervals, and a table of
every way this run differs from theirs).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import sys
import time

import numpy as np

from aac_jax.cli import parse_script, script_error
from aac_jax.files import write_json, write_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCE = "github.com/PaoShou-China/Adviser-Actor-Critic@1f5048b"
TASKS = {
    "FetchReach-v4": "FetchReach",
    "FetchPush-v4": "FetchPush",
    "FetchPickAndPlace-v4": "FetchPick",
    "HandManipulateBlockRotateParallel-v1": "HandManipulateBlockRotateParallel",
}
THEIRS, SOUND = "theirs", "sound adviser"


def arms_of(task: str) -> tuple[str, ...]:
    """The arms a task runs: Fetch's two are one law, so only theirs."""
    return (THEIRS,) if task.startswith("Fetch") else (THEIRS, SOUND)


def advisers_of(task: str, arm: str = THEIRS) -> list[str]:
    """No adviser of the task's kind first (ki 0), then the authors' grid, as specs."""
    from aac_jax.outside.pretrained import AUTHORS_KI, AUTHORS_SIGMA

    grid = [(ki, s) for ki in AUTHORS_KI for s in AUTHORS_SIGMA]
    if task.startswith("Fetch"):
        return ["antiwindup:1,0,0.1"] + [f"antiwindup:1,{ki:g},{s:g}" for ki, s in grid]
    kind = "authors_pose" if arm == THEIRS else "pose"
    return [f"{kind}:1,0,0.1/1,0,0.1"] + [f"{kind}:1,0,0.1/1,{ki:g},{s:g}" for ki, s in grid]


def run_chunk(job) -> list[dict]:
    """Episodes ``first..first+count`` of one task and arm with every adviser (one process)."""
    task, arm, specs, first, count, steps, window = job
    from aac_jax.advising.specs import parse_spec
    from aac_jax.envs import robotics
    from aac_jax.envs.gymnasium import Advised
    from aac_jax.outside import policies
    from aac_jax.outside.pretrained import task_distance
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()
    policy = policies.load_policy(os.path.join(ROOT, "examples", "authors_policies", f"{TASKS[task]}_pqe_sd100.pt"))
    rows = []
    for spec in specs:
        env = Advised(robotics.make(task, max_episode_steps=steps), parse_spec(spec))
        for i in range(first, first + count):
            obs, _ = env.reset(seed=100 + i)
            distances = [task_distance(env, obs["achieved_goal"], env.real_goal)]  # before step 1
            for _ in range(steps):
                obs, _, _, _, info = env.step(policy(obs))
                distances.append(task_distance(env, obs["achieved_goal"], env.real_goal))
            rows.append(
                {
                    "task": task,
                    "arm": arm,
                    "adviser": spec,
                    "episode": i,
                    "final_distance": distances[-2],  # theirs: the observation before the last step
                    "distance_after_last_step": distances[-1],
                    "last_window_distance": float(np.mean(distances[-window:])),
                    "success": bool(info["is_success"]),
                }
            )
        env.close()
    return rows


def summarise(rows: list[dict], tasks: list[str]) -> dict:
    """Per task and arm, per adviser: intervals over episodes, and reductions paired by episode
    against that arm's no adviser (ratio of means and median per episode)."""
    from aac_jax.reports import stats

    out = {}
    for task in tasks:
        for arm in arms_of(task):
            specs = advisers_of(task, arm)
            per = {
                s: sorted(
                    (r for r in rows if r["task"] == task and r.get("arm", THEIRS) == arm and r["adviser"] == s),
                    key=lambda r: r["episode"],
                )
                for s in specs
            }
            entries = {}
            for s in specs:
                measures = {m: np.array([r[m] for r in per[s]]) for m in MEASURES}
                entry = {m: stats.bootstrap(stats.mean, v).as_dict() for m, v in measures.items()}
                entry["success"] = stats.wilson(sum(r["success"] for r in per[s]), len(per[s])).as_dict()
                entry["episodes"] = len(per[s])
                entry["diverged"] = stats.diverged(*measures.values())
                if s != specs[0]:
                    for m in MEASURES:
                        base = np.array([r[m] for r in per[specs[0]]])
                        entry[m + "_reduction"] = stats.bootstrap(stats.reduction, base, measures[m]).as_dict()
                        entry[m + "_median_reduction"] = stats.bootstrap(
                            stats.median_reduction, base, measures[m]
                        ).as_dict()
                entries[s] = entry
            out[f"{task} | {arm}"] = entries
    return out


MEASURES = ("final_distance", "distance_after_last_step", "last_window_distance")
"""Per episode: their final distance (before the last step), the one after it, the last-window mean."""


def pick(entries: dict) -> str:
    """The grid point their protocol picks: the lowest mean final distance."""
    grid = {s: e for s, e in entries.items() if "final_distance_reduction" in e}
    return min(grid, key=lambda s: grid[s]["final_distance"]["point"])


def differences(versions: dict) -> list[str]:
    """Every way this run differs from theirs, as a Markdown table."""
    rows = [
        ("Fetch env versions", "FetchReach/Push/PickAndPlace-v2", "-v4",
         "gymnasium-robotics 1.4.2 no longer registers -v2 (only -v1, on mujoco-py, and -v4). v3 made reset "
         "restore the whole state (github.com/Farama-Foundation/Gymnasium-Robotics/issues/207); v4 made the initial "
         "state match its documentation (github.com/Farama-Foundation/Gymnasium-Robotics/issues/251). Their pool ran each episode on a fresh copy of a never-reset env, so v2's reset bug did not reach "
         "them; v4's documented initial state may differ from the one their actors met"),
        ("Hand env", "HandManipulateBlockRotateParallel-v1", "the same",
         "an earlier version of this report ran BlockRotateXYZ-v1, which their README does not evaluate"),
        ("packages", "gymnasium 0.28.1, gymnasium-robotics 1.2.4, MuJoCo 2.3.7",
         f"gymnasium {versions['gymnasium']}, gymnasium-robotics {versions['gymnasium_robotics']}, "
         f"MuJoCo {versions['mujoco']}", "contact solver and defaults changed across MuJoCo 3 and 4"),
        ("Hand attitude adviser", "their quaternion PI", "theirs (arm 'theirs') and the sound one (arm 'sound adviser')",
         "theirs takes the error rotation as it comes: its 'no adviser' shows a wrong goal when the error's real "
         "part is negative; the sound one takes the short rotation"),
        ("episodes", "200 per model and grid point", "--episodes per grid point (this run: see above)",
         "fewer episodes: wider intervals, same estimand"),
        ("actors", "three critics (pqe, wn, asym), seed 100", "pqe, seed 100", "one of their three actors per task"),
        ("final distance", "the observation before the last step", "the same; the one after it is given too",
         "none"),
        ("reset seeds, horizon, dt", "100 + i, 1,000 steps (their loop never stops early), 0.04",
         "the same", "none"),
        ("statistics", "means and per-episode improvement percentages",
         "means with 95 % bootstrap intervals; reductions paired by episode (ratio of means, and the median "
         "per episode); Wilson intervals for success", "intervals added"),
    ]  # fmt: skip
    lines = ["| what | theirs | here | why, and what it can change |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return lines


def markdown(report: dict) -> str:
    from aac_jax.advising.specs import label_of
    from aac_jax.outside.summaries import interval_text, reduction_text

    lines = [
        "# The authors' protocol on their pretrained actors\n",
        f"Command: `{report['command']}`. Their protocol ({report['source']}), reproduced: {report['episodes']} "
        f"episodes per task, arm and adviser (reset seeds 100 to {99 + report['episodes']}), {report['steps']} "
        "steps each; distance = the task's own (Fetch: position, m; Hand rotation: angle, rad) to the real goal. "
        "'final': their measure, the observation before the last step; 'after last': the one after it; "
        f"'last {report['window']}': the mean over the last {report['window']} steps. Arms: **theirs** (their "
        "advisers exactly; on the Hand their attitude PI, whose no adviser shows a wrong goal when the error "
        "rotation's real part is negative) and, on the Hand, **sound adviser** (the same protocol with our "
        "short-rotation attitude PI); on Fetch their position PI is ours, so one arm. Intervals: 95 % bootstrap "
        "over episodes; reductions paired by episode against the arm's no adviser, as a ratio of means and as "
        "the median per-episode reduction; success at the last step, Wilson 95 %. The pick: the grid point "
        f"their protocol would choose (lowest mean final distance on these same episodes). Wall time "
        f"{report['wall_s']:.0f} s on {report['jobs']} processes.\n",
        "## How this run differs from theirs\n",
        *differences(report["versions"]),
        "",
        "## Every grid point\n",
        "| task | arm | adviser | final distance [95 % CI] | reduction | median per-episode | after last step | "
        f"last {report['window']} [95 % CI] | reduction | success [95 % CI] |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key, entries in report["summary"].items():
        task, arm = key.split(" | ")
        chosen = pick(entries)
        for spec, e in entries.items():
            star = " (pick)" if spec == chosen else ""
            count = f" ({e['diverged']} diverged)" if e.get("diverged") else ""
            lines.append(
                f"| {task} | {arm} | {label_of(spec)}{star}{count} | {interval_text(e['final_distance'])} | "
                f"{reduction_text(e.get('final_distance_reduction'))} | "
                f"{reduction_text(e.get('final_distance_median_reduction')) if spec != next(iter(entries)) else ''} | "
                f"{interval_text(e['distance_after_last_step'])} | {interval_text(e['last_window_distance'])} | "
                f"{reduction_text(e.get('last_window_distance_reduction'))} | {interval_text(e['success'], 2)} |"
            )
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    """The authors' protocol on their pretrained Fetch and Hand actors."""

    tasks: tuple[str, ...] = tuple(TASKS)
    """Tasks to run (default: all)."""
    episodes: int = 50
    """Episodes per grid point; >= 1."""
    steps: int = 1000
    """Steps per episode (theirs: 1,000)."""
    window: int = 100
    """Steady-state window; in [1, --steps]."""
    jobs: int = os.cpu_count() or 1
    """Worker processes; >= 1."""
    out: str = os.path.join(ROOT, "results", "pretrained")
    """Output folder."""


def versions() -> dict:
    """The installed versions that the differences table names."""
    from importlib.metadata import version

    return {n.replace("-", "_"): version(n) for n in ("gymnasium", "gymnasium-robotics", "mujoco")}


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if any(t not in TASKS for t in args.tasks):
        script_error(f"--tasks: choose from {', '.join(TASKS)}")
    if args.episodes < 1 or args.steps < args.window or args.window < 1 or args.jobs < 1:
        script_error("need --episodes >= 1, --jobs >= 1 and 1 <= --window <= --steps")
    arms = [(task, arm) for task in args.tasks for arm in arms_of(task)]
    chunk = max(1, -(-args.episodes // max(1, 2 * args.jobs // len(arms) or 1)))
    jobs = [
        (task, arm, advisers_of(task, arm), first, min(chunk, args.episodes - first), args.steps, args.window)
        for task, arm in arms
        for first in range(0, args.episodes, chunk)
    ]
    start, rows = time.perf_counter(), []
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for done, part in enumerate(pool.imap_unordered(run_chunk, jobs), 1):
            rows += part
            print(
                f"[{done}/{len(jobs)}] {part[0]['task']}, {part[0]['arm']}: episodes {part[0]['episode']}+ "
                f"({time.perf_counter() - start:.0f} s)",
                flush=True,
            )
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()
    report = {
        "command": "python experiments/authors_protocol.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "source": SOURCE,
        "versions": versions(),
        "episodes": args.episodes,
        "steps": args.steps,
        "window": args.window,
        "jobs": args.jobs,
        "wall_s": time.perf_counter() - start,
        "summary": summarise(rows, args.tasks),
        "rows": rows,
    }
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "authors_protocol.json"), report, indent=1)
    write_text(os.path.join(args.out, "AUTHORS_PROTOCOL.md"), markdown(report))
    print(markdown(report))
    print(f"wrote {args.out}/authors_protocol.json, AUTHORS_PROTOCOL.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
