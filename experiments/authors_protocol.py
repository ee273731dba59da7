"""The authors' 2025 protocol for advisers in front of pretrained policies, on their committed
actors (``examples/authors_policies``): per task, no adviser and their (ki, sigma) grid with
kp = 1, over the same episodes.

    python experiments/authors_protocol.py --episodes 50 --out results/pretrained

Their protocol (``main.py`` / ``evaluate.py`` of github.com/PaoShou-China/Adviser-Actor-Critic,
1f5048b): 1,000-step episodes, reset seeds 100 + i, the distance to the real goal at the final
step, success at the final step. Fetch tasks put ``antiwindup:1,KI,SIGMA`` on the position goal;
the Hand rotation task puts ``pose:1,0,0.1/1,KI,SIGMA`` on its 7-D goal (no position adviser, as
theirs). Beside their final-step figures, the mean distance over the last ``--window`` steps.
Episodes run in ``--jobs`` processes. Writes ``<out>/authors_protocol.json`` and
``<out>/AUTHORS_PROTOCOL.md`` (means with 95 % bootstrap intervals over episodes, the
reduction against no adviser paired by episode, success rates with Wilson intervals).
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import sys
import time

import numpy as np

from aac_jax.cli import parse_script, script_error

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASKS = {
    "FetchReach-v4": "FetchReach",
    "FetchPush-v4": "FetchPush",
    "FetchPickAndPlace-v4": "FetchPick",
    "HandManipulateBlockRotateXYZ-v1": "HandManipulateBlockRotateXYZ",
}


def advisers_of(task: str) -> list[str]:
    """No adviser of the task's kind first (ki 0), then the authors' grid, as specs."""
    from aac_jax.advising.gains import format_spec
    from aac_jax.run.pretrained import authors_grid

    baseline = "antiwindup:1,0,0.1" if task.startswith("Fetch") else "pose:1,0,0.1/1,0,0.1"
    return [baseline] + [format_spec(g) for g in authors_grid(task)]


def run_chunk(job) -> list[dict]:
    """Episodes ``first..first+count`` of one task with every adviser (one process)."""
    task, specs, first, count, steps, window = job
    from aac_jax.advising.gains import parse_spec
    from aac_jax.envs import robotics
    from aac_jax.envs.gymnasium import Advised
    from aac_jax.run import policies
    from aac_jax.run.pretrained import task_distance
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()
    policy = policies.load_policy(os.path.join(ROOT, "examples", "authors_policies", f"{TASKS[task]}_pqe_sd100.pt"))
    rows = []
    for spec in specs:
        env = Advised(robotics.make(task, max_episode_steps=steps), parse_spec(spec))
        for i in range(first, first + count):
            obs, _ = env.reset(seed=100 + i)
            distances = []
            for _ in range(steps):
                obs, _, _, _, info = env.step(policy(obs))
                distances.append(task_distance(env, obs["achieved_goal"], env.real_goal))
            rows.append(
                {
                    "task": task,
                    "adviser": spec,
                    "episode": i,
                    "final_distance": distances[-1],
                    "last_window_distance": float(np.mean(distances[-window:])),
                    "success": bool(info["is_success"]),
                }
            )
        env.close()
    return rows


def summarise(rows: list[dict], tasks: list[str]) -> dict:
    from aac_jax.run import stats

    out = {}
    for task in tasks:
        specs = advisers_of(task)
        per = {
            s: sorted((r for r in rows if r["task"] == task and r["adviser"] == s), key=lambda r: r["episode"])
            for s in specs
        }
        base = per[specs[0]]
        entries = {}
        for s in specs:
            final = np.array([r["final_distance"] for r in per[s]])
            window = np.array([r["last_window_distance"] for r in per[s]])
            wins = sum(r["success"] for r in per[s])
            entry = {
                "final_distance": stats.bootstrap(stats.mean, final).as_dict(),
                "last_window_distance": stats.bootstrap(stats.mean, window).as_dict(),
                "success": stats.wilson(wins, len(final)).as_dict(),
                "episodes": len(final),
            }
            if s != specs[0]:
                b = np.array([r["final_distance"] for r in base])
                bw = np.array([r["last_window_distance"] for r in base])
                entry["final_reduction"] = stats.bootstrap(stats.reduction, b, final).as_dict()
                entry["window_reduction"] = stats.bootstrap(stats.reduction, bw, window).as_dict()
            entries[s] = entry
        out[task] = entries
    return out


def _ci(i: dict, digits=4) -> str:
    return f"{i['point']:.{digits}f} [{i['low']:.{digits}f}, {i['high']:.{digits}f}]"


def _pct(i: dict) -> str:
    return f"{i['point']:+.0%} [{i['low']:+.0%}, {i['high']:+.0%}]"


def markdown(report: dict) -> str:
    lines = [
        "# The authors' protocol on their pretrained actors\n",
        f"Command: `{report['command']}`. {report['episodes']} episodes per task and adviser (reset seeds 100 to "
        f"{99 + report['episodes']}), {report['steps']} steps each; distance = the task's own (Fetch: position, m; "
        f"Hand rotation: angle, rad) to the real goal; 'last {report['window']}': the mean over the last "
        f"{report['window']} steps. Intervals: 95 % bootstrap over episodes; reductions paired by episode against no "
        f"adviser; success at the last step, Wilson 95 %. Wall time {report['wall_s']:.0f} s on {report['jobs']} processes.\n",
        "| task | adviser | final distance [95 % CI] | reduction [CI] | last-window distance [CI] | reduction [CI] | success [95 % CI] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for task, entries in report["summary"].items():
        for spec, e in entries.items():
            lines.append(
                f"| {task} | {spec} | {_ci(e['final_distance'])} | {_pct(e['final_reduction']) if 'final_reduction' in e else 'baseline'} | "
                f"{_ci(e['last_window_distance'])} | {_pct(e['window_reduction']) if 'window_reduction' in e else 'baseline'} | "
                f"{_ci(e['success'], 2)} |"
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


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if any(t not in TASKS for t in args.tasks):
        script_error(f"--tasks: choose from {', '.join(TASKS)}")
    if args.episodes < 1 or args.steps < args.window or args.window < 1 or args.jobs < 1:
        script_error("need --episodes >= 1, --jobs >= 1 and 1 <= --window <= --steps")
    chunk = max(1, -(-args.episodes // max(1, 2 * args.jobs // len(args.tasks) or 1)))
    jobs = [
        (task, advisers_of(task), first, min(chunk, args.episodes - first), args.steps, args.window)
        for task in args.tasks
        for first in range(0, args.episodes, chunk)
    ]
    start, rows = time.perf_counter(), []
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for done, part in enumerate(pool.imap_unordered(run_chunk, jobs), 1):
            rows += part
            print(
                f"[{done}/{len(jobs)}] {part[0]['task']} episodes {part[0]['episode']}+ ({time.perf_counter() - start:.0f} s)",
                flush=True,
            )
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()
    report = {
        "command": "python experiments/authors_protocol.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "source": "github.com/PaoShou-China/Adviser-Actor-Critic@1f5048b",
        "episodes": args.episodes,
        "steps": args.steps,
        "window": args.window,
        "jobs": args.jobs,
        "wall_s": time.perf_counter() - start,
        "summary": summarise(rows, args.tasks),
        "rows": rows,
    }
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "authors_protocol.json"), "w") as f:
        json.dump(report, f, indent=1)
    with open(os.path.join(args.out, "AUTHORS_PROTOCOL.md"), "w") as f:
        f.write(markdown(report))
    print(markdown(report))
    print(f"wrote {args.out}/authors_protocol.json, AUTHORS_PROTOCOL.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
