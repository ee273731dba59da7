"""What one training run carries from step to step, and what each chunk of it reports.

:class:`RunnerState` is the whole carried state of :func:`aac_jax.core.train.make_train`'s program
(a ``flax.struct.dataclass``, so it passes through ``jit``, ``vmap`` and checkpoints as a pytree);
:class:`ChunkMetrics` is the record each chunk of ``eval_interval`` steps returns.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax import envs as envs_lib
from aac_jax.agents.base import Metrics
from aac_jax.core import config as config_lib
from aac_jax.core import evaluate as eval_lib
from aac_jax.core import replay


@struct.dataclass
class TrainStats:
    """Sums accumulated over one chunk (reset at its start)."""

    episode_return: jax.Array
    episodes: jax.Array
    successes: jax.Array
    agent: Metrics
    """The sums of the metrics each update of the agent reports, by the agent's own names."""
    updates: jax.Array
    physics_overflow: jax.Array
    """The physics buffers that ran out in any training env in the chunk (``env.physics_overflow``'s
    bits, OR'd; 0 when none did)."""


@struct.dataclass
class RunnerState:
    """Everything one training run carries between steps."""

    agent: Any
    """The agent's state (parameters and optimiser states; ``agent.actor_params`` is the actor)."""
    env_state: envs_lib.State
    buffer: replay.ReplayBuffer
    key: jax.Array
    hparams: config_lib.HParams
    episode_return: jax.Array
    """Return of the training episode in progress."""
    stats: TrainStats
    reward_scale: jax.Array = 0.0
    """The largest |reward| seen so far, in the env's steps and in the learner's (relabelled) batches."""
    evaluation: Optional[eval_lib.LockstepEval] = None
    """The evaluation in lockstep (None when evaluations are separate rollouts)."""


class ChunkMetrics(NamedTuple):
    """What each chunk reports; under vmap every field gains leading axes."""

    train_return: jax.Array
    """Mean return of the training episodes that ended in the chunk (NaN if none)."""
    train_episodes: jax.Array
    train_success_rate: jax.Array
    value_scale: jax.Array
    """The bound of a value the critic can learn: the largest |reward| seen so far over
    max(1 - gamma, VALUE_SCALE_FLOOR); an agent's divergence bounds are multiples of it."""
    agent: Metrics
    """The agent's own metrics, by its names: its per-update means over the chunk, as its
    ``report`` gives them with its state at the chunk's end (SAC: critic_loss, actor_loss,
    q_value, alpha, entropy)."""
    eval: eval_lib.EvalMetrics
    """Per (evaluation adviser, evaluation episode); see the module docstring for which weights."""
    physics_overflow: jax.Array
    """The physics buffers that ran out in the chunk's training envs (0: none; see
    ``GoalEnv.physics_overflow``); a run that reports one is stopped by the driver."""


VALUE_SCALE_FLOOR = 1e-3
"""1 - gamma below this counts as this (gamma = 1 would make the value scale infinite)."""


def zero_stats(agent_metrics: Metrics) -> TrainStats:
    """Empty sums, with the agent's metrics shaped like ``agent_metrics`` (abstract or concrete)."""
    z = jnp.zeros((), jnp.float32)
    zeros = jax.tree.map(lambda m: jnp.zeros(m.shape, m.dtype), agent_metrics)
    return TrainStats(z, z, z, zeros, z, jnp.zeros((), jnp.int32))
