"""Batching that compiles faster on XLA:CPU: a function whose ``vmap`` is a loop.

Batched threefry (``jax_threefry_partitionable``, JAX's default) compiles several times slower
on XLA:CPU than the same draws for one key: SAC's parameter init for a batch of runs took 14 s
to compile against 4.5 s for one run.  An init runs once per run, so looping over the batch
costs nothing that matters, and the draws are the same to the bit (a key's random numbers do
not depend on how it is batched; tests/test_train_init.py).
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp


def map_under_vmap(fn: Callable) -> Callable:
    """``fn``, whose batching rule is a ``lax.map`` over the batch instead of a vmap.

    Arguments that are not batched are broadcast to the batch; every output is batched.  Meant for
    functions of a key, such as network initialisers, whose outputs all depend on the key.
    """
    mapped = jax.custom_batching.custom_vmap(fn)

    @mapped.def_vmap
    def _rule(axis_size, in_batched, *args):
        def spread(x, batched):
            return x if batched else jnp.broadcast_to(x, (axis_size, *jnp.shape(x)))

        args = jax.tree.map(spread, args, tuple(in_batched))
        out = jax.lax.map(lambda one: mapped(*one), args)
        return out, jax.tree.map(lambda _: True, out)

    return mapped
