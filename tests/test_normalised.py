"""The input normaliser (``TrainConfig.normalize_inputs``): its running moments and standardisation
against NumPy over the same rows, and a run trained with it whose saved actor carries the statistics
and standardises through ``policy`` alone."""

import shutil

import jax
import jax.numpy as jnp
import numpy as np
from helpers import tiny_config

from aac_jax.agents import normalised
from aac_jax.run import checkpoint, driver


def _rows(seed: int, n: int):
    rng = np.random.default_rng(seed)
    # inputs at the scales a Fetch observation mixes: ~1 m offsets, cm spreads, a constant input
    x = rng.normal(size=(n, 5)) * np.array([0.1, 0.01, 1e-4, 1.0, 0.0]) + np.array([1.3, 0.7, 0.4, 0.0, 2.0])
    return x.astype(np.float32)


def test_running_moments_merged_batch_by_batch_are_those_of_all_rows():
    batches = [_rows(s, n) for s, n in ((1, 7), (2, 64), (3, 1), (4, 300))]
    stats = normalised.empty(5)
    for batch in batches:
        stats = normalised.merged(stats, jnp.asarray(batch))
    every = np.concatenate(batches).astype(np.float64)
    assert float(stats.count) == len(every)
    np.testing.assert_allclose(stats.mean, every.mean(axis=0), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.asarray(stats.m2) / len(every), every.var(axis=0), rtol=1e-4, atol=1e-9)


def test_standardised_is_numpys_clipped_z_score_and_unseen_inputs_pass_unchanged():
    seen = _rows(5, 500)
    stats = normalised.merged(normalised.empty(5), jnp.asarray(seen))
    x = _rows(6, 20)
    x[0, 0] = 40.0  # far out: clipped
    std = np.maximum(seen.astype(np.float64).std(axis=0), normalised.MIN_STD)
    expected = np.clip((x - seen.mean(axis=0)) / std, -normalised.CLIP, normalised.CLIP)
    got = np.asarray(normalised.standardised(stats, jnp.asarray(x)))
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)
    assert got[0, 0] == normalised.CLIP and np.all(np.abs(got) <= normalised.CLIP)
    # the constant input's spread is taken as MIN_STD, not zero
    np.testing.assert_allclose(got[:, 4], 0.0, atol=1e-3)
    np.testing.assert_array_equal(normalised.standardised(normalised.empty(5), jnp.asarray(x)), x)


def test_a_normalised_run_saves_an_actor_that_standardises_through_policy(tmp_path):
    config = tiny_config(normalize_inputs=True)
    result = driver.run(config, [1, 2], out_dir=str(tmp_path / "run"), show_progress=False)
    assert np.isfinite(result.summary[0]["steady_state_error"]["mean"])
    program, runs, params = checkpoint.load_actors(str(tmp_path / "run"))
    assert isinstance(program.agent, normalised.Normalised) and runs == [1, 2]
    stats = params["input_stats"]
    # every update merged one minibatch: one update per step from the step that stored the
    # learning_starts-th transition on, of batch_size inputs each
    updates = config.total_steps - config.learning_starts + 1
    np.testing.assert_array_equal(stats.count, [updates * config.batch_size] * 2)
    assert np.all(np.asarray(stats.m2) > 0)
    one = jax.tree.map(lambda leaf: leaf[0], params)
    x = jax.random.normal(jax.random.PRNGKey(7), (4, stats.mean.shape[-1])) * 3.0
    inner = program.agent.inner.policy(one["network"])
    np.testing.assert_array_equal(program.agent.policy(one)(x), inner(normalised.standardised(one["input_stats"], x)))
    assert not np.allclose(program.agent.policy(one)(x), inner(x))
    # the exported actors file (what a GPU sweep brings back) holds the statistics too
    exported = tmp_path / "exported"
    shutil.copytree(tmp_path / "run", exported, ignore=shutil.ignore_patterns("checkpoint"))
    shutil.copy(checkpoint.export_actors(str(tmp_path / "run")), exported / checkpoint.ACTORS_FILE)
    _, _, loaded = checkpoint.load_actors(str(exported))
    for a, b in zip(jax.tree.leaves(loaded), jax.tree.leaves(params)):
        np.testing.assert_array_equal(a, b)
