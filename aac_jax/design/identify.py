"""Identification of a trained actor's error dynamics: probing rollouts with small shifts of the
synthetic error, and a least-squares fit of the paper's model per goal dimension ``i``::

    e_i'' = a0_i e_i + a1_i e_i' + sum_j B_ij eps_j + d_i

``e = g_d - g_a`` is the goal error and ``eps`` the synthetic error the actor is shown in place of
``g_a - g_d`` (so ``eps = -e`` without an adviser).  The model is saved beside a run as
``stability.json`` (:data:`MODEL_FILE`).
"""

from __future__ import annotations

import dataclasses
import json
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.core import evaluate as eval_lib
from aac_jax.core import observation as obs_lib
from aac_jax.errors import BadInput

MODEL_FILE = "stability.json"


class ErrorModel(NamedTuple):
    """The second-order error model fitted per goal dimension, with its fit quality."""

    a0: np.ndarray
    """(n,) stiffness term of each dimension."""
    a1: np.ndarray
    """(n,) damping term."""
    B: np.ndarray
    """(n, n) input matrix: B[i, j] is the effect of eps_j on e_i''."""
    disturbance: np.ndarray
    """(episodes, n) constant disturbance d of each rollout (it depends on the goal)."""
    r2: np.ndarray
    """(n,) coefficient of determination of the fit of e''."""
    residual_rms: np.ndarray
    """(n,) root-mean-square residual of e''."""
    dt: float
    """Sample time of the data (the env's control step)."""
    samples: int
    """Samples per dimension used by the fit."""

    def tracking_gain(self) -> np.ndarray:
        """(n, n) steady-state change of ``e`` per unit shift ``u`` of the shown error
        (``eps = -e + u``): the paper's ``B`` of the command-tracking condition.  At rest,
        ``0 = a0 e + B (u - e) + d``, so ``de/du = (B - diag(a0))^-1 B``."""
        return np.linalg.solve(self.B - np.diag(self.a0), self.B)

    def to_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self._asdict().items()}

    @classmethod
    def from_dict(cls, d: dict) -> "ErrorModel":
        return cls(**{k: (np.asarray(d[k], np.float64) if k not in ("dt", "samples") else d[k]) for k in cls._fields})


def fit_error_model(errors, synthetic, dt: float) -> ErrorModel:
    """Least-squares fit of ``e'' = a0 e + a1 e' + B eps + d`` from sampled rollouts.

    ``errors`` and ``synthetic`` are ``(episodes, steps, n)`` arrays of ``e`` and of the
    ``eps`` the actor saw at the same step; ``d`` is one constant per episode.  Derivatives
    are central differences, so the first and last step of each episode only feed them; the
    synthetic error is held over each sample (it sets the action), so the second difference
    at ``t`` is regressed on the mean of ``eps[t - 1]`` and ``eps[t]``.
    """
    e = np.asarray(errors, np.float64)
    eps = np.asarray(synthetic, np.float64)
    if e.ndim != 3 or e.shape != eps.shape:
        raise BadInput(
            f"errors and synthetic must be (episodes, steps, n) arrays of one shape, got {e.shape} and {eps.shape}"
        )
    if not dt > 0:
        raise BadInput(f"dt must be > 0, got {dt}")
    episodes, steps, n = e.shape
    if steps < 3:
        raise BadInput("need at least 3 steps per episode to form second differences")
    rate = (e[:, 2:] - e[:, :-2]) / (2 * dt)
    accel = (e[:, 2:] - 2 * e[:, 1:-1] + e[:, :-2]) / dt**2
    # eps[t - 1] acts over (t - 1, t) and eps[t] over (t, t + 1): the second difference at t
    # sees their mean
    mid, shown = e[:, 1:-1], 0.5 * (eps[:, :-2] + eps[:, 1:-1])
    samples = episodes * (steps - 2)
    episode_dummies = np.repeat(np.eye(episodes), steps - 2, axis=0)
    a0, a1, r2, rms = (np.zeros(n) for _ in range(4))
    B = np.zeros((n, n))
    disturbance = np.zeros((episodes, n))
    for i in range(n):
        X = np.concatenate(
            [mid[..., i].reshape(-1, 1), rate[..., i].reshape(-1, 1), shown.reshape(samples, n), episode_dummies],
            axis=1,
        )
        y = accel[..., i].reshape(-1)
        coef, *_ = np.linalg.lstsq(X, y, rcond=None)
        residual = y - X @ coef
        a0[i], a1[i], B[i] = coef[0], coef[1], coef[2 : 2 + n]
        disturbance[:, i] = coef[2 + n :]
        total = np.sum((y - y.mean()) ** 2)
        r2[i] = 1.0 - np.sum(residual**2) / total if total > 0 else 0.0
        rms[i] = float(np.sqrt(np.mean(residual**2)))
    return ErrorModel(a0, a1, B, disturbance, r2, rms, float(dt), int(samples))


