"""The MJX mass-spring-damper against an RK4 reference, and its rules."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.advising import adviser as adv
from aac_jax.envs import mass_spring_damper as msd


def rk4_reference(state, force, dt, m=0.5, c=0.25, k=0.25):
    """Classic RK4 of m x'' = f - c x' - k x per axis (state = x, y, vx, vy)."""

    def deriv(s):
        x, v = s[:2], s[2:]
        return np.concatenate([v, (force - c * v - k * x) / m])

    k1 = deriv(state)
    k2 = deriv(state + dt / 2 * k1)
    k3 = deriv(state + dt / 2 * k2)
    k4 = deriv(state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.fixture(scope="module")
def env():
    return envs.make("mass_spring_damper")


@pytest.fixture(scope="module")
def jitted(env):
    return jax.jit(env.reset), jax.jit(env.step)


def test_dynamics_match_rk4(env, jitted):
    reset, step = jitted
    rng = np.random.default_rng(0)
    state = reset(jax.random.PRNGKey(3))
    ref = np.asarray(state.obs.observation, np.float64)
    worst = 0.0
    for _ in range(50):
        action = rng.uniform(-1, 1, size=2)
        state = step(state, jnp.asarray(action, jnp.float32))
        ref = rk4_reference(ref, action, env.dt)
        worst = max(worst, float(np.max(np.abs(np.asarray(state.obs.observation) - ref))))
    assert worst < 1e-5


def test_overridden_constants_reach_the_physics():
    env = envs.make("mass_spring_damper", mass=2.0, damping=0.1, stiffness=1.0, force_limit=0.5)
    state = env.eval_reset(0)
    step = jax.jit(env.step)
    ref = np.zeros(4)
    for _ in range(20):
        state = step(state, jnp.array([1.0, -1.0]))
        ref = rk4_reference(ref, np.array([0.5, -0.5]), env.dt, m=2.0, c=0.1, k=1.0)
    np.testing.assert_allclose(np.asarray(state.obs.observation), ref, atol=1e-5)


def test_reset_distribution(env):
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 2000))
    obs, goal = np.asarray(states.obs.observation), np.asarray(states.obs.desired_goal)
    assert np.all(np.abs(obs[:, :2]) <= 2.4) and np.all(np.abs(obs[:, 2:]) <= 0.1)
    assert np.all(np.abs(goal[:, :2]) <= 2.4) and np.all(goal[:, 2:] == 0)
    assert obs[:, :2].std() > 1.0 and goal[:, :2].std() > 1.0
    assert np.all(np.asarray(states.steps) == 0)


def test_reward_matches_formula():
    rng = np.random.default_rng(1)
    ag = rng.normal(size=(100, 4)).astype(np.float32)
    g = rng.normal(size=(100, 4)).astype(np.float32)
    a = rng.uniform(-1, 1, size=(100, 2)).astype(np.float32)
    obs = ag * 3
    got = np.asarray(msd.compute_reward(ag, g, a, obs))
    d = np.linalg.norm(ag[:, :2] - g[:, :2], axis=1)
    v = np.linalg.norm(ag[:, 2:] - g[:, 2:], axis=1)
    fail = np.any(np.abs(obs[:, :2]) > 4.8, axis=1)
    succ = (d < 0.01) & (v < 0.01)
    expected = (-(d**2) - 0.5 * v**2 - 0.1 * np.linalg.norm(a, axis=1) - 1.0) * 0.05 + 50 * succ - 50 * fail
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)
    assert fail.any()


def test_success_bonus_and_failure_penalty():
    g = np.array([1.0, 1.0, 0.0, 0.0], np.float32)
    at_goal = g + np.array([0.005, 0.0, 0.005, 0.0], np.float32)
    assert bool(msd.is_success(at_goal, g))
    assert not bool(msd.is_success(g + np.array([0.0, 0.0, 0.02, 0.0], np.float32), g))
    assert float(msd.compute_reward(at_goal, g, np.zeros(2), at_goal)) > 49
    far = np.array([5.0, 0.0, 0.0, 0.0], np.float32)
    assert bool(msd.is_failure(far))
    assert float(msd.compute_reward(far, g, np.zeros(2), far)) < -49


def test_failure_terminates_and_limit_truncates():
    env = envs.make("mass_spring_damper", max_steps=30)
    step = jax.jit(env.step)
    state = env.eval_reset(0)
    state = state.replace(data=state.data.replace(qpos=jnp.array([4.79, 0.0]), qvel=jnp.array([2.0, 0.0])))
    state = step(state, jnp.array([1.0, 0.0]))
    assert bool(state.terminated) and not bool(state.truncated)
    state = env.eval_reset(1)
    for i in range(30):
        state = step(state, jnp.zeros(2))
        assert bool(state.truncated) == (i == 29)
        assert not bool(state.terminated)


def test_auto_reset_new_goal_and_zero_adviser(env):
    pid = adv.PID(1.3, 0.5, 0.1)
    state = env.reset(jax.random.PRNGKey(0), pid)
    step = jax.jit(env.step)
    for _ in range(5):
        state = step(state, jnp.zeros(2), pid)
    assert np.any(np.asarray(state.adviser.integral) != 0)
    done = state.replace(truncated=jnp.array(True))
    auto_reset = jax.jit(env.auto_reset)
    fresh = auto_reset(done, jax.random.PRNGKey(1), pid)
    assert not np.allclose(fresh.obs.desired_goal, state.obs.desired_goal)
    assert int(fresh.steps) == 0
    # the new episode's adviser memory holds only the first sample of the new episode
    e0 = np.asarray(fresh.obs.desired_goal - fresh.obs.achieved_goal)
    np.testing.assert_allclose(fresh.adviser.integral, e0 * env.dt, rtol=1e-5, atol=1e-7)
    kept = auto_reset(state, jax.random.PRNGKey(1), pid)
    np.testing.assert_array_equal(kept.obs.desired_goal, state.obs.desired_goal)


def test_synthetic_error_is_plain_error_without_adviser(jitted):
    reset, step = jitted
    state = step(reset(jax.random.PRNGKey(5)), jnp.array([0.3, 0.1]))
    np.testing.assert_array_equal(state.synthetic_error, state.obs.achieved_goal - state.obs.desired_goal)


def test_eval_set_is_the_authors(env):
    np.testing.assert_allclose(env.eval_goals, [[1.2, 1.2, 0, 0], [1.2, 0, 0, 0], [0, 1.2, 0, 0]])
    state = env.eval_reset(2)
    assert np.all(np.asarray(state.obs.observation) == 0)


def test_unknown_env_lists_valid_ones():
    with pytest.raises(ValueError, match="mass_spring_damper"):
        envs.make("cartpole")


def test_unknown_override_lists_settings():
    with pytest.raises(ValueError, match="valid settings"):
        envs.make("mass_spring_damper", masss=1.0)
