"""What cpu_backend.configure() leaves: intra-op workers, every thread's affinity, XLA_FLAGS (JSON).

A program of the test suite, run in a fresh interpreter with a deadline
(tests/helpers.py: run_script); it is an entry point, so it configures XLA:CPU itself.
"""

import json
import os

import jax
import jax.numpy as jnp

from aac_jax.xla import cpu_backend

cpu_backend.configure()  # before any JAX work: this program is an entry point

jax.block_until_ready(jax.jit(lambda x: x * 2)(jnp.ones(3)))
masks = {tid: sorted(os.sched_getaffinity(int(tid))) for tid in os.listdir("/proc/self/task")}
print(json.dumps({"workers": cpu_backend.intra_op_workers(), "masks": masks, "flags": os.environ.get("XLA_FLAGS", "")}))
