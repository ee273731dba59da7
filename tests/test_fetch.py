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


def test_at_exactly_the_threshold_reward_and_success_agree():
    """d == 0.05 in float32 (a 3-4-5 triangle scaled to it): no success, so reward -1, in the env's
    rule and in HER's, which is the same function."""
    goal = np.zeros((1, 3), np.float32)
    achieved = np.array([[0.03, 0.04, 0.0]], np.float32)
    d = np.asarray(fetch.goal_distance(achieved, goal))
    assert d[0] == np.float32(0.05)  # the edge itself, not a neighbour of it
    assert not bool(fetch.is_success(achieved, goal)[0])
    assert float(fetch.compute_reward(achieved, goal, None, None)[0]) == -1.0
    rules = envs.make("fetch_reach").rules
    assert rules.compute_reward is fetch.compute_reward and rules.is_success is fetch.is_success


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


@pytest.mark.parametrize("name", ["fetch_push", "fetch_pick_and_place"])
def test_the_contacts_left_out_never_occur_in_gymnasium_robotics_episodes(name):
    """task_contacts leaves out fetch_model.UNUSED_CONTACTS; on Gymnasium-Robotics' own env (MuJoCo's
    C solver, every contact of its model), 30 random and 30 scripted episodes make none of them at
    any substep, while the contacts the tasks need (the fingers on the block) do occur; and MuJoCo's
    C solver never needs more Newton iterations than the env's default cap."""
    import mujoco
    from fetch_reference import scripted_action

    from aac_jax.envs import fetch_model, robotics

    gym_env = robotics.make(fetch.GYMNASIUM_IDS[name]).unwrapped
    model, data = gym_env.model, gym_env.data
    left_out = {frozenset(pair) for pair in fetch_model.UNUSED_CONTACTS}
    seen, iterations = set(), []

    def substeps(action):  # Gymnasium-Robotics' mj_step(nstep=n_substeps), one substep at a time
        for _ in range(gym_env.n_substeps):
            mujoco.mj_step(model, data)
            iterations.append(int(data.solver_niter[0]))
            seen.update(map(frozenset, model.geom_bodyid[data.contact.geom[: data.ncon]].tolist()))

    gym_env._mujoco_step = substeps
    rng = np.random.default_rng(0)
    for episode in range(60):
        obs, _ = gym_env.reset(seed=episode)
        for _ in range(50):
            if episode < 30:
                action = rng.uniform(-1, 1, 4)
            else:
                action = scripted_action(obs["observation"], obs["desired_goal"], name.removeprefix("fetch_"))
            obs, *_ = gym_env.step(action)
    seen = {frozenset(model.body(b).name for b in pair) for pair in seen}  # body ids to names, once
    assert not seen & left_out, seen & left_out
    assert any("object0" in pair and any("finger" in b for b in pair) for pair in seen), seen
    # the env's default cap (FetchConfig.solver_iterations) is what C's solver needs at most, here
    counts = np.bincount(iterations)
    print(name, "C solver iterations per substep:", dict(enumerate(counts.tolist())))
    assert max(iterations) <= fetch.FetchConfig().solver_iterations, counts
