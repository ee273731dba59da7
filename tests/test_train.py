"""The whole training program: it learns, seeds differ, it compiles once."""

import jax
import numpy as np
import pytest
from helpers import run_script

from aac_jax import TrainConfig, make_train
from aac_jax.core.config import Hyperparameters
from aac_jax.core.presets import SMALL_CONFIG, random_policy_metrics  # noqa: E402


def test_learning_beats_random_policy(small_program, small_run):
    metrics = small_run.metrics
    env = small_program.program.env
    random_err, random_ret = random_policy_metrics(
        env, SMALL_CONFIG.eval_horizon, SMALL_CONFIG.steady_state_window, jax.random.PRNGKey(0)
    )
    # every run, last evaluation, evaluated without an adviser
    trained_err = float(np.mean(np.asarray(metrics.eval.steady_state_error)[:, -1, 0]))
    trained_ret = float(np.mean(np.asarray(metrics.eval.episode_return)[:, -1, 0]))
    assert trained_err < 0.5 * random_err, (trained_err, random_err)
    assert trained_ret > random_ret + 10.0, (trained_ret, random_ret)
    # and the evaluation adviser helps on the same weights
    advised_err = float(np.mean(np.asarray(metrics.eval.steady_state_error)[:, -1, 1]))
    assert advised_err < trained_err


def test_vmapped_seeds_give_different_parameters(small_run):
    sac = small_run.agent
    for leaf in jax.tree.leaves(sac.actor_params):
        leaf = np.asarray(leaf)
        assert leaf.shape[0] == 3
        if leaf.ndim > 1:  # weights (biases start at zero, the log-std at its constant)
            assert not np.allclose(leaf[0], leaf[1]) and not np.allclose(leaf[1], leaf[2])


def test_training_adviser_and_learning_rate_are_traced_settings():
    """One program, vmapped over (seed, hyperparameters): same seed, different adviser -> different weights."""
    run_script("traced_adviser.py", [], "traced")


def test_metric_shapes_and_values(small_run):
    metrics = small_run.metrics
    n_chunks = SMALL_CONFIG.total_steps // SMALL_CONFIG.eval_interval
    assert metrics.eval.steady_state_error.shape == (3, n_chunks, 2, 3)
    for field in metrics.eval:
        assert np.all(np.isfinite(np.asarray(field)))
    assert np.all(np.asarray(metrics.eval.success_rate) >= 0) and np.all(np.asarray(metrics.eval.success_rate) <= 1)
    assert np.all(np.asarray(metrics.eval.settling_time) <= SMALL_CONFIG.eval_horizon * 0.05 + 1e-6)
    # no updates in the first chunk's first 500 steps, then losses are finite
    assert list(metrics.agent) == ["critic_loss", "actor_loss", "q_value", "alpha", "entropy"]  # SAC's own names
    assert all(np.all(np.isfinite(np.asarray(v))) for v in metrics.agent.values())


def test_compiles_exactly_once(small_run):
    """All chunks of the fixture's runs reused one compiled step: no retrace across chunks."""
    assert small_run.traces == 1
    n_chunks = SMALL_CONFIG.total_steps // SMALL_CONFIG.eval_interval
    assert np.asarray(small_run.metrics.train_return).shape[1] == n_chunks > 1


def test_chunks_equal_the_whole_program():
    """init + run_chunk (the CLI path) computes what the one-program train(key) computes."""
    run_script("whole_vs_chunks.py", [], "equal")


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(her="sometimes"), "HER strategy"),
        (dict(activation="gelu"), "activation"),
        (dict(critic_loss="l3"), "critic loss"),
        (dict(total_steps=1500, eval_interval=1000), "multiple"),
        (dict(batch_size=0), "batch_size"),
        (dict(env="cartpole"), "valid envs"),
        (dict(buffer_size=500), "buffer_size"),
        (dict(hyper=Hyperparameters(train_adviser=(1.0, float("nan"), 0.0))), "finite"),
        (dict(hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, -0.1),))), "T must be > 0"),
        (dict(hyper=Hyperparameters(eval_advisers=())), "evaluation adviser"),
        (dict(hyper=Hyperparameters(gamma=1.5)), "gamma"),
    ],
)
def test_bad_config_is_rejected(changes, message):
    import dataclasses

    with pytest.raises(ValueError, match=message):
        make_train(dataclasses.replace(TrainConfig(), **changes))
