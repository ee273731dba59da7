"""Adviser design: Routh-Hurwitz on the paper's error model, identification of a trained
actor's error dynamics, and a vmapped search over PID gains.

The model (paper section 4, docs/method.md, the adviser), per goal dimension ``i``::

    e_i'' = a0_i e_i + a1_i e_i' + sum_j B_ij eps_j + d_i

``e = g_d - g_a`` is the goal error and ``eps`` the synthetic error the actor is shown in
place of ``g_a - g_d`` (so ``eps = -e`` without an adviser).  Under the PID adviser
``eps = -Kp e - Ki int(e) - Kd e'`` the closed loop of dimension ``i`` (decoupled, ``b = B_ii``)
has the characteristic polynomial

    s^3 + (b Kd - a1) s^2 + (b Kp - a0) s + b Ki,

which is the paper's ``s^3 + Kd' s^2 + Kp' s + Ki`` for ``b = 1``.  Routh-Hurwitz: stable iff
``b Kd - a1 > 0``, ``b Ki > 0`` and ``(b Kd - a1)(b Kp - a0) > b Ki``.  The appendix's MIMO
condition for command tracking is ``rho(I - B) < 1``.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising.specs import Gains, spec_of
from aac_jax.core import evaluate as eval_lib
from aac_jax.core import observation as obs_lib
from aac_jax.errors import BadInput

STABLE, MARGINAL, UNSTABLE, UNKNOWN = "stable", "marginal", "unstable", "no verdict"
CONDITIONS = ("Kd' > 0", "Ki > 0", "Kd' Kp' > Ki")
"""The paper's three Routh-Hurwitz conditions, in the order ``RouthResult.margins`` holds them."""
MODEL_FILE = "stability.json"
"""Where ``aac-jax stability`` saves the identified model of a run (read back by ``aac-jax eval``)."""


class RouthResult(NamedTuple):
    """Routh-Hurwitz on ``s^3 + c2 s^2 + c1 s + c0``; every field has the gains' broadcast shape."""

    verdict: np.ndarray
    """stable / marginal / unstable (strings)."""
    violated: np.ndarray
    """The first condition that fails (``CONDITIONS``), '' when none fails; for a marginal
    verdict, the condition that holds with equality."""
    margins: np.ndarray
    """(..., 3): ``Kd'``, ``Ki`` and ``Kd' Kp' - Ki`` (all > 0 means stable)."""
    poles: np.ndarray
    """(..., 3) complex closed-loop poles."""
    coefficients: np.ndarray
    """(..., 3): ``c2, c1, c0``."""


def characteristic(kp, ki, kd, a0, a1, b=1.0):
    """``(c2, c1, c0)`` of ``s^3 + c2 s^2 + c1 s + c0``, broadcast over the arguments."""
    kp, ki, kd, a0, a1, b = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (kp, ki, kd, a0, a1, b)))
    return b * kd - a1, b * kp - a0, b * ki


def routh_hurwitz(kp, ki, kd, a0, a1, b=1.0, tol: float = 1e-9) -> RouthResult:
    """The stable / marginal / unstable verdict of the PID loop on the error model, vectorised.

    A margin within ``tol`` (relative to the coefficients' scale) of zero with none negative
    is marginal: a pole on the imaginary axis.
    """
    c2, c1, c0 = characteristic(kp, ki, kd, a0, a1, b)
    margins = np.stack([c2, c0, c2 * c1 - c0], axis=-1)
    scale = 1.0 + np.abs(np.stack([c2, c0, np.abs(c2 * c1) + np.abs(c0)], axis=-1))
    negative = margins < -tol * scale
    zero = np.abs(margins) <= tol * scale
    names = np.asarray(CONDITIONS + ("",))
    first_negative = np.where(negative.any(-1), np.argmax(negative, axis=-1), 3)
    first_zero = np.where(zero.any(-1), np.argmax(zero, axis=-1), 3)
    verdict = np.where(negative.any(-1), UNSTABLE, np.where(zero.any(-1), MARGINAL, STABLE))
    violated = np.where(negative.any(-1), names[first_negative], names[first_zero])
    companion = np.zeros(c2.shape + (3, 3))
    companion[..., 0, :] = np.stack([-c2, -c1, -c0], axis=-1)
    companion[..., 1, 0] = 1.0
    companion[..., 2, 1] = 1.0
    poles = np.linalg.eigvals(companion)
    order = np.lexsort((poles.imag, poles.real), axis=-1)
    poles = np.take_along_axis(poles, order, axis=-1)
    return RouthResult(verdict, violated, margins, poles, np.stack([c2, c1, c0], axis=-1))


