"""AAC-JAX: the Adviser-Actor-Critic method (PID adviser + SAC/HER, or TD3/HER) as pure, jitted JAX.

Public surface for scripts::

    import aac_jax
    aac_jax.configure_cpu()  # a script's first line on a CPU, before any JAX work
    from aac_jax import TrainConfig, Hyperparameters, make_train, Gains, PID
    import aac_jax.envs

Importing or calling the library changes nothing in the process: no environment variables, no
CPU affinity, no global JAX state.  Entry points configure what they need explicitly: the CLI,
the experiments and the test suite call :func:`configure_cpu` first, and so should a script
that trains on a CPU (docs/cpu-backend.md says why).  The names below load on first use, so
``import aac_jax`` loads nothing but this file, and ``import aac_jax.envs`` stays light.

Layers (imports only go down): ``errors``, ``files``, ``fields``, ``plugins``, ``adapters``,
``xla`` < ``advising`` < ``envs`` < ``agents`` < ``core`` < ``design`` < ``run`` < ``deploy`` <
``cli``; this package's root re-exports from them and nothing imports it.
"""

import importlib

__all__ = [
    "Gains",
    "PID",
    "PIDAdviser",
    "PIDState",
    "TrainConfig",
    "Hyperparameters",
    "configure_cpu",
    "make_train",
    "traced_hparams",
    "stack_hparams",
]
__version__ = "0.1.0"

_EXPORTS = {
    "Gains": ("aac_jax.advising.specs", "Gains"),
    "PID": ("aac_jax.advising.pid", "PID"),
    "PIDAdviser": ("aac_jax.advising.pid", "PIDAdviser"),
    "PIDState": ("aac_jax.advising.pid", "PIDState"),
    "TrainConfig": ("aac_jax.core.config", "TrainConfig"),
    "Hyperparameters": ("aac_jax.core.config", "Hyperparameters"),
    "traced_hparams": ("aac_jax.core.config", "traced_hparams"),
    "stack_hparams": ("aac_jax.core.config", "stack_hparams"),
    "make_train": ("aac_jax.core.train", "make_train"),
    "configure_cpu": ("aac_jax.xla.cpu_backend", "configure"),
}


def __getattr__(name):
    if name in _EXPORTS:
        module, attr = _EXPORTS[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'aac_jax' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_EXPORTS))
