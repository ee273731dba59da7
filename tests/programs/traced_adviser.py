"""A training adviser and a learning rate are traced settings: two runs of one program differ.

A program of the test suite, run in a fresh interpreter with a deadline
(tests/helpers.py: run_script, which puts tests/ on its PYTHONPATH); it is an entry point,
so it configures XLA:CPU itself.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from helpers import tiny_config

from aac_jax import make_train, stack_hparams, traced_hparams
from aac_jax.xla import cpu_backend

cpu_backend.configure()  # before any JAX work: this program is an entry point

config = tiny_config()
program = make_train(config)
plain = traced_hparams(config)
advised = traced_hparams(config, dataclasses.replace(config.hyper, train_adviser=(1.3, 0.01, 0.01, 0.1), q_lr=1e-3))
key = jax.random.PRNGKey(7)
sac, metrics = jax.jit(jax.vmap(program.train))(jnp.stack([key, key]), stack_hparams([plain, advised]))
leaves = [np.asarray(leaf) for leaf in jax.tree.leaves(sac.actor_params)]
assert all(leaf.shape[0] == 2 for leaf in leaves)
assert any(not np.allclose(leaf[0], leaf[1]) for leaf in leaves)
print("traced")
