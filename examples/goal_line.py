"""A small third-party-style goal env that ends its episode on success, as panda-gym's PandaReach
does: a point on a line, moved by the action, ``terminated`` within 5 cm of the goal. Importing
this module registers it as ``GoalLine-v0``; ``aac-jax eval-policy --import examples/goal_line.py
--env GoalLine-v0`` finds it, as ``--import panda_gym --env PandaReach-v3`` would find panda-gym's.

``biased_policy`` stands for a trained policy that stops short of its goal: it aims 8 cm below
the goal it is shown (see docs/tutorials/pretrained.md, "A third-party env")."""

import gymnasium
import numpy as np
from gymnasium import spaces

SUCCESS_DISTANCE = 0.05


class GoalLine(gymnasium.Env):
    """x' = x + 0.1 * a, a in [-1, 1]; goal g in [-1, 1]; success |x - g| < 0.05, which terminates."""

    metadata = {"render_modes": []}
    dt = 0.1

    def __init__(self):
        box = spaces.Box(-2.0, 2.0, (1,), np.float64)
        self.observation_space = spaces.Dict(
            {"observation": spaces.Box(-2.0, 2.0, (2,), np.float64), "achieved_goal": box, "desired_goal": box}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def _obs(self):
        return {
            "observation": np.array([self.x, 0.0]),
            "achieved_goal": np.array([self.x]),
            "desired_goal": np.array([self.goal]),
        }

    def compute_reward(self, achieved_goal, desired_goal, info):
        return -(np.abs(np.asarray(achieved_goal) - desired_goal)[..., 0] >= SUCCESS_DISTANCE).astype(np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(-1.0, 1.0))
        self.goal = float(self.np_random.uniform(-1.0, 1.0))
        return self._obs(), {"is_success": False}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.1 * float(np.asarray(action).reshape(-1)[0]), -2.0, 2.0))
        success = abs(self.x - self.goal) < SUCCESS_DISTANCE
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], {}))
        return obs, reward, success, False, {"is_success": success}


OFFSET = 0.08
"""Where :func:`biased_policy` settles: this far below the goal it is shown, outside the band."""


def biased_policy(obs):
    """Aims 8 cm below the goal it is shown. From above the goal it passes through the success band
    on the way down (the env terminates there); held on, it settles 8 cm short: a steady-state
    error that an episode stopped at ``terminated`` never shows."""
    x, g = float(np.asarray(obs["achieved_goal"])[0]), float(np.asarray(obs["desired_goal"])[0])
    return np.array([np.clip(5.0 * (g - OFFSET - x), -1.0, 1.0)], np.float32)


if "GoalLine-v0" not in gymnasium.registry:
    gymnasium.register("GoalLine-v0", entry_point=GoalLine, max_episode_steps=100)
