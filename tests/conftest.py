"""Shared fixtures: small shapes, and compiled programs cached for the whole session."""
from __future__ import annotations

import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from aac_jax import TrainConfig, make_train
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


class TracedProgram:
    """A make_train program run as the CLI runs it (vmapped init, then vmapped chunks), traces counted.

    The whole-run ``train`` is exercised separately, in a subprocess, by test_train.py.
    """

    def __init__(self, config):
        self.traces = 0
        self.program = make_train(config)
        self._init = jax.jit(jax.vmap(self.program.init))

        def counted(state, chunk):
            self.traces += 1
            return jax.vmap(self.program.run_chunk, in_axes=(0, None))(state, chunk)

        self._chunk = jax.jit(counted)

    def train(self, keys, hparams=None):
        state = self._init(keys) if hparams is None else self._init(keys, hparams)
        rows = []
        for c in range(self.program.num_chunks):
            state, metrics = self._chunk(state, c)
            rows.append(metrics)
        return state.sac, jax.tree.map(lambda *xs: jnp.stack(xs, axis=1), *rows)


@pytest.fixture(scope="session")
def small_config():
    return SMALL_CONFIG


@pytest.fixture(scope="session")
def small_program():
    return TracedProgram(SMALL_CONFIG)


@pytest.fixture(scope="session")
def small_batch():
    """Three seeds, no training adviser, the CLI's batch shape.

    The hyperparameters are not batched here: XLA:CPU (jaxlib 0.10.2) hangs within minutes on
    this program when its hyperparameters are vmapped (reproduced on the 2-core machine), while
    seed batches ran for hours of tests.  Batched hyperparameters are tested in test_train.py
    in a subprocess with a deadline.
    """
    keys = jnp.stack([jax.random.PRNGKey(7), jax.random.PRNGKey(8), jax.random.PRNGKey(9)])
    return keys, None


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
