"""Running a sweep: one compiled program per env and agent, a progress bar over the whole sweep, outputs.

``run_sweep(spec, out_dir)`` works in ``.<out_dir>.partial`` beside ``out_dir`` and renames it
at the end, so ``out_dir`` only ever holds a finished sweep.  Every ``checkpoint_every``
episodes the env in flight is checkpointed whole (:mod:`aac_jax.run.progress`); a sweep that
was killed continues from there with ``resume=True`` (``aac-jax sweep ... --resume``) and
ends with the same numbers as an uninterrupted one.  Outputs:

* ``config.json``: the spec, every group's TrainConfig, the cells, device and times;
* ``<env>/`` (``<env>-<algo>/`` when the spec names several agents): the Orbax checkpoint of
  every cell's final agent state, ``metrics.json``
  and the CSVs (one row per cell x episode [x evaluation adviser]), TensorBoard files;
* ``fake_goals.png`` (with the mass-spring-damper): a trained actor's trajectory and the
  adviser's fake goals from (0, 0) to (1.2, 1.2); ``pid_response.png``: the paper's error
  model under stable, marginal and unstable gains;
* ``curves.png``: steady-state error and return against episode, one panel per env x
  algorithm, one line per strategy (mean +- std over seeds);
* ``RESULTS.md`` and ``results.json``: the final table (see :mod:`aac_jax.run.sweep.report`).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import time
from typing import Any, NamedTuple

import jax
import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.core.train import make_train
from aac_jax.errors import BadInput
from aac_jax.files import read_json
from aac_jax.run import checkpoint, outputs, progress, results, tracking
from aac_jax.run import driver as runner
from aac_jax.run.sweep import report as sweep_report
from aac_jax.run.sweep import spec as sweep_lib
from aac_jax.xla import cpu_backend, memory, sharding


def check_fits(spec, group: str, program, n_cells: int, limit) -> int:
    """Refuse, before anything runs, a group whose cells' state would not fit; suggest a split."""
    return memory.check_memory(
        program,
        n_cells,
        f"sweep {spec.name!r}, env {group}",
        "cells",
        "split the seeds over several specs, or lower buffer_size in [train]",
        limit,
    )


def _identity(spec, configs) -> dict:
    """What the sweep runs, whole: its spec, each group's config and the env source behind it
    (a ``file.py:Class`` env's hash), and its cells.  A resumed sweep must match it."""
    from aac_jax.xla import cpu_backend

    records = {name: checkpoint.config_record(c) for name, c in configs.items()}
    return {
        "spec": sweep_lib.spec_to_dict(spec),
        "train_configs": {name: r["train_config"] for name, r in records.items()},
        "env_sources": {name: r["env_source"] for name, r in records.items()},
        # a plug-in edited, or the CPU set-up changed, between the stop and the resume would mix two sweeps
        "plugins": {name: r["plugins"] for name, r in records.items()},
        "cpu_isa": cpu_backend.isa_setting(),
    }


def group_identity(spec, config, cells) -> dict:
    """What one group's folder holds the results of (its env, the env's source, its agent and
    settings, every cell with its seed), as JSON: a finished group is recognised by this, never by
    a file's presence."""
    record = checkpoint.config_record(config)
    return json.loads(json.dumps({**record, "cells": [c._asdict() for c in cells]}))


def finished(env_dir: str, identity: dict) -> bool:
    """Whether ``env_dir`` holds the finished results of exactly ``identity``: its timing record
    (written last) carries that identity's digest."""
    path = os.path.join(env_dir, "timing.json")
    if not os.path.isfile(path):
        return False
    try:
        with open(path) as f:
            return json.load(f).get("identity_sha256") == progress.digest(identity)
    except (OSError, ValueError, AttributeError):
        return False


