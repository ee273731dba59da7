"""Adam and the Polyak average over one flat vector per network instead of one pass per leaf.

An actor of three dense layers has eight leaves and the twin critics eight more; optax's
Adam and :func:`optax.incremental_update` map over the leaves, which XLA may compile into a
kernel per leaf (or per group of leaves) with each pass reading its own small buffers.  On a
vector, each is one elementwise pass.  The maths is the same elementwise arithmetic on the
same values (tests/test_agents.py checks the trained runs agree); what differs is the
optimiser state's layout (the moments are one vector per network), so a checkpoint of a
learner with one layout does not restore into the other.
"""

from __future__ import annotations

import optax
from jax.flatten_util import ravel_pytree


def adam(learning_rate, flat: bool) -> optax.GradientTransformation:
    """Adam at ``learning_rate``, on the raveled parameters where ``flat``."""
    inner = optax.adam(learning_rate)
    return optax.flatten(inner) if flat else inner


def polyak(new, old, tau, flat: bool):
    """``tau * new + (1 - tau) * old`` (the target copies' average), in one pass over a raveled
    vector where ``flat``."""
    if not flat:
        return optax.incremental_update(new, old, tau)
    new_vector, unravel = ravel_pytree(new)
    old_vector, _ = ravel_pytree(old)
    return unravel(optax.incremental_update(new_vector, old_vector, tau))
