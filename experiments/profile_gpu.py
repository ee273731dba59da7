"""Where a training chunk's time goes on the device: a ``jax.profiler`` trace of whole chunks,
reduced to kernel counts, time per kernel and the device's busy fraction.

For each variant and seed count it compiles the training program as ``experiments/bench.py``
does (the one chunk driver), runs chunk 0 and one more chunk as a warm-up, then traces
``--chunks`` chunks.  The trace (``*.trace.json.gz``, written by the profiler itself) is read
back and its device events are summed:

* ``kernels_per_chunk``: device events (kernels and copies) per traced chunk;
* ``device_busy_s`` / ``wall_s``: the summed event time against the wall time of the traced
  chunks (a low fraction means the device waits on launches, not on arithmetic);
* ``top``: the kernels that take the most device time, with their count and mean duration.

    bash experiments/device_run.sh experiments/profile_gpu.py --out "$OUT/profile_gpu.json"
    python experiments/profile_gpu.py --seeds 1 --out /tmp/profile_cpu.json   # a CPU check

On CPU the trace has no device streams: the script says so and lists the host tracks only.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time

import jax

from aac_jax import Hyperparameters, TrainConfig, make_train
from aac_jax.bench.timing import summarise, trace_events
from aac_jax.cli import parse_script, script_error
from aac_jax.core.presets import BENCH_EVAL_ADVISERS
from aac_jax.files import write_json
from aac_jax.run import driver as runner
from aac_jax.xla import cpu_backend

EVAL_ADVISERS = BENCH_EVAL_ADVISERS
VARIANTS = {
    "default": (),
    "lockstep evaluation": (("eval_mode", "lockstep"),),
    "separate evaluation": (("eval_mode", "separate"),),
}


@dataclasses.dataclass(frozen=True)
class Args:
    seeds: tuple[int, ...] = (1, 256)
    """Seed counts profiled."""
    variants: tuple[str, ...] = ("lockstep evaluation", "separate evaluation")
    """Variants profiled (names in VARIANTS)."""
    chunks: int = 2
    """Traced 1000-step chunks per run."""
    buffer_size: int = 100_000
    """Buffer rows per seed (the sampling cost does not depend on it; memory does)."""
    top: int = 15
    """Kernels listed per run, by device time."""
    out: str = "results/profile_gpu.json"
    """JSON file to write."""


def profile(seeds: int, changes: tuple, args: Args) -> dict:
    config = TrainConfig(
        total_steps=52_000, buffer_size=args.buffer_size, hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS)
    )
    config = dataclasses.replace(config, **dict(changes))
    program = make_train(config)
    chunks = runner.start_chunks(program, jax.random.split(jax.random.PRNGKey(0), seeds))
    state, _ = chunks.step(chunks.state, 0)
    state, _ = chunks.step(state, program.num_chunks - args.chunks - 1)
    jax.block_until_ready(state)
    print(f"  {seeds} seeds: compiled and warm, tracing {args.chunks} chunk(s)", flush=True)
    with tempfile.TemporaryDirectory() as log_dir:
        jax.profiler.start_trace(log_dir)
        start = time.perf_counter()
        for c in range(program.num_chunks - args.chunks, program.num_chunks):
            state, _ = chunks.step(state, c)
        jax.block_until_ready(state)
        wall = time.perf_counter() - start
        print(f"  traced in {wall:.1f} s, exporting", flush=True)
        jax.profiler.stop_trace()
        print(f"  exported in {time.perf_counter() - start - wall:.1f} s", flush=True)
        events, processes, threads = trace_events(log_dir)
    row = summarise(events, processes, threads, args.chunks, wall, args.top)
    return {"seeds": seeds, "changes": dict(changes), "chunk_s": wall / args.chunks, **row}


def main(argv=None):
    cpu_backend.configure()
    args = parse_script(Args, argv, __doc__)
    unknown = sorted(set(args.variants) - set(VARIANTS))
    if unknown:
        script_error(f"unknown variant(s) {unknown}; known: {sorted(VARIANTS)}")
    device = jax.devices()[0]
    result = {"device": device.device_kind, "platform": device.platform, "jax": jax.__version__, "runs": []}
    for name in args.variants:
        for n in args.seeds:
            row = dict(variant=name, **profile(n, VARIANTS[name], args))
            result["runs"].append(row)
            write_json(args.out, result)
            print(
                f"{name}, {n} seeds: {row['chunk_s']:.3f} s a chunk, {row['kernels_per_chunk']:,.0f} kernels a chunk "
                f"({row['mean_kernel_us']:.1f} us mean), busy {row['busy_fraction']:.0%}; top: "
                + ", ".join(f"{t['name'][:40]} {t['share']:.0%}" for t in row["top"][:4]),
                flush=True,
            )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