def _prepare(spec, configs, out_dir: str, overwrite: bool, resume: bool) -> str:
    """The partial folder to work in: a fresh one, or (``resume``) the interrupted one of this very sweep."""
    if resume and overwrite:
        raise BadInput(
            "--resume continues the interrupted sweep and --overwrite throws it away: give one of them, not both"
        )
    out_dir = os.path.abspath(out_dir)
    partial = outputs.partial_dir(out_dir)
    marker = os.path.join(partial, "sweep_identity.json")
    identity = json.loads(json.dumps(_identity(spec, configs)))
    outputs.check_not_live(partial)
    if resume and not os.path.isdir(partial):
        raise BadInput(
            f"nothing to resume: no interrupted sweep in {partial} (for --out {out_dir}); run it without --resume"
        )
    if resume:
        try:
            with open(marker) as f:
                started = json.load(f)
        except (OSError, ValueError):
            raise BadInput(
                f"{partial} is not a resumable sweep (no readable sweep_identity.json); start again with --overwrite "
                "instead of --resume"
            ) from None
        if started != identity:
            why = (
                ", ".join(progress.explain_difference(progress.differing(started, identity)))
                if isinstance(started, dict)
                else "?"
            )
            raise BadInput(
                f"the interrupted sweep in {partial} was started with another spec or config (they differ in {why}); "
                "resume it with the same spec, or start again with --overwrite instead of --resume"
            )
        outputs.claim(partial)
        return partial
    if os.path.isdir(partial) and not overwrite:
        raise BadInput(
            f"an interrupted sweep is in {partial}: pass --resume to continue it, or --overwrite to start again"
        )

    def first_files(partial):
        with open(marker, "w") as f:
            json.dump(identity, f, indent=2)

    return outputs.begin(out_dir, overwrite, first_files)


def run_sweep(
    spec: sweep_lib.SweepSpec,
    out_dir: str,
    overwrite: bool = False,
    show_progress: bool = True,
    command: str = "",
    resume: bool = False,
    checkpoint_every: int = 10,
    devices=None,
    wandb=None,
) -> dict:
    """Run (or, with ``resume``, continue) a sweep; progress checkpoints every ``checkpoint_every`` episodes.

    ``devices=N`` splits the cells of each env over N devices (of every host); only process 0
    writes ``out_dir``, the others work in a scratch folder that is removed.
    """
    if checkpoint_every < 1:
        raise BadInput(f"checkpoint_every must be >= 1, got {checkpoint_every}")
    tracking.check(wandb)
    sweep_lib.validate(spec, configs=False)  # the spec's own fields; make_train checks each group's config
    command = command or f"Python: aac_jax.run.sweep.run.run_sweep(<the spec {spec.name!r}>, {out_dir!r})"
    if not sharding.is_writer():
        import tempfile

        scratch = tempfile.mkdtemp(prefix="aac-jax-sweep-")
        try:
            return _run_sweep(
                spec, os.path.join(scratch, "out"), True, False, command, False, checkpoint_every, devices, None
            )
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    return _run_sweep(spec, out_dir, overwrite, show_progress, command, resume, checkpoint_every, devices, wandb)


