"""The host-side driver of a training run: chunks, a progress bar, outputs.

``run(config, seeds, out_dir)`` compiles the vmapped chunk once, runs it with a
progress bar (ETA included), then writes, into ``out_dir``:

* ``config.json``, the Orbax ``checkpoint/`` of the final agent states,
* ``metrics.json``, ``train_metrics.csv``, ``eval_metrics.csv``, ``tensorboard/``,
* ``curves.png`` and ``summary.json`` (the final table).

Everything is written into a partial folder beside it that is renamed at the end
(:mod:`aac_jax.run.outputs`), so a failed run leaves no half-written output directory.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from typing import Any, Callable, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax import agents as agents_lib
from aac_jax.advising.specs import spec_of
from aac_jax.core import config as config_lib
from aac_jax.core.train import align_chunks, make_train
from aac_jax.envs import mjx_backend
from aac_jax.errors import BadInput
from aac_jax.run import checkpoint, outputs, progress, results, tracking
from aac_jax.xla import cpu_backend, sharding
from aac_jax.xla.memory import check_memory, check_program_memory


class RunResult(NamedTuple):
    out_dir: Optional[str]
    summary: list
    arrays: dict
    table: str
    wall_time: float
    compile_time: float
    diverged: list = []
    """Each run whose metrics became non-finite (``results.diverged_runs``); empty when none did."""


SEED_LIMIT = 2**32
"""Seed numbers lie in [0, SEED_LIMIT): a PRNG key holds 32 bits of one, so larger ones would wrap onto others."""
FASTEST_STEP_RATE = 20_000
"""Collection steps per second per seed (each steps num_envs envs) that no device has reached (the
fastest measured is 5,955, one seed on an H200: results/update_limit/bench_h200.json;
tests/test_driver_limits.py checks that every committed benchmark is below it): a lower bound on
any run's time."""
MAX_RUN_DAYS = 30
"""Runs whose lower-bound time exceeds this are refused before anything compiles."""


def check_seeds(seeds: Sequence[int], what: str = "seeds") -> None:
    """Refuse seed numbers outside [0, 2^32) or repeated (a repeated seed is the same run twice);
    a ``range`` is checked by its ends, so a huge one is refused without being listed."""
    if isinstance(seeds, range):
        if not seeds:
            raise BadInput(f"at least one seed is needed, got {seeds}")
        if min(seeds[0], seeds[-1]) < 0 or max(seeds[0], seeds[-1]) >= SEED_LIMIT:
            raise BadInput(
                f"{what} {seeds[0]}..{seeds[-1]}: seed numbers must lie in [0, 2^32) (a key holds 32 bits; a larger "
                "one would wrap onto a smaller one's run)"
            )
        return
    bad = [s for s in seeds if not (isinstance(s, (int, np.integer)) and 0 <= int(s) < SEED_LIMIT)]
    if bad:
        raise BadInput(f"{what} must be integers in [0, 2^32) (a key holds 32 bits), got {bad[:3]}")
    if len(set(int(s) for s in seeds)) != len(seeds):
        raise BadInput(f"{what} must be distinct (a repeated seed trains the same run twice), got {list(seeds)[:10]}")


def check_duration(total_steps: int, what: str, num_envs: int = 1) -> None:
    """Refuse, before anything compiles, a run that could not finish within MAX_RUN_DAYS even at
    FASTEST_STEP_RATE collection steps per second (``total_steps / num_envs`` of them)."""
    days = total_steps / max(num_envs, 1) / FASTEST_STEP_RATE / 86_400
    if days > MAX_RUN_DAYS:
        per = "" if num_envs == 1 else f" of {num_envs} envs each"
        raise BadInput(
            f"{what}: {total_steps:,} steps per run take at least {days:,.0f} days even at {FASTEST_STEP_RATE:,} "
            f"collection steps/s per seed{per} (faster than any device measured), more than the {MAX_RUN_DAYS} days "
            "accepted; lower --total-steps"
        )


def seed_keys(seeds: Sequence[int]) -> jax.Array:
    """One key per seed number (checked by :func:`check_seeds` first), independent of how many seeds run together."""
    return jnp.stack([jax.random.PRNGKey(int(s)) for s in seeds])


