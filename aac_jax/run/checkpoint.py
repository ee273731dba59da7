"""Orbax checkpoints of trained agents' states (any registered agent's), with the config saved beside them."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from typing import Any, Optional

import jax
import numpy as np
import orbax.checkpoint as ocp
from flax import serialization

from aac_jax.core import config as config_lib
from aac_jax.errors import BadInput, first_line
from aac_jax.files import field, read_json, write_file

CONFIG_FILE = "config.json"
CHECKPOINT_DIR = "checkpoint"
ACTORS_FILE = "actors.msgpack"
"""The actors alone (every run's policy weights, a few MB), written by :func:`export_actors`
so that trained weights can travel and be committed without the critics, optimiser states
and replay-sized checkpoint; :func:`load_actors` reads it where no checkpoint is."""


class CheckpointError(BadInput):
    """A checkpoint is missing or does not match the program."""


def save(directory: str, sac_state: Any, metadata: dict, replace: bool = False) -> str:
    """Write ``sac_state`` (any pytree of arrays) and ``metadata`` (JSON) under ``directory``;
    ``replace``: a checkpoint already there is removed first (a run's own partial folder, where a
    stop during the final writes left one that its resume writes again)."""
    directory = os.path.abspath(directory)
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, CHECKPOINT_DIR)
    if replace and os.path.isdir(path):
        shutil.rmtree(path)
    with ocp.StandardCheckpointer(multiprocessing_options=_this_process_only()) as checkpointer:
        checkpointer.save(path, sac_state)
        checkpointer.wait_until_finished()
    from aac_jax.run import outputs

    with open(os.path.join(directory, META_FILE), "w") as f:
        json.dump({**metadata, "checkpoint_files": outputs.file_hashes(path)}, f, indent=2)
    return path


META_FILE = "checkpoint_meta.json"
"""Beside the checkpoint: what the saving command recorded (chunks, seeds) and ``checkpoint_files``,
the sha256 of each of its files, so that a damaged copy is refused wherever it was moved."""


def _damaged(path: str) -> list[str]:
    """The checkpoint's files that differ from what was saved: by the manifest of the published
    folder it is in, else by its own record beside it; empty where neither is known (an older run)."""
    from aac_jax.run import outputs

    changed = outputs.changed_since_published(path)
    if changed is not None:
        return changed
    try:
        with open(os.path.join(os.path.dirname(path), META_FILE)) as f:
            listed = json.load(f)["checkpoint_files"]
        if not isinstance(listed, dict):
            return []
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return outputs.changed_files(path, listed)


def _this_process_only():
    """Orbax options for a save made by this process alone (with the gathered, host-local
    arrays): in a multi-host run only process 0 writes, so Orbax must not wait for the rest."""
    index = jax.process_index()
    return ocp.options.MultiprocessingOptions(primary_host=index, active_processes={index})


def config_record(config: config_lib.TrainConfig) -> dict:
    """What a run's ``config.json`` holds of its config: ``train_config`` (a ``file.py:Class``
    env by its absolute path), ``env_source`` (that file's path and hash, else None) and
    ``plugins`` (where its agent, env and adviser kinds come from, for those not aac-jax's own)."""
    from aac_jax.envs import registry

    data = config_lib.to_dict(config)
    data["env"] = registry.portable_name(config.env)
    return {"train_config": data, "env_source": registry.source_record(config.env), "plugins": plugin_record(config)}


def plugin_record(config: config_lib.TrainConfig) -> dict:
    """``{"agent"|"env"|"adviser_kinds": ...}``: the module (and where it was registered from) of each
    of the config's agent, env and adviser kinds that is not aac-jax's own; empty for a run of the
    shipped ones.  A run loaded where they are missing says what to load."""
    from aac_jax import agents, plugins
    from aac_jax import envs as envs_lib
    from aac_jax.advising import registry as kinds

    def foreign(obj) -> bool:
        return not getattr(obj, "__module__", "aac_jax.").startswith("aac_jax.")

    out = {}
    agent = agents.check(config.algo).cls
    if foreign(agent):
        out["agent"] = {
            "name": config.algo,
            "module": agent.__module__,
            "origin": agents.origin(config.algo),
            "source_sha256": module_digest(agent.__module__),
        }
    env_cls = envs_lib.spec(config.env).env_cls
    if foreign(env_cls):
        out["env"] = {
            "name": envs_lib.registry.portable_name(config.env),
            "module": env_cls.__module__,
            "origin": envs_lib.registry.origin(config.env),
            "source_sha256": module_digest(env_cls.__module__),
        }
    specs = [config.hyper.train_adviser, *config.hyper.eval_advisers]
    foreign_kinds = {kinds.of_spec(s).name: kinds.of_spec(s).spec.__module__ for s in specs if foreign(type(s))}
    if foreign_kinds:
        out["adviser_kinds"] = [
            {"name": k, "module": m, "origin": kinds.origin(k), "source_sha256": module_digest(m)}
            for k, m in foreign_kinds.items()
        ]
    if out and plugins.loaded():
        out["loaded"] = list(plugins.loaded())
    return out


def module_digest(name: str) -> Optional[str]:
    """SHA-256 of a loaded module's source file (None where it has none): what a resumed run checks,
    so that a plug-in edited between the stop and the resume is not mixed into one run."""
    import sys

    module = sys.modules.get(name)
    path = getattr(module, "__file__", None)
    if not path or not os.path.isfile(path):
        return None
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _plugin_hint(record: dict) -> str:
    """What to load for a run made with plug-ins (from its ``plugins`` record), as advice."""
    parts = [f"{what} {r['name']!r} from module {r['module']!r}" for what, r in
             [("agent", record.get("agent")), ("env", record.get("env"))] if r]  # fmt: skip
    parts += [f"adviser kind {r['name']!r} from module {r['module']!r}" for r in record.get("adviser_kinds", [])]
    if not parts:
        return ""
    loaded = record.get("loaded") or sorted(
        {r["module"] for r in [record.get("agent"), *record.get("adviser_kinds", [])] if r}
    )
    return (
        f" (this run was made with plug-ins: {'; '.join(parts)}; install them, or load them with "
        + " ".join(f"--plugin {m}" for m in loaded)
        + ")"
    )


def load_config(run_dir: str) -> config_lib.TrainConfig:
    """The TrainConfig a run was made with (its ``config.json``); ``run_dir`` may also be the
    path of such a file, whatever its name.  Warns when the run's env file has changed since."""
    path = run_dir if os.path.isfile(run_dir) else os.path.join(run_dir, CONFIG_FILE)
    if not os.path.isfile(path):
        raise CheckpointError(f"no {CONFIG_FILE} in {run_dir!r}: not an aac-jax run directory")
    return config_from_record(read_json(path, "run config"), path)


def config_from_record(data, path: str) -> config_lib.TrainConfig:
    """The TrainConfig of a parsed ``config.json`` (``path`` names it in errors)."""
    from aac_jax.envs import registry

    if isinstance(data, dict) and "spec" in data and "train_config" not in data:
        raise CheckpointError(_whole_sweep(os.path.dirname(os.path.abspath(path)), data))
    saved = field(data, "train_config", path, "run config")
    hint = _plugin_hint(data.get("plugins") or {}) if isinstance(data, dict) else ""
    try:
        config = config_lib.from_dict(saved)
        if hint:  # the agent and env are known here, or the message says which plug-in to load
            from aac_jax import agents
            from aac_jax import envs as envs_lib

            agents.check(config.algo)
            envs_lib.spec(config.env)
    except (TypeError, KeyError, AttributeError) as err:
        raise CheckpointError(f"{path}: train_config is damaged or from another version ({first_line(err)})") from None
    except BadInput as err:
        raise CheckpointError(f"{path}: {err}{hint}") from None
    registry.check_source(data.get("env_source"), path)
    return config


def restore(run_dir: str, target: Any) -> Any:
    """Restore the checkpoint of ``run_dir`` into the structure of ``target`` (arrays or ShapeDtypeStructs)."""
    path = os.path.join(os.path.abspath(run_dir), CHECKPOINT_DIR)
    if not os.path.isdir(path):
        raise CheckpointError(f"no checkpoint in {run_dir!r} (expected {path})")
    changed = _damaged(path)
    if changed:  # found before Orbax reads it: a read failing part-way makes Orbax's threads print pages
        shown = ", ".join(changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
        raise CheckpointError(
            f"{path}: this checkpoint is damaged or incomplete (changed since it was written: {shown})"
        )
    # Every leaf lands whole on this process's first device, whatever devices wrote it (a GPU,
    # several, another host): the sharding of the saved arrays is not restored.
    sharding = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), target)
    saved = _saved_shapes(path)
    if saved is None:
        raise CheckpointError(f"{path}: this checkpoint is damaged or incomplete (its metadata cannot be read)")
    if saved != sorted(tuple(x.shape) for x in jax.tree.leaves(abstract)):
        # told from the metadata, before any array is read: a read that fails part-way leaves
        # Orbax's reads pending, and their clean-up later prints pages of asyncio errors
        raise CheckpointError(
            f"{path}: this checkpoint does not match the run's config.json (it was saved by another env or "
            "other settings, or the config was edited)"
        )
    try:
        with ocp.StandardCheckpointer(multiprocessing_options=_this_process_only()) as checkpointer:
            return checkpointer.restore(path, abstract)
    except Exception as err:  # orbax and tensorstore raise many types, with pages of text, for a bad checkpoint
        # not the reader's own message: TensorStore's runs to pages and ends in advice that does not apply
        raise CheckpointError(
            f"{path}: this checkpoint is damaged or incomplete (reading it failed with {type(err).__name__})"
        ) from None


def _saved_shapes(path: str):
    """The sorted leaf shapes the checkpoint's own metadata records (None when it cannot be read)."""
    try:
        with ocp.StandardCheckpointer() as checkpointer:
            meta = checkpointer.metadata(path)
        tree = getattr(meta, "item_metadata", meta)
        shapes = [tuple(leaf.shape) for leaf in jax.tree.leaves(tree) if hasattr(leaf, "shape")]
    except Exception:  # the metadata itself is damaged
        return None
    return sorted(shapes) or None


def load_run(run_dir: str):
    """``(program, runs, agent_state)`` of a finished run directory; the state's leaves have a run axis.

    ``runs`` are the seeds of a ``aac-jax train`` directory, or the cells (dicts) of one env
    of a sweep (``runs/<sweep>/<env>/``).
    """
    program, runs = _program_and_runs(run_dir)
    keys = jax.ShapeDtypeStruct((len(runs), 2), jax.numpy.uint32)
    target = jax.eval_shape(jax.vmap(program.init), keys).agent
    return program, runs, restore(run_dir, target)


def _program_and_runs(run_dir: str, env_settings: Optional[dict] = None):
    from aac_jax.core.train import make_train

    if not os.path.isdir(run_dir):
        raise CheckpointError(f"run directory {run_dir!r} does not exist")
    path = os.path.join(run_dir, CONFIG_FILE)
    config = load_config(run_dir)
    if env_settings:
        kept = tuple((k, v) for k, v in config.env_overrides if k not in env_settings)
        config = dataclasses.replace(config, env_overrides=kept + tuple(env_settings.items()))
    meta = read_json(path, "run config")
    runs = meta.get("seeds", meta.get("cells")) if isinstance(meta, dict) else None
    if not isinstance(runs, list) or not runs:
        raise CheckpointError(f"{path}: this run config lists no seeds or cells (damaged, or not a run's)")
    return make_train(config), runs


def _actor_target(program, count: int):
    keys = jax.ShapeDtypeStruct((count, 2), jax.numpy.uint32)
    return jax.eval_shape(jax.vmap(program.init), keys).agent.actor_params


def load_actors(run_dir: str, env_settings: Optional[dict] = None):
    """``(program, runs, actor params with a run axis)``, from the checkpoint of ``run_dir``
    or, where it has none, from the ``actors.msgpack`` that :func:`export_actors` wrote.
    ``env_settings`` replace the run's own env settings in the program built for the actors
    (``{"physics": "mjx"}``: a GPU run's actors on a CPU); exported actors only."""
    exported = os.path.join(run_dir, ACTORS_FILE)
    if os.path.isdir(os.path.join(run_dir, CHECKPOINT_DIR)) or not os.path.isfile(exported):
        if env_settings:
            raise CheckpointError(f"{run_dir}: other env settings apply to exported actors only ({ACTORS_FILE})")
        program, runs, sac = load_run(run_dir)
        return program, runs, sac.actor_params
    program, runs = _program_and_runs(run_dir, env_settings)
    target = jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), _actor_target(program, len(runs)))
    with open(exported, "rb") as f:
        data = f.read()
    try:
        params = serialization.from_bytes(target, data)
    except Exception as err:  # msgpack and flax raise many types for a truncated or foreign file
        raise CheckpointError(
            f"{exported}: this actors file does not match the run's config.json, or is damaged "
            f"({type(err).__name__}: {first_line(err, 160)})"
        ) from None
    return program, runs, jax.tree.map(jax.numpy.asarray, params)


