"""The Gymnasium adapter under the real checkers of Gymnasium and Stable-Baselines3."""

import tempfile
import warnings

import gymnasium
import numpy as np
import pytest

# Stable-Baselines3 imports torch; do it here, at collection, before any test has started a
# thread. Imported first inside a test, torch was once imported by a second, non-main thread
# at the same time (on a fresh clone; etils' array checks, used by Orbax and Flax, import torch
# as soon as it is in sys.modules), Python 3.11's module lock failed with a KeyError, and
# every later import of torch in that worker failed on the half-initialised module.
import stable_baselines3  # noqa: F401

from aac_jax import envs
from aac_jax.envs import gymnasium as gym_adapter
from aac_jax.errors import BadInput

# the MJX Fetch envs have their own tests (test_fetch.py; test_fetch_validation.py under make test-fetch)
CLOSED_FORM_ENVS = [name for name in envs.names() if not name.startswith("fetch_")]


@pytest.fixture(scope="module", params=CLOSED_FORM_ENVS)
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


def test_sb3_sac_with_her_runs_on_the_adapter(experiment, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger would write
    env = gym_adapter.make("mass_spring_damper", max_steps=100)
    model = experiment("compat_advised").her_sac(env, 0, learning_starts=100, batch_size=32, width=32)
    model.learn(total_timesteps=300)
    assert not list(tmp_path.glob("SB3-*"))  # learn() made no log folder in the temp dir
    sample = model.replay_buffer.sample(16)
    assert sample.rewards.shape == (16, 1) and np.all(np.isfinite(sample.rewards.numpy()))
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,)


def test_missing_info_is_a_clear_error(adapter):
    obs, _ = adapter.reset(seed=0)
    with pytest.raises(KeyError, match="copy_info_dict=True"):
        adapter.compute_reward(obs["achieved_goal"][None], obs["desired_goal"][None], [{}])


# ---- Advised: an adviser in front of any Gymnasium goal env's policy -------------------------------
def test_advised_passes_gymnasiums_checker():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        # the one warning a checker gives any wrapper; every other one fails the test
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(
            gym_adapter.Advised(gym_adapter.make("mass_spring_damper", max_steps=50), (1.3, 0.1, 0.1)),
            skip_render_check=True,
        )


def test_advised_shows_the_synthetic_error_of_the_envs_own_advised_step():
    """Through the wrapper, achieved_goal - desired_goal is the synthetic error the JAX env's own
    advise() computes on the same observations; the reward, info and real goal are untouched."""
    from aac_jax.advising.adviser import PID

    inner = gym_adapter.make("mass_spring_damper", max_steps=40)
    wrapped = gym_adapter.Advised(inner, (1.3, 0.1, 0.1))
    pid, env = PID(1.3, 0.1, 0.1), inner.env
    obs, _ = wrapped.reset(seed=5)
    memory = env.initial_adviser_memory()
    rng = np.random.default_rng(0)
    for t in range(40):
        synthetic, memory = env.advise(pid, memory, inner._state.obs)
        np.testing.assert_allclose(obs["achieved_goal"] - obs["desired_goal"], synthetic, atol=1e-5)
        np.testing.assert_array_equal(wrapped.real_goal, np.asarray(inner._state.obs.desired_goal))
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, reward, terminated, truncated, info = wrapped.step(action)
        assert reward == pytest.approx(float(inner._state.reward))  # the env's reward, with the real goal
        assert info["is_success"] == bool(inner._state.success)
        if terminated or truncated:
            break
    # a new episode starts the adviser's memory from zero again
    obs, _ = wrapped.reset(seed=6)
    first, _ = env.advise(pid, env.initial_adviser_memory(), inner._state.obs)
    np.testing.assert_allclose(obs["achieved_goal"] - obs["desired_goal"], first, atol=1e-5)


def test_the_identity_adviser_changes_nothing():
    wrapped = gym_adapter.Advised(gym_adapter.make("robot_arm", max_steps=20), (1, 0, 0))
    obs, _ = wrapped.reset(seed=1)
    for _ in range(5):
        np.testing.assert_allclose(obs["desired_goal"], wrapped.real_goal, atol=1e-6)
        obs, *_ = wrapped.step(wrapped.action_space.sample())


