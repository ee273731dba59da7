"""A trained quadcopter actor with its adviser, as the bridge runs it, and its MAVLink setpoint.

``FlightPolicy.act`` is one jitted call per control tick: the adviser's step on the goal error
(its memory carried by the caller, as the env carries it in its state) and the deterministic
actor on the extended observation, exactly the evaluation rollout's step. ``simulate`` runs
the same policy in the pure simulator from rest, the reference a MAVLink flight is compared to.

The thrust mapping. The policy's first output is a vertical-speed setpoint, but
``SET_ATTITUDE_TARGET`` carries a normalised thrust. The bridge therefore closes the
simulator's own vertical-speed law on its side, ``V = vz_gain (vz_sp - body vz) + V_hover``
(volts, with the body vz from telemetry), and sends ``thrust = hover_thrust * V / V_hover``
clipped to [0, 1]. The default ``hover_thrust`` is ``V_hover / V_max`` (1/3 for the paper's
5 V hover and 15 V limit), which the loopback vehicle maps back to exactly ``V``
(``V = thrust * V_max``). On a real airframe, set ``hover_thrust`` to its measured hover
thrust (PX4's MPC_THR_HOVER).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.advising import adviser as adviser_lib
from aac_jax.core import evaluate as eval_lib
from aac_jax.core import observation as obs_lib
from aac_jax.envs import GoalObs
from aac_jax.errors import BadInput

from . import frames


class Setpoint(NamedTuple):
    """One attitude + thrust setpoint, in the sim's frame (the policy's units)."""

    vz: float
    """Vertical-speed setpoint, m/s up."""
    pitch: float
    roll: float
    yaw: float
    """Attitude setpoint, rad, sim frame (pitch > 0 nose down, yaw > 0 left)."""


class AttitudeTarget(NamedTuple):
    """The fields of SET_ATTITUDE_TARGET."""

    q: np.ndarray
    """(w, x, y, z), FRD to NED."""
    thrust: float
    """Normalised collective thrust in [0, 1]."""


def setpoint_of_action(action, config) -> Setpoint:
    """The env's mapping of an action in [-1, 1]^4 to (vz, pitch, roll, yaw) setpoints."""
    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    return Setpoint(
        config.vz_limit * a[0], config.angle_limit * a[1], config.angle_limit * a[2], config.angle_limit * a[3]
    )


def attitude_target(setpoint: Setpoint, body_vz: float, env, hover_thrust: Optional[float] = None) -> AttitudeTarget:
    """The MAVLink attitude target of a sim-frame setpoint (see the module's thrust mapping)."""
    c, k = env.config, env.constants
    hover_thrust = default_hover_thrust(env) if hover_thrust is None else hover_thrust
    volts = c.vz_gain * (setpoint.vz - body_vz) + k.hover_voltage
    thrust = float(np.clip(hover_thrust * volts / k.hover_voltage, 0.0, 1.0))
    roll, pitch, yaw = frames.euler_sim_to_ned(setpoint.roll, setpoint.pitch, setpoint.yaw)
    return AttitudeTarget(frames.quaternion_from_euler(roll, pitch, yaw), thrust)


def default_hover_thrust(env) -> float:
    """``V_hover / V_max``: the thrust the loopback vehicle maps back to the hover voltage."""
    return env.constants.hover_voltage / env.config.voltage_limits[1]


def hold_target(env, hover_thrust: Optional[float] = None) -> AttitudeTarget:
    """Level attitude, yaw north, hover thrust: what the bridge sends when it cannot trust the policy."""
    thrust = default_hover_thrust(env) if hover_thrust is None else hover_thrust
    return AttitudeTarget(np.array([1.0, 0.0, 0.0, 0.0]), float(thrust))


