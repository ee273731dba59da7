"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER) as pure, jitted JAX.

Public surface for scripts::

    from aac_jax import TrainConfig, Hyperparameters, make_train, PID
    import aac_jax.envs
"""
from aac_jax.adviser import PID, PIDAdviser, PIDState
from aac_jax.config import Hyperparameters, TrainConfig, traced_hparams, stack_hparams
from aac_jax.train import make_train

__all__ = ["PID", "PIDAdviser", "PIDState", "TrainConfig", "Hyperparameters", "make_train",
           "traced_hparams", "stack_hparams"]
__version__ = "0.1.0"
