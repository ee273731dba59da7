"""How close the MJX Fetch envs are to Gymnasium-Robotics: paired episodes, written down.

XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/fetch_validation.py --out results/fetch/validation.json

Every episode starts our env from Gymnasium-Robotics' own reset and applies the same actions to
both (tests/fetch_reference.py, the reference the `fetch` tests use): reach under random actions
(the gripper's distance from Gymnasium-Robotics' per step), push and pick-and-place under random
actions, and pick-and-place under a scripted grasp (success at the last step and the return of
both); then 100 paired episodes of push and pick-and-place under each policy, with intervals, and
the scripted pushes again under the env's other solver settings (SOLVER_CHECKS). docs/tutorials/fetch.md
quotes the file.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import time

import jax
import numpy as np

from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = (("fetch_reach", "random", 3), ("fetch_push", "random", 6), ("fetch_pick_and_place", "random", 6))
SCRIPTED = (("fetch_pick_and_place", "scripted", 6),)


def reference():
    """tests/fetch_reference.py, the tests' own reference, loaded by path."""
    spec = importlib.util.spec_from_file_location("fetch_reference", os.path.join(ROOT, "tests", "fetch_reference.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def summary(name: str, policy: str, episodes: int, paired) -> dict:
    gap = np.linalg.norm(paired.ours - paired.theirs, axis=-1)
    return {
        "env": name,
        "policy": policy,
        "episodes": episodes,
        "gap_after_one_step_m": float(gap[:, 0].max()),
        "gap_max_m": float(gap.max()),
        "gap_final_median_m": float(np.median(gap[:, -1])),
        "success_ours": float(paired.ours_success.mean()),
        "success_theirs": float(paired.theirs_success.mean()),
        "return_ours": float(paired.ours_return.mean()),
        "return_theirs": float(paired.theirs_return.mean()),
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """Paired episodes of the MJX Fetch envs and Gymnasium-Robotics'."""

    out: str = "results/fetch/validation.json"
    """JSON file to write."""
    batched_episodes: int = 100
    """Paired episodes of push and pick-and-place under each policy, ours batched (0: skip)."""
    solver_checks: bool = True
    """Also the scripted pushes under each of SOLVER_CHECKS' settings (how the env's solver cap was chosen)."""
    physics: str = "mjx"
    """The MJX backend of our side: mjx or mjx-warp (a CUDA GPU with warp-lang)."""


SOLVER_CHECKS = (  # the scripted pushes are the task most sensitive to the solver (contacts that drive the block)
    {"solver_iterations": 4, "ls_iterations": 8},  # a cheaper cap, tried first and rejected
    {"solver_iterations": 100, "ls_iterations": 50, "task_contacts": False},  # Gymnasium-Robotics' own
)
BATCHED = tuple((name, policy) for name in ("fetch_push", "fetch_pick_and_place") for policy in ("random", "scripted"))


def episode_outcomes(paired) -> dict:
    """Each paired episode's outcome on both sides, so that the intervals recompute from the file."""
    return {
        "success_ours": paired.ours_success.astype(bool).tolist(),
        "success_theirs": paired.theirs_success.astype(bool).tolist(),
        "return_ours": np.asarray(paired.ours_return, float).tolist(),
        "return_theirs": np.asarray(paired.theirs_return, float).tolist(),
        "final_gap_m": np.linalg.norm(paired.ours[:, -1] - paired.theirs[:, -1], axis=-1).tolist(),
    }


def statistics(name: str, policy: str, episodes: int, paired) -> dict:
    """Success and return of both over ``episodes`` paired episodes, with 95 % intervals: Wilson's for
    each success rate, a paired bootstrap for each difference (ours minus Gymnasium-Robotics')."""
    from aac_jax.reports import stats

    difference = lambda a, b: np.mean(a - b, axis=-1)  # noqa: E731
    ours_ok, theirs_ok = paired.ours_success.astype(float), paired.theirs_success.astype(float)
    return {
        "env": name,
        "policy": policy,
        "episodes": episodes,
        "success_ours": stats.wilson(int(ours_ok.sum()), episodes).as_dict(),
        "success_theirs": stats.wilson(int(theirs_ok.sum()), episodes).as_dict(),
        "success_difference": stats.bootstrap(difference, ours_ok, theirs_ok).as_dict(),
        "return_ours": float(paired.ours_return.mean()),
        "return_theirs": float(paired.theirs_return.mean()),
        "return_difference": stats.bootstrap(difference, paired.ours_return, paired.theirs_return).as_dict(),
        "per_episode": episode_outcomes(paired),
    }


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    paired_episodes = reference().paired_episodes
    rows, start = [], time.perf_counter()
    for name, policy, episodes in RUNS + SCRIPTED:
        row = summary(name, policy, episodes, paired_episodes(name, episodes, policy, physics=args.physics))
        rows.append(row)
        print(
            f"{name:>21} {policy:>8}: gap max {row['gap_max_m']:.4f} m, success {row['success_ours']:.2f} "
            f"(theirs {row['success_theirs']:.2f}), return {row['return_ours']:.1f} (theirs {row['return_theirs']:.1f})",
            flush=True,
        )
    batched = []
    for name, policy in BATCHED if args.batched_episodes else ():
        paired = reference().paired_batch(name, args.batched_episodes, policy, physics=args.physics)
        row = statistics(name, policy, args.batched_episodes, paired)
        batched.append(row)
        diff = row["return_difference"]
        print(f"{name:>21} {policy:>8}, {args.batched_episodes} episodes: return {row['return_ours']:.2f} (theirs "
              f"{row['return_theirs']:.2f}), difference {diff['point']:+.2f} [{diff['low']:+.2f}, {diff['high']:+.2f}]",
              flush=True)  # fmt: skip
    solver_checks = []
    for overrides in SOLVER_CHECKS if args.solver_checks and args.batched_episodes else ():
        paired = reference().paired_batch(
            "fetch_push", args.batched_episodes, "scripted", physics=args.physics, **overrides
        )
        row = {**statistics("fetch_push", "scripted", args.batched_episodes, paired), "overrides": overrides}
        solver_checks.append(row)
        diff = row["return_difference"]
        print(f"fetch_push scripted under {overrides}: return difference {diff['point']:+.2f} "
              f"[{diff['low']:+.2f}, {diff['high']:+.2f}]", flush=True)  # fmt: skip
    write_json(
        args.out,
        {"physics": args.physics, "device": jax.devices()[0].device_kind, "runs": rows, "batched": batched,
         "solver_checks": solver_checks, "wall_s": time.perf_counter() - start,
         "xla_flags": os.environ.get("XLA_FLAGS", "")},
    )  # fmt: skip
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
