"""What importing aac_jax.envs and aac_jax changes in the process, and whether MJX got imported (JSON);
a program of the test suite."""

import json
import os
import sys


def seen():
    return {
        "affinity": sorted(os.sched_getaffinity(0)),
        "xla_flags": os.environ.get("XLA_FLAGS"),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "env": dict(os.environ),
    }


before = seen()
import aac_jax.envs  # noqa: E402  (the imports this program measures)

after_envs = seen()
learner = sorted(
    m
    for m in sys.modules
    if m in ("aac_jax.core.train", "aac_jax.core.her", "optax") or m.startswith("aac_jax.agents.")
)
import aac_jax  # noqa: E402, F401
from aac_jax import PID, TrainConfig  # noqa: E402, F401

after = seen()
import jax  # noqa: E402

backend_started = jax._src.xla_bridge.backends_are_initialized()
mjx_after_import = "mujoco.mjx" in sys.modules
for name in ("mass_spring_damper", "robot_arm"):
    aac_jax.envs.make(name)  # closed form: no MJX model, so no MJX import (over a second)
print(
    json.dumps(
        {
            "before": before,
            "after_envs": after_envs,
            "after": after,
            "learner": learner,
            "backend_started": backend_started,
            "mjx_after_import": mjx_after_import,
            "mjx_after_closed_form_envs": "mujoco.mjx" in sys.modules,
        }
    )
)