class ChunkDriver(NamedTuple):
    """The compiled chunk step of a batch of runs, on one device or spread over several."""

    state: Any
    """The initial RunnerState (padded and sharded on the multi-device path)."""
    step: Callable
    """``(state, chunk index) -> (state, metrics as NumPy without padding)``; the metrics' ``eval``
    is of the weights the chunk started with (``aac_jax.core.train.align_chunks``)."""
    finish: Callable
    """``state -> EvalMetrics as NumPy``: the evaluation of the state's (final) weights."""
    to_host: Callable
    """``state -> NumPy state without padding``."""
    adopt: Callable
    """``NumPy state (e.g. a restored checkpoint) -> state placed as the step expects``."""
    compiled: Any = None
    """The compiled chunk executable (its HLO is what the benchmarks count kernels in)."""


def _chunk(program):
    return jax.jit(jax.vmap(program.run_chunk, in_axes=(0, None)), donate_argnums=0)


def compile_chunk(program, keys, hparams=None):
    """The vmapped chunk of ``program`` for this batch, compiled from the state's shapes alone (no
    device memory), for :func:`start_chunks`'s ``compiled``: a sweep compiles its next program in a
    thread while the current one trains."""
    args = (keys,) if hparams is None else (keys, hparams)
    state = jax.eval_shape(jax.vmap(program.init), *args)
    return _chunk(program).lower(state, 0).compile()


def start_chunks(program, keys, hparams=None, devices: Optional[int] = None, compiled=None) -> ChunkDriver:
    """Initialise ``program`` for a batch of keys and compile its vmapped chunk once.

    ``devices=None`` keeps every run on the default device; ``devices=N`` splits the run
    axis over the first N devices (``aac_jax.xla.sharding``), padding it to a multiple of N.
    ``compiled``: the chunk already compiled by :func:`compile_chunk` (unsharded path only).
    """
    runs = int(keys.shape[0])
    args = (keys,) if hparams is None else (keys, hparams)
    if compiled is not None and devices is not None:
        raise ValueError("a chunk compiled ahead serves the unsharded path only")
    if devices is None:
        init = jax.jit(jax.vmap(program.init))
        if compiled is None:
            shapes = jax.eval_shape(init, *args)
            compiled = _chunk(program).lower(shapes, 0).compile()
        check_program_memory(compiled, f"{program.config.env} x{runs} runs")
        state = init(*args)

        def step(state, c):
            state, metrics = compiled(state, c)
            return state, jax.device_get(metrics)

        finish = jax.jit(jax.vmap(program.finish))
        return ChunkDriver(
            state,
            step,
            lambda s: jax.device_get(finish(s)),
            jax.device_get,
            lambda host: jax.tree.map(jnp.asarray, host),
            compiled,
        )
    where = sharding.placement(runs, devices)
    init = jax.jit(jax.vmap(program.init), out_shardings=where.sharding)
    state = init(*(sharding.place(a, where) for a in args))
    chunk = jax.jit(
        jax.vmap(program.run_chunk, in_axes=(0, None)),
        in_shardings=(where.sharding, where.replicated),
        out_shardings=where.sharding,
        donate_argnums=0,
    )
    index = jax.ShapeDtypeStruct((), jnp.int32, sharding=where.replicated)
    compiled = chunk.lower(state, index).compile()

    def step(state, c):
        state, metrics = compiled(state, jax.device_put(jnp.int32(c), where.replicated))
        return state, sharding.to_host(metrics, runs)

    finish = jax.jit(jax.vmap(program.finish), in_shardings=where.sharding, out_shardings=where.sharding)
    return ChunkDriver(
        state,
        step,
        lambda s: sharding.to_host(finish(s), runs),
        lambda s: sharding.to_host(s, runs),
        lambda host: sharding.place(host, where),
        compiled,
    )


class ChunkDone(NamedTuple):
    """What ``train_in_chunks`` tells ``on_chunk`` after every chunk."""

    index: int
    """The chunk just run."""
    metrics: Any
    """Its metrics as NumPy; ``eval`` is of the weights the chunk started with."""
    rows: list
    """The metrics of every chunk so far (what a progress checkpoint saves)."""
    host_state: Callable
    """``() -> the RunnerState as NumPy without padding`` (fetched only when called)."""
    clock: tuple = ()
    """The training seconds at the end of every chunk so far, each taken once its metrics were on
    the host: from the first chunk's start (compile and init excluded, progress checkpoints'
    writes included); a resumed run goes on from the clock its progress checkpoint saved, so work
    lost to a stop and the restart are not in it (NaN for chunks restored from a checkpoint
    saved without a clock)."""


