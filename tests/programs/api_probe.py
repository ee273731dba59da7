"""What the Python API leaves in the process (JSON): its environment, CPU affinity, XLA:CPU's
intra-op workers and the warnings it gave, around ``load_spec`` and two ``make_train`` calls.

Run in a fresh interpreter as a user's script would be: it does not call aac_jax.configure_cpu().
``first``: make_train is the first JAX work; ``late``: JAX ran before it.
"""

import json
import os
import sys
import warnings

import aac_jax
from aac_jax import adapters

mode = sys.argv[1]


def seen():
    return {"environ": dict(os.environ), "affinity": sorted(os.sched_getaffinity(0))}


before = seen()
if mode == "late":
    import jax
    import jax.numpy as jnp

    jax.block_until_ready(jnp.ones(3) * 2)  # starts JAX's backend the default way
from aac_jax.run.sweep import spec  # noqa: E402

spec.load_spec(os.path.join(os.path.dirname(__file__), "..", "..", "experiments", "paper.toml"))  # validates it
started_by_load = adapters.backends_started()
config = aac_jax.TrainConfig(total_steps=200, eval_interval=100, eval_horizon=50, steady_state_window=10)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("default")
    aac_jax.make_train(config)
    aac_jax.make_train(config)  # a second call: still at most one warning from this place
after = seen()
print(
    json.dumps(
        {
            "before": before,
            "after": after,
            "started_by_load": started_by_load,
            "warnings": [str(w.message) for w in caught],
        }
    )
)
