"""5 seeds trained unsharded and over 4 simulated devices (padded to 8); pickles the results to argv[1].

A program of the test suite, run in a fresh interpreter with a deadline
(tests/helpers.py: run_script, which puts tests/ on its PYTHONPATH); it is an entry point,
so it configures XLA:CPU itself.
"""

import pickle
import sys

import jax
from helpers import tiny_config

from aac_jax.core.config import Hyperparameters
from aac_jax.core.train import make_train
from aac_jax.run import driver as runner
from aac_jax.xla import cpu_backend

cpu_backend.configure()  # before any JAX work: this program is an entry point

assert jax.device_count() == 4, jax.devices()
config = tiny_config(
    hidden_sizes=(16, 16),
    env_overrides=(("max_steps", 100),),
    hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))),
)
program = make_train(config)
out = {}
for seeds, devices in ((5, None), (5, 4)):
    keys = runner.seed_keys(range(1, seeds + 1))
    state, metrics, _ = runner.train_in_chunks(program, keys, devices=devices)
    state, metrics = jax.device_get((state, metrics))
    out[f"{seeds}-{devices}"] = (jax.tree.leaves(state.agent.actor_params), jax.tree.leaves(metrics))
with open(sys.argv[1], "wb") as f:
    pickle.dump(out, f)
print("sharded-ok")
