"""The benchmarks' clocks (``experiments/bench*.py``): a compiled chunk loop timed chunk by chunk,
a jitted function timed apart from its compile, and the rates they give."""

from __future__ import annotations

import time
from typing import Any

import jax
import numpy as np

from aac_jax.errors import BadInput
from aac_jax.run.driver import ChunkDriver


def time_chunks(driver: ChunkDriver, num_chunks: int, timed: int) -> tuple[Any, Any, list]:
    """Wall seconds of each of the last ``timed`` chunks, after chunk 0 as a warm-up (learning
    starts at its end): the benchmarks' clock.  Returns ``(state, last chunk's metrics, seconds)``."""
    if not 1 <= timed < num_chunks:
        raise BadInput(f"timed chunks must be in [1, {num_chunks - 1}], got {timed}")
    state, metrics = driver.step(driver.state, 0)
    jax.block_until_ready(state)
    times = []
    for c in range(num_chunks - timed, num_chunks):
        start = time.perf_counter()
        state, metrics = driver.step(state, c)
        jax.block_until_ready(state)
        times.append(time.perf_counter() - start)
    return state, metrics, times


def time_compiled(fn, *args) -> tuple[Any, float, float]:
    """The jitted ``fn`` on ``args``, timed as the env benchmarks do: ``(output, seconds to
    compile, seconds of one call after a warm-up call)``."""
    start = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(*args))
    start = time.perf_counter()
    out = jax.block_until_ready(compiled(*args))
    return out, compile_s, time.perf_counter() - start


def chunk_rates(times: list, config, seeds: int) -> dict:
    """The benchmarks' rates from :func:`time_chunks`'s seconds: env steps and updates per second,
    per seed and over all ``seeds``, at the median chunk time (a chunk is ``eval_interval`` env
    steps, ``eval_interval / num_envs`` collection steps of ``updates_per_step`` updates each)."""
    per_seed = config.eval_interval / float(np.median(times))
    updates = per_seed * config.updates_per_step / config.num_envs  # updates_per_step per collection step of num_envs
    return {
        "chunk_s": times,
        "env_steps_per_s_per_seed": per_seed,
        "env_steps_per_s_aggregate": per_seed * seeds,
        "updates_per_s_per_seed": updates,
        "updates_per_s_aggregate": updates * seeds,
    }
