"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER) as pure, jitted JAX.

Public surface for scripts::

    from aac_jax import TrainConfig, Hyperparameters, make_train, PID
    import aac_jax.envs
"""
import os as _os

# XLA:CPU's multi-threaded Eigen pool can wedge (every thread parked, the result never
# ready) on vmapped programs like ours; seen here on the 2-core machine and reported
# upstream.  Single-threaded Eigen avoids it and is as fast for our small matrices.
# It must be set before JAX starts its CPU backend; AAC_JAX_KEEP_XLA_FLAGS=1 opts out.
if not _os.environ.get("AAC_JAX_KEEP_XLA_FLAGS"):
    _flags = _os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" not in _flags:
        _os.environ["XLA_FLAGS"] = (_flags + " --xla_cpu_multi_thread_eigen=false").strip()

# Offscreen MuJoCo rendering (aac-jax render) needs a headless GL; EGL works here.
_os.environ.setdefault("MUJOCO_GL", "egl")

from aac_jax.adviser import PID, PIDAdviser, PIDState
from aac_jax.config import Hyperparameters, TrainConfig, traced_hparams, stack_hparams
from aac_jax.train import make_train

__all__ = ["PID", "PIDAdviser", "PIDState", "TrainConfig", "Hyperparameters", "make_train",
           "traced_hparams", "stack_hparams"]
__version__ = "0.1.0"
