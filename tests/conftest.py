"""Shared fixtures: small shapes, and compiled programs cached for the whole session."""
from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")

import jax  # noqa: E402
import pytest  # noqa: E402

from aac_jax import TrainConfig, make_train  # noqa: E402
from aac_jax.config import Hyperparameters  # noqa: E402

# A CPU-sized run that still learns the mass-spring-damper.
SMALL_CONFIG = TrainConfig(
    total_steps=6000,
    eval_interval=1000,
    eval_horizon=300,
    steady_state_window=50,
    learning_starts=500,
    buffer_size=20_000,
    hidden_sizes=(64, 64),
    env_overrides=(("max_steps", 300),),
    hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))),
)


class TracedProgram:
    """A make_train program whose trace count is recorded."""

    def __init__(self, config):
        self.traces = 0
        self.program = make_train(config)

        def counted(keys):
            self.traces += 1
            return jax.vmap(self.program.train)(keys)

        self.train = jax.jit(counted)


@pytest.fixture(scope="session")
def small_program():
    return TracedProgram(SMALL_CONFIG)


@pytest.fixture(scope="session")
def small_run(small_program):
    """Two seeds of SMALL_CONFIG trained once for every test that needs a trained policy."""
    keys = jax.random.split(jax.random.PRNGKey(7), 2)
    sac, metrics = small_program.train(keys)
    jax.block_until_ready(sac)
    return sac, metrics
