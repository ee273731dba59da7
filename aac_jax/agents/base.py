"""What the trainer needs of an off-policy agent, and the records it passes.

An agent is built once per program (:func:`aac_jax.agents.make`) and is a set of pure
functions on its own state, a ``flax.struct`` dataclass with an ``actor_params`` field
(what evaluation, the stability tools, checkpoints of actors and deployment read):

* ``init(key, input_size, hp) -> state``;
* ``act(state, x, key) -> action``: the behaviour policy while training (exploration included);
* ``policy(actor_params) -> (x -> action)``: the deterministic policy that is evaluated and
  deployed; the one seam between an agent and everything that runs a trained actor;
* ``update(state, batch, key, hp) -> (state, metrics)``: one gradient update on a
  :class:`LearnBatch`; ``metrics`` is a dict of scalars named by the agent (SAC's
  ``critic_loss``, ``actor_loss``, ``q_value``, ``entropy``), which the trainer averages over
  each chunk's updates;
* optionally ``report(state, means) -> metrics``: what a chunk reports at its end, from those
  means and the agent's state then (SAC adds its temperature ``alpha``); without it, the means.

The names an agent reports are its own: they land in ``metrics.json``, the CSVs and
TensorBoard as they are (:class:`Metrics` keeps them in the agent's order), and every one of
them must stay finite in a healthy run (a non-finite one marks the run diverged).  An agent may
also bound them, ``divergence_bounds(value_scale) -> {name: bound}`` (NumPy, elementwise): a
finite metric beyond its bound marks the run diverged too.  ``value_scale`` is the largest
|reward| seen over (1 - gamma), what a learnt value can reach; :func:`value_bounds` is SAC's and
TD3's rule.

``hp`` is the program's traced :class:`aac_jax.core.config.HParams`; an agent reads the
shared fields it uses (``gamma``, ``tau``, ``q_lr``, ``actor_lr``) and its own traced
hyperparameters as ``hp.agent`` (its ``Hyper``: SAC's ``alpha_lr`` and ``initial_alpha``).
Static settings of its own come in its ``Settings`` dataclass.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import jax


class LearnBatch(NamedTuple):
    """A minibatch as a learner sees it: extended observations, actions, rewards, terminals."""

    x: Any
    action: Any
    reward: Any
    next_x: Any
    terminated: Any


@jax.tree_util.register_pytree_node_class
class Metrics(Mapping):
    """An agent's named scalars as a pytree that keeps the agent's order of names (a dict's
    pytree sorts its keys), so tables and files list them as the agent wrote them."""

    def __init__(self, items=()):
        self._items = dict(items)

    def __getitem__(self, name):
        return self._items[name]

    def __iter__(self):
        return iter(self._items)

    def __len__(self):
        return len(self._items)

    def __repr__(self):
        return f"Metrics({self._items!r})"

    def tree_flatten(self):
        return tuple(self._items.values()), tuple(self._items)

    @classmethod
    def tree_unflatten(cls, names, values):
        return cls(zip(names, values))


EXPLODED = 10.0
"""A learnt value beyond this many value scales has exploded (a healthy critic stays within one)."""
TEMPERATURE_BOUND = 1e3
"""SAC's entropy temperature beyond this has exploded (it starts at 0.2 and learns slowly)."""


def value_bounds(value_scale, critic_loss: str) -> dict:
    """Bounds of the metrics every actor-critic reports: ``|q_value|`` and ``|actor_loss|`` (the
    negated value, plus a temperature's term) within :data:`EXPLODED` value scales, and the critic's
    regression within what a target and a value that far apart give (Huber: their distance; MSE:
    its square)."""
    value = EXPLODED * value_scale
    distance = 2.0 * value
    return {
        "q_value": value,
        "actor_loss": value + TEMPERATURE_BOUND,
        "critic_loss": distance if critic_loss == "huber" else distance**2,
    }


class NetworkSpec(NamedTuple):
    """The network settings every agent shares (from the TrainConfig)."""

    hidden_sizes: tuple
    activation: str
    critic_loss: str
    dtype: Any
    """Layer computation dtype: None (float32) or jnp.bfloat16."""
