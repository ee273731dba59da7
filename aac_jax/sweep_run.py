"""Running a sweep: one compiled program per env, a progress bar over the whole sweep, outputs.

``run_sweep(spec, out_dir)`` writes, into ``out_dir`` (through a temporary sibling
folder renamed at the end, so a failed sweep leaves nothing half-written):

* ``config.json``: the spec, every env's TrainConfig, the cells, device and times;
* ``<env>/``: the Orbax checkpoint of every cell's final SAC state, ``metrics.json``
  and the CSVs (one row per cell x episode [x evaluation adviser]), TensorBoard files;
* ``fake_goals.png`` (with the mass-spring-damper): a trained actor's trajectory and the
  adviser's fake goals from (0, 0) to (1.2, 1.2); ``pid_response.png``: the paper's error
  model under stable, marginal and unstable gains;
* ``curves.png``: steady-state error and return against episode, one panel per env x
  algorithm, one line per strategy (mean +- std over seeds);
* ``RESULTS.md`` and ``results.json``: the final table (see :mod:`aac_jax.sweep_report`).
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import time

import jax
import numpy as np

from aac_jax import checkpoint, results, sweep_report
from aac_jax import config as config_lib
from aac_jax import sweep as sweep_lib
from aac_jax.runner import _finalise_output, prepare_output_dir, train_in_chunks
from aac_jax.train import make_train

MEMORY_FRACTION = 0.8


def state_bytes(program, n_cells: int) -> int:
    """Bytes of the batched RunnerState (replay buffers included), from shapes only."""
    keys = jax.ShapeDtypeStruct((n_cells, 2), np.uint32)
    shapes = jax.eval_shape(jax.vmap(program.init), keys)
    return int(sum(np.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(shapes)))


def memory_limit() -> int | None:
    """What the default device can hold: its reported limit, or the host's RAM for the CPU."""
    device = jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:
        stats = {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    if device.platform == "cpu" and hasattr(os, "sysconf"):
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    return None


def check_fits(spec, env: str, program, n_cells: int, limit) -> int:
    """Refuse, before anything runs, a program whose state would not fit; suggest a split."""
    need = state_bytes(program, n_cells)
    if limit and need > MEMORY_FRACTION * limit:
        per_cell = need / n_cells
        fit = max(int(MEMORY_FRACTION * limit // per_cell), 0)
        raise ValueError(
            f"sweep {spec.name!r}, env {env}: {n_cells} cells need about {need / 2**30:.1f} GiB of state "
            f"(replay buffers included), more than {MEMORY_FRACTION:.0%} of the device's {limit / 2**30:.1f} GiB; "
            f"about {fit} cells fit: split the seeds over several specs, or lower buffer_size in [train]")
    return need


def run_sweep(spec: sweep_lib.SweepSpec, out_dir: str, overwrite: bool = False, show_progress: bool = True,
              command: str = "") -> dict:
    from tqdm import tqdm

    cells = sweep_lib.cells(spec)
    configs = {env: sweep_lib.program_config(spec, env) for env in spec.envs}
    programs = {env: make_train(configs[env]) for env in spec.envs}
    limit = memory_limit()
    needs = {env: check_fits(spec, env, programs[env], len(cells), limit) for env in spec.envs}
    tmp = prepare_output_dir(out_dir, overwrite)
    try:
        start = time.perf_counter()
        total = sum(configs[e].total_steps for e in spec.envs) * len(cells)
        bar = tqdm(total=total, unit="step", unit_scale=True, disable=not show_progress, file=sys.stderr,
                   desc=f"sweep {spec.name}: {len(spec.envs)} envs x {len(cells)} cells", mininterval=0.5)
        per_env = {}
        with bar:
            for env in spec.envs:
                config, program = configs[env], programs[env]
                keys, hparams = sweep_lib.batch(spec, config)
                bar.set_postfix_str(f"{env}: compiling")

                def on_chunk(index, metrics, env=env, config=config):
                    bar.update(config.eval_interval * len(cells))
                    sse = np.mean(metrics.eval.steady_state_error, axis=(0, 2))
                    bar.set_postfix_str(f"{env} ep {index + 1}: sse " + " ".join(f"{v:.3g}" for v in sse))

                t_env = time.perf_counter()
                state, stacked, compile_time = train_in_chunks(program, keys, hparams, on_chunk=on_chunk)
                arrays = results.to_numpy(stacked)
                _write_env(os.path.join(tmp, env), config, program, cells, state, arrays)
                if env == "mass_spring_damper":
                    _fake_goal_figure(os.path.join(tmp, "fake_goals.png"), spec, program, cells, state)
                per_env[env] = {"arrays": arrays, "compile_s": compile_time,
                                "wall_s": time.perf_counter() - t_env, "state_bytes": needs[env]}
        wall = time.perf_counter() - start
        meta = {
            "spec": dict(sweep_lib.spec_to_dict(spec)),
            "train_configs": {env: config_lib.to_dict(c) for env, c in configs.items()},
            "cells": [c._asdict() for c in cells],
            "command": command,
            "device": str(jax.devices()[0].device_kind),
            "platform": platform.platform(),
            "jax_version": jax.__version__,
            "wall_time_s": wall,
            "per_env": {e: {k: v for k, v in d.items() if k != "arrays"} for e, d in per_env.items()},
        }
        with open(os.path.join(tmp, "config.json"), "w") as f:
            json.dump(meta, f, indent=2)
        sweep_report.regenerate(tmp)  # from the saved files, so a rerun of the report gives the same bytes
        _finalise_output(tmp, out_dir)
        return meta
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _fake_goal_figure(path, spec, program, cells, state):
    """Figure (b), from a SAC+HER cell trained without an adviser when there is one, else the first cell."""
    from aac_jax import adviser as adviser_lib
    from aac_jax import figures

    advised = [g for g in spec.eval_advisers if tuple(g[:3]) != (1.0, 0.0, 0.0)]
    if not advised:
        return None
    plain = [i for i, c in enumerate(cells) if tuple(c.train_adviser[:3]) == (1.0, 0.0, 0.0)] or [0]
    index = next((i for i in plain if cells[i].her == "future"), plain[0])
    params = jax.tree.map(lambda x: x[index], state.sac.actor_params)
    return figures.fake_goal_picture(path, program.env, program.networks, params,
                                     adviser_lib.PID(*results.full_gains(advised[0])), adviser_lib.identity())


def _write_env(directory, config, program, cells, state, arrays):
    os.makedirs(directory)
    steps = [(c + 1) * config.eval_interval for c in range(program.num_chunks)]
    gains = [results.full_gains(g) for g in config.hyper.eval_advisers]
    checkpoint.save(directory, state.sac, {"chunks_done": program.num_chunks, "cells": [c._asdict() for c in cells]})
    labels = [f"{c.her}|{results.adviser_label(c.train_adviser)}|seed{c.seed}" for c in cells]
    results.write_metrics(directory, arrays, labels, steps, gains)
    results.write_tensorboard(directory, arrays, steps, gains)
    with open(os.path.join(directory, "config.json"), "w") as f:
        json.dump({"train_config": config_lib.to_dict(config), "cells": [c._asdict() for c in cells]}, f, indent=2)