def command_tracking(B) -> tuple[float, bool]:
    """``(rho(I - B), rho < 1)``: the appendix's MIMO condition that advising reduces the error.

    ``B`` is the steady-state gain from a shift of the shown error to the error (for an
    identified model, ``ErrorModel.tracking_gain()``)."""
    B = np.asarray(B, np.float64)
    if B.ndim != 2 or B.shape[0] != B.shape[1]:
        raise BadInput(f"B must be a square matrix, got shape {B.shape}")
    rho = float(np.max(np.abs(np.linalg.eigvals(np.eye(B.shape[0]) - B))))
    return rho, rho < 1.0


# ---- identification -------------------------------------------------------------------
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


PROBE = ProbeSettings()
"""The default probe settings."""


def probe_rollouts(
    policy,
    env,
    key,
    episodes: int = PROBE.episodes,
    steps: int = PROBE.steps,
    amplitude: float = PROBE.amplitude,
    hold: int = PROBE.hold,
):
    """Rollouts of ``policy`` shown ``eps = -e + u``, with ``u`` a small random staircase.

    ``u`` is uniform in ``+-amplitude`` per dimension, held for ``hold`` steps; without it
    ``eps = -e`` exactly and ``B`` could not be told apart from ``a0``.  Jitted and vmapped
    over episodes.  Returns ``(errors, synthetic)``, each ``(episodes, steps, n)``.
    """
    if steps < 3 or episodes < 1 or hold < 1:
        raise BadInput("probe_rollouts needs steps >= 3, episodes >= 1 and hold >= 1")
    if not amplitude >= 0:
        raise BadInput(f"probe amplitude must be >= 0, got {amplitude}")
    levels = -(-steps // hold)

    def one(k):
        k_reset, k_probe = jax.random.split(k)
        probe = jax.random.uniform(k_probe, (levels, env.goal_size), minval=-amplitude, maxval=amplitude)
        probe = jnp.repeat(probe, hold, axis=0)[:steps]

        def shown(state, u):  # the env's block is g_a - g_d = -e without an adviser
            return state.synthetic_error + u

        def act(state, u):
            return policy(obs_lib.extended(state.obs.observation, state.obs.achieved_goal, shown(state, u)))

        def kept(state, u, nxt):
            return state.obs.desired_goal - state.obs.achieved_goal, shown(state, u)

        _, (errors, shown_errors) = eval_lib.run_steps(env, act, None, env.reset(k_reset), kept, xs=probe)
        return errors, shown_errors

    return jax.jit(jax.vmap(one))(jax.random.split(key, episodes))


def identify_actors(
    policy_of,
    actors,
    env,
    key,
    episodes: int = PROBE.episodes,
    steps: int = PROBE.steps,
    amplitude: float = PROBE.amplitude,
    hold: int = PROBE.hold,
    skip: int = PROBE.skip,
) -> list:
    """:func:`identify` for every actor of ``actors`` (parameters with a leading run axis; ``policy_of``
    is the agent's ``policy``, actor parameters -> policy), all
    probed in one vmapped program on the same probe episodes; one ErrorModel per actor."""
    if not 0 <= skip <= steps - 3:
        raise BadInput(f"skip must be in [0, steps - 3 = {steps - 3}], got {skip}")
    probe = jax.jit(jax.vmap(lambda p: probe_rollouts(policy_of(p), env, key, episodes, steps, amplitude, hold)))
    errors, shown = (np.asarray(x) for x in probe(actors))
    return [fit_error_model(e[:, skip:], s[:, skip:], env.dt) for e, s in zip(errors, shown)]


def identify(
    policy,
    env,
    key,
    episodes: int = PROBE.episodes,
    steps: int = PROBE.steps,
    amplitude: float = PROBE.amplitude,
    hold: int = PROBE.hold,
    skip: int = PROBE.skip,
) -> ErrorModel:
    """Fit the error model of ``policy`` (a function of the extended observation) on ``env``.

    The first ``skip`` steps of each probing rollout (the large-error transient, where the
    actor saturates and no linear model holds) are left out of the fit.
    """
    if not 0 <= skip <= steps - 3:
        raise BadInput(f"skip must be in [0, steps - 3 = {steps - 3}], got {skip}")
    errors, shown = probe_rollouts(policy, env, key, episodes, steps, amplitude, hold)
    return fit_error_model(np.asarray(errors)[:, skip:], np.asarray(shown)[:, skip:], env.dt)


def judged_dims(n: int, dims) -> list[int]:
    """The goal dimensions a verdict covers: ``dims`` checked against ``n`` (default all)."""
    dims = list(range(n)) if dims is None else [int(d) for d in dims]
    if not dims or any(d < 0 or d >= n for d in dims):
        raise BadInput(f"dims must be goal dimensions in [0, {n}), got {dims}")
    return dims


def model_verdict(model: ErrorModel, kp, ki, kd, min_r2: float = PROBE.min_r2, dims=None):
    """Routh-Hurwitz per dimension under ``model``, and the overall verdict of each gain set.

    Returns ``(overall, per_dim)``: ``overall`` has the gains' broadcast shape (the worst of
    ``dims`` (default all) wins; 'no verdict' when one of them was fitted with R^2 below
    ``min_r2``), and ``per_dim`` is a RouthResult with a trailing axis over every dimension.
    """
    dims = judged_dims(len(model.a0), dims)
    kp, ki, kd = (np.asarray(v, np.float64)[..., None] for v in (kp, ki, kd))
    per_dim = routh_hurwitz(kp, ki, kd, model.a0, model.a1, np.diag(model.B))
    rank = {STABLE: 0, MARGINAL: 1, UNSTABLE: 2}
    worst = np.vectorize(rank.get, otypes=[int])(per_dim.verdict[..., dims]).max(axis=-1)
    overall = np.asarray([STABLE, MARGINAL, UNSTABLE])[worst]
    if np.any(model.r2[dims] < min_r2):
        overall = np.full(overall.shape, UNKNOWN)
    return overall, per_dim


def coupled_verdict(model: ErrorModel, kp, ki, kd, min_r2: float = PROBE.min_r2, dims=None, tol: float = 1e-9):
    """The PID loop on the judged dimensions *with their full input matrix*: ``(verdict, growth)``.

    :func:`model_verdict` judges each dimension alone on ``B_ii``; the fitted ``B`` also couples
    dimensions (an arm's joints move every coordinate of its tip), and a loop stable per
    dimension can be unstable coupled.  The state ``[int e, e, e']`` of the ``k`` judged dimensions
    has the closed-loop matrix ``[[0, I, 0], [0, 0, I], [-Ki B, diag(a0) - Kp B, diag(a1) - Kd B]]``;
    ``growth`` is its largest eigenvalue real part (1/s), stable when negative.  With a diagonal
    ``B`` this is Routh-Hurwitz per dimension.  'no verdict' below ``min_r2`` in a judged dimension.
    """
    dims = judged_dims(len(model.a0), dims)
    B = np.asarray(model.B, np.float64)[np.ix_(dims, dims)]
    a0, a1 = np.asarray(model.a0, np.float64)[dims], np.asarray(model.a1, np.float64)[dims]
    k = len(dims)
    eye, zero = np.eye(k), np.zeros((k, k))
    closed = np.block([[zero, eye, zero], [zero, zero, eye], [-ki * B, np.diag(a0) - kp * B, np.diag(a1) - kd * B]])
    growth = float(np.max(np.linalg.eigvals(closed).real))
    if np.any(np.asarray(model.r2)[dims] < min_r2):
        return UNKNOWN, growth
    scale = 1.0 + float(np.max(np.abs(closed)))
    verdict = STABLE if growth < -tol * scale else UNSTABLE if growth > tol * scale else MARGINAL
    return verdict, growth


def stable_region(model: ErrorModel) -> list[str]:
    """The Routh-Hurwitz conditions on (Kp, Ki, Kd) of each dimension, in words."""
    lines = []
    for i in range(len(model.a0)):
        b, a0, a1 = model.B[i, i], model.a0[i], model.a1[i]
        if abs(b) < 1e-12:
            lines.append(f"dim {i}: B_ii = 0, the adviser has no effect on this dimension")
            continue
        rel = ">" if b > 0 else "<"
        lines.append(
            f"dim {i}: Kd {rel} {a1 / b:.4g}, Ki {rel} 0, and "
            f"({b:.4g} Kd {-a1:+.4g}) ({b:.4g} Kp {-a0:+.4g}) > {b:.4g} Ki"
        )
    return lines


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


def unstable_warnings(model: ErrorModel, gains: list, min_r2: float = PROBE.min_r2, dims=None) -> list[str]:
    """A warning line for every adviser (Kp, Ki, Kd[, T]) that ``model`` predicts unstable or marginal."""
    dims = judged_dims(len(model.a0), dims)
    lines = []
    for g in gains:
        spec = spec_of(g)
        kp, ki, kd, _ = spec.pid
        if spec.is_identity:  # no adviser: eps = -e, no loop added
            continue
        overall, per_dim = model_verdict(model, kp, ki, kd, min_r2, dims)
        if overall in (UNSTABLE, MARGINAL):
            bad = [f"dim {i}: {per_dim.violated[i]}" for i in dims if per_dim.verdict[i] != STABLE]
            lines.append(
                f"warning: adviser {spec.label} is predicted {overall} under the identified "
                f"error model ({'; '.join(bad)}); it is used as given"
            )
    return lines


# ---- gain search -------------------------------------------------------------------------
class GainMetrics(NamedTuple):
    """Per gain set, averaged over the evaluation episodes."""

    steady_state_error: jax.Array
    itae: jax.Array
    overshoot: jax.Array
    """Largest excursion past the goal along the initial error, over the initial error."""
    unsettled: jax.Array
    """Fraction of episodes that did not settle: mean error over the last window above
    ``settle_band`` x the initial error, or non-finite (divergence or sustained oscillation)."""


def gain_grid(kp, ki, kd):
    """Flattened (Kp, Ki, Kd) of the Cartesian grid, each (len(kp) * len(ki) * len(kd),)."""
    grids = np.meshgrid(
        np.asarray(kp, np.float64), np.asarray(ki, np.float64), np.asarray(kd, np.float64), indexing="ij"
    )
    return tuple(g.reshape(-1) for g in grids)


class GainSearch(NamedTuple):
    """What :func:`make_gain_search` builds: a gain search and its companions, as one record."""

    search: Callable
    """``search(actor_params, kp, ki, kd, T, episodes=None) -> GainMetrics`` over flat arrays of gains."""
    advisers: Callable
    """``advisers(actor_params, batch, episodes=None) -> GainMetrics`` for a stacked batch of advisers
    of any one kind (``adviser.stack``); the unsharded program."""
    compiled: Callable
    """``compiled() -> int``: how many programs the search has compiled (one per shape of gains)."""

    def __call__(self, actor_params, kp, ki, kd, T, episodes=None):
        return self.search(actor_params, kp, ki, kd, T, episodes)


def _episode_metrics(env, policy_of, horizon: int, window: int, settle_band: float, random_episodes: bool):
    """``(actor_params, adviser, episode) -> (steady-state error, ITAE, overshoot, unsettled)`` of one
    episode under one adviser (``episode``: an evaluation index, or a PRNG key with ``random_episodes``)."""

    def one_episode(actor_params, adviser, episode):
        first = env.reset(episode, adviser) if random_episodes else env.eval_reset(episode, adviser)

        def kept(state, _, nxt):
            ag, g = nxt.obs.achieved_goal, nxt.obs.desired_goal
            return env.steady_state_error(ag, g), g - ag

        _, (sse, error) = eval_lib.run_steps(
            env, eval_lib.deterministic_policy(policy_of(actor_params)), adviser, first, kept, length=horizon
        )
        e0 = first.obs.desired_goal - first.obs.achieved_goal
        size0 = jnp.maximum(jnp.linalg.norm(e0), 1e-6)
        along = error @ e0 / size0  # > 0: short of the goal; < 0: past it
        overshoot = jnp.maximum(0.0, -jnp.min(along)) / size0
        time = (jnp.arange(horizon) + 1.0) * env.dt
        initial_sse = env.steady_state_error(first.obs.achieved_goal, first.obs.desired_goal)
        finite = jnp.all(jnp.isfinite(sse))
        clean = jnp.where(jnp.isfinite(sse), sse, jnp.inf)
        unsettled = jnp.logical_or(~finite, jnp.mean(clean[horizon - window :]) > settle_band * initial_sse)
        return (
            jnp.mean(clean[horizon - window :]),
            jnp.sum(time * clean) * env.dt,
            overshoot,
            unsettled.astype(jnp.float32),
        )

    return one_episode


class _Compiles:
    """Counts the traces of the functions it wraps: each is one compiled program (public JAX
    only: a Python side effect runs once per trace, never in the compiled program)."""

    def __init__(self):
        self.count = 0

    def counted(self, fn):
        def traced(*args):
            self.count += 1
            return fn(*args)

        return traced

    def __call__(self) -> int:
        return self.count


def _sharded_search(walk, stacked, chosen, devices: int, compiles: _Compiles):
    """The gain search with its gain sets split over ``devices`` (padded to a multiple, the
    padding dropped from the results)."""
    from aac_jax.xla import sharding

    per_device = jax.jit(compiles.counted(jax.vmap(walk, in_axes=(None, 0, None))))

    def sharded_search(actor_params, kp, ki, kd, T, episodes=None):
        count = int(np.asarray(kp).shape[0])
        where = sharding.placement(count, devices)
        gains = tuple(jnp.asarray(v, jnp.float32) for v in (kp, ki, kd, T))
        split = stacked(tuple(sharding.pad(g, where.padded).reshape(devices, -1) for g in gains))
        out = per_device(
            jax.device_put(actor_params, where.replicated),
            jax.device_put(split, where.sharding),
            jax.device_put(chosen(episodes), where.replicated),
        )
        return jax.tree.map(lambda x: np.asarray(sharding.to_host(x)).reshape(-1)[:count], out)

    return sharded_search


def make_gain_search(
    env,
    policy_of,
    horizon: int,
    window: int,
    batch_size: int = 64,
    settle_band: float = eval_lib.SETTLE_BAND,
    devices=None,
    adviser=None,
    random_episodes: bool = False,
):
    """A jitted gain search (:class:`GainSearch`: ``search(actor_params, kp, ki, kd, T, episodes=None)
    -> GainMetrics`` over a flat batch of gains), for the agent policy ``policy_of`` (actor
    parameters -> policy).

    One program for any number of gain sets of one shape: the gains are traced, and
    ``lax.map`` walks them ``batch_size`` at a time so memory stays bounded.  ``devices=N``
    splits the gain sets over N devices (padded to a multiple of N, the padding dropped).
    ``adviser`` is the spec whose kind (and non-PID settings) every grid point keeps, a PID
    by default.  The episodes are the env's fixed evaluation episodes (indices, all of them
    by default) or, with ``random_episodes``, episodes drawn by ``env.reset`` from PRNG keys
    (shape ``(E, 2)``), so that gains can be tuned on one draw and validated on another.
    """
    if window < 1 or window > horizon:
        raise BadInput(f"window must be in [1, horizon={horizon}], got {window}")
    template = spec_of(adviser) if adviser is not None else Gains(1.0, 0.0, 0.0)
    default_episodes = None if random_episodes else jnp.arange(env.num_eval_episodes)
    one_episode = _episode_metrics(env, policy_of, horizon, window, settle_band, random_episodes)
    compiles = _Compiles()

    def one_adviser(actor_params, adviser, episodes):
        per_episode = jax.vmap(one_episode, in_axes=(None, None, 0))(actor_params, adviser, episodes)
        return GainMetrics(*[jnp.mean(m) for m in per_episode])

    def stacked(gains):
        return jax.vmap(lambda *g: adviser_lib.build(template.with_gains(*g)))(*gains)

    def walk(actor_params, advisers, episodes):
        return jax.lax.map(lambda a: one_adviser(actor_params, a, episodes), advisers, batch_size=batch_size)

    def chosen(episodes):
        if episodes is None:
            if default_episodes is None:
                raise BadInput("a search over random episodes needs their PRNG keys (episodes=)")
            return default_episodes
        return jnp.asarray(episodes)

    run = jax.jit(
        compiles.counted(
            lambda actor_params, kp, ki, kd, T, episodes: walk(
                actor_params, stacked(tuple(jnp.asarray(v, jnp.float32) for v in (kp, ki, kd, T))), episodes
            )
        )
    )
    run_advisers = jax.jit(walk)

    def advisers(actor_params, batch, episodes=None):
        return run_advisers(actor_params, batch, chosen(episodes))

    if devices is None:
        return GainSearch(
            lambda p, kp, ki, kd, T, episodes=None: run(p, kp, ki, kd, T, chosen(episodes)), advisers, compiles
        )
    return GainSearch(_sharded_search(walk, stacked, chosen, devices, compiles), advisers, compiles)


class SearchResult(NamedTuple):
    """Everything ``search_gains`` found, one entry per gain set."""

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    T: float
    metrics: dict
    """steady_state_error, itae, overshoot, unsettled: (gain sets,) arrays."""
    verdict: np.ndarray
    """Routh-Hurwitz under the identified model (or 'no verdict')."""

    def best(self, stable_only: bool = True) -> int:
        """Index of the lowest steady-state error (among the predicted-stable sets if any)."""
        sse = np.where(np.isfinite(self.metrics["steady_state_error"]), self.metrics["steady_state_error"], np.inf)
        if stable_only and np.any(self.verdict == STABLE):
            sse = np.where(self.verdict == STABLE, sse, np.inf)
        return int(np.argmin(sse))


def search_gains(
    search,
    actor_params,
    model: Optional[ErrorModel],
    kp,
    ki,
    kd,
    T: float = 0.1,
    min_r2: float = PROBE.min_r2,
    dims=None,
    episodes=None,
) -> SearchResult:
    """Evaluate every gain set (flat arrays of one length) with ``search`` from ``make_gain_search``,
    on its default episodes or on ``episodes`` (indices, or PRNG keys for a random-episode search)."""
    kp, ki, kd = (np.asarray(v, np.float64).reshape(-1) for v in (kp, ki, kd))
    if not (kp.shape == ki.shape == kd.shape):
        raise BadInput(f"kp, ki and kd must have one length, got {kp.shape}, {ki.shape}, {kd.shape}")
    if not T > 0:
        raise BadInput(f"the derivative filter constant T must be > 0, got {T}")
    if kp.size == 0:
        raise BadInput("no gain sets to search")
    out = search(actor_params, kp, ki, kd, np.full(kp.shape, T), episodes)
    metrics = {k: np.asarray(v, np.float64) for k, v in out._asdict().items()}
    verdict = model_verdict(model, kp, ki, kd, min_r2, dims)[0] if model is not None else np.full(kp.shape, UNKNOWN)
    return SearchResult(kp, ki, kd, float(T), metrics, np.asarray(verdict))


def parse_range(text: str, name: str) -> np.ndarray:
    """``start:stop:step`` (stop included when it lands on the grid) or one number."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise BadInput(f"--{name} must be a number or start:stop:step, got {text!r}") from None
    if len(values) == 1:
        return np.asarray(values)
    if len(values) != 3:
        raise BadInput(f"--{name} must be a number or start:stop:step, got {text!r}")
    start, stop, step = values
    if not step > 0 or stop < start:
        raise BadInput(f"--{name} {text!r}: need step > 0 and stop >= start")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(count)
