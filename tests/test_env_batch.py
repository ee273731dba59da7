"""Every env under jit and vmap: 1,024 envs of random steps, stable shapes, no NaN.

1,000 control steps for the mass-spring-damper and the arm; 100 for the quadcopter,
whose control step is 50 physics steps (so 5,000 physics steps), to keep CI short.
"""

import jax
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.advising import adviser
from aac_jax.core.presets import random_batch_rollout

# the MJX Fetch envs have their own tests (test_fetch.py; test_fetch_validation.py under make test-fetch)
CLOSED_FORM_ENVS = [name for name in envs.names() if not name.startswith("fetch_")]


@pytest.mark.parametrize("name", CLOSED_FORM_ENVS)
def test_1024_envs_1000_random_steps(name):
    env = envs.make(name)
    pid = adviser.PID(1.3, 0.1, 0.1)
    n, steps = 1024, (100 if name == "quadcopter" else 1000)

    run = random_batch_rollout(env, pid, n, steps)
    before = jax.eval_shape(run, jax.random.PRNGKey(0))
    final, (finite, dones) = jax.jit(run)(jax.random.PRNGKey(0))
    assert np.all(np.asarray(finite))
    assert final.obs.observation.shape == (n, env.observation_size)
    assert final.obs.desired_goal.shape == (n, env.goal_size)
    assert jax.tree.structure(final) == jax.tree.structure(before[0])
    for a, b in zip(jax.tree.leaves(final), jax.tree.leaves(before[0])):
        assert a.shape == b.shape and a.dtype == b.dtype
    assert int(np.sum(dones)) > 0  # episodes ended and auto-reset inside the scan
