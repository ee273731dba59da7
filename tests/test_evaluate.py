"""The evaluation in lockstep with training equals the separate rollout of the same weights."""

import dataclasses

import jax
import numpy as np
import pytest
from helpers import tiny_config

from aac_jax import make_train
from aac_jax.core import evaluate as eval_lib
from aac_jax.core.config import Hyperparameters
from aac_jax.core.train import align_chunks

ADVISERS = ((1.0, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))


def _config(horizon: int):
    return tiny_config(
        total_steps=600, eval_horizon=horizon, hyper=Hyperparameters(eval_advisers=ADVISERS), eval_mode="lockstep"
    )


@pytest.mark.parametrize("horizon", [200, 70])
def test_lockstep_metrics_equal_the_separate_rollout(horizon):
    """Each chunk's evaluation, run in lockstep with the next chunk's training, gives the metrics
    that evaluate.evaluate (the separate rollout) gives for the weights at that chunk's end."""
    program = make_train(_config(horizon))
    state = jax.jit(program.init)(jax.random.PRNGKey(3))
    assert state.evaluation is not None  # horizon <= interval: lockstep is on
    chunk, finish = jax.jit(program.run_chunk), jax.jit(program.finish)
    rows, separate = [], []
    for c in range(program.num_chunks):
        state, metrics = chunk(state, c)
        rows.append(metrics)
        separate.append(finish(state))  # the reference: a separate rollout of the chunk's end weights
    for c, (row, reference) in enumerate(zip(align_chunks(rows, finish(state)), separate)):
        for name, got, want in zip(eval_lib.METRICS, row.eval, reference):
            np.testing.assert_allclose(
                np.asarray(got, np.float64),
                np.asarray(want, np.float64),
                rtol=1e-5,
                atol=1e-6,
                err_msg=f"chunk {c}, {name}",
            )
    assert np.asarray(rows[-1].eval.steady_state_error).shape == (len(ADVISERS), program.env.num_eval_episodes)
    # the weights did change between chunks, so equal metrics are not equal by accident
    assert not np.allclose(np.asarray(separate[0].itae), np.asarray(separate[-1].itae))


def test_separate_evaluation_reports_the_weights_each_chunk_started_with():
    program = make_train(dataclasses.replace(_config(200), eval_mode="separate"))
    state = jax.jit(program.init)(jax.random.PRNGKey(3))
    assert state.evaluation is None
    state, metrics = jax.jit(program.run_chunk)(state, 0)
    initial = jax.jit(program.finish)(jax.jit(program.init)(jax.random.PRNGKey(3)))
    np.testing.assert_array_equal(np.asarray(metrics.eval.itae), np.asarray(initial.itae))


def test_auto_mode_and_a_lockstep_that_cannot_be(monkeypatch):
    from aac_jax.core import config as config_lib

    # auto: separate rollouts on a CPU, lockstep on an accelerator where the horizon fits the chunk
    auto = dataclasses.replace(_config(200), eval_mode="auto")
    assert not config_lib.lockstep_evaluation(auto)
    monkeypatch.setattr(config_lib.jax, "default_backend", lambda: "gpu")
    assert config_lib.lockstep_evaluation(auto)
    assert not config_lib.lockstep_evaluation(dataclasses.replace(auto, eval_horizon=auto.eval_interval + 1))
    assert not config_lib.lockstep_evaluation(dataclasses.replace(auto, eval_mode="separate"))
    monkeypatch.undo()
    with pytest.raises(ValueError, match="eval_horizon"):
        make_train(dataclasses.replace(_config(200), eval_horizon=300))
