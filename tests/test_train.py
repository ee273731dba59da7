"""The whole training program: it learns, seeds differ, it compiles once."""

import dataclasses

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


def test_gamma_2_is_refused_by_the_one_check_from_the_cli_a_sweep_and_the_batch_path(tmp_path, cli_in_process):
    """The traced hyperparameters pass one check whichever way they come: the CLI's flags, a sweep
    spec's [train.hyper], and the batch path's per-run Hyperparameters (traced_hparams)."""
    from helpers import tiny_config

    from aac_jax import Hyperparameters, traced_hparams
    from aac_jax.errors import BadInput

    says = "gamma must be in [0, 1], got 2"
    done = cli_in_process("train", "--gamma", "2", "--out", str(tmp_path / "run"))
    assert done.returncode == 2 and says in done.stderr and not (tmp_path / "run").exists()
    spec = tmp_path / "gamma.toml"
    spec.write_text(
        'name = "gamma"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[train]\ntotal_steps = 400\n'
        "eval_interval = 200\n[train.hyper]\ngamma = 2.0\n"
    )
    done = cli_in_process("sweep", str(spec), "--out", str(tmp_path / "sweep"))
    assert done.returncode == 2 and says in done.stderr and not (tmp_path / "sweep").exists()
    with pytest.raises(BadInput, match=r"gamma must be in \[0, 1\], got 2"):
        traced_hparams(tiny_config(), Hyperparameters(gamma=2.0))
    with pytest.raises(BadInput, match="traced_hparams takes a Hyperparameters"):
        traced_hparams(tiny_config(), {"gamma": 0.9})


REFERENCE = {"jax": "0.10.2", "cpu": ("AMD EPYC", ("sse4_2", "avx", "avx2", "avx512f", "avx512_bf16")),
             "digest": "2d85499bd633417c"}  # fmt: skip
"""The tiny run's metrics and final agent state (seeds 1, 2), hashed before ``num_envs`` existed,
on the machine the suite was written on (XLA:CPU pinned to AVX2; another CPU model may differ)."""


def _tiny_digest(**changes) -> str:
    import hashlib

    from helpers import tiny_config

    from aac_jax.run import driver

    program = make_train(tiny_config(eval_horizon=60, **changes))
    state, metrics, _ = driver.train_in_chunks(program, driver.seed_keys([1, 2]))
    digest = hashlib.sha256()
    # physics_overflow came after the reference: a field added beside the numbers, not one of them
    assert not np.any(np.asarray(metrics.physics_overflow))
    for leaf in jax.tree.leaves((metrics._replace(physics_overflow=None), state.agent)):
        digest.update(np.asarray(leaf).tobytes())
    return digest.hexdigest()[:16]


def test_one_env_per_run_is_the_program_it_was_to_the_bit():
    from aac_jax.xla import cpu_backend

    cpu = cpu_backend.cpu_model()
    if (jax.__version__, (cpu["model"], tuple(cpu["vector_isa"]))) != (REFERENCE["jax"], REFERENCE["cpu"]):
        pytest.skip(f"the reference digest is of jax {REFERENCE['jax']} on {REFERENCE['cpu']}; this is {cpu}")
    assert _tiny_digest(num_envs=1, eval_mode="separate") == REFERENCE["digest"]
    assert _tiny_digest(num_envs=1, eval_mode="lockstep") == REFERENCE["digest"]


def test_several_envs_per_run_collect_side_by_side():
    """num_envs = 4: four times the episodes per collection step, the same transitions counted,
    lockstep and separate evaluations agree, and the settings that must divide refuse otherwise."""
    from helpers import tiny_config

    from aac_jax.errors import BadInput
    from aac_jax.run import driver

    config = tiny_config(num_envs=4, total_steps=1600, eval_interval=400, buffer_size=4000, eval_horizon=40,
                         steady_state_window=10)  # fmt: skip
    rows = {}
    for mode in ("separate", "lockstep"):
        program = make_train(dataclasses.replace(config, eval_mode=mode))
        _, metrics, _ = driver.train_in_chunks(program, driver.seed_keys([1, 2]))
        rows[mode] = metrics
        assert np.asarray(metrics.train_episodes).sum(axis=1).tolist() == [8, 8]  # 1,600 steps / 200 per episode
    for a, b in zip(jax.tree.leaves(rows["separate"]), jax.tree.leaves(rows["lockstep"])):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for changes, says in (
        (dict(eval_interval=402, total_steps=1608), "eval_interval \\(402\\) must be a multiple of num_envs"),
        (dict(buffer_size=4002), "buffer_size \\(4002\\) must be a multiple of num_envs"),
        (dict(buffer_size=800), "over num_envs \\(4\\) must exceed the env's episode limit"),
        (dict(eval_mode="lockstep", eval_horizon=200), "eval_horizon \\(200\\) <= eval_interval / num_envs"),
    ):
        with pytest.raises(BadInput, match=says):
            make_train(dataclasses.replace(config, **changes))
