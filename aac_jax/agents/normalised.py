"""Inputs standardised by running statistics, around any agent (``TrainConfig.normalize_inputs``).

HER's Fetch recipe (Plappert et al. 2018, "Multi-goal reinforcement learning") feeds the actor and
the critics each input minus its running mean, over its running standard deviation, clipped to
+-5: a Fetch observation mixes positions near 1 m, offsets of centimetres and velocities of
millimetres per step, which plain inputs leave at very different scales.

:class:`Normalised` wraps an agent of :mod:`aac_jax.agents.base` and keeps its protocol:

* the statistics are of the learner's minibatches (relabelled goals included), merged in before
  each update, so they follow what the critics are fitted on;
* ``actor_params`` is ``{"network": the inner actor's, "input_stats": the statistics}`` and
  ``policy`` standardises with them, so evaluation, saved actors, the gain tools and deployment,
  which all run an actor through ``policy(actor_params)``, see the inputs it was trained on;
* before any update (no statistics yet) the inputs pass unchanged.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

CLIP = 5.0
"""Standardised inputs are clipped to [-CLIP, CLIP] (the HER recipe's bound)."""
MIN_STD = 1e-2
"""A standard deviation below this counts as this: an input that barely varies is not blown up."""


@struct.dataclass
class InputStats:
    """Running moments of each input, merged batch by batch (Chan et al.'s parallel update)."""

    count: jax.Array
    """() float32: inputs seen."""
    mean: jax.Array
    """(input_size,) float32: their mean."""
    m2: jax.Array
    """(input_size,) float32: their summed squared deviations from the mean."""


def empty(input_size: int) -> InputStats:
    zeros = jnp.zeros((input_size,), jnp.float32)
    return InputStats(count=jnp.zeros((), jnp.float32), mean=zeros, m2=zeros)


def merged(stats: InputStats, x) -> InputStats:
    """``stats`` with the rows of ``x`` (``(n, input_size)``) added."""
    n = jnp.asarray(x.shape[0], jnp.float32)
    batch_mean = x.mean(axis=0)
    batch_m2 = jnp.square(x - batch_mean).sum(axis=0)
    total = stats.count + n
    delta = batch_mean - stats.mean
    return InputStats(
        count=total,
        mean=stats.mean + delta * (n / total),
        m2=stats.m2 + batch_m2 + jnp.square(delta) * (stats.count * n / total),
    )


def standardised(stats: InputStats, x):
    """``x`` minus the mean over the standard deviation, clipped; ``x`` itself while nothing was seen."""
    seen = stats.count > 0
    std = jnp.sqrt(jnp.maximum(stats.m2 / jnp.maximum(stats.count, 1.0), MIN_STD**2))
    scaled = jnp.clip((x - stats.mean) / std, -CLIP, CLIP)
    return jnp.where(seen, scaled, x)


@struct.dataclass
class NormalisedState:
    """The inner agent's state and the input statistics."""

    inner: Any
    stats: InputStats

    @property
    def actor_params(self) -> dict:
        """What runs the trained actor: the inner actor's parameters with the statistics it reads."""
        return {"network": self.inner.actor_params, "input_stats": self.stats}


class Normalised:
    """``agent`` fed standardised inputs (see the module docstring)."""

    def __init__(self, agent):
        self.inner = agent
        if hasattr(agent, "report"):
            self.report = lambda state, means: agent.report(state.inner, means)
        if hasattr(agent, "divergence_bounds"):
            self.divergence_bounds = agent.divergence_bounds

    def init(self, key, input_size: int, hp) -> NormalisedState:
        return NormalisedState(inner=self.inner.init(key, input_size, hp), stats=empty(input_size))

    def act(self, state: NormalisedState, x, key):
        return self.inner.act(state.inner, standardised(state.stats, x), key)

    def policy(self, actor_params: dict):
        policy, stats = self.inner.policy(actor_params["network"]), actor_params["input_stats"]
        return lambda x: policy(standardised(stats, x))

    def update(self, state: NormalisedState, batch, key, hp):
        stats = merged(state.stats, batch.x.reshape(-1, batch.x.shape[-1]))
        seen = batch._replace(x=standardised(stats, batch.x), next_x=standardised(stats, batch.next_x))
        inner, metrics = self.inner.update(state.inner, seen, key, hp)
        return state.replace(inner=inner, stats=stats), metrics
