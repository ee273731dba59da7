"""SMALL_CONFIG trained on seeds 7, 8, 9 as the CLI runs it; pickles (agent state, metrics, traces) to argv[1].

A program of the test suite, run in a fresh interpreter with a deadline
(tests/helpers.py: run_script, which puts tests/ on its PYTHONPATH); it is an entry point,
so it configures XLA:CPU itself.
"""

import pickle
import sys

import jax
import jax.numpy as jnp
from helpers import SMALL_CONFIG, TracedProgram

from aac_jax.xla import cpu_backend

cpu_backend.configure()  # before any JAX work: this program is an entry point

program = TracedProgram(SMALL_CONFIG)
keys = jnp.stack([jax.random.PRNGKey(7), jax.random.PRNGKey(8), jax.random.PRNGKey(9)])
sac, metrics = program.train(keys)
with open(sys.argv[1], "wb") as f:
    pickle.dump((jax.device_get(sac), jax.device_get(metrics), program.traces), f)
print("trained")
