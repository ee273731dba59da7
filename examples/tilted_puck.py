"""An env the package does not ship, in one file: a puck on a tilted, sticky table.

The puck slides on two joints with viscous friction; the table's tilt pulls it with a
constant force that the policy must hold against, the classic source of a steady-state
error that an adviser's integral action removes.  The physics is MuJoCo's own (``mjx.step``
on ``tilted_puck.xml``).  Train it from the CLI with

    aac-jax train --env examples/tilted_puck.py:TiltedPuck --eval-adviser 1,0,0 --eval-adviser 1.3,0.1,0.1

or run this file, which trains through the Python API and prints the steady-state table of
the same weights without and with the PID adviser.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from aac_jax.envs import GoalEnv, Rules
from aac_jax.run.flags import Widths

XML = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tilted_puck.xml")


@dataclasses.dataclass(frozen=True)
class TiltedPuckConfig:
    """Constants of the tilted puck."""

    dt: float = 0.05
    """Control step (and MuJoCo's RK4 step), s."""
    mass: float = 0.4
    """Puck mass, kg."""
    friction: float = 0.5
    """Viscous friction per axis, N s/m."""
    force_limit: float = 2.0
    """Actions in [-1, 1] push with up to this many N per axis."""
    tilt_deg: tuple = (3.0, 1.0)
    """Table tilt about y and x, degrees: gravity pulls the puck along x and y."""
    goal_range: float = 1.0
    """Goals and starts are drawn from U(-r, r) per axis."""
    success_radius: float = 0.02
    """Success: position and velocity errors below this."""
    failure_bound: float = 2.5
    """Failure: the puck leaves the table, |x| or |y| beyond this."""
    max_steps: int = 200
    """Episodes truncate after this many steps."""
    eval_goals: tuple = ((0.8, 0.8), (-0.5, 0.6), (0.3, -0.7))
    """Fixed evaluation goals, each from rest at the origin."""


def compute_reward(achieved_goal, desired_goal, action, observation, config):
    diff = achieved_goal - desired_goal
    shaped = -jnp.sum(diff[..., :2] ** 2, -1) - 0.1 * jnp.sum(diff[..., 2:] ** 2, -1)
    return shaped * config.dt + 1.0 * is_success(achieved_goal, desired_goal, config)


def is_success(achieved_goal, desired_goal, config):
    return jnp.all(jnp.abs(achieved_goal - desired_goal) < config.success_radius, axis=-1)


def is_failure(observation, config):
    return jnp.any(jnp.abs(observation[..., :2]) > config.failure_bound, axis=-1)


class TiltedPuck(GoalEnv):
    """Hold a puck at a goal on a tilted table (goal = position and zero velocity)."""

    name = "tilted_puck"
    config_class = TiltedPuckConfig
    rules = Rules(compute_reward, is_success, is_failure)
    observation_size, goal_size, action_size = 4, 4, 2

    def __init__(self, config: TiltedPuckConfig = TiltedPuckConfig()):
        self.config, self.dt, self.max_steps = config, float(config.dt), int(config.max_steps)
        goals = np.asarray(config.eval_goals, np.float32).reshape(-1, 2)
        self.eval_goals = np.concatenate([goals, np.zeros_like(goals)], axis=1)
        self.num_eval_episodes = len(goals)
        model = mujoco.MjModel.from_xml_path(XML)
        model.opt.timestep = config.dt
        model.dof_damping[:] = config.friction
        model.body_mass[model.body("puck").id] = config.mass
        model.actuator_gear[:, 0] = config.force_limit
        tilt = np.radians(config.tilt_deg)
        model.opt.gravity[:] = (9.81 * np.sin(tilt[0]), 9.81 * np.sin(tilt[1]), 0.0)
        with jax.ensure_compile_time_eval():  # made eagerly: inside a trace it would leak tracers
            self.mjx_model = mjx.put_model(model)

    def steady_state_error(self, achieved_goal, desired_goal):
        return jnp.linalg.norm(achieved_goal[..., :2] - desired_goal[..., :2], axis=-1)

    def _data(self, qpos):
        return mjx.make_data(self.mjx_model).replace(qpos=jnp.asarray(qpos, jnp.float32))

    def _sample_initial(self, key):
        k_start, k_goal = jax.random.split(key)
        r = self.config.goal_range
        goal = jax.random.uniform(k_goal, (2,), minval=-r, maxval=r)
        return self._data(jax.random.uniform(k_start, (2,), minval=-r, maxval=r)), jnp.concatenate([goal, jnp.zeros(2)])

    def _eval_initial(self, index):
        return self._data(jnp.zeros(2)), jnp.asarray(self.eval_goals)[index]

    def _physics_step(self, data, action):
        return mjx.step(self.mjx_model, data.replace(ctrl=action))

    def _observe(self, data):
        state = jnp.concatenate([data.qpos, data.qvel]).astype(jnp.float32)
        return state, state


@dataclasses.dataclass(frozen=True)
class Args:
    """Train SAC+HER on the tilted puck and evaluate it without and with the paper's adviser."""

    total_steps: int = 40_000
    """Env steps per seed."""
    seeds: int = 3
    """Seeds trained together."""
    eval_interval: int = 1000
    """Steps between evaluations."""
    hidden_sizes: Widths = (128, 128)
    """Widths of the hidden layers, as the CLI takes them (``--hidden-sizes 64,64``)."""
    out: Optional[str] = None
    """Also write a run directory here."""


def main(argv=None) -> None:
    from aac_jax import Hyperparameters, TrainConfig
    from aac_jax.cli import parse_script
    from aac_jax.run import driver
    from aac_jax.xla import cpu_backend

    args = parse_script(Args, argv, __doc__)
    cpu_backend.configure()
    config = TrainConfig(
        env=f"{os.path.abspath(__file__)}:TiltedPuck",
        total_steps=args.total_steps,
        eval_interval=args.eval_interval,
        learning_starts=min(1000, args.eval_interval),
        hidden_sizes=tuple(args.hidden_sizes),
        eval_horizon=200,
        steady_state_window=50,
        hyper=Hyperparameters(eval_advisers=((1, 0, 0), (1.3, 0.1, 0.1))),
    )
    result = driver.run(config, range(1, args.seeds + 1), args.out, overwrite=True)
    print(f"tilted puck, SAC+HER, {args.seeds} seeds, the same weights without and with the adviser:")
    print(result.table)


if __name__ == "__main__":
    main()
