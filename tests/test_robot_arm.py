"""The MJX robot arm against an RK4 reference of th'' = u - th', and its rules."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.envs import robot_arm as arm


def rk4_reference(q, v, u, dt):
    """Classic RK4 of independent joints th'' = u - th'."""

    def deriv(s):
        return np.concatenate([s[3:], u - s[3:]])

    s = np.concatenate([q, v])
    k1 = deriv(s)
    k2 = deriv(s + dt / 2 * k1)
    k3 = deriv(s + dt / 2 * k2)
    k4 = deriv(s + dt * k3)
    s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s[:3], s[3:]


def numpy_fk(q, l1=0.5, l2=1.0, l3=1.0):
    r = l2 * np.cos(q[1]) + l3 * np.cos(q[1] + q[2])
    return np.array([r * np.cos(q[0]), r * np.sin(q[0]), l1 + l2 * np.sin(q[1]) + l3 * np.sin(q[1] + q[2])])


@pytest.fixture(scope="module")
def env():
    return envs.make("robot_arm")


def test_paper_dynamics_match_rk4(env):
    step = jax.jit(env.step)
    state = env.reset(jax.random.PRNGKey(0))
    q = np.arctan2(np.asarray(state.obs.observation[3:6]), np.asarray(state.obs.observation[:3]))
    v = np.asarray(state.obs.observation[6:9], np.float64)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(50):
        u = rng.uniform(-1, 1, 3)
        state = step(state, jnp.asarray(u, jnp.float32))
        q, v = rk4_reference(q, v, u, env.dt)
        obs = np.asarray(state.obs.observation)
        worst = max(
            worst,
            np.max(np.abs(obs[:3] - np.cos(q))),
            np.max(np.abs(obs[3:6] - np.sin(q))),
            np.max(np.abs(obs[6:] - v)),
        )
        np.testing.assert_allclose(state.obs.achieved_goal, numpy_fk(q), atol=1e-4)
    assert worst < 1e-4


def test_end_effector_site_is_the_forward_kinematics(env):
    """The MJCF geometry and the analytic forward kinematics agree."""
    for variant in ("paper", "physical"):
        model = envs.make("robot_arm", variant=variant).mj_model
        data = mujoco.MjData(model)
        for q in np.random.default_rng(1).uniform(-np.pi, np.pi, size=(20, 3)):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            np.testing.assert_allclose(data.site_xpos[model.site("end_effector").id], numpy_fk(q), atol=1e-6)


@pytest.fixture(scope="module")
def physical_rollouts():
    """The physical variant, 1000 control steps from 64 eval-like starts, compiled once for both
    tests below: start 0 is the arm held straight out at rest under zero torque, the other 63
    get random full +-1 torques (bang-bang).  Returns (observations, achieved goals), (64, 1000, ...)."""
    env = envs.make("robot_arm", variant="physical")
    k_reset, k_act = jax.random.split(jax.random.PRNGKey(3))
    starts = jax.vmap(env.reset)(jax.random.split(k_reset, 64))
    data = starts.data.replace(qpos=starts.data.qpos.at[0].set(0.0), qvel=starts.data.qvel.at[0].set(0.0))
    torques = jnp.sign(jax.random.uniform(k_act, (64, 1000, 3), minval=-1, maxval=1)).at[0].set(0.0)

    def rollout(state, actions):
        def body(s, action):
            nxt = env.step(s, action)
            return nxt, (nxt.obs.observation, nxt.obs.achieved_goal)

        return jax.lax.scan(body, state, actions)[1]

    obs, achieved = jax.jit(jax.vmap(rollout))(starts.replace(data=data), torques)
    return np.asarray(obs), np.asarray(achieved)


def test_physical_variant_has_gravity_and_coupling(physical_rollouts):
    first = physical_rollouts[0][0, 0]  # start 0, after one step at rest under zero torque
    assert float(first[7]) < -0.1  # the shoulder falls under gravity
    assert abs(float(first[6])) < 1e-6  # the yaw joint feels no gravity


def test_physical_variant_stays_finite_under_bang_bang_torques(physical_rollouts):
    """Full random +-1 torques for 1000 control steps from 63 eval-like starts: no NaN, no blow-up."""
    obs, achieved = (x[1:] for x in physical_rollouts)
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(achieved))
    assert np.max(np.abs(achieved)) <= 2.5 + 1e-4  # the end effector stays within the arm's reach


def test_reset_distribution_and_goal_box(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 2000))
    goal = np.asarray(states.obs.desired_goal)
    assert np.all(goal >= [0.5, 0.5, 0.0]) and np.all(goal <= [1.0, 1.0, 0.3])
    v = np.asarray(states.obs.observation[:, 6:])
    assert np.all(np.abs(v) <= 0.005)


def test_reward_success_failure_hand_worked():
    g = np.array([0.8, 0.7, 0.1], np.float32)
    obs = np.zeros(9, np.float32)
    obs[6:] = [1.0, 2.0, 2.0]  # |th'| = 3
    a = np.array([0.6, 0.8, 0.0], np.float32)  # |a| = 1
    ag = g + np.array([0.3, 0.4, 0.0], np.float32)  # d = 0.5
    expected = (-0.5 - 0.1 * 3.0 - 0.1 * 1.0) * 0.1
    assert float(arm.compute_reward(ag, g, a, obs)) == pytest.approx(expected, abs=1e-6)
    assert bool(arm.is_success(g + 0.005, g)) and not bool(arm.is_success(g + 0.01, g))
    fast = obs.copy()
    fast[7] = -3.1
    assert bool(arm.is_failure(fast)) and not bool(arm.is_failure(obs))
    assert float(arm.compute_reward(ag, g, a, fast)) < -49
    assert float(arm.compute_reward(g, g, np.zeros(3), np.zeros(9))) == pytest.approx(50.0)


def test_eval_set_is_fixed_and_documented(env):
    again = envs.make("robot_arm")
    np.testing.assert_array_equal(env.eval_goals, again.eval_goals)
    assert env.eval_goals.shape == (10, 3)
    s0 = env.eval_reset(3)
    np.testing.assert_array_equal(s0.obs.desired_goal, env.eval_goals[3])


def test_unknown_variant_is_a_clear_error():
    with pytest.raises(ValueError, match="valid variants: paper, physical"):
        envs.make("robot_arm", variant="floppy")
    with pytest.raises(ValueError, match="valid variants: paper"):
        envs.make("mass_spring_damper", variant="physical")
