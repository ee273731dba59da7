"""The carried state of a training run and its chunk record (aac_jax/core/run_state.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.core import run_state, train


def test_zero_stats_take_the_agent_metrics_shapes_from_abstract_values():
    metrics = {"critic_loss": jax.ShapeDtypeStruct((), jnp.float32), "q": jax.ShapeDtypeStruct((2,), jnp.float32)}
    stats = run_state.zero_stats(metrics)
    assert stats.agent["q"].shape == (2,) and float(jnp.sum(stats.agent["q"])) == 0.0
    assert stats.physics_overflow.dtype == jnp.int32 and float(stats.episodes) == 0.0


def test_the_run_state_is_a_pytree_that_train_re_exports():
    """make_train's init gives a RunnerState that jax maps leaf by leaf and rebuilds as one."""
    from helpers import tiny_config

    assert train.RunnerState is run_state.RunnerState and train.ChunkMetrics is run_state.ChunkMetrics
    state = jax.eval_shape(train.make_train(tiny_config()).init, jax.random.PRNGKey(0))
    assert isinstance(state, run_state.RunnerState)
    leaves, tree = jax.tree.flatten(state)
    rebuilt = jax.tree.unflatten(tree, [np.zeros(x.shape, x.dtype) for x in leaves])
    assert isinstance(rebuilt, run_state.RunnerState) and isinstance(rebuilt.stats, run_state.TrainStats)
    assert rebuilt.buffer.__class__ is state.buffer.__class__ and len(leaves) > 10
