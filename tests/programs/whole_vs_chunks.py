"""init + run_chunk + finish (the CLI path) compute what the one-program train(key) computes.

A program of the test suite, run in a fresh interpreter with a deadline
(tests/helpers.py: run_script, which puts tests/ on its PYTHONPATH); it is an entry point,
so it configures XLA:CPU itself.
"""

import jax
import numpy as np
from helpers import tiny_config

from aac_jax import make_train
from aac_jax.core.train import align_chunks
from aac_jax.xla import cpu_backend

cpu_backend.configure()  # before any JAX work: this program is an entry point

config = tiny_config(total_steps=600, eval_horizon=50)
program = make_train(config)
key = jax.random.PRNGKey(3)
sac, metrics = jax.jit(program.train)(key)
state = jax.jit(program.init)(key)
chunk = jax.jit(program.run_chunk)
rows = []
for c in range(program.num_chunks):
    state, m = chunk(state, c)
    rows.append(m)
rows = align_chunks(rows, jax.jit(program.finish)(state))
for c, m in enumerate(rows):
    np.testing.assert_allclose(
        np.asarray(m.eval.steady_state_error), np.asarray(metrics.eval.steady_state_error[c]), rtol=1e-4, atol=1e-5
    )
for a, b in zip(jax.tree.leaves(state.agent.actor_params), jax.tree.leaves(sac.actor_params)):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
print("equal")
