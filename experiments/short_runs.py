"""A short CPU training run on every env, against a uniform random policy on the same evaluation set.

For each env: train SAC+HER (no training adviser) for a few thousand steps, then
compare the final steady-state error (the sound metric, no evaluation adviser)
and the evaluation return with those of a random policy on the env's fixed
evaluation episodes.  Writes a JSON table.

    python experiments/short_runs.py --out results/short_runs.json
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from aac_jax import Hyperparameters, TrainConfig, make_train
from aac_jax.cli import parse_script
from aac_jax.core import presets
from aac_jax.files import write_json
from aac_jax.run.driver import train_in_chunks
from aac_jax.xla import cpu_backend

BUDGETS = {"mass_spring_damper": 10_000, "robot_arm": 20_000, "quadcopter": 20_000}


random_policy = presets.random_policy_metrics


@dataclasses.dataclass(frozen=True)
class Args:
    """Short training runs per env."""

    seeds: int = 2
    """Seeds per env."""
    horizon: int = 300
    """Episode limit and evaluation horizon."""
    names: tuple[str, ...] = tuple(BUDGETS)
    """Envs to train."""
    out: str = "results/short_runs.json"
    """JSON file to write."""


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    rows = []
    for name in args.names:
        config = TrainConfig(
            env=name,
            total_steps=BUDGETS[name],
            eval_interval=BUDGETS[name] // 4,
            eval_horizon=args.horizon,
            steady_state_window=50,
            env_overrides=(("max_steps", args.horizon),),
            hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))),
        )
        program = make_train(config)
        t = time.perf_counter()
        _, metrics, _ = train_in_chunks(program, jax.random.split(jax.random.PRNGKey(0), args.seeds))
        sse = np.asarray(metrics.eval.steady_state_error)[:, -1].mean(-1)  # (seeds, advisers)
        ret = np.asarray(metrics.eval.episode_return)[:, -1].mean(-1)
        wall = time.perf_counter() - t
        rand_err, rand_ret = random_policy(program.env, args.horizon, 50, jax.random.PRNGKey(1))
        row = {
            "env": name,
            "steps": BUDGETS[name],
            "seeds": args.seeds,
            "wall_s": wall,
            "trained_sse_no_adviser": sse[:, 0].tolist(),
            "trained_sse_pid_1.3_0.1_0.1": sse[:, 1].tolist(),
            "trained_return_no_adviser": ret[:, 0].tolist(),
            "random_sse": rand_err,
            "random_return": rand_ret,
            "beats_random": bool(np.all(sse[:, 0] < rand_err) and np.all(ret[:, 0] > rand_ret)),
        }
        rows.append(row)
        print(
            f"{name:>20}: trained sse {np.round(sse[:, 0], 3).tolist()} (PID eval {np.round(sse[:, 1], 3).tolist()}) "
            f"vs random {rand_err:.3f}; return {np.round(ret[:, 0], 1).tolist()} vs random {rand_ret:.1f} "
            f"({wall:.0f} s)",
            flush=True,
        )
    write_json(args.out, {"device": jax.devices()[0].device_kind, "runs": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
