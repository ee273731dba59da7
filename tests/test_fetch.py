"""The MJX Fetch envs: their rules, sizes and batching, and their first observation against
Gymnasium-Robotics' at the same state (the heavier trajectory and statistics checks are in
test_fetch_validation.py, marked ``fetch``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aac_jax.envs as envs
from aac_jax.envs import fetch

pytest.importorskip("gymnasium_robotics")


@pytest.fixture(scope="module")
def reach():
    return envs.make("fetch_reach")


def test_the_rules_are_gymnasium_robotics_sparse_reward_and_5_cm_success():
    goal = np.zeros((2, 3), np.float32)
    achieved = np.array([[0.049, 0, 0], [0.051, 0, 0]], np.float32)
    reward = fetch.compute_reward(achieved, goal, None, None)
    np.testing.assert_array_equal(np.asarray(reward), [0.0, -1.0])
    np.testing.assert_array_equal(np.asarray(fetch.is_success(achieved, goal)), [True, False])
    dense = fetch.compute_reward(achieved, goal, None, None, fetch.FetchConfig(reward_type="dense"))
    np.testing.assert_allclose(np.asarray(dense), [-0.049, -0.051], rtol=1e-6)


def test_success_does_not_end_an_episode_in_the_env_nor_in_her(reach):
    goal = jnp.zeros(3)
    assert not bool(reach.is_terminal(goal, goal, jnp.zeros(reach.observation_size)))
    assert bool(
        envs.make("mass_spring_damper").is_terminal(goal[:1], goal[:1], jnp.zeros(2))
    )  # the paper's envs end on success


def test_sizes_and_dt_are_the_v4_tasks(reach):
    assert (reach.observation_size, reach.goal_size, reach.action_size) == (10, 3, 4)
    assert reach.dt == pytest.approx(0.04) and reach.max_steps == 50


def test_the_first_observation_is_gymnasium_robotics_at_the_same_state(reach):
    import mujoco
    from fetch_reference import copied_state

    from aac_jax.envs import _mjx, robotics

    mjx = _mjx.load()

    theirs = robotics.make("FetchReach-v4").unwrapped
    obs, _ = theirs.reset(seed=3)
    # the kinematics from MuJoCo's C forward on our model (mjx.forward is MuJoCo's own, and
    # compiling it for Fetch on XLA:CPU takes most of a minute; test_fetch_validation steps MJX)
    ours = mujoco.MjData(reach.mj_model)
    ours.qpos[:], ours.qvel[:] = copied_state(reach, theirs)
    mujoco.mj_forward(reach.mj_model, ours)
    observation, achieved = jax.jit(reach._observe)(mjx.put_data(reach.mj_model, ours))
    np.testing.assert_allclose(np.asarray(observation), obs["observation"], atol=1e-5)
    np.testing.assert_allclose(np.asarray(achieved), obs["achieved_goal"], atol=1e-5)
    # the settled start is Gymnasium-Robotics' to 0.2 mm (its base slides and mesh contacts are gone)
    np.testing.assert_allclose(reach.settled.gripper_xpos, theirs.initial_gripper_xpos, atol=2e-4)


def test_goals_are_drawn_around_the_settled_gripper_within_the_target_range(reach):
    keys = jax.random.split(jax.random.PRNGKey(0), 256)
    _, goals = jax.vmap(reach._sample)(keys)
    offset = np.asarray(goals) - reach.settled.gripper_xpos
    assert np.abs(offset).max() <= 0.15 + 1e-6 and np.abs(offset).max() > 0.13
