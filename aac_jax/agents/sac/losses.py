"""SAC losses with explicit parameters (Haarnoja et al. 2018, "SAC: algorithms and applications").

Each takes the parameters it differentiates as its first argument.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aac_jax.agents import networks as nets
from aac_jax.agents.losses import critic_regression, regression  # noqa: F401  (SAC's critic loss; re-exported)


def bellman_target(
    target_critic_params, alpha, next_x, next_action, next_log_prob, reward, terminated, gamma, networks: nets.Networks
):
    """``y = r + gamma (1 - terminated) (min_i Q'_i(s', a') - alpha log pi(a'|s'))``, without gradient.

    Truncation is not a terminal: only ``terminated`` stops the bootstrap.
    """
    next_q = jnp.min(nets.twin_q(networks, target_critic_params, next_x, next_action), axis=0)
    target = reward + gamma * (1.0 - terminated.astype(jnp.float32)) * (next_q - alpha * next_log_prob)
    return jax.lax.stop_gradient(target)


def critic_loss(
    critic_params,
    target_critic_params,
    actor_params,
    alpha,
    x,
    action,
    reward,
    next_x,
    terminated,
    key,
    gamma,
    networks: nets.Networks,
    kind: str = "huber",
):
    """Soft Bellman residual, eq. (5)-(6) with the twin-critic minimum, ``a' ~ pi(s')``
    (:func:`bellman_target`, :func:`critic_regression`)."""
    next_action, next_log_prob = nets.sample_action(networks, actor_params, next_x, key)
    target = bellman_target(
        target_critic_params, alpha, next_x, next_action, next_log_prob, reward, terminated, gamma, networks
    )
    return critic_regression(critic_params, x, action, target, networks, kind)


def actor_objective(policy, critic_params, alpha, x, key, networks: nets.Networks):
    """Policy objective, eq. (7)/(9): ``E[alpha log pi(a|s) - min_i Q_i(s, a)]``, ``a ~ pi(s)`` reparameterised,
    as a function of the actor's output ``policy = (mean, log_std)`` at ``x``.

    Returns the loss and the per-sample log-probabilities (for the temperature loss).
    """
    action, log_prob = nets.squash(*policy, key)
    q = jnp.min(nets.twin_q(networks, critic_params, x, action), axis=0)
    return jnp.mean(alpha * log_prob - q), log_prob


def actor_loss(actor_params, critic_params, alpha, x, key, networks: nets.Networks):
    """:func:`actor_objective` of the actor's parameters."""
    return actor_objective(networks.actor.apply(actor_params, x), critic_params, alpha, x, key, networks)


def alpha_loss(alpha, log_prob, target_entropy):
    """Temperature objective, eq. (18): ``E[-alpha (log pi(a|s) + H_target)]`` on a raw alpha."""
    return -jnp.mean(alpha * jax.lax.stop_gradient(log_prob + target_entropy))