def _run_sweep(spec, out_dir, overwrite, show_progress, command, resume, checkpoint_every, devices, wandb) -> dict:

    cells = sweep_lib.cells(spec)
    groups = sweep_lib.groups(spec)
    configs = {g.name: sweep_lib.program_config(spec, g.env, g.algo) for g in groups}
    for name, config in configs.items():
        runner.check_duration(config.total_steps, f"sweep {spec.name}, {name}", config.num_envs)
    programs = {g.name: _program(spec, g, configs[g.name]) for g in groups}
    limit = memory.memory_limit()
    per_device = -(-len(cells) // (devices or 1))
    needs = {name: check_fits(spec, name, programs[name], per_device, limit) for name in configs}
    tmp = _prepare(spec, configs, out_dir, overwrite, resume)
    try:
        return _sweep_in(tmp, spec, out_dir, cells, groups, configs, programs, needs, show_progress, command, resume,
                         checkpoint_every, devices, wandb)  # fmt: skip
    except BaseException:
        outputs.release(tmp)  # kept for --resume
        raise


def _sweep_in(tmp, spec, out_dir, cells, groups, configs, programs, needs, show_progress, command, resume,
              checkpoint_every, devices, wandb) -> dict:  # fmt: skip
    """The sweep's work in its partial folder ``tmp``, which it publishes when done."""
    from tqdm import tqdm

    start = time.perf_counter()
    total = sum(c.total_steps for c in configs.values()) * len(cells)
    bar = tqdm(
        total=total,
        unit="step",
        unit_scale=True,
        disable=not show_progress,
        file=sys.stderr,
        desc=f"sweep {spec.name}: {len(groups)} programs x {len(cells)} cells",
        mininterval=0.5,
    )
    todo = [g for g in groups if not finished(os.path.join(tmp, g.name), group_identity(spec, configs[g.name], cells))]
    ahead = _CompileAhead(spec, configs, programs, todo if devices is None else [])
    with bar, ahead:
        for g in groups:
            env_dir = os.path.join(tmp, g.name)
            identity = group_identity(spec, configs[g.name], cells)
            if g not in todo:  # finished before an interruption
                bar.update(configs[g.name].total_steps * len(cells))
                continue
            if os.path.isdir(env_dir) and progress.recorded(env_dir) != identity:
                shutil.rmtree(env_dir)  # another group's leftovers under this name: never mixed into these results
            figure = g.env == "mass_spring_damper" and g.algo == spec.algos[0]
            config, program, need = configs[g.name], programs[g.name], needs[g.name]
            run = _GroupRun(g.name, config, program, cells, env_dir, need, identity, ahead.take(g))
            _train_env(spec, run, bar, checkpoint_every, devices, figure)
            if wandb is not None:  # logged as each env finishes (one finished before a --resume was logged then)
                name = os.path.basename(os.path.abspath(out_dir))
                _log_env(wandb, env_dir, name, g.name, configs[g.name], cells, command)
    per_env = {}
    for g in groups:
        per_env[g.name] = read_json(os.path.join(tmp, g.name, "timing.json"), "sweep timing record")
    meta = {
        **_identity(spec, configs),
        "cells": [c._asdict() for c in cells],
        "command": command,
        "device": str(jax.devices()[0].device_kind),
        "platform": platform.platform(),
        "jax_version": jax.__version__,
        "cpu": cpu_backend.cpu_model(),
        "wall_time_s": time.perf_counter() - start,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "resumed": bool(resume),
        "devices": devices or 1,
        "per_env": per_env,
    }
    with open(os.path.join(tmp, "config.json"), "w") as f:
        json.dump(meta, f, indent=2)
    sweep_report.regenerate(tmp)  # from the saved files, so a rerun of the report gives the same bytes
    os.remove(os.path.join(tmp, "sweep_identity.json"))
    outputs.publish(tmp, out_dir)
    return meta


def _program(spec, group, config):
    """The group's training program (its config checked by make_train, with the sweep's name in front)."""
    try:
        return make_train(config)
    except BadInput as err:
        raise BadInput(f"sweep {spec.name!r}, env {sweep_lib.where(spec, group.env, group.algo)}: {err}") from None


class _CompileAhead:
    """Each group's chunk compiled one group ahead, in a thread, while the group before it trains
    (XLA's compiler leaves Python's lock while it works, and the trainer mostly waits on the
    device): the first group's compile is the only one the sweep waits for in full."""

    def __init__(self, spec, configs, programs, groups):
        self._jobs, self._groups, self._next = {}, list(groups), 0
        self._spec, self._configs, self._programs = spec, configs, programs
        self._pool = None

    def __enter__(self):
        if self._groups:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(1, thread_name_prefix="aac-jax-compile")
            self._submit()
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def _submit(self):
        if self._next < len(self._groups):
            g = self._groups[self._next]
            keys, hparams = sweep_lib.batch(self._spec, self._configs[g.name])
            self._jobs[g.name] = self._pool.submit(runner.compile_chunk, self._programs[g.name], keys, hparams)
            self._next += 1

    def take(self, group):
        """The group's compiled chunk (waiting for it if need be), with the next group's compile started;
        None where nothing was compiled ahead (then the driver compiles)."""
        job = self._jobs.pop(group.name, None)
        if job is None:
            return None
        compiled = job.result()
        self._submit()
        return compiled


class _GroupRun(NamedTuple):
    """What training one group of a sweep needs."""

    name: str
    config: Any
    program: Any
    cells: list
    env_dir: str
    need: int
    """The estimated bytes of its batched state."""
    identity: dict
    """:func:`group_identity`."""
    compiled: Any = None
    """Its chunk compiled ahead (:class:`_CompileAhead`), or None."""


def _train_env(spec, group: _GroupRun, bar, checkpoint_every, devices=None, figure=False):
    """Train every cell of one group, from its newest progress checkpoint if there is one (only one
    of this very group: its folder records the identity); ``figure``: also draw the fake-goal figure from it."""
    env, config, program, cells, env_dir, need = group[:6]
    progress.begin(env_dir, group.identity)
    keys, hparams = sweep_lib.batch(spec, config)
    t_env = time.perf_counter()
    bar.set_postfix_str(f"{env}: compiling")
    first = 0

    from_latest = progress.restorer(env_dir, program)

    def restore(driver):
        nonlocal first
        resumed = from_latest(driver)
        if resumed is not None:
            first = resumed[2]
            bar.update(first * config.eval_interval * len(cells))
            bounds = runner.divergence_bounds(program)
            runner.warn_restored(resumed[1], labels, config.eval_interval, warned, bar, bounds)
        return resumed

    warned = set()
    labels = [f"{c.her}|{spec_of(c.train_adviser).label}|seed {c.seed}" for c in cells]

    clock = ()

    def on_chunk(done: runner.ChunkDone):
        nonlocal clock
        c, clock = done.index, done.clock
        runner.stop_on_physics_overflow(done, labels, config.eval_interval, program.env)
        runner.warn_diverged(done, labels, config.eval_interval, warned, bar, runner.divergence_bounds(program))
        bar.update(config.eval_interval * len(cells))
        sse = np.mean(done.metrics.eval.steady_state_error, axis=(0, 2))
        bar.set_postfix_str(f"{env} ep {c + 1}: sse " + " ".join(f"{v:.3g}" for v in sse))
        if (c + 1) % checkpoint_every == 0 and c + 1 < program.num_chunks:
            progress.save(env_dir, c, done.host_state(), done.rows, done.clock)

    state, stacked, compile_time = runner.train_in_chunks(
        program, keys, hparams, on_chunk=on_chunk, devices=devices, restore=restore, compiled=group.compiled
    )
    state = jax.device_get(state)
    arrays = results.to_numpy(stacked)
    _write_env(env_dir, config, program, cells, state, arrays)
    if figure:
        _fake_goal_figure(os.path.join(os.path.dirname(env_dir), "fake_goals.png"), spec, program, cells, state)
    progress.clear(env_dir)
    steps = [(i + 1) * config.eval_interval for i in range(program.num_chunks)]
    diverged = results.diverged_runs(arrays, labels, steps, runner.divergence_bounds(program))
    with open(os.path.join(env_dir, "timing.json"), "w") as f:  # written last: marks the env finished
        json.dump(
            {
                "identity_sha256": progress.digest(group.identity),
                "diverged": diverged,
                "compile_s": compile_time,
                "compiled_ahead": group.compiled is not None,
                "wall_s": time.perf_counter() - t_env,
                "state_bytes": need,
                "resumed_from_episode": first,
                "chunk_clock_s": list(clock),
                "device": str(jax.devices()[0].device_kind),
            },
            f,
            indent=2,
        )


def _log_env(wandb, env_dir, name, env, config, cells, command):
    """One W&B run per cell of ``env``, grouped by (env, HER, training adviser), from its saved metrics."""
    arrays, steps = results.read_arrays(env_dir)
    gains = [spec_of(g) for g in config.hyper.eval_advisers]
    settings = [f"{env}|{c.her}|{spec_of(c.train_adviser).label}" for c in cells]
    labels = [f"{s}|seed{c.seed}" for s, c in zip(settings, cells)]
    record = {**checkpoint.config_record(config), "command": command}
    tracking.log_or_keep(wandb, env_dir, name, record, labels, settings, arrays, steps, gains)


def _fake_goal_figure(path, spec, program, cells, state):
    """Figure (b), from a SAC+HER cell trained without an adviser when there is one, else the first cell."""
    from aac_jax.advising import adviser as adviser_lib
    from aac_jax.design import figures

    advised = [g for g in spec.eval_advisers if not spec_of(g).is_identity]
    if not advised:
        return None
    plain = [i for i, c in enumerate(cells) if spec_of(c.train_adviser).is_identity] or [0]
    index = next((i for i in plain if cells[i].her == "future"), plain[0])
    params = jax.tree.map(lambda x: x[index], state.agent.actor_params)
    return figures.fake_goal_picture(
        path,
        program.env,
        program.agent.policy,
        params,
        adviser_lib.build(advised[0]),
        adviser_lib.identity(),
    )


def _write_env(directory, config, program, cells, state, arrays):
    os.makedirs(directory, exist_ok=True)
    steps = [(c + 1) * config.eval_interval for c in range(program.num_chunks)]
    gains = [spec_of(g) for g in config.hyper.eval_advisers]
    checkpoint.save(
        directory, state.agent, {"chunks_done": program.num_chunks, "cells": [c._asdict() for c in cells]}, replace=True
    )
    labels = [f"{c.her}|{spec_of(c.train_adviser).label}|seed{c.seed}" for c in cells]
    results.write_metrics(directory, arrays, labels, steps, gains, runner.divergence_bounds(program))
    results.write_tensorboard(directory, arrays, steps, gains)
    with open(os.path.join(directory, "config.json"), "w") as f:
        json.dump({**checkpoint.config_record(config), "cells": [c._asdict() for c in cells]}, f, indent=2)
