"""The actor's and critics' extended observation ``s_e = [s, g_a, block]``.

``block`` is ``g_a - g_d`` (the plain error) or the adviser's synthetic error.
"""

from __future__ import annotations

import jax.numpy as jnp


def extended(observation, achieved_goal, error_block):
    """Concatenate ``[s, g_a, error_block]`` on the last axis."""
    return jnp.concatenate([observation, achieved_goal, error_block], axis=-1)


def input_size(env) -> int:
    return env.observation_size + 2 * env.goal_size