class FlightPolicy:
    """A trained quadcopter actor, with an optional evaluation adviser in front of it."""

    def __init__(self, program, actor_params, adviser: Optional[adviser_lib.Adviser], label: str = "", spec=None):
        if program.env.name != "quadcopter":
            raise BadInput(f"aac-jax fly flies quadcopter runs; this run's env is {program.env.name!r}")
        self.program, self.env, self.adviser, self.label = program, program.env, adviser, label
        self.spec = spec
        """The adviser's spec (PID gains or another kind's), as flight logs record it."""
        policy, env = program.agent.policy(actor_params), program.env

        def act(memory, observation, achieved, goal):
            obs = GoalObs(observation, achieved, goal)
            synthetic_error, memory = env.advise(adviser, memory, obs)
            x = obs_lib.extended(obs.observation, obs.achieved_goal, synthetic_error)
            return policy(x), synthetic_error, memory

        self._act = jax.jit(act)
        self._params = actor_params

    def warm_up(self) -> None:
        """Compile the control tick now, so that the first tick in the air does not wait for it."""
        goal = np.zeros(self.env.goal_size, np.float32)
        self.act(self.initial_memory(), np.zeros(self.env.observation_size, np.float32), goal, goal)

    def initial_memory(self):
        """The adviser's memory at the start of a flight (zeros, as at an episode start)."""
        return self.env.initial_adviser_memory(self.adviser)

    def act(self, memory, observation, achieved, goal):
        """``(action, synthetic error, new memory)`` for one control tick (NumPy in, arrays out)."""
        action, synthetic, memory = self._act(
            memory,
            jnp.asarray(observation, jnp.float32),
            jnp.asarray(achieved, jnp.float32),
            jnp.asarray(goal, jnp.float32),
        )
        return np.asarray(action), np.asarray(synthetic), memory

    def simulate(self, goal_sim, seconds: float, start: str = "rest"):
        """The same policy flown in the pure simulator for ``seconds`` from ``start``: "rest"
        (rotors stopped) or "hover" (rotors carrying the weight, as after a takeoff); the
        world velocity (sim frame) after every control step, shape (steps, 3)."""
        env, policy, adviser = self.env, self.program.agent.policy(self._params), self.adviser
        steps = int(round(seconds / env.dt))
        starts = {"rest": env.physics_at_rest, "hover": env.physics_in_hover}
        if start not in starts:
            raise BadInput(f"start must be one of {', '.join(starts)}, not {start!r}")

        def rollout(goal):
            state = env.start_episode(starts[start](), goal, adviser)

            _, velocities = eval_lib.run_steps(
                env,
                eval_lib.deterministic_policy(policy),
                adviser,
                state,
                lambda state, _, nxt: nxt.obs.achieved_goal,
                length=steps,
            )
            return velocities

        return np.asarray(jax.jit(rollout)(jnp.asarray(goal_sim, jnp.float32)))


def load_policy(run_dir: str, cell: int = 0, adviser_gains=None) -> FlightPolicy:
    """The FlightPolicy of run ``cell`` of a quadcopter run directory (train or one sweep env);
    ``adviser_gains`` is any adviser spec (PID gains, an ``AdaptiveGains``), or None for none."""
    from aac_jax.advising.specs import spec_of
    from aac_jax.run.checkpoint import load_actor

    program, run, params = load_actor(run_dir, cell)
    spec = spec_of(adviser_gains) if adviser_gains is not None else None
    adviser = adviser_lib.build(spec) if spec is not None else None
    return FlightPolicy(program, params, adviser, label=str(run), spec=spec)


def velocity_error(velocities, goal) -> np.ndarray:
    """``|v - g|`` per sample."""
    return np.linalg.norm(np.asarray(velocities) - np.asarray(goal), axis=-1)


def steady_state_error(times, velocities, goal, window: float) -> float:
    """Mean ``|v - g|`` over the last ``window`` seconds of a trace (NaN for an empty trace)."""
    times = np.asarray(times)
    if times.size == 0:
        return math.nan
    keep = times >= times[-1] - window
    return float(velocity_error(np.asarray(velocities)[keep], goal).mean())
