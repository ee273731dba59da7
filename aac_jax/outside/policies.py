"""The policy seam: anything that maps a goal env's observation dict to an action.

A :class:`Policy` is called on one observation dict (``observation``, ``achieved_goal``,
``desired_goal``, NumPy arrays) and returns one action.  An adviser goes in front of any of them
through ``aac_jax.envs.gymnasium.Advised``, which changes only the ``desired_goal`` the policy
sees.  :func:`load_policy` reads the three kinds there are:

* ``FILE.pt``: a Metric Residual Network actor of the authors' 2025 code (an MLP on the
  normalised observation and goal, with their normalisers; ``examples/authors_policies``).
  torch (the ``compat`` extra) only reads the file, with ``weights_only=True`` and the few
  globals those files hold allowed; the actor then runs in NumPy;
* ``FILE.zip``: a Stable-Baselines3 model (``compat`` extra), acting deterministically;
* ``DIR`` or ``DIR:CELL``: one of our runs (a train run or a sweep env folder), its actor on
  our envs' Gymnasium adapter (``aac_jax.envs.gymnasium.GymnasiumGoalEnv``).
"""

from __future__ import annotations

import argparse
import os
from typing import Protocol, runtime_checkable

import numpy as np

from aac_jax.errors import BadInput, first_line


@runtime_checkable
class Policy(Protocol):
    def __call__(self, obs: dict) -> np.ndarray:
        """The action for one observation dict."""
        ...


class MLPPolicy:
    """The authors' actor: ``max_action * tanh(MLP([norm(clip(s)), norm(clip(g))]))``, ReLU
    between layers, inputs clipped to ``+-clip_obs`` and normalised ones to ``+-clip_range``."""

    def __init__(self, layers, s_mean, s_std, g_mean, g_std, clip_obs, clip_range, max_action, info=None):
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in layers]
        self.s_mean, self.s_std = np.asarray(s_mean, np.float32), np.asarray(s_std, np.float32)
        self.g_mean, self.g_std = np.asarray(g_mean, np.float32), np.asarray(g_std, np.float32)
        self.clip_obs, self.clip_range, self.max_action = float(clip_obs), float(clip_range), float(max_action)
        self.info = info or {}
        """What the checkpoint says of itself (env, seed, the horizon it was trained on)."""

    def observation_sizes(self) -> dict:
        """What the actor was trained on: the sizes of the observation and the goal it reads."""
        return {"observation": int(self.s_mean.size), "desired_goal": int(self.g_mean.size)}

    def _normalise(self, v, mean, std):
        v = np.clip(np.asarray(v, np.float32), -self.clip_obs, self.clip_obs)
        return np.clip((v - mean) / (std + 1e-8), -self.clip_range, self.clip_range)

    def __call__(self, obs: dict) -> np.ndarray:
        x = np.concatenate(
            [
                self._normalise(obs["observation"], self.s_mean, self.s_std),
                self._normalise(obs["desired_goal"], self.g_mean, self.g_std),
            ],
            axis=-1,
        )
        for i, (w, b) in enumerate(self.layers):
            x = x @ w.T + b
            x = np.maximum(x, 0.0) if i < len(self.layers) - 1 else np.tanh(x)
        return (self.max_action * x).astype(np.float32)


def _torch_load(path: str) -> dict:
    try:
        import torch
    except ImportError:
        raise BadInput(f"reading {path} needs torch: pip install -e '.[compat]'") from None
    import numpy._core.multiarray as multiarray

    # the globals these checkpoints pickle, and no others (weights_only refuses the rest)
    allowed = [
        argparse.Namespace,
        np.ndarray,
        np.dtype,
        (multiarray._reconstruct, "numpy.core.multiarray._reconstruct"),
        (multiarray.scalar, "numpy.core.multiarray.scalar"),
        *(getattr(np.dtypes, name) for name in ("Float32DType", "Float64DType", "Int64DType", "Int32DType")),
    ]
    try:
        with torch.serialization.safe_globals(allowed):
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several kinds; each means "not a checkpoint we read"
        raise BadInput(
            f"{path} is not a checkpoint of the authors' actors: torch cannot read it as one "
            f"({type(err).__name__}: {first_line(err)})"
        ) from None


def load_mrn(path: str) -> MLPPolicy:
    """The actor of one of the authors' ``.pt`` checkpoints."""
    data = _torch_load(path)
    missing = [k for k in ("actor", "args", "s_mean", "s_std", "g_mean", "g_std") if k not in data]
    if missing:
        raise BadInput(f"{path} is not a checkpoint of the authors' actors: no {', '.join(missing)}")
    state, args = data["actor"], vars(data["args"])
    count = len([k for k in state if k.endswith(".weight")])
    layers = [(state[f"net.{2 * i}.weight"].numpy(), state[f"net.{2 * i}.bias"].numpy()) for i in range(count)]
    info = {
        k: (v.tolist() if hasattr(v, "tolist") else v)
        for k, v in args.items()
        if k in ("env_name", "critic", "seed", "max_episode_steps", "dim_state", "dim_goal", "dim_action")
    }
    return MLPPolicy(
        layers,
        data["s_mean"],
        data["s_std"],
        data["g_mean"],
        data["g_std"],
        args["clip_obs"],
        args["clip_range"],
        args["max_action"],
        info,
    )


