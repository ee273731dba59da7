"""What the Python API's first training call leaves (JSON): intra-op workers, XLA_FLAGS, warnings.

Run in a fresh interpreter as a user's script would be: it does not call cpu_backend.configure().
``first``: make_train is the first JAX work; ``late``: JAX ran before it (the backend unconfigured).
"""

import json
import os
import sys
import warnings

import jax
import jax.numpy as jnp

import aac_jax
from aac_jax.xla import cpu_backend

mode = sys.argv[1]
if mode == "late":
    jax.block_until_ready(jnp.ones(3) * 2)  # starts JAX's backend the default way
config = aac_jax.TrainConfig(total_steps=200, eval_interval=100, eval_horizon=50, steady_state_window=10)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("default")
    aac_jax.make_train(config)
    aac_jax.make_train(config)  # a second call: still at most one warning from this place
jax.block_until_ready(jax.jit(lambda x: x @ x)(jnp.ones((64, 64))))
print(
    json.dumps(
        {
            "workers": cpu_backend.intra_op_workers(),
            "flags": os.environ.get("XLA_FLAGS", ""),
            "warnings": [str(w.message) for w in caught],
        }
    )
)
