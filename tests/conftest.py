"""Shared fixtures: small shapes, and compiled programs cached for the whole session."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from aac_jax import TrainConfig, make_train, stack_hparams, traced_hparams
from aac_jax.config import Hyperparameters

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


PID2_TRAIN = (1.3, 0.01, 0.01, 0.1)


class TracedProgram:
    """A make_train program, vmapped over (key, hparams), whose traces are counted."""

    def __init__(self, config):
        self.traces = 0
        self.program = make_train(config)

        def counted(keys, hparams):
            self.traces += 1
            return jax.vmap(self.program.train)(keys, hparams)

        self.train = jax.jit(counted)


@pytest.fixture(scope="session")
def small_config():
    return SMALL_CONFIG


@pytest.fixture(scope="session")
def small_program():
    return TracedProgram(SMALL_CONFIG)


@pytest.fixture(scope="session")
def small_batch():
    """Runs 0 and 1: two seeds, no training adviser.  Run 2: run 0's seed with the PID2 training adviser."""
    keys = jnp.stack([jax.random.PRNGKey(7), jax.random.PRNGKey(8), jax.random.PRNGKey(7)])
    plain = traced_hparams(SMALL_CONFIG)
    advised = traced_hparams(SMALL_CONFIG, dataclasses.replace(SMALL_CONFIG.hyper, train_adviser=PID2_TRAIN))
    return keys, stack_hparams([plain, plain, advised])


@pytest.fixture(scope="session")
def small_run(small_program, small_batch):
    """SMALL_CONFIG trained once, for every test that needs a trained policy."""
    sac, metrics = small_program.train(*small_batch)
    jax.block_until_ready(sac)
    return sac, metrics


TINY_CLI = ["--total-steps", "400", "--eval-interval", "200", "--eval-horizon", "60", "--steady-state-window", "20",
            "--learning-starts", "100", "--buffer-size", "3000", "--hidden-sizes", "16,16", "--batch-size", "16",
            "--env-set", "max_steps=200", "--no-progress"]


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "aac_jax.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


@pytest.fixture(scope="session")
def cli():
    """Run the aac-jax command line as a real subprocess."""
    return _cli


@pytest.fixture(scope="session")
def tiny_args():
    return list(TINY_CLI)


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """A tiny 2-seed run written by the CLI, shared by the CLI and render tests."""
    out = tmp_path_factory.mktemp("cli") / "run"
    proc = _cli("train", "--env", "mass_spring_damper", "--her", "future", "--train-adviser", "1.3,0.01,0.01",
                "--eval-adviser", "1,0,0", "--eval-adviser", "1.3,0.1,0.1", "--seeds", "2", "--out", str(out),
                *TINY_CLI)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc
