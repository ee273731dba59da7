"""Orbax checkpoints of trained SAC states, with the config saved beside them."""

from __future__ import annotations

import json
import os
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp
from flax import serialization

from aac_jax.core import config as config_lib

CONFIG_FILE = "config.json"
CHECKPOINT_DIR = "checkpoint"
ACTORS_FILE = "actors.msgpack"
"""The actors alone (every run's policy weights, a few MB), written by :func:`export_actors`
so that trained weights can travel and be committed without the critics, optimiser states
and replay-sized checkpoint; :func:`load_actors` reads it where no checkpoint is."""


class CheckpointError(ValueError):
    """A checkpoint is missing or does not match the program."""


def save(directory: str, sac_state: Any, metadata: dict) -> str:
    """Write ``sac_state`` (any pytree of arrays) and ``metadata`` (JSON) under ``directory``."""
    directory = os.path.abspath(directory)
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, CHECKPOINT_DIR)
    checkpointer = ocp.StandardCheckpointer(multiprocessing_options=_this_process_only())
    checkpointer.save(path, sac_state)
    checkpointer.wait_until_finished()
    with open(os.path.join(directory, "checkpoint_meta.json"), "w") as f:
        json.dump(metadata, f, indent=2)
    return path


def _this_process_only():
    """Orbax options for a save made by this process alone (with the gathered, host-local
    arrays): in a multi-host run only process 0 writes, so Orbax must not wait for the rest."""
    index = jax.process_index()
    return ocp.options.MultiprocessingOptions(primary_host=index, active_processes={index})


def load_config(run_dir: str) -> config_lib.TrainConfig:
    """The TrainConfig a run was made with (its ``config.json``)."""
    path = os.path.join(run_dir, CONFIG_FILE)
    if not os.path.isfile(path):
        raise CheckpointError(f"no {CONFIG_FILE} in {run_dir!r}: not an aac-jax run directory")
    with open(path) as f:
        data = json.load(f)
    return config_lib.from_dict(data["train_config"])


def restore(run_dir: str, target: Any) -> Any:
    """Restore the checkpoint of ``run_dir`` into the structure of ``target`` (arrays or ShapeDtypeStructs)."""
    path = os.path.join(os.path.abspath(run_dir), CHECKPOINT_DIR)
    if not os.path.isdir(path):
        raise CheckpointError(f"no checkpoint in {run_dir!r} (expected {path})")
    # Every leaf lands whole on this process's first device, whatever devices wrote it (a GPU,
    # several, another host): the sharding of the saved arrays is not restored.
    sharding = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), target)
    try:
        return ocp.StandardCheckpointer(multiprocessing_options=_this_process_only()).restore(path, abstract)
    except Exception as err:  # orbax raises several types for a mismatch
        raise CheckpointError(f"checkpoint in {run_dir!r} does not match this program: {err}") from None


def load_run(run_dir: str):
    """``(program, runs, sac_state)`` of a finished run directory; the SAC leaves have a run axis.

    ``runs`` are the seeds of a ``aac-jax train`` directory, or the cells (dicts) of one env
    of a sweep (``runs/<sweep>/<env>/``).
    """
    program, runs = _program_and_runs(run_dir)
    keys = jax.ShapeDtypeStruct((len(runs), 2), jax.numpy.uint32)
    target = jax.eval_shape(jax.vmap(program.init), keys).sac
    return program, runs, restore(run_dir, target)


def _program_and_runs(run_dir: str):
    from aac_jax.core.train import make_train

    if not os.path.isdir(run_dir):
        raise CheckpointError(f"run directory {run_dir!r} does not exist")
    config = load_config(run_dir)
    with open(os.path.join(run_dir, CONFIG_FILE)) as f:
        meta = json.load(f)
    return make_train(config), meta["seeds"] if "seeds" in meta else meta["cells"]


def _actor_target(program, count: int):
    keys = jax.ShapeDtypeStruct((count, 2), jax.numpy.uint32)
    return jax.eval_shape(jax.vmap(program.init), keys).sac.actor_params


def load_actors(run_dir: str):
    """``(program, runs, actor params with a run axis)``, from the checkpoint of ``run_dir``
    or, where it has none, from the ``actors.msgpack`` that :func:`export_actors` wrote."""
    exported = os.path.join(run_dir, ACTORS_FILE)
    if os.path.isdir(os.path.join(run_dir, CHECKPOINT_DIR)) or not os.path.isfile(exported):
        program, runs, sac = load_run(run_dir)
        return program, runs, sac.actor_params
    program, runs = _program_and_runs(run_dir)
    target = jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), _actor_target(program, len(runs)))
    with open(exported, "rb") as f:
        data = f.read()
    try:
        params = serialization.from_bytes(target, data)
    except (ValueError, KeyError) as err:
        raise CheckpointError(f"{exported!r} does not match this program: {err}") from None
    return program, runs, jax.tree.map(jax.numpy.asarray, params)


def export_actors(run_dir: str) -> str:
    """Write ``actors.msgpack`` (every run's actor weights) beside the checkpoint of ``run_dir``."""
    _, _, sac = load_run(run_dir)
    path = os.path.join(run_dir, ACTORS_FILE)
    tmp = path + ".partial"
    with open(tmp, "wb") as f:
        f.write(serialization.to_bytes(jax.device_get(sac.actor_params)))
    os.replace(tmp, path)
    return path


def load_actor(run_dir: str, cell: int):
    """``(program, run label, actor params)`` of run ``cell`` of ``run_dir``."""
    if os.path.isfile(os.path.join(run_dir, CONFIG_FILE)):
        with open(os.path.join(run_dir, CONFIG_FILE)) as f:
            meta = json.load(f)
        if "spec" in meta:
            envs = ", ".join(os.path.join(run_dir, e) for e in meta["spec"]["envs"])
            raise CheckpointError(f"{run_dir!r} is a whole sweep: pass one env's folder ({envs})")
    program, runs, actors = load_actors(run_dir)
    if not 0 <= cell < len(runs):
        raise ValueError(f"--cell must be in [0, {len(runs)}) for {run_dir!r}, got {cell}")
    params = jax.tree.map(lambda x: x[cell], actors)
    return program, runs[cell], params
