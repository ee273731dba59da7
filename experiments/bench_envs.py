"""CPU (or GPU) env steps/s of every env at N parallel envs, with the PID adviser, under jit + vmap.

python experiments/bench_envs.py --envs 1024 --steps 200 --out results/bench_envs.json
XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/bench_envs.py \
    --names fetch_reach fetch_push fetch_pick_and_place --envs 1 1024 --steps 10 --merge

With ``--merge`` the rows of other (env, parallel envs) pairs already in ``--out`` are kept.
Every row records the XLA flags it ran under: batched MJX Fetch on XLA:CPU needs the older
fusion emitters (docs/tutorials/fetch.md).
"""

from __future__ import annotations

import dataclasses
import os

import jax

from aac_jax import envs
from aac_jax.advising import adviser
from aac_jax.cli import parse_script
from aac_jax.core.presets import random_batch_rollout
from aac_jax.files import read_json, write_json
from aac_jax.run import flags
from aac_jax.run.benchmark import time_compiled
from aac_jax.xla import cpu_backend


def measure(name: str, n: int, steps: int, overrides: tuple = ()) -> dict:
    env = envs.make(name, **dict(overrides))
    pid = adviser.PID(1.3, 0.1, 0.1)

    run = jax.jit(random_batch_rollout(env, pid, n, steps))
    _, compile_s, elapsed = time_compiled(run, jax.random.PRNGKey(0))
    return {
        "env": name,
        "parallel_envs": n,
        "steps": steps,
        "compile_s": compile_s,
        "run_s": elapsed,
        "env_steps_per_s": n * steps / elapsed,
        "overrides": dict(overrides),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """Env steps/s of many parallel envs."""

    envs: tuple[int, ...] = (1024,)
    """Parallel envs (each count timed in turn)."""
    steps: int = 200
    """Steps timed."""
    names: tuple[str, ...] = ()
    """Envs to time (default: every registered one)."""
    out: str = "results/bench_envs.json"
    """JSON file to write."""
    merge: bool = False
    """Keep the rows of ``--out`` for (env, parallel envs, overrides) rows not timed now."""
    set: tuple[flags.NameValue, ...] = ()
    """Env settings NAME=VALUE for every env timed (e.g. solver_iterations=100 ls_iterations=50
    task_contacts=false: Gymnasium-Robotics' Fetch solver and contacts)."""


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    overrides = tuple(args.set)
    rows = []
    for name in args.names or envs.names():
        for n in args.envs:
            row = measure(name, n, args.steps, overrides)
            rows.append(row)
            print(
                f"{name:>20}: {row['env_steps_per_s']:,.0f} env steps/s at {n} envs (compile {row['compile_s']:.1f} s)",
                flush=True,
            )
    if args.merge and os.path.exists(args.out):
        key = lambda row: (row["env"], row["parallel_envs"], sorted(row.get("overrides", {}).items()))  # noqa: E731
        timed = {repr(key(row)) for row in rows}
        kept = [row for row in read_json(args.out)["runs"] if repr(key(row)) not in timed]
        rows = kept + rows
    write_json(args.out, {"device": jax.devices()[0].device_kind, "runs": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
