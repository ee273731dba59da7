"""HER relabelling against a NumPy relabeller, on a buffer with known episodes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.core import her, replay


def numpy_goal_step(strategy, u, step, start, end):
    if strategy == "future":
        return step + min(int(np.floor(u * (end - step + 1))), end - step)
    if strategy == "episode":
        return start + min(int(np.floor(u * (end - start + 1))), end - start)
    return end


def fill(capacity, lengths, max_steps):
    """Insert episodes of the given lengths; next_achieved_goal = (episode id, absolute step, 0, 0)."""
    example = replay.Transition(
        *[jnp.zeros(4)] * 4, jnp.zeros(2), jnp.zeros(4), jnp.zeros(4), jnp.zeros(4), jnp.array(False)
    )
    buffer = replay.init(capacity, example)
    insert = jax.jit(replay.insert)
    step = 0
    episode_of_step = {}
    for ep, length in enumerate(lengths):
        for t in range(length):
            marker = jnp.array([ep, step, 0.0, 0.0], jnp.float32)
            tr = example._replace(
                next_achieved_goal=marker,
                achieved_goal=marker,
                next_observation=marker,
                desired_goal=jnp.array([9.0, 9.0, 0.0, 0.0]),
                terminated=jnp.array(t == length - 1),
            )
            buffer = insert(buffer, tr, step, jnp.array(t == length - 1 or t == max_steps - 1))
            episode_of_step[step] = ep
            step += 1
    return buffer, step, episode_of_step


def episode_range(lengths):
    """(start, end) absolute steps of each episode."""
    bounds, s = [], 0
    for length in lengths:
        bounds.append((s, s + length - 1))
        s += length
    return bounds


@pytest.mark.parametrize("capacity", [200, 64])  # 64 wraps the ring
def test_episode_bounds_match_numpy(capacity):
    lengths = [7, 20, 3, 30, 1, 12, 25, 9]  # the last one is still running
    buffer, inserted, episode_of_step = fill(capacity, lengths, 40)
    bounds = episode_range(lengths)
    slots = jnp.arange(min(inserted, capacity))
    start, end = replay.episode_bounds(buffer, slots, inserted, 40)
    absolute = np.asarray(replay.absolute_step(buffer, slots, inserted))
    oldest = max(inserted - capacity, 0)
    for slot, step, s, e in zip(np.asarray(slots), absolute, np.asarray(start), np.asarray(end)):
        ep = episode_of_step[int(step)]
        true_start, true_end = bounds[ep]
        assert slot == step % capacity
        assert e == true_end
        assert s == max(true_start, oldest)


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_goal_step_matches_numpy(strategy):
    rng = np.random.default_rng(0)
    start = rng.integers(0, 100, 500)
    end = start + rng.integers(0, 50, 500)
    step = start + (rng.uniform(size=500) * (end - start + 1)).astype(int)
    u = rng.uniform(size=500).astype(np.float32)
    got = np.asarray(her.goal_step(strategy, jnp.asarray(u), jnp.asarray(step), jnp.asarray(start), jnp.asarray(end)))
    expected = [numpy_goal_step(strategy, *args) for args in zip(u, step, start, end)]
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
@pytest.mark.parametrize("capacity", [300, 80])
def test_sampled_goals_come_from_the_same_episode(strategy, capacity):
    env = envs.make("mass_spring_damper", max_steps=40)
    lengths = [7, 20, 3, 30, 1, 12, 25, 9, 40, 14]
    buffer, inserted, episode_of_step = fill(capacity, lengths, 40)
    bounds = episode_range(lengths)
    sample = jax.jit(lambda k: her.sample(k, buffer, inserted, 512, env, strategy, 0.8))
    relabel_count = 0
    for i in range(4):
        batch = sample(jax.random.PRNGKey(i))
        own = np.asarray(batch.achieved_goal)
        goal = np.asarray(batch.desired_goal)
        for row, (o, g, r) in enumerate(zip(own, goal, np.asarray(batch.relabelled))):
            if not r:
                assert np.array_equal(g, [9.0, 9.0, 0.0, 0.0])
                continue
            relabel_count += 1
            ep, step = int(o[0]), int(o[1])
            goal_ep, goal_step = int(g[0]), int(g[1])
            assert goal_ep == ep, "a goal from another episode"
            if strategy == "future":
                assert step <= goal_step <= bounds[ep][1]
            elif strategy == "final":
                assert goal_step == bounds[ep][1]
            else:
                assert bounds[ep][0] <= goal_step <= bounds[ep][1]
        # rewards and terminals are the env's own rules on the new goal
        expected_reward = env.compute_reward(
            batch.next_achieved_goal, batch.desired_goal, batch.action, batch.next_observation
        )
        np.testing.assert_allclose(batch.reward, expected_reward, rtol=1e-6)
        expected_done = np.logical_or(
            np.asarray(env.is_success(batch.next_achieved_goal, batch.desired_goal)),
            np.asarray(env.is_failure(batch.next_observation)),
        )
        np.testing.assert_array_equal(batch.terminated, expected_done)
    fraction = relabel_count / (4 * 512)
    assert 0.75 < fraction < 0.85


def test_future_goal_at_own_step_gives_success_reward():
    """A 'final' relabel of an episode's last step makes that transition a success."""
    env = envs.make("mass_spring_damper", max_steps=40)
    buffer, inserted, _ = fill(100, [5, 6], 40)
    batch = her.sample(jax.random.PRNGKey(0), buffer, inserted, 256, env, "final", 1.0)
    # episode 0 ends at step 4; its marker (0, 4) stays inside the failure bound
    last = np.asarray(batch.achieved_goal)[:, 1] == 4
    assert last.any()
    assert np.all(np.asarray(batch.terminated)[last])
    assert np.all(np.asarray(batch.reward)[last] > 49)