@dataclasses.dataclass(frozen=True)
class ProbeSettings:
    """How a trained actor's error model is identified and when it is trusted: the one set of
    defaults that the commands, the saved-run tools and the experiments read."""

    episodes: int = 16
    """Probing rollouts."""
    steps: int = 300
    """Steps per probing rollout."""
    amplitude: float = 0.3
    """Probe amplitude added to the synthetic error."""
    hold: int = 5
    """Steps each probe level is held."""
    skip: int = 60
    """Initial transient steps left out of the fit (where the actor saturates and no linear model holds)."""
    min_r2: float = 0.5
    """Below this R^2 of any judged dimension, no verdict is given."""

    def check(self) -> None:
        """Raise :class:`BadInput` naming every setting out of its range."""
        problems = []
        if self.steps < 3 or self.episodes < 1 or self.hold < 1:
            problems.append("probing needs steps >= 3, episodes >= 1 and hold >= 1")
        if not self.amplitude >= 0:
            problems.append(f"probe amplitude must be >= 0, got {self.amplitude}")
        if not 0 <= self.skip <= self.steps - 3:
            problems.append(f"skip must be in [0, steps - 3 = {self.steps - 3}], got {self.skip}")
        if problems:
            raise BadInput("; ".join(problems))


PROBE = ProbeSettings()
"""The default probe settings."""


def probe_rollouts(policy, env, key, probe: ProbeSettings = PROBE):
    """Rollouts of ``policy`` shown ``eps = -e + u``, with ``u`` a small random staircase.

    ``u`` is uniform in ``+-amplitude`` per dimension, held for ``hold`` steps; without it
    ``eps = -e`` exactly and ``B`` could not be told apart from ``a0``.  Jitted and vmapped
    over episodes.  Returns ``(errors, synthetic)``, each ``(episodes, steps, n)``.
    """
    probe.check()
    steps, hold, amplitude = probe.steps, probe.hold, probe.amplitude
    levels = -(-steps // hold)

    def one(k):
        k_reset, k_probe = jax.random.split(k)
        shifts = jax.random.uniform(k_probe, (levels, env.goal_size), minval=-amplitude, maxval=amplitude)
        shifts = jnp.repeat(shifts, hold, axis=0)[:steps]

        def shown(state, u):  # the env's block is g_a - g_d = -e without an adviser
            return state.synthetic_error + u

        def act(state, u):
            return policy(obs_lib.extended(state.obs.observation, state.obs.achieved_goal, shown(state, u)))

        def kept(state, u, nxt):
            return state.obs.desired_goal - state.obs.achieved_goal, shown(state, u)

        _, (errors, shown_errors) = eval_lib.run_steps(env, act, None, env.reset(k_reset), kept, xs=shifts)
        return errors, shown_errors

    return jax.jit(jax.vmap(one))(jax.random.split(key, probe.episodes))


def identify_actors(policy_of, actors, env, key, probe: ProbeSettings = PROBE) -> list:
    """:func:`identify` for every actor of ``actors`` (parameters with a leading run axis; ``policy_of``
    is the agent's ``policy``, actor parameters -> policy), all
    probed in one vmapped program on the same probe episodes; one ErrorModel per actor."""
    probe.check()
    rollouts = jax.jit(jax.vmap(lambda p: probe_rollouts(policy_of(p), env, key, probe)))
    errors, shown = (np.asarray(x) for x in rollouts(actors))
    return [fit_error_model(e[:, probe.skip :], s[:, probe.skip :], env.dt) for e, s in zip(errors, shown)]


def identify(policy, env, key, probe: ProbeSettings = PROBE) -> ErrorModel:
    """Fit the error model of ``policy`` (a function of the extended observation) on ``env``.

    The first ``probe.skip`` steps of each probing rollout (the large-error transient, where the
    actor saturates and no linear model holds) are left out of the fit.
    """
    errors, shown = probe_rollouts(policy, env, key, probe)
    return fit_error_model(np.asarray(errors)[:, probe.skip :], np.asarray(shown)[:, probe.skip :], env.dt)


def judged_dims(n: int, dims) -> list[int]:
    """The goal dimensions a verdict covers: ``dims`` checked against ``n`` (default all)."""
    dims = list(range(n)) if dims is None else [int(d) for d in dims]
    if not dims or any(d < 0 or d >= n for d in dims):
        raise BadInput(f"dims must be goal dimensions in [0, {n}), got {dims}")
    return dims


def save_model(path: str, model: ErrorModel, extra: Optional[dict] = None) -> str:
    """Write the model as JSON (atomically, signed as aac-jax's); ``extra`` is stored beside it."""
    from aac_jax.files import write_json_file

    return write_json_file(path, {"model": model.to_dict(), **(extra or {})}, "aac-jax stability model")


def load_model(path: str) -> ErrorModel:
    try:
        with open(path) as f:
            return ErrorModel.from_dict(json.load(f)["model"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise BadInput(f"{path} is not a stability model written by aac-jax stability ({err})") from None
