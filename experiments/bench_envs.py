"""CPU (or GPU) env steps/s of every env at N parallel envs, with the PID adviser, under jit + vmap.

python experiments/bench_envs.py --envs 1024 --steps 200 --out results/bench_envs.json
"""

from __future__ import annotations

import dataclasses

import jax

from aac_jax import envs
from aac_jax.advising import adviser
from aac_jax.cli import parse_script
from aac_jax.core.presets import random_batch_rollout
from aac_jax.files import write_json
from aac_jax.run.driver import time_compiled
from aac_jax.xla import cpu_backend


def measure(name: str, n: int, steps: int) -> dict:
    env = envs.make(name)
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
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """Env steps/s of many parallel envs."""

    envs: int = 1024
    """Parallel envs."""
    steps: int = 200
    """Steps timed."""
    names: tuple[str, ...] = ()
    """Envs to time (default: every registered one)."""
    out: str = "results/bench_envs.json"
    """JSON file to write."""


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    rows = []
    for name in args.names or envs.names():
        row = measure(name, args.envs, args.steps)
        rows.append(row)
        print(
            f"{name:>20}: {row['env_steps_per_s']:,.0f} env steps/s at {args.envs} envs "
            f"(compile {row['compile_s']:.1f} s)",
            flush=True,
        )
    write_json(args.out, {"device": jax.devices()[0].device_kind, "runs": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
