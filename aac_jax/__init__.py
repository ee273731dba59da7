"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER) as pure, jitted JAX.

Public surface for scripts::

    from aac_jax import TrainConfig, Hyperparameters, make_train, PID
    import aac_jax.envs
"""
import os as _os

from aac_jax import cpu_backend as _cpu_backend

# XLA:CPU flags and a one-worker intra-op pool (see aac_jax/cpu_backend.py for the measured
# reasons): the flags must be in XLA_FLAGS and the pool sized before JAX starts its CPU
# backend, so both happen at import.  AAC_JAX_CPU_BACKEND=default leaves JAX as it is.
if not _cpu_backend._opted_out():
    _cpu_backend.add_flags()
_cpu_backend.start()

# Offscreen MuJoCo rendering (aac-jax render) needs a headless GL; EGL works here.
_os.environ.setdefault("MUJOCO_GL", "egl")

from aac_jax.adviser import PID, PIDAdviser, PIDState
from aac_jax.config import Hyperparameters, TrainConfig, traced_hparams, stack_hparams
from aac_jax.train import make_train

__all__ = ["PID", "PIDAdviser", "PIDState", "TrainConfig", "Hyperparameters", "make_train",
           "traced_hparams", "stack_hparams"]
__version__ = "0.1.0"
