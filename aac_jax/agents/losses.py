"""The critic regression every agent shares."""

from __future__ import annotations

import jax.numpy as jnp
import optax

from aac_jax.agents import networks as nets


def regression(pred, target, kind: str):
    """Huber (= PyTorch's smooth L1 with beta 1, the authors' choice) or squared error."""
    if kind == "huber":
        return optax.huber_loss(pred, target, delta=1.0)
    return jnp.square(pred - target)


def critic_regression(critic_params, x, action, target, networks: nets.Networks, kind: str = "huber", weights=None):
    """The batch mean of the loss summed over both critics (each weighted by ``weights``, default 1),
    and the mean Q."""
    q = nets.twin_q(networks, critic_params, x, action)
    per_critic = jnp.mean(regression(q, target[None], kind), axis=-1)
    loss = jnp.sum(per_critic if weights is None else weights * per_critic)
    return loss, jnp.mean(q)