def test_none_strategy_keeps_goals_and_stored_done():
    env = envs.make("mass_spring_damper", max_steps=40)
    buffer, inserted, _ = fill(100, [5, 6], 40)
    batch = her.sample(jax.random.PRNGKey(0), buffer, inserted, 128, env, "none", 0.8, recompute_termination=False)
    assert not np.any(np.asarray(batch.relabelled))
    assert np.all(np.asarray(batch.desired_goal)[:, 0] == 9.0)
    episode_last = np.isin(np.asarray(batch.achieved_goal)[:, 1], [4, 10])
    np.testing.assert_array_equal(np.asarray(batch.terminated), episode_last)


def test_lanes_keep_each_envs_episodes_apart():
    """A buffer of 3 envs side by side (num_envs = 3), each with episodes of its own lengths: every
    sampled transition is one that lane wrote, and a "future" goal comes from the same lane, the same
    episode and no earlier step (against the per-lane bookkeeping in NumPy)."""
    lengths = {0: [5, 9, 4, 7], 1: [12, 3, 10], 2: [25]}  # lane 2's episode is still running
    example = replay.Transition(
        *[jnp.zeros(4)] * 4, jnp.zeros(2), jnp.zeros(4), jnp.zeros(4), jnp.zeros(4), jnp.array(False)
    )
    buffer = replay.init(3 * 64, example, lanes=3)
    insert = jax.jit(replay.insert_lanes)
    ends = {lane: np.cumsum(ls) - 1 for lane, ls in lengths.items()}
    steps = 25
    for step in range(steps):
        markers, done = [], []
        for lane in range(3):
            episode = int(np.searchsorted(ends[lane], step))
            markers.append(example._replace(achieved_goal=jnp.array([lane, episode, step, 0.0]),
                                            next_achieved_goal=jnp.array([lane, episode, step, 0.0])))  # fmt: skip
            done.append(step in set(ends[lane].tolist()))
        batch = jax.tree.map(lambda *xs: jnp.stack(xs), *markers)
        buffer = insert(buffer, batch, step, jnp.array(done))

    env = envs.make("mass_spring_damper")
    sample = jax.jit(lambda k: her.sample(k, buffer, steps, 512, env, "future", 1.0), static_argnums=())
    batch = sample(jax.random.PRNGKey(0))
    lane, episode, step = (np.asarray(batch.achieved_goal[:, i]).astype(int) for i in range(3))
    goal_lane, goal_episode, goal_step = (np.asarray(batch.desired_goal[:, i]).astype(int) for i in range(3))
    assert set(lane.tolist()) == {0, 1, 2}
    np.testing.assert_array_equal(goal_lane, lane)
    np.testing.assert_array_equal(goal_episode, episode)
    assert np.all(goal_step >= step)
    for lane_id, ep, st in zip(lane, episode, goal_step):
        end = ends[lane_id][ep] if ep < len(ends[lane_id]) else steps - 1
        assert st <= min(end, steps - 1)
