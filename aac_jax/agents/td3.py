"""TD3 (Fujimoto et al. 2018) as an agent of the trainer, with DDPG as its special case.

A deterministic actor ``tanh(MLP(x))`` with a target copy, twin critics with target copies:

* **clipped double Q**: the target is ``r + gamma (1 - terminated) min_i Q'_i(s', a')``;
* **target policy smoothing**: ``a' = clip(pi'(s') + clip(N(0, target_noise), -c, c), -1, 1)``;
* **delayed updates**: the critics learn every update, the actor and every target copy
  every ``policy_delay`` updates (the first update included).

The actor maximises ``Q_1(s, pi(s))`` under the critics just updated.  Exploration adds
``N(0, exploration_noise)`` to the actor's action, clipped to [-1, 1].

DDPG with target networks is ``twin_critics=false, target_noise=0, policy_delay=1``: one
critic learns and gives the target (the second is neither trained nor read).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from aac_jax.agents import losses
from aac_jax.agents import networks as nets
from aac_jax.agents.base import LearnBatch, NetworkSpec, value_bounds


@dataclasses.dataclass(frozen=True)
class Settings:
    """TD3's own static settings (``--agent-set NAME=VALUE``); the defaults are the paper's."""

    exploration_noise: float = 0.1
    """Standard deviation of the Gaussian noise added to the behaviour action (actions lie in [-1, 1]); >= 0."""
    target_noise: float = 0.2
    """Standard deviation of the target policy smoothing noise; >= 0 (0: no smoothing)."""
    target_noise_clip: float = 0.5
    """The smoothing noise is clipped to [-c, c]; >= 0."""
    policy_delay: int = 2
    """Critic updates per actor and target update; >= 1 (1: no delay)."""
    twin_critics: bool = True
    """Clipped double Q over two critics; false: one critic (DDPG)."""

    def problems(self) -> list[str]:
        out = []
        for name in ("exploration_noise", "target_noise", "target_noise_clip"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < float("inf")):
                out.append(f"{name} must be a finite number >= 0, got {value!r}")
        delay = self.policy_delay
        if not (isinstance(delay, int) and not isinstance(delay, bool) and delay >= 1):
            out.append(f"policy_delay must be an integer >= 1, got {delay!r}")
        if not isinstance(self.twin_critics, bool):
            out.append(f"twin_critics must be true or false, got {self.twin_critics!r}")
        return out


@struct.dataclass
class TD3State:
    """Parameters, target copies, optimiser states and the update counter of the TD3 learner."""

    actor_params: Any
    target_actor_params: Any
    critic_params: Any
    target_critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    updates: jax.Array
    """Updates done so far (the delay counts these)."""


@dataclasses.dataclass(frozen=True)
class TD3:
    """The TD3 agent of one program (see :mod:`aac_jax.agents.base` for the protocol)."""

    networks: nets.Networks
    action_size: int
    critic_loss: str
    settings: Settings
    name: str = "td3"
    Settings = Settings

    @classmethod
    def build(cls, settings: Settings, spec: NetworkSpec, action_size: int) -> "TD3":
        networks = nets.make_deterministic_networks(spec.hidden_sizes, action_size, spec.activation, spec.dtype)
        return cls(networks, action_size, spec.critic_loss, settings)

    def init(self, key, input_size: int, hp) -> TD3State:
        start = nets.init_learner(self.networks, key, input_size, self.action_size, hp)
        return TD3State(**start._asdict(), target_actor_params=start.actor_params,
                        target_critic_params=start.critic_params, updates=jnp.zeros((), jnp.int32))  # fmt: skip

    def act(self, state: TD3State, x, key):
        action = self.networks.actor.apply(state.actor_params, x)
        noise = self.settings.exploration_noise * jax.random.normal(key, action.shape, action.dtype)
        return jnp.clip(action + noise, -1.0, 1.0)

    def policy(self, actor_params):
        return lambda x: self.networks.actor.apply(actor_params, x)

    def divergence_bounds(self, value_scale) -> dict:
        """What marks a run diverged before it is NaN: the actor-critic's value bounds."""
        return value_bounds(value_scale, self.critic_loss)

    def _critic_weights(self):
        return None if self.settings.twin_critics else jnp.array([1.0, 0.0], jnp.float32)

    def _q(self, critic_params, x, action):
        """The value the target and the actor use: the twin minimum, or the first critic alone."""
        q = nets.twin_q(self.networks, critic_params, x, action)
        return jnp.min(q, axis=0) if self.settings.twin_critics else q[0]

    def update(self, td3: TD3State, batch: LearnBatch, key, hp) -> tuple[TD3State, dict]:
        s, actor = self.settings, self.networks.actor
        noise = s.target_noise * jax.random.normal(key, batch.action.shape, batch.action.dtype)
        noise = jnp.clip(noise, -s.target_noise_clip, s.target_noise_clip)
        next_action = jnp.clip(actor.apply(td3.target_actor_params, batch.next_x) + noise, -1.0, 1.0)
        next_q = self._q(td3.target_critic_params, batch.next_x, next_action)
        target = batch.reward + hp.gamma * (1.0 - batch.terminated.astype(jnp.float32)) * next_q
        target = jax.lax.stop_gradient(target)
        (critic_loss, q_value), critic_grads = jax.value_and_grad(losses.critic_regression, has_aux=True)(
            td3.critic_params, batch.x, batch.action, target, self.networks, self.critic_loss, self._critic_weights()
        )
        updates, critic_opt_state = optax.adam(hp.q_lr).update(critic_grads, td3.critic_opt_state, td3.critic_params)
        critic_params = optax.apply_updates(td3.critic_params, updates)

        def actor_objective(params):
            q = nets.twin_q(self.networks, critic_params, batch.x, actor.apply(params, batch.x))[0]
            return -jnp.mean(q)

        actor_loss, actor_grads = jax.value_and_grad(actor_objective)(td3.actor_params)

        def delayed(_):
            updates, opt_state = optax.adam(hp.actor_lr).update(actor_grads, td3.actor_opt_state, td3.actor_params)
            actor_params = optax.apply_updates(td3.actor_params, updates)
            return (
                actor_params,
                opt_state,
                optax.incremental_update(actor_params, td3.target_actor_params, hp.tau),
                optax.incremental_update(critic_params, td3.target_critic_params, hp.tau),
            )

        def wait(_):
            return td3.actor_params, td3.actor_opt_state, td3.target_actor_params, td3.target_critic_params

        now = td3.updates % s.policy_delay == 0
        actor_params, actor_opt_state, target_actor, target_critic = jax.lax.cond(now, delayed, wait, None)
        new = TD3State(
            actor_params=actor_params,
            target_actor_params=target_actor,
            critic_params=critic_params,
            target_critic_params=target_critic,
            actor_opt_state=actor_opt_state,
            critic_opt_state=critic_opt_state,
            updates=td3.updates + 1,
        )
        return new, {"critic_loss": critic_loss, "actor_loss": actor_loss, "q_value": q_value}
