"""The benchmarks' clocks (``experiments/bench*.py``): a compiled chunk loop timed chunk by chunk,
a jitted function timed apart from its compile, the rates they give, and a ``jax.profiler`` trace
reduced to where the device's time went."""

from __future__ import annotations

import collections
import glob
import gzip
import json
import os
import tempfile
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
    _, out, compile_s, run_s = compile_and_time(fn, *args)
    return out, compile_s, run_s


def compile_and_time(fn, *args) -> tuple[Any, Any, float, float]:
    """:func:`time_compiled`, with the compiled function first (for a trace of it after)."""
    start = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(*args))
    start = time.perf_counter()
    out = jax.block_until_ready(compiled(*args))
    return compiled, out, compile_s, time.perf_counter() - start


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


def trace_events(log_dir: str) -> tuple[list, dict, dict]:
    """The complete events of the newest trace under ``log_dir``, with process and thread names."""
    (path,) = sorted(glob.glob(os.path.join(log_dir, "plugins", "profile", "*", "*.trace.json.gz")))[-1:]
    with gzip.open(path, "rb") as fp:
        trace = json.load(fp)
    processes, threads = {}, {}
    for e in trace["traceEvents"]:
        if e.get("ph") == "M" and e.get("name") == "process_name":
            processes[e["pid"]] = e["args"]["name"]
        elif e.get("ph") == "M" and e.get("name") == "thread_name":
            threads[(e["pid"], e["tid"])] = e["args"]["name"]
    return [e for e in trace["traceEvents"] if e.get("ph") == "X"], processes, threads


def summarise(
    events: list, processes: dict, threads: dict, chunks: int, wall_s: float, top: int, unit: str = "chunk"
) -> dict:
    """Device stream events (GPU) or host XLA ops (CPU), summed per kernel name; counts are per
    ``unit`` (``chunks`` of them were traced)."""
    device_pids = {p for p, name in processes.items() if "/device:" in name and "CPU" not in name.upper()}

    def on_stream(e):
        return e["pid"] in device_pids and threads.get((e["pid"], e["tid"]), "").startswith("Stream")

    picked = [e for e in events if on_stream(e)]
    source = "device streams"
    if not picked:
        source = "none: the trace has no device streams (CPU traces record no per-kernel events)"
    per_name = collections.defaultdict(lambda: [0, 0.0])
    for e in picked:
        entry = per_name[e["name"]]
        entry[0] += 1
        entry[1] += e.get("dur", 0.0) * 1e-6
    busy = sum(v[1] for v in per_name.values())
    tracks = collections.Counter()
    track_s = collections.Counter()
    for e in events:
        track = f"{processes.get(e['pid'], e['pid'])} / {threads.get((e['pid'], e['tid']), e['tid'])}"
        tracks[track] += 1
        track_s[track] += e.get("dur", 0.0) * 1e-6
    ranked = sorted(per_name.items(), key=lambda kv: -kv[1][1])[:top]
    return {
        "source": source,
        "streams": sorted({threads.get((e["pid"], e["tid"]), "") for e in picked}),
        f"kernels_per_{unit}": len(picked) / chunks,
        "distinct_kernels": len(per_name),
        "device_busy_s": busy,
        "wall_s": wall_s,
        "busy_fraction": busy / wall_s if wall_s else float("nan"),
        "mean_kernel_us": 1e6 * busy / max(len(picked), 1),
        "tracks": [{"track": k, "events": n, "total_s": track_s[k]} for k, n in tracks.most_common(12)],
        "top": [
            {
                "name": name[:120],
                f"count_per_{unit}": n / chunks,
                "total_s": s,
                "mean_us": 1e6 * s / n,
                "share": s / busy,
            }
            for name, (n, s) in ranked
        ],
    }


def trace_call(compiled, args: tuple, per: int, unit: str, top: int = 15) -> dict:
    """One call of the compiled ``compiled(*args)`` (already warm) under ``jax.profiler``, its
    device events summed per kernel (:func:`summarise`; counts are per ``unit``, of which the call
    makes ``per``)."""
    with tempfile.TemporaryDirectory() as log_dir:
        jax.profiler.start_trace(log_dir)
        start = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        wall = time.perf_counter() - start
        jax.profiler.stop_trace()
        events, processes, threads = trace_events(log_dir)
    return summarise(events, processes, threads, per, wall, top, unit)
