"""The Gymnasium adapter under the real checkers of Gymnasium and Stable-Baselines3."""

import warnings

import numpy as np
import pytest

from aac_jax import envs
from aac_jax.envs import gymnasium as gym_adapter


@pytest.fixture(scope="module", params=envs.names())
def adapter(request):
    return gym_adapter.make(request.param, max_steps=50)


def test_gymnasium_check_env(adapter):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)  # a checker warning fails the test
        check_env(adapter, skip_render_check=True)


def test_sb3_check_env(adapter):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        check_env(adapter, warn=True)


def test_vectorised_goal_methods_match_single_calls(adapter):
    obs, info = adapter.reset(seed=3)
    infos, ags, dgs = [], [], []
    for _ in range(8):
        obs, reward, terminated, truncated, info = adapter.step(adapter.action_space.sample())
        assert reward == pytest.approx(
            adapter.compute_reward(obs["achieved_goal"], obs["desired_goal"], info), abs=1e-5
        )
        infos.append(info)
        ags.append(obs["achieved_goal"])
        dgs.append(obs["desired_goal"])
    batch = adapter.compute_reward(np.stack(ags), np.stack(dgs), np.array(infos))
    single = [adapter.compute_reward(a, d, i) for a, d, i in zip(ags, dgs, infos)]
    np.testing.assert_allclose(batch, single, rtol=1e-6)
    done = adapter.compute_terminated(np.stack(ags), np.stack(ags), np.array(infos))
    assert done.shape == (8,) and np.all(done)  # the achieved goal as goal is a success
    assert adapter.compute_truncated(np.stack(ags), np.stack(dgs), infos).shape == (8,)


def test_seeding_is_reproducible(adapter):
    a, _ = adapter.reset(seed=11)
    b, _ = adapter.reset(seed=11)
    c, _ = adapter.reset(seed=12)
    np.testing.assert_array_equal(a["desired_goal"], b["desired_goal"])
    assert not np.array_equal(a["desired_goal"], c["desired_goal"])


def test_sb3_sac_with_her_runs_on_the_adapter():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym_adapter.make("mass_spring_damper", max_steps=100)
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future", copy_info_dict=True),
        learning_starts=100,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=300)
    sample = model.replay_buffer.sample(16)
    assert sample.rewards.shape == (16, 1) and np.all(np.isfinite(sample.rewards.numpy()))
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,)


def test_missing_info_is_a_clear_error(adapter):
    obs, _ = adapter.reset(seed=0)
    with pytest.raises(KeyError, match="copy_info_dict=True"):
        adapter.compute_reward(obs["achieved_goal"][None], obs["desired_goal"][None], [{}])