class SB3Policy:
    """A Stable-Baselines3 model, deterministic."""

    def __init__(self, model):
        self.model = model

    def observation_sizes(self) -> dict | None:
        """The sizes of the goal-env Dict the model was trained on (None for another space)."""
        spaces = getattr(self.model.observation_space, "spaces", None)
        if not spaces:
            return None
        return {k: int(np.prod(s.shape)) for k, s in spaces.items()}

    def __call__(self, obs: dict) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, np.float32)


SB3_ALGORITHMS = ("SAC", "TD3", "DDPG", "PPO", "A2C")


def load_sb3(path: str) -> SB3Policy:
    """A Stable-Baselines3 zip, of whichever off- or on-policy algorithm saved it."""
    import contextlib
    import io
    import zipfile

    try:
        # SB3 imports the old gym where it is installed (rlschool needs it), whose import prints a
        # deprecation banner on stderr that is not about anything the user did: import both quietly
        with contextlib.redirect_stderr(io.StringIO()):
            import stable_baselines3 as sb3

            try:
                import gym  # noqa: F401
            except ImportError:
                pass
    except ImportError:
        raise BadInput(f"reading {path} needs stable-baselines3: pip install -e '.[compat]'") from None
    if not zipfile.is_zipfile(path):
        raise BadInput(f"{path} is not a Stable-Baselines3 zip")
    with zipfile.ZipFile(path) as z:
        data = z.read("data").decode() if "data" in z.namelist() else ""
    for name in SB3_ALGORITHMS:  # the saved policy class names its algorithm's module
        if f"stable_baselines3.{name.lower()}." in data:
            algorithm = getattr(sb3, name)
            if "HerReplayBuffer" not in data:
                return SB3Policy(algorithm.load(path, device="cpu"))
            # a HER model needs its env for the buffer, which acting does not use: a plain one
            from stable_baselines3.common.buffers import DictReplayBuffer

            buffer = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}}
            return SB3Policy(algorithm.load(path, device="cpu", custom_objects=buffer))
    raise BadInput(f"{path}: no Stable-Baselines3 algorithm of {', '.join(SB3_ALGORITHMS)} saved it")


class RunPolicy:
    """One of our actors on our envs' Gymnasium adapter: its input is the extended observation
    ``[s, g_a, g_a - g_d]`` it was trained on (``aac_jax.core.observation.extended``)."""

    def __init__(self, program, params, label: str = ""):
        import jax

        from aac_jax.core import observation as obs_lib

        self.program, self.label = program, label

        policy = program.agent.policy(params)

        def act(observation, achieved, desired):
            return policy(obs_lib.extended(observation, achieved, achieved - desired))

        self._act = jax.jit(act)

    def observation_sizes(self) -> dict:
        """The sizes of its env's observation and goals."""
        env = self.program.env
        spaces = env.spaces()
        return {"observation": int(spaces["observation"]), "achieved_goal": int(spaces["goal"]),
                "desired_goal": int(spaces["goal"])}  # fmt: skip

    def __call__(self, obs: dict) -> np.ndarray:
        parts = (np.asarray(obs[k], np.float32) for k in ("observation", "achieved_goal", "desired_goal"))
        return np.asarray(self._act(*parts))


def load_run(run_dir: str, cell: int = 0) -> RunPolicy:
    from aac_jax.run.checkpoint import load_actor

    program, run, params = load_actor(run_dir, cell)
    return RunPolicy(program, params, str(run))


def load_function(source: str) -> Policy:
    """``FILE.py:NAME``: the function NAME of a Python file, called on one observation dict."""
    from aac_jax import plugins

    path, _, name = source.rpartition(":")
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise BadInput(f"no policy file {path!r}")
    module = plugins.import_module(path, path)
    policy = getattr(module, name, None)
    if not callable(policy):
        raise BadInput(f"{path} has no function {name!r}")
    return policy


def load_policy(source: str) -> Policy:
    """A policy from ``FILE.pt`` (the authors'), ``FILE.zip`` (Stable-Baselines3), ``FILE.py:NAME``
    (a Python function of one observation dict), or one of our runs ``DIR[:CELL]``."""
    if ".py:" in str(source) and not os.path.exists(source):
        return load_function(str(source))
    path, _, cell = str(source).partition(":") if not os.path.exists(source) else (source, "", "")
    if path.endswith(".pt") and os.path.isfile(path):
        return load_mrn(path)
    if path.endswith(".zip") and os.path.isfile(path):
        return load_sb3(path)
    if os.path.isdir(path):
        try:
            index = int(cell) if cell else 0
        except ValueError:
            raise BadInput(f"a run's cell is a number: {source!r}") from None
        return load_run(path, index)
    raise BadInput(
        f"no policy at {source!r}: give FILE.pt (the authors'), FILE.zip (Stable-Baselines3), FILE.py:FUNCTION or DIR[:CELL]"
    )
