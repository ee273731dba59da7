"""What the trainer needs of an off-policy agent, and the records it passes.

An agent is built once per program (:func:`aac_jax.agents.make`) and is a set of pure
functions on its own state, a ``flax.struct`` dataclass with an ``actor_params`` field
(what evaluation, the stability tools, checkpoints of actors and deployment read):

* ``init(key, input_size, hp) -> state``;
* ``act(state, x, key) -> action``: the behaviour policy while training (exploration included);
* ``policy(actor_params) -> (x -> action)``: the deterministic policy that is evaluated and
  deployed; the one seam between an agent and everything that runs a trained actor;
* ``update(state, batch, key, hp) -> (state, UpdateInfo)``: one gradient update on a
  :class:`LearnBatch`;
* ``temperature(state)``: SAC's entropy temperature (0 for agents without one), reported per chunk.

``hp`` is the program's traced :class:`aac_jax.core.config.HParams`; an agent reads the
shared fields it uses (``gamma``, ``tau``, ``q_lr``, ``actor_lr``) and its own traced
hyperparameters as ``hp.agent`` (its ``Hyper``: SAC's ``alpha_lr`` and ``initial_alpha``).
Static settings of its own come in its ``Settings`` dataclass.
"""

from __future__ import annotations

from typing import Any, NamedTuple


class LearnBatch(NamedTuple):
    """A minibatch as a learner sees it: extended observations, actions, rewards, terminals."""

    x: Any
    action: Any
    reward: Any
    next_x: Any
    terminated: Any


class UpdateInfo(NamedTuple):
    """Scalars one update reports (summed per chunk by the trainer)."""

    critic_loss: Any
    actor_loss: Any
    q_value: Any
    entropy: Any
    """SAC's policy entropy estimate; 0 for a deterministic policy."""


class NetworkSpec(NamedTuple):
    """The network settings every agent shares (from the TrainConfig)."""

    hidden_sizes: tuple
    activation: str
    critic_loss: str
    dtype: Any
    """Layer computation dtype: None (float32) or jnp.bfloat16."""