def divergence_bounds(program):
    """The agent's bounds on its own metrics (``divergence_bounds(value_scale) -> {name: bound}``), or None."""
    return getattr(program.agent, "divergence_bounds", None)


def stop_on_physics_overflow(done: ChunkDone, labels, interval: int, env) -> None:
    """Stop, with an error naming the buffers, at the first chunk in which a run's physics buffers
    ran out (``GoalEnv.physics_overflow``): what it trained on after that was not the model."""
    masks = np.asarray(done.metrics.physics_overflow).reshape(-1)[: len(labels)]  # not the padding
    for run in np.flatnonzero(masks):
        names = ", ".join(mjx_backend.overflow_names(int(masks[run]))) or f"bits {int(masks[run]):#x}"
        raise BadInput(
            f"run {labels[run]}: the physics ran out of its {names} buffer in the chunk ending at step "
            f"{(done.index + 1) * interval:,}, so it is stopped; a larger --env-set worlds=N (now "
            f"{getattr(env.config, 'worlds', '?')}) sizes warp's contact pool for more worlds"
        )


def warn_diverged(done: ChunkDone, labels, interval: int, warned: set, bar=None, bounds=None) -> None:
    """One warning line, at the chunk where it happens, for each run whose metrics turned non-finite
    or (``bounds``: the agent's) exploded beyond the agent's bound."""
    for run, fields in enumerate(results.nonfinite_fields(done.metrics, bounds)[: len(labels)]):  # not the padding
        if fields and run not in warned:
            warned.add(run)
            reasons = ", ".join(results.reason(f) for f in fields)
            line = (
                f"warning: run {labels[run]} diverged in the chunk ending at step {(done.index + 1) * interval:,} "
                f"({reasons}); training goes on, and the outputs will say so"
            )
            (bar.write if bar is not None else print)(line, file=sys.stderr)


def warn_restored(rows: list, labels, interval: int, warned: set, bar=None, bounds=None) -> None:
    """:func:`warn_diverged` over the chunks a resume restored, so that a run that diverged before
    the stop is named at the chunk where it did, as its files say, not at the first chunk after."""
    for index, metrics in enumerate(rows):
        warn_diverged(ChunkDone(index, metrics, rows[: index + 1], lambda: None), labels, interval, warned, bar, bounds)


def train_in_chunks(
    program,
    keys,
    hparams=None,
    on_chunk: Optional[Callable[[ChunkDone], None]] = None,
    devices: Optional[int] = None,
    restore: Optional[Callable[[ChunkDriver], Optional[tuple]]] = None,
    compiled=None,
):
    """The one chunk loop: vmapped init, one compiled chunk at a time, the final evaluation.

    Returns ``(final RunnerState, metrics stacked as (runs, chunks, ...), seconds spent before the
    first chunk ran (compilation and init))``; each chunk's ``eval`` is of the weights at its end.
    ``on_chunk(ChunkDone)`` is called after each chunk (progress bars, progress checkpoints), with
    the evaluation of the weights that chunk started with.  ``restore(driver)`` may return
    ``(state, rows, first chunk)`` to continue an interrupted run (``aac-jax sweep --resume``).
    With ``devices`` the run axis is sharded (see ``start_chunks``) and the final state comes
    back as NumPy without the padding.  ``compiled``: the chunk compiled ahead (:func:`compile_chunk`).
    """
    start = time.perf_counter()
    driver = start_chunks(program, keys, hparams, devices, compiled)
    state, rows, first = driver.state, [], 0
    startup = time.perf_counter() - start
    resumed = restore(driver) if restore is not None else None
    clock = []
    if resumed is not None:
        state, rows, first = resumed[:3]
        clock = list(resumed[3]) if len(resumed) > 3 and len(resumed[3]) == len(rows) else [float("nan")] * len(rows)
    begun, before = time.perf_counter(), (clock[-1] if clock else 0.0)
    for c in range(first, program.num_chunks):
        state, metrics = driver.step(state, c)
        rows.append(metrics)
        clock.append(before + time.perf_counter() - begun)
        if on_chunk is not None:
            on_chunk(ChunkDone(c, metrics, rows, lambda: driver.to_host(state), tuple(clock)))
    rows = align_chunks(rows, driver.finish(state))
    jax.block_until_ready(state)
    if devices is not None:
        state = driver.to_host(state)
    return state, jax.tree.map(lambda *xs: np.stack(xs, axis=1), *rows), startup


