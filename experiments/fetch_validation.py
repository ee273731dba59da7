"""How close the MJX Fetch envs are to Gymnasium-Robotics: paired episodes, written down.

XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/fetch_validation.py --out results/fetch/validation.json

Every episode starts our env from Gymnasium-Robotics' own reset and applies the same actions to
both (tests/fetch_reference.py, the reference the `fetch` tests use): reach under random actions
(the gripper's distance from Gymnasium-Robotics' per step), push and pick-and-place under random
actions, and pick-and-place under a scripted grasp (success at the last step and the return of
both).  docs/tutorials/fetch.md quotes the file.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import time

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


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    paired_episodes = reference().paired_episodes
    rows, start = [], time.perf_counter()
    for name, policy, episodes in RUNS + SCRIPTED:
        row = summary(name, policy, episodes, paired_episodes(name, episodes, policy))
        rows.append(row)
        print(
            f"{name:>21} {policy:>8}: gap max {row['gap_max_m']:.4f} m, success {row['success_ours']:.2f} "
            f"(theirs {row['success_theirs']:.2f}), return {row['return_ours']:.1f} (theirs {row['return_theirs']:.1f})",
            flush=True,
        )
    write_json(
        args.out, {"runs": rows, "wall_s": time.perf_counter() - start, "xla_flags": os.environ.get("XLA_FLAGS", "")}
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
