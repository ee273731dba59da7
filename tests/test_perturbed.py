"""Evaluation-time perturbations (envs/perturbed.py) against the unperturbed env stepped by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.advising import adviser as adviser_lib
from aac_jax.envs import perturbed


@pytest.fixture(scope="module")
def env():
    return envs.make("mass_spring_damper")


def test_actuator_gain_and_disturbance_reach_the_env_as_one_command(env):
    wrapped = perturbed.Perturbed(env, perturbed.Perturbation(actuator_gain=0.8, input_disturbance=0.1))
    pid = adviser_lib.PID(1.3, 0.1, 0.1)
    state = env.eval_reset(0, pid)
    action = jnp.array([0.5, -0.7])
    mine = wrapped.step(state, action, pid)
    theirs = env.step(state, 0.8 * action + 0.1, pid)
    for a, b in zip(jax.tree.leaves(mine), jax.tree.leaves(theirs)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # a large command saturates after the perturbation, as an actuator would
    pushed = perturbed.Perturbed(env, perturbed.Perturbation(actuator_gain=0.8, input_disturbance=0.5))
    clipped = pushed.step(state, jnp.array([1.0, -1.0]), pid)
    np.testing.assert_allclose(
        np.asarray(clipped.obs.achieved_goal),
        np.asarray(env.step(state, jnp.array([1.0, -0.3]), pid).obs.achieved_goal),
        rtol=1e-5,
    )


def test_sensor_noise_touches_the_observation_only_and_differs_per_episode(env):
    noise = perturbed.Perturbation(observation_noise=0.05, noise_seed=3)
    wrapped = perturbed.Perturbed(env, noise)
    first = jax.vmap(wrapped.eval_reset)(jnp.arange(env.num_eval_episodes))
    clean = jax.vmap(env.eval_reset)(jnp.arange(env.num_eval_episodes))
    np.testing.assert_array_equal(np.asarray(first.obs.achieved_goal), np.asarray(clean.obs.achieved_goal))
    np.testing.assert_array_equal(np.asarray(first.synthetic_error), np.asarray(clean.synthetic_error))
    diff = np.asarray(first.obs.observation - clean.obs.observation)
    assert 0.01 < diff.std() < 0.1 and not np.allclose(diff[0], diff[1])
    again = jax.vmap(perturbed.Perturbed(env, noise).eval_reset)(jnp.arange(env.num_eval_episodes))
    np.testing.assert_array_equal(np.asarray(again.obs.observation), np.asarray(first.obs.observation))
    # the physics follows the true state: stepping the noisy state moves like the clean one
    action = jnp.zeros((env.num_eval_episodes, env.action_size))
    nxt, ref = jax.vmap(wrapped.step)(first, action), jax.vmap(env.step)(clean, action)
    np.testing.assert_array_equal(np.asarray(nxt.obs.achieved_goal), np.asarray(ref.obs.achieved_goal))


def test_parse_and_refusals():
    p = perturbed.parse(["actuator_gain=0.8", "input_disturbance=-0.2", "observation_noise=0.01", "noise_seed=4"])
    assert p == perturbed.Perturbation(0.8, -0.2, 0.01, 4)
    assert p.label == "actuator gain x0.8, input disturbance -0.2, sensor noise 0.01"
    assert perturbed.parse([]).is_identity
    for bad, match in (
        (["gain=1"], "NAME one of"),
        (["actuator_gain"], "NAME=VALUE"),
        (["actuator_gain=x"], "needs a number"),
        (["actuator_gain=-1"], ">= 0"),
        (["observation_noise=nan"], "finite"),
    ):
        with pytest.raises(ValueError, match=match):
            perturbed.parse(bad)
