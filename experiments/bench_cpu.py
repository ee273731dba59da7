"""Training throughput at the paper's settings, measured on this machine.

Mass-spring-damper, SAC+HER future, UTD 1, batch 64, a 1e6-transition buffer per
seed and an evaluation of 2 advisers x 3 goals x 1000 steps after every 1000
steps (the paper's per-episode evaluation).  For each seed count it records the
compile time, then times whole 1000-step chunks: env steps/s and gradient
updates/s, per seed and in aggregate.  The timed chunks are the last ones of the
paper's 52-chunk schedule (the ring's step counter is the chunk index), so
minibatches are drawn from a buffer of ~50k transitions, as at the end of a run.

    python experiments/bench_cpu.py --seeds 1 8 --chunks 3 --out results/bench_cpu.json
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time

import jax
import jax.numpy as jnp

from aac_jax import TrainConfig, make_train
from aac_jax.bench import timing as benchmark
from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.run import driver as runner
from aac_jax.xla import cpu_backend


def bench_training(seeds: int, chunks: int, buffer_size: int) -> dict:
    config = TrainConfig(total_steps=52_000, buffer_size=buffer_size)
    program = make_train(config)
    keys = jnp.stack([jax.random.PRNGKey(s) for s in range(seeds)])
    t0 = time.perf_counter()
    driver = runner.start_chunks(program, keys)  # the one driver, as the CLI runs it
    compile_s = time.perf_counter() - t0
    state, metrics, times = benchmark.time_chunks(driver, program.num_chunks, chunks)
    return {
        "seeds": seeds,
        "buffer_size_per_seed": buffer_size,
        "compile_s": compile_s,
        **benchmark.chunk_rates(times, config, seeds),
        "note": "each chunk = 1000 env steps + 1000 updates + evaluation of 2 advisers x 3 goals x 1000 steps",
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """CPU throughput of one and several seeds."""

    seeds: tuple[int, ...] = (1, 8)
    """Seed counts timed."""
    chunks: int = 3
    """Timed 1000-step chunks per seed count."""
    buffer_size: int = 1_000_000
    """Replay capacity per seed."""
    out: str = "results/bench_cpu.json"
    """JSON file to write."""


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    rows = []
    for n in args.seeds:
        row = bench_training(n, args.chunks, args.buffer_size)
        rows.append(row)
        print(
            f"{n:>5} seeds: compile {row['compile_s']:.1f} s, {row['env_steps_per_s_per_seed']:.0f} env steps/s "
            f"per seed, {row['env_steps_per_s_aggregate']:.0f} aggregate, "
            f"{row['updates_per_s_aggregate']:.0f} updates/s",
            flush=True,
        )
    result = {
        "benchmark": "mass_spring_damper SAC+HER, UTD 1, batch 64, per-chunk evaluation",
        "device": jax.devices()[0].device_kind,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "jax_version": jax.__version__,
        "runs": rows,
    }
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