def export_actors(run_dir: str) -> str:
    """Write ``actors.msgpack`` (every run's actor weights) beside the checkpoint of ``run_dir``."""
    _, _, sac = load_run(run_dir)
    path = os.path.join(run_dir, ACTORS_FILE)
    weights = serialization.to_bytes(jax.device_get(sac.actor_params))

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(weights)

    write_file(path, write)
    from aac_jax.run import outputs

    outputs.add_to_manifest(path)  # ours: --overwrite may replace it with its folder
    return path


def _whole_sweep(run_dir: str, meta: dict) -> str:
    """The one message for a sweep's folder given where one run's is wanted, naming its env folders."""
    groups = meta.get("train_configs") if isinstance(meta.get("train_configs"), dict) else None
    names = list(groups) if groups else list(meta.get("spec", {}).get("envs", []))
    folders = ", ".join(os.path.join(run_dir, n) for n in names)
    return f"{run_dir!r} is a whole sweep: pass one env's folder ({folders})"


def load_actor(run_dir: str, cell: int):
    """``(program, run label, actor params)`` of run ``cell`` of ``run_dir``."""
    program, runs, actors = load_actors(run_dir)
    if not 0 <= cell < len(runs):
        raise BadInput(f"--cell must be in [0, {len(runs)}) for {run_dir!r}, got {cell}")
    params = jax.tree.map(lambda x: x[cell], actors)
    return program, runs[cell], params
