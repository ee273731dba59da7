"""The agents' networks, in Flax: SAC's Gaussian actor, TD3's deterministic one, twin critics.

Two hidden layers plus the output layer, width 128, SELU by default, orthogonal
weights and zero biases (the authors' code).  SAC's actor is a tanh-squashed
Gaussian with a state-independent trainable log-std; TD3's is ``tanh(MLP(x))``.
The twin critics are one critic module with its parameters stacked on a leading
axis of 2 and applied with ``jax.vmap``, so both run as one fused computation.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from aac_jax.xla.batching import map_under_vmap

ACTIVATION_FNS = {"selu": nn.selu, "silu": nn.silu, "relu": nn.relu, "elu": nn.elu, "tanh": nn.tanh}
LOG_STD_BOUNDS = (-20.0, 2.0)
LOG_PROB_EPS = 1e-3
"""The authors' correction term: log(1 - a^2 + 1e-3)."""


class MLP(nn.Module):
    hidden_sizes: Sequence[int]
    out_size: int
    activation: str = "selu"
    dtype: Any = None
    """Computation dtype of the layers (None: float32); parameters and the output stay float32."""

    @nn.compact
    def __call__(self, x):
        act = ACTIVATION_FNS[self.activation]
        init = dict(kernel_init=nn.initializers.orthogonal(), bias_init=nn.initializers.zeros, dtype=self.dtype)
        for width in self.hidden_sizes:
            x = act(nn.Dense(width, **init)(x))
        return nn.Dense(self.out_size, **init)(x).astype(jnp.float32)


class _PolicyHead(nn.Module):
    """What both actors are built of: an :class:`MLP` from the input to ``action_size`` outputs."""

    hidden_sizes: Sequence[int]
    action_size: int
    activation: str = "selu"
    dtype: Any = None


class Actor(_PolicyHead):
    """Gaussian policy head: returns (mean, log_std) of the pre-tanh action."""

    initial_log_std: float = 0.0

    @nn.compact
    def __call__(self, x):
        mean = MLP(self.hidden_sizes, self.action_size, self.activation, self.dtype)(x)
        log_std = self.param("log_std", nn.initializers.constant(self.initial_log_std), (self.action_size,))
        log_std = jnp.clip(log_std, *LOG_STD_BOUNDS)
        return mean, jnp.broadcast_to(log_std, mean.shape)


class DeterministicActor(_PolicyHead):
    """TD3's policy: ``tanh(MLP(x))``, an action in [-1, 1]."""

    @nn.compact
    def __call__(self, x):
        return jnp.tanh(MLP(self.hidden_sizes, self.action_size, self.activation, self.dtype)(x))


class Critic(nn.Module):
    """Q(x, a) -> scalar."""

    hidden_sizes: Sequence[int]
    activation: str = "selu"
    dtype: Any = None

    @nn.compact
    def __call__(self, x, action):
        return MLP(self.hidden_sizes, 1, self.activation, self.dtype)(jnp.concatenate([x, action], axis=-1))[..., 0]


class Networks(NamedTuple):
    actor: nn.Module
    """SAC's :class:`Actor` or TD3's :class:`DeterministicActor`."""
    critic: Critic


def make_networks(hidden_sizes, action_size: int, activation: str, initial_log_std: float, dtype=None) -> Networks:
    """SAC's networks.  ``dtype``: the layers' computation dtype (None = float32; jnp.bfloat16 for bf16 matmuls)."""
    hidden = tuple(hidden_sizes)
    return Networks(
        Actor(hidden, action_size, activation, dtype, initial_log_std=initial_log_std),
        Critic(hidden, activation, dtype),
    )


def make_deterministic_networks(hidden_sizes, action_size: int, activation: str, dtype=None) -> Networks:
    """TD3's networks: a deterministic actor and the same twin critics."""
    hidden = tuple(hidden_sizes)
    return Networks(DeterministicActor(hidden, action_size, activation, dtype), Critic(hidden, activation, dtype))


def init_params(networks: Networks, key, input_size: int, action_size: int):
    """``(actor_params, twin_critic_params)``; the critics' leaves have a leading axis of 2."""
    x = jnp.zeros((1, input_size), jnp.float32)
    a = jnp.zeros((1, action_size), jnp.float32)

    @map_under_vmap  # loops over a batch of runs: batched draws compile slowly on XLA:CPU
    def draw(key):
        k_actor, k_critic = jax.random.split(key)
        critic_params = jax.lax.map(lambda k: networks.critic.init(k, x, a), jax.random.split(k_critic, 2))
        return networks.actor.init(k_actor, x), critic_params

    return draw(key)


class Learner(NamedTuple):
    """A fresh actor and twin critics, each with its Adam state: what every agent starts from."""

    actor_params: Any
    critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any


def init_learner(networks: Networks, key, input_size: int, action_size: int, hp, flat: bool = False) -> Learner:
    """:func:`init_params`, with Adam states at ``hp.actor_lr`` and ``hp.q_lr`` (one flat vector
    per network where ``flat``: :mod:`aac_jax.agents.flat`)."""
    from aac_jax.agents import flat as flat_lib

    actor_params, critic_params = init_params(networks, key, input_size, action_size)
    return Learner(
        actor_params,
        critic_params,
        flat_lib.adam(hp.actor_lr, flat).init(actor_params),
        flat_lib.adam(hp.q_lr, flat).init(critic_params),
    )


def twin_q(networks: Networks, critic_params, x, action):
    """Both critics' values, shape (2,) + batch."""
    return jax.vmap(networks.critic.apply, in_axes=(0, None, None))(critic_params, x, action)


def squash(mean, log_std, key):
    """A reparameterised tanh-Gaussian sample of the actor's ``(mean, log_std)`` and its log-probability."""
    std = jnp.exp(log_std)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    pre_tanh = mean + std * noise
    action = jnp.tanh(pre_tanh)
    gaussian_log_prob = -0.5 * jnp.square(noise) - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_prob = jnp.sum(gaussian_log_prob - jnp.log(1.0 - jnp.square(action) + LOG_PROB_EPS), axis=-1)
    return action, log_prob


def sample_action(networks: Networks, actor_params, x, key):
    """A reparameterised tanh-Gaussian sample and its log-probability."""
    mean, log_std = networks.actor.apply(actor_params, x)
    return squash(mean, log_std, key)


def deterministic_action(networks: Networks, actor_params, x):
    """SAC's policy mode, tanh(mean): what it is evaluated and deployed with."""
    mean, _ = networks.actor.apply(actor_params, x)
    return jnp.tanh(mean)
