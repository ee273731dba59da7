"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER) as pure, jitted JAX.

Public surface for scripts::

    from aac_jax import TrainConfig, Hyperparameters, make_train, PID
    import aac_jax.envs
"""
import os as _os

# XLA:CPU settings for our many small matmuls: without XNNPACK and with single-threaded
# Eigen, training measured 976 (1 seed) and 1,378 (8 seeds) env steps/s on the 2-core
# machine, against 872 and 1,289 with XNNPACK.  They must be set before JAX starts its CPU
# backend; AAC_JAX_KEEP_XLA_FLAGS=1 leaves XLA_FLAGS alone.
_CPU_FLAGS = ("--xla_cpu_use_xnnpack=false", "--xla_cpu_multi_thread_eigen=false")
if not _os.environ.get("AAC_JAX_KEEP_XLA_FLAGS"):
    _flags = _os.environ.get("XLA_FLAGS", "")
    for _flag in _CPU_FLAGS:
        if _flag.split("=")[0] not in _flags:
            _flags = (_flags + " " + _flag).strip()
    _os.environ["XLA_FLAGS"] = _flags

# Offscreen MuJoCo rendering (aac-jax render) needs a headless GL; EGL works here.
_os.environ.setdefault("MUJOCO_GL", "egl")

from aac_jax.adviser import PID, PIDAdviser, PIDState
from aac_jax.config import Hyperparameters, TrainConfig, traced_hparams, stack_hparams
from aac_jax.train import make_train

__all__ = ["PID", "PIDAdviser", "PIDState", "TrainConfig", "Hyperparameters", "make_train",
           "traced_hparams", "stack_hparams"]
__version__ = "0.1.0"
