"""A plug-in agent checked against the trainer's contract (:mod:`aac_jax.agents.base`) before
anything compiles, so that a broken one is refused in one line naming it, not deep in JAX.

Every check traces the agent's functions abstractly (``jax.eval_shape``: nothing runs, no memory):

* ``act`` and ``policy(actor_params)`` return one action of the env's size;
* ``update`` returns a state of the very structure, shapes and dtypes it was given (the trainer
  carries it through a loop), and metrics that are scalars.

The shipped agents are tested by the suite instead (:func:`aac_jax.core.train.make_train` checks
only agents from elsewhere).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aac_jax.agents.base import LearnBatch
from aac_jax.errors import BadInput


def _shapes(tree) -> list:
    return [(tuple(x.shape), jnp.dtype(x.dtype).name) for x in jax.tree.leaves(tree)]


def check(agent, name: str, input_size: int, action_size: int, batch_size: int, hp) -> None:
    """Refuse ``agent`` (registered as ``name``) where it breaks the contract, in one line."""
    key = jax.random.PRNGKey(0)

    def refuse(what: str, err: Exception | None = None):
        cause = f" ({type(err).__name__}: {str(err).splitlines()[0][:160]})" if err is not None else ""
        raise BadInput(f"agent {name!r} ({type(agent).__module__}): {what}{cause}") from None

    try:
        state = jax.eval_shape(lambda k: agent.init(k, input_size, hp), key)
    except Exception as err:  # an agent's own bug: named, in one line
        refuse("its init(key, input_size, hp) fails", err)
    x = jax.ShapeDtypeStruct((input_size,), jnp.float32)
    want = (action_size,)
    try:
        action = jax.eval_shape(lambda s, xx, k: agent.act(s, xx, k), state, x, key)
    except Exception as err:
        refuse("its act(state, x, key) fails", err)
    if not hasattr(action, "shape") or tuple(action.shape) != want:
        refuse(f"act returns {_describe(action)}, but the env's action is one array of shape {want}")
    if not hasattr(state, "actor_params"):
        refuse("its state has no actor_params field (what evaluation and checkpoints read)")
    try:
        evaluated = jax.eval_shape(lambda s, xx: agent.policy(s.actor_params)(xx), state, x)
    except Exception as err:
        refuse("its policy(actor_params)(x) fails", err)
    if not hasattr(evaluated, "shape") or tuple(evaluated.shape) != want:
        refuse(f"policy(actor_params) returns {_describe(evaluated)}, but the env's action has shape {want}")
    f32 = lambda *shape: jax.ShapeDtypeStruct(shape, jnp.float32)  # noqa: E731
    batch = LearnBatch(
        x=f32(batch_size, input_size),
        action=f32(batch_size, action_size),
        reward=f32(batch_size),
        next_x=f32(batch_size, input_size),
        terminated=jax.ShapeDtypeStruct((batch_size,), jnp.bool_),
    )
    try:
        new_state, metrics = jax.eval_shape(lambda s, b, k: agent.update(s, b, k, hp), state, batch, key)
    except Exception as err:
        refuse("its update(state, batch, key, hp) fails or does not return (state, metrics)", err)
    if jax.tree.structure(new_state) != jax.tree.structure(state) or _shapes(new_state) != _shapes(state):
        refuse(
            "update returns a state of another structure, shape or dtype than the one it was given; the trainer "
            "carries the state through a loop, so it must keep its form"
        )
    if not hasattr(metrics, "items"):
        refuse(f"update's metrics must be a mapping of names to scalars, got {type(metrics).__name__}")
    vectors = [f"{k} {tuple(v.shape)}" for k, v in metrics.items() if tuple(getattr(v, "shape", ())) != ()]
    if vectors:
        refuse(f"update's metrics must be scalars (the trainer averages them over updates), got {', '.join(vectors)}")


def _describe(value) -> str:
    if hasattr(value, "shape"):
        return f"shape {tuple(value.shape)}"
    return f"a {type(value).__name__}"
