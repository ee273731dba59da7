"""Soft actor-critic (Haarnoja et al. 2018) as an agent of the trainer: the paper's learner.

A tanh-Gaussian actor, twin critics with target copies, and a learned temperature.  One
update is one actor pass over ``[s'; s]``: its first half gives the critic target's
``a' ~ pi(s')`` and its second half the actor's loss, whose gradient flows back through
the same pass's VJP (fewer kernels than a pass per loss, the same maths:
tests/test_agents.py checks it against the update with a pass each).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from aac_jax.agents import flat
from aac_jax.agents import networks as nets
from aac_jax.agents.base import TEMPERATURE_BOUND, LearnBatch, NetworkSpec, value_bounds
from aac_jax.agents.sac import losses


@dataclasses.dataclass(frozen=True)
class Settings:
    """SAC's own static settings (``--agent-set NAME=VALUE``)."""

    initial_log_std: float = 0.0
    """Initial value of the actor's state-independent log standard deviation; in [-20, 2]."""
    flat_optimizer: bool = False
    """Adam and the target critics' Polyak average over one flat vector per network, not a pass
    per parameter leaf (the same arithmetic; fewer, fuller kernels: BENCHMARKS.md)."""

    def problems(self) -> list[str]:
        out = []
        if not (isinstance(self.initial_log_std, (int, float)) and -20.0 <= self.initial_log_std <= 2.0):
            out.append(f"initial_log_std must be in [-20, 2], got {self.initial_log_std!r}")
        if not isinstance(self.flat_optimizer, bool):
            out.append(f"flat_optimizer must be true or false, got {self.flat_optimizer!r}")
        return out


@struct.dataclass
class Hyper:
    """SAC's own traced hyperparameters (``--agent-hyper NAME=VALUE``): runs of one compiled
    program may differ in them; the trainer passes them as ``hp.agent``."""

    alpha_lr: float = 3e-4
    """Adam learning rate of the entropy temperature; > 0."""
    initial_alpha: float = 0.2
    """Initial entropy temperature (a raw parameter, as in the authors' code, not its log); >= 0."""

    def problems(self) -> list[str]:
        def finite(v):
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        out = []
        if not (finite(self.alpha_lr) and self.alpha_lr > 0):
            out.append(f"alpha_lr must be a finite number > 0, got {self.alpha_lr!r}")
        if not (finite(self.initial_alpha) and self.initial_alpha >= 0):
            out.append(f"initial_alpha must be a finite number >= 0, got {self.initial_alpha!r}")
        return out


@struct.dataclass
class SACState:
    """Parameters and optimiser states of the SAC learner."""

    actor_params: Any
    critic_params: Any
    target_critic_params: Any
    alpha: jax.Array
    actor_opt_state: Any
    critic_opt_state: Any
    alpha_opt_state: Any


def target_entropy(action_size: int) -> float:
    """SAC's target entropy: minus the action dimension."""
    return -float(action_size)


@dataclasses.dataclass(frozen=True)
class SAC:
    """The SAC agent of one program (see :mod:`aac_jax.agents.base` for the protocol)."""

    networks: nets.Networks
    action_size: int
    critic_loss: str
    flat: bool = False
    name: str = "sac"
    Settings = Settings
    Hyper = Hyper

    @classmethod
    def build(cls, settings: Settings, spec: NetworkSpec, action_size: int) -> "SAC":
        networks = nets.make_networks(
            spec.hidden_sizes, action_size, spec.activation, settings.initial_log_std, spec.dtype
        )
        return cls(networks, action_size, spec.critic_loss, settings.flat_optimizer)

    def init(self, key, input_size: int, hp) -> SACState:
        start = nets.init_learner(self.networks, key, input_size, self.action_size, hp, self.flat)
        alpha = jnp.asarray(hp.agent.initial_alpha, jnp.float32)
        return SACState(**start._asdict(), target_critic_params=start.critic_params, alpha=alpha,
                        alpha_opt_state=optax.adam(hp.agent.alpha_lr).init(alpha))  # fmt: skip

    def act(self, state: SACState, x, key):
        action, _ = nets.sample_action(self.networks, state.actor_params, x, key)
        return action

    def policy(self, actor_params):
        return lambda x: nets.deterministic_action(self.networks, actor_params, x)

    def divergence_bounds(self, value_scale) -> dict:
        """What marks a run diverged before it is NaN: the actor-critic's value bounds, and the temperature's."""
        return {**value_bounds(value_scale, self.critic_loss), "alpha": TEMPERATURE_BOUND}

    def report(self, state: SACState, means: dict) -> dict:
        """A chunk's metrics: the update means, with the entropy temperature at the chunk's end."""
        return {**{k: means[k] for k in ("critic_loss", "actor_loss", "q_value")}, "alpha": state.alpha,
                "entropy": means["entropy"]}  # fmt: skip

    def update(self, sac: SACState, batch: LearnBatch, key, hp) -> tuple[SACState, dict]:
        networks, x, next_x = self.networks, batch.x, batch.next_x
        k_critic, k_actor = jax.random.split(key)
        batch_size = x.shape[0]
        policy, actor_vjp = jax.vjp(lambda p: networks.actor.apply(p, jnp.concatenate([next_x, x])), sac.actor_params)
        next_action, next_log_prob = nets.squash(policy[0][:batch_size], policy[1][:batch_size], k_critic)
        target = losses.bellman_target(
            sac.target_critic_params,
            sac.alpha,
            next_x,
            next_action,
            next_log_prob,
            batch.reward,
            batch.terminated,
            hp.gamma,
            networks,
        )
        (critic_loss, q_value), critic_grads = jax.value_and_grad(losses.critic_regression, has_aux=True)(
            sac.critic_params, x, batch.action, target, networks, self.critic_loss
        )
        critic_adam = flat.adam(hp.q_lr, self.flat)
        updates, critic_opt_state = critic_adam.update(critic_grads, sac.critic_opt_state, sac.critic_params)
        critic_params = optax.apply_updates(sac.critic_params, updates)

        own = jax.tree.map(lambda p: p[batch_size:], policy)
        (actor_loss, log_prob), policy_grads = jax.value_and_grad(losses.actor_objective, has_aux=True)(
            own, critic_params, sac.alpha, x, k_actor, networks
        )
        padded = jax.tree.map(lambda g: jnp.concatenate([jnp.zeros_like(g), g]), policy_grads)
        (actor_grads,) = actor_vjp(padded)
        actor_adam = flat.adam(hp.actor_lr, self.flat)
        updates, actor_opt_state = actor_adam.update(actor_grads, sac.actor_opt_state, sac.actor_params)
        actor_params = optax.apply_updates(sac.actor_params, updates)

        alpha_grad = jax.grad(losses.alpha_loss)(sac.alpha, log_prob, target_entropy(self.action_size))
        updates, alpha_opt_state = optax.adam(hp.agent.alpha_lr).update(alpha_grad, sac.alpha_opt_state, sac.alpha)
        alpha = optax.apply_updates(sac.alpha, updates)

        target = flat.polyak(critic_params, sac.target_critic_params, hp.tau, self.flat)
        new = SACState(actor_params, critic_params, target, alpha, actor_opt_state, critic_opt_state, alpha_opt_state)
        return new, {"critic_loss": critic_loss, "actor_loss": actor_loss, "q_value": q_value,
                     "entropy": -jnp.mean(log_prob)}  # fmt: skip