def run(
    config: config_lib.TrainConfig,
    seeds: Sequence[int],
    out_dir: Optional[str] = None,
    overwrite: bool = False,
    show_progress: bool = True,
    command: str = "",
    devices: Optional[int] = None,
    wandb: Optional[tracking.Settings] = None,
    checkpoint_every: Optional[int] = None,
    resume: bool = False,
) -> RunResult:
    """Train ``len(seeds)`` runs of ``config`` together; write outputs if ``out_dir`` is given
    (by process 0 only).  ``devices``: split the seeds over that many devices.  ``wandb``: also
    log each seed to Weights & Biases (:mod:`aac_jax.run.tracking`) when outputs are written.
    ``command``: what the run's record says ran (default: this call).  ``checkpoint_every``: keep
    the whole state in the partial output folder every that many chunks (:mod:`aac_jax.run.progress`),
    so that a killed run continues with ``resume=True`` to the same bytes."""
    if not isinstance(config, config_lib.TrainConfig):  # before its fields are read; make_train checks the rest
        raise BadInput(f"a training run takes a TrainConfig, got {type(config).__name__} {config!r:.60}")
    if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__"):
        raise BadInput(f"seeds is a list of seed numbers (e.g. [1, 2, 3] or range(1, 4)), got {seeds!r}")
    command = (
        command
        or f"Python: aac_jax.run.driver.run(<a TrainConfig of {config.env!r}>, seeds={list(seeds[:8])}{'...' if len(seeds) > 8 else ''})"
    )
    if not len(seeds):
        raise BadInput("at least one seed is needed")
    if checkpoint_every is not None and not (isinstance(checkpoint_every, int) and checkpoint_every >= 1):
        raise BadInput(f"checkpoint_every must be an integer >= 1, got {checkpoint_every!r}")
    if resume and not out_dir:
        raise BadInput("resume continues a run written to a folder: give its out_dir (--out)")
    if resume and overwrite:
        raise BadInput(
            "--resume continues the interrupted run and --overwrite throws it away: give one of them, not both"
        )
    check_seeds(seeds)  # once, here: a range by its ends, before anything is listed or compiled
    tracking.check(wandb)
    program = make_train(config)  # validates the config
    if config.learning_starts >= config.total_steps:
        print(
            f"warning: learning_starts ({config.learning_starts:,}) is not below total_steps ({config.total_steps:,}): "
            "no update will run, and the actor stays as initialised",
            file=sys.stderr,
        )
    check_duration(config.total_steps, f"train {config.env}", config.num_envs)
    per_device = -(-len(seeds) // (devices or 1))
    check_memory(
        program,
        per_device,
        f"train {config.env}",
        "seeds" if devices is None else "seeds per device",
        "train fewer seeds at a time (--seeds), spread them over devices (--devices), or lower --buffer-size",
    )
    seeds = list(seeds)  # only now: a range of 10^9 seeds is refused above, not listed
    if not sharding.is_writer():
        out_dir = None
    # the CPU set-up too: a run resumed under another instruction set would mix two runs' arithmetic
    cpu_isa = cpu_backend.isa_setting()
    identity = json.loads(json.dumps({**checkpoint.config_record(config), "seeds": seeds, "cpu_isa": cpu_isa}))
    partial = progress.prepare(out_dir, overwrite, resume, identity) if out_dir else None
    try:
        kept = progress.Kept(
            partial, checkpoint_every if partial else None, resume, command, program.num_chunks, config, seeds
        )
        name = os.path.basename(os.path.abspath(out_dir)) if out_dir else ""
        result = _run(program, config, seeds, kept, show_progress, devices, wandb, name)
        if partial:
            progress.finish(partial)
        return result._replace(out_dir=outputs.publish(partial, out_dir) if out_dir else None)
    except BaseException:
        if partial and not (checkpoint_every and progress.latest(partial) is not None):
            outputs.discard(partial)  # nothing kept to resume from: no half-written folder either
        elif partial:
            outputs.release(partial)  # kept for --resume
        raise


def _run(program, config, seeds, kept: progress.Kept, show_progress, devices=None, wandb=None, name="") -> RunResult:
    from tqdm import tqdm

    out = kept.partial
    keys = seed_keys(seeds)
    start = time.perf_counter()
    bar = tqdm(
        total=config.total_steps,
        unit="step",
        unit_scale=True,
        disable=not show_progress,
        desc=f"train {config.env} {agents_lib.run_label(config.algo, config.her)} x{len(seeds)} seeds",
        file=sys.stderr,
        mininterval=0.5,
    )

    warned, resumed_from, clock = set(), 0, ()
    from_latest = progress.restorer(out, program) if kept.resume else None

    def restore(driver):
        nonlocal resumed_from
        resumed = from_latest(driver)
        if resumed is not None:
            resumed_from = resumed[2]
            bar.update(resumed_from * config.eval_interval)
            warn_restored(resumed[1], seeds, config.eval_interval, warned, bar, divergence_bounds(program))
        return resumed

    def on_chunk(done: ChunkDone):
        nonlocal clock
        clock = done.clock
        bar.update(config.eval_interval)
        sse = np.mean(done.metrics.eval.steady_state_error, axis=(0, 2))
        bar.set_postfix_str("sse " + " ".join(f"{v:.3g}" for v in sse))
        stop_on_physics_overflow(done, seeds, config.eval_interval, program.env)
        warn_diverged(done, seeds, config.eval_interval, warned, bar, divergence_bounds(program))
        if kept.every and (done.index + 1) % kept.every == 0 and done.index + 1 < program.num_chunks:
            progress.save(out, done.index, done.host_state(), done.rows, done.clock)
            kept.note(done.index + 1)

    kept.note(0)
    with bar:
        state, stacked, compile_time = train_in_chunks(
            program, keys, on_chunk=on_chunk, devices=devices, restore=restore if from_latest else None
        )
    wall_time = time.perf_counter() - start
    arrays = results.to_numpy(stacked)
    eval_gains = [spec_of(g) for g in config.hyper.eval_advisers]
    steps = [(c + 1) * config.eval_interval for c in range(program.num_chunks)]
    summary = results.final_summary(arrays, eval_gains)
    diverged = results.diverged_runs(arrays, seeds, steps, divergence_bounds(program))
    table = results.format_table(summary) + ("\n" + results.diverged_text(diverged) if diverged else "")
    if out:
        times = {
            "wall_time_s": wall_time,
            "compile_time_s": compile_time,
            "resumed_from_chunk": resumed_from,
            "chunk_clock_s": list(clock),
        }
        _write_run(
            out,
            program,
            config,
            seeds,
            kept.command,
            state,
            arrays,
            steps,
            (summary, diverged, table),
            times,
            devices,
            wandb,
            name,
        )
    return RunResult(out, summary, arrays, table, wall_time, compile_time, diverged)


def _write_run(out, program, config, seeds, command, state, arrays, steps, tables, times, devices, wandb, name) -> None:
    """Write a finished run's folder: its record, checkpoint, metrics, curves and summary."""
    summary, diverged, table = tables
    eval_gains = [spec_of(g) for g in config.hyper.eval_advisers]
    meta = {
        **checkpoint.config_record(config),
        "seeds": seeds,
        "command": command,
        "device": str(jax.devices()[0].device_kind),
        "devices": devices or 1,
        "platform": platform.platform(),
        "jax_version": jax.__version__,
        **times,
        "cpu": cpu_backend.cpu_model(),
        "cpu_isa": cpu_backend.isa_setting(),
    }
    with open(os.path.join(out, checkpoint.CONFIG_FILE), "w") as f:
        json.dump(meta, f, indent=2)
    checkpoint.save(out, state.agent, {"chunks_done": program.num_chunks, "seeds": seeds}, replace=True)
    results.write_metrics(out, arrays, seeds, steps, eval_gains, divergence_bounds(program))
    results.write_tensorboard(out, arrays, steps, eval_gains)
    if wandb is not None:
        labels = [f"seed{s}" for s in seeds]
        record = {**checkpoint.config_record(config), "command": command}
        tracking.log_or_keep(wandb, out, name, record, labels, [name] * len(seeds), arrays, steps, eval_gains)
    from aac_jax.reports import plotting  # matplotlib's import is half a second: only a run with a folder draws

    plotting.training_curves(
        os.path.join(out, "curves.png"),
        arrays,
        steps,
        eval_gains,
        title=f"{config.env}, {agents_lib.run_label(config.algo, config.her)}, HER={config.her}, train adviser "
        f"{spec_of(config.hyper.train_adviser).label}, {len(seeds)} seeds",
    )
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(
            {
                "summary": summary,
                "diverged": diverged,
                "wall_time_s": times["wall_time_s"],
                "compile_time_s": times["compile_time_s"],
            },
            f,
            indent=2,
        )
    with open(os.path.join(out, "summary.txt"), "w") as f:
        f.write(table + "\n")
