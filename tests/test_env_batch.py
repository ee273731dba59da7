"""Every env under jit and vmap: 1,024 envs of random steps, stable shapes, no NaN.

1,000 control steps for the mass-spring-damper and the arm; 100 for the quadcopter,
whose control step is 50 physics steps (so 5,000 physics steps), to keep CI short.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.advising import adviser


@pytest.mark.parametrize("name", envs.names())
def test_1024_envs_1000_random_steps(name):
    env = envs.make(name)
    pid = adviser.PID(1.3, 0.1, 0.1)
    n, steps = 1024, (100 if name == "quadcopter" else 1000)

    def run(key):
        k_reset, k_steps = jax.random.split(key)
        state = jax.vmap(lambda k: env.reset(k, pid))(jax.random.split(k_reset, n))

        def body(s, k):
            k_act, k_auto = jax.random.split(k)
            action = jax.random.uniform(k_act, (n, env.action_size), minval=-1, maxval=1)
            nxt = jax.vmap(lambda st, a: env.step(st, a, pid))(s, action)
            nxt_reset = jax.vmap(lambda st, kk: env.auto_reset(st, kk, pid))(nxt, jax.random.split(k_auto, n))
            bad = jnp.logical_not(jnp.all(jnp.isfinite(nxt.obs.observation))) | jnp.logical_not(
                jnp.all(jnp.isfinite(nxt.reward))
            )
            return nxt_reset, (bad, jnp.sum(nxt.done))

        return jax.lax.scan(body, state, jax.random.split(k_steps, steps))

    before = jax.eval_shape(run, jax.random.PRNGKey(0))
    final, (bad, dones) = jax.jit(run)(jax.random.PRNGKey(0))
    assert not np.any(np.asarray(bad))
    assert final.obs.observation.shape == (n, env.observation_size)
    assert final.obs.desired_goal.shape == (n, env.goal_size)
    assert jax.tree.structure(final) == jax.tree.structure(before[0])
    for a, b in zip(jax.tree.leaves(final), jax.tree.leaves(before[0])):
        assert a.shape == b.shape and a.dtype == b.dtype
    assert int(np.sum(dones)) > 0  # episodes ended and auto-reset inside the scan