def test_advised_refuses_what_is_not_a_goal_env():
    import gymnasium

    class Plain(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(-1, 1, (3,))
        action_space = gymnasium.spaces.Box(-1, 1, (1,))

    with pytest.raises(ValueError, match="Dict observation"):
        gym_adapter.Advised(Plain(), (1.3, 0.1, 0.1), dt=0.1)
    with pytest.raises(ValueError, match="pass dt"):
        inner = gym_adapter.make("mass_spring_damper")

        class NoDt(gymnasium.Wrapper):
            @property
            def unwrapped(self):
                return self

        gym_adapter.Advised(NoDt(inner), (1.3, 0.1, 0.1))
    with pytest.raises(ValueError, match="finite"):
        gym_adapter.Advised(gym_adapter.make("mass_spring_damper"), (1.3, float("nan"), 0.1))


def test_an_sb3_policy_on_our_adapter_holds_a_lower_error_behind_the_paper_pid():
    """The SB3 SAC+HER policy that experiments/compat_advised.py trained and committed, evaluated
    again here on three fixed episodes: PID (1.3, 0.1, 0.1) in front of it lowers its error."""
    import os
    import sys

    from stable_baselines3 import SAC

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sys.path.insert(0, os.path.join(root, "experiments"))
    try:
        import compat_advised
    finally:
        sys.path.pop(0)
    name = "mass_spring_damper"
    path = os.path.join(root, "results", "compat", f"sb3_{name}.zip")
    model = SAC.load(path, env=compat_advised.make_env(name), device="cpu")
    bare = compat_advised.steady_state_errors(model, name, None, episodes=3, horizon=400, window=100)
    advised = compat_advised.steady_state_errors(model, name, (1.3, 0.1, 0.1), episodes=3, horizon=400, window=100)
    assert advised.mean() < 0.7 * bare.mean(), (bare, advised)


# ---- Advised on goal envs other than ours: dt, spec, goal space, dtype --------------------------
class PointGoal(gymnasium.Env):
    """A float64 point mass goal env with a small goal space; dt where the test puts it."""

    def __init__(self, bound=1.0):
        box = gymnasium.spaces.Box(-bound, bound, (2,), np.float64)
        self.observation_space = gymnasium.spaces.Dict(
            observation=gymnasium.spaces.Box(-10, 10, (2,), np.float64), achieved_goal=box, desired_goal=box
        )
        self.action_space = gymnasium.spaces.Box(-1, 1, (2,), np.float32)
        self.x = np.zeros(2)

    def _obs(self):
        return {"observation": self.x.copy(), "achieved_goal": self.x.copy(), "desired_goal": np.array([0.9, -0.9])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = np.zeros(2)
        return self._obs(), {}

    def step(self, action):
        self.x = np.clip(self.x + 0.05 * np.asarray(action, np.float64), -1, 1)
        return self._obs(), 0.0, False, False, {}


class Repeat(gymnasium.Wrapper):
    def __init__(self, env, action_repeat=4, dt=None):
        super().__init__(env)
        self.action_repeat = action_repeat
        if dt is not None:
            self.dt = dt


class Simulator:
    dt = 0.02


class Model:
    class opt:
        timestep = 0.002


def test_advised_finds_dt_in_order_and_refuses_what_it_cannot_trust():
    plain = PointGoal()
    with pytest.raises(BadInput, match="tried the dt argument, env.unwrapped.dt, env.unwrapped.model"):
        gym_adapter.Advised(plain, (1.3, 0.1, 0.1))
    plain.sim = Simulator()
    assert gym_adapter.Advised(plain, (1, 0, 0)).dt_source == "env.unwrapped.sim.dt"
    plain.model, plain.frame_skip = Model(), 5
    advised = gym_adapter.Advised(plain, (1, 0, 0))
    assert advised.dt == pytest.approx(0.01) and "frame_skip" in advised.dt_source
    plain.dt = 0.03
    assert gym_adapter.Advised(plain, (1, 0, 0)).dt == pytest.approx(0.03)
    with pytest.raises(BadInput, match="repeats actions"):  # the env's own dt is not the policy's step
        gym_adapter.Advised(Repeat(plain), (1, 0, 0))
    assert gym_adapter.Advised(Repeat(plain, dt=0.12), (1, 0, 0)).dt == pytest.approx(0.12)
    assert gym_adapter.Advised(Repeat(plain), (1, 0, 0), dt=0.5).dt_source == "the dt argument"
    for bad in ("0.05", 0.0, -1.0, float("inf"), True):
        with pytest.raises(BadInput, match="must be a finite number > 0"):
            gym_adapter.Advised(plain, (1, 0, 0), dt=bad)


def test_advised_keeps_the_goal_dtype_and_warns_once_or_clips_when_the_goal_leaves_its_space():
    env = PointGoal(bound=1.0)
    env.dt = 0.1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        advised = gym_adapter.Advised(env, (3.0, 0.5, 0.0))  # |eps| > |e|: the fake goal overshoots the space
        obs, _ = advised.reset(seed=0)
        for _ in range(3):
            obs, *_ = advised.step(np.zeros(2, np.float32))
    assert obs["desired_goal"].dtype == np.float64 and advised.real_goal.dtype == np.float64
    assert not env.observation_space["desired_goal"].contains(obs["desired_goal"])
    assert len([w for w in caught if "left the env's desired_goal space" in str(w.message)]) == 1
    clipped = gym_adapter.Advised(env, (3.0, 0.5, 0.0), clip_goal=True)
    obs, _ = clipped.reset(seed=0)
    assert env.observation_space["desired_goal"].contains(obs["desired_goal"])


def test_gymnasium_make_rebuilds_advised_from_its_spec():
    gymnasium.register(
        id="AACJaxTest/MassSpringDamper-v0",
        entry_point="aac_jax.envs.gymnasium:GymnasiumGoalEnv",
        kwargs={"name": "mass_spring_damper", "max_steps": 20},
    )
    advised = gym_adapter.Advised(gymnasium.make("AACJaxTest/MassSpringDamper-v0"), (1.3, 0.1, 0.1))
    again = gymnasium.make(advised.spec)
    assert isinstance(again, gym_adapter.Advised) and again.dt == advised.dt
    first, _ = advised.reset(seed=3)
    second, _ = again.reset(seed=3)
    np.testing.assert_allclose(first["desired_goal"], second["desired_goal"])
