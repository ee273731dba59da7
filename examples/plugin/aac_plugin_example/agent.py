"""``fixed_sac``: soft actor-critic with a fixed entropy temperature, as an agent of one's own.

Built from aac-jax's public pieces (its networks and SAC's losses) and nothing else of the
trainer's: the agent protocol of ``aac_jax.agents.base`` is ``build``, ``init``, ``act``,
``policy`` and ``update``, plus the class attributes ``Settings`` (static) and ``Hyper``
(traced: here the temperature itself, so runs of one program may differ in it). Its update
reports metrics under names of its own, which land in ``metrics.json`` as they are.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from aac_jax.agents import networks as nets
from aac_jax.agents.sac import losses


@dataclasses.dataclass(frozen=True)
class Settings:
    """Static settings (``--agent-set NAME=VALUE``)."""

    initial_log_std: float = 0.0
    """Initial log standard deviation of the actor; in [-20, 2]."""

    def problems(self) -> list[str]:
        ok = isinstance(self.initial_log_std, (int, float)) and -20.0 <= self.initial_log_std <= 2.0
        return [] if ok else [f"initial_log_std must be in [-20, 2], got {self.initial_log_std!r}"]


@struct.dataclass
class Hyper:
    """Traced hyperparameters (``--agent-hyper NAME=VALUE``)."""

    alpha: float = 0.05
    """The fixed entropy temperature; >= 0."""

    def problems(self) -> list[str]:
        value = self.alpha
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0
        return [] if ok else [f"alpha must be a finite number >= 0, got {value!r}"]


@struct.dataclass
class State:
    """Parameters, target critics and optimiser states."""

    actor_params: Any
    critic_params: Any
    target_critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any


@dataclasses.dataclass(frozen=True)
class FixedTemperatureSAC:
    """SAC whose temperature is a hyperparameter, not learnt."""

    networks: nets.Networks
    action_size: int
    critic_loss: str
    Settings = Settings
    Hyper = Hyper
    label = "FixedSAC"

    @classmethod
    def build(cls, settings: Settings, spec, action_size: int) -> "FixedTemperatureSAC":
        networks = nets.make_networks(
            spec.hidden_sizes, action_size, spec.activation, settings.initial_log_std, spec.dtype
        )
        return cls(networks, action_size, spec.critic_loss)

    def init(self, key, input_size: int, hp) -> State:
        start = nets.init_learner(self.networks, key, input_size, self.action_size, hp)
        return State(start.actor_params, start.critic_params, start.critic_params, start.actor_opt_state,
                     start.critic_opt_state)  # fmt: skip

    def act(self, state: State, x, key):
        return nets.sample_action(self.networks, state.actor_params, x, key)[0]

    def policy(self, actor_params):
        return lambda x: nets.deterministic_action(self.networks, actor_params, x)

    def update(self, state: State, batch, key, hp):
        k_critic, k_actor = jax.random.split(key)
        alpha = hp.agent.alpha
        (bellman, q), critic_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
            state.critic_params, state.target_critic_params, state.actor_params, alpha, batch.x, batch.action,
            batch.reward, batch.next_x, batch.terminated, k_critic, hp.gamma, self.networks, self.critic_loss,
        )  # fmt: skip
        updates, critic_opt_state = optax.adam(hp.q_lr).update(critic_grads, state.critic_opt_state)
        critic_params = optax.apply_updates(state.critic_params, updates)
        (policy_loss, log_prob), actor_grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
            state.actor_params, critic_params, alpha, batch.x, k_actor, self.networks
        )
        updates, actor_opt_state = optax.adam(hp.actor_lr).update(actor_grads, state.actor_opt_state)
        actor_params = optax.apply_updates(state.actor_params, updates)
        target = optax.incremental_update(critic_params, state.target_critic_params, hp.tau)
        new = State(actor_params, critic_params, target, actor_opt_state, critic_opt_state)
        return new, {"bellman_loss": bellman, "policy_loss": policy_loss, "q_mean": q, "log_prob": jnp.mean(log_prob)}
