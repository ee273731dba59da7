"""A vmapped, jitted search over adviser gains on a trained actor's weights: every gain set's
steady-state error, ITAE, overshoot and whether it settles, on the env's evaluation episodes
(or a draw of random ones), with the Routh-Hurwitz verdict of an identified model beside it."""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising.specs import Gains, spec_of
from aac_jax.core import evaluate as eval_lib
from aac_jax.design.identify import PROBE, ErrorModel
from aac_jax.design.routh_hurwitz import STABLE, UNKNOWN, model_verdict
from aac_jax.errors import BadInput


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
        initial_sse = env.steady_state_error(first.obs.achieved_goal, first.obs.desired_goal)
        finite = jnp.all(jnp.isfinite(sse))
        clean = jnp.where(jnp.isfinite(sse), sse, jnp.inf)
        band = eval_lib.settling_threshold(initial_sse, settle_band)
        # unsettled: the final window's mean error is outside the band evaluation's settling time uses
        unsettled = jnp.logical_or(~finite, jnp.mean(clean[horizon - window :]) > band)
        return (
            jnp.mean(clean[horizon - window :]),
            eval_lib.itae(clean, env.dt),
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


MAX_AXIS = 10_000
"""Values one gain's range may hold."""
MAX_GAIN_SETS = 200_000
"""Gain sets one search may hold (the product of its three ranges): each is a vmapped rollout."""


def parse_range(text: str, name: str) -> np.ndarray:
    """``start:stop:step`` (stop included when it lands on the grid) or one number; every number
    finite, and at most :data:`MAX_AXIS` values (refused with the count, before any array is made)."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise BadInput(f"--{name} must be a number or start:stop:step, got {text!r}") from None
    if len(values) not in (1, 3):
        raise BadInput(f"--{name} must be a number or start:stop:step, got {text!r}")
    if not all(np.isfinite(values)):
        raise BadInput(f"--{name} {text!r}: every number must be finite")
    if len(values) == 1:
        return np.asarray(values)
    start, stop, step = values
    if not step > 0 or stop < start:
        raise BadInput(f"--{name} {text!r}: need step > 0 and stop >= start")
    count = np.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_AXIS:
        raise BadInput(
            f"--{name} {text!r} holds {count:,.0f} values, more than the {MAX_AXIS:,} a range may; widen the step"
        )
    return start + step * np.arange(int(count))


def check_grid_size(*axes) -> int:
    """The number of gain sets of ``axes`` (their product), refused above :data:`MAX_GAIN_SETS`."""
    size = int(np.prod([len(a) for a in axes], dtype=np.float64))
    if size > MAX_GAIN_SETS:
        shape = " x ".join(f"{len(a):,}" for a in axes)
        raise BadInput(f"the gain grid holds {shape} = {size:,} sets, more than the {MAX_GAIN_SETS:,} one search may")
    return size
