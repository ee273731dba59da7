"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER, or TD3/HER) as pure, jitted JAX.

Public surface for scripts::

    from aac_jax import TrainConfig, Hyperparameters, make_train, Gains, PID
    import aac_jax.envs

Importing changes nothing in the process: no environment variables, no CPU affinity, no
backend start-up.  Entry points configure what they need explicitly; a script on a CPU
calls ``aac_jax.xla.cpu_backend.configure()`` first (docs/cpu-backend.md).
``make_train`` and the learner load on first use, so ``import aac_jax.envs`` stays light.

Layers (imports only go down): ``xla`` < ``advising`` < ``envs`` < ``agents`` < ``core`` <
``design`` < ``run`` < ``deploy`` < ``cli``.
"""

from aac_jax.advising.adviser import PID, PIDAdviser, PIDState
from aac_jax.advising.specs import Gains
from aac_jax.core.config import Hyperparameters, TrainConfig, stack_hparams, traced_hparams

__all__ = [
    "Gains",
    "PID",
    "PIDAdviser",
    "PIDState",
    "TrainConfig",
    "Hyperparameters",
    "make_train",
    "traced_hparams",
    "stack_hparams",
]
__version__ = "0.1.0"


def __getattr__(name):
    if name == "make_train":
        from aac_jax.core.train import make_train

        return make_train
    raise AttributeError(f"module 'aac_jax' has no attribute {name!r}")
