"""Fetch reach, push and pick-and-place (Gymnasium-Robotics' ``-v4`` tasks) as pure MJX goal envs.

The task definitions are Gymnasium-Robotics' (``gymnasium_robotics/envs/fetch``):

* **control**: a 4-D action in [-1, 1]; each step moves the mocap body welded to the gripper to
  the gripper's pose plus ``0.05 * action[:3]`` m (its quaternion plus ``(1, 0, 1, 0)``), sets the
  finger actuators (pick-and-place only) to the finger positions plus ``action[3]``, then runs
  ``n_substeps`` = 20 MuJoCo steps of 0.002 s: dt = 0.04 s.  Reach and push block the
  gripper: its fingers are put back to 0 after every step, and the physics re-evaluated;
* **observation** ``(grip_pos, object_pos, object_rel_pos, gripper_state, object_rot,
  object_velp, object_velr, grip_velp, gripper_vel)``, velocities times dt: 10 values for
  reach, 25 with the block;
* **achieved goal**: the grip site (reach) or the block;
* **goals**: the settled grip position plus U(-0.15, 0.15) per axis; with the block, at the
  table's height, and for pick-and-place lifted by U(0, 0.45) half the time;
* **block**: U(-0.15, 0.15) around the gripper in x and y, at least 0.1 m from it;
* **reward** sparse, ``-(d >= 0.05)`` (dense: ``-d``); **success** ``d < 0.05``; episodes never
  terminate (``terminates_on_success = False``) and truncate at 50 steps.

The model is Gymnasium-Robotics' own, with the collision changes of :mod:`.fetch_model`.
How close the trajectories are to Gymnasium-Robotics' is measured by
``tests/test_fetch_validation.py`` and stated in docs/tutorials/fetch.md.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from aac_jax.advising.attitude import rotation_matrix

from . import _mjx, fetch_model, mjx_backend
from .base import GoalEnv, Rules
from .validation import COUNT, NONNEGATIVE, POSITIVE, validate

REWARD_TYPES = ("sparse", "dense")
EPS4 = float(np.finfo(float).eps * 4.0)


@dataclasses.dataclass(frozen=True)
class FetchConfig:
    """Constants of a Fetch task; the defaults are Gymnasium-Robotics' FetchReach-v4."""

    reward_type: str = "sparse"
    """sparse (-1 until within distance_threshold, then 0) or dense (minus the distance)."""
    distance_threshold: float = 0.05
    """Success when the achieved goal is closer than this to the goal, in metres."""
    target_range: float = 0.15
    """Goals ~ settled grip position + U(-r, r) per axis."""
    obj_range: float = 0.15
    """The block starts at the gripper + U(-r, r) in x and y (tasks with a block)."""
    n_substeps: int = 20
    """MuJoCo steps of 0.002 s per control step."""
    max_steps: int = 50
    """Episodes truncate (never terminate) after this many steps."""
    num_eval_episodes: int = 10
    """Size of the fixed evaluation set, drawn once from the env's own distribution."""
    eval_seed: int = 2025
    """Seed of that draw (the set is the same on every machine)."""
    solver_iterations: int = 10
    """Newton iterations per physics step (Gymnasium-Robotics' model: 100).  MuJoCo's C solver
    never needs more than 9 on these tasks (tests/test_fetch.py); batched MJX iterates until its
    last env converges, so the cap sets the step's cost.  The cheaper cap tried first and the
    originals are compared with Gymnasium-Robotics in results/fetch/validation.json
    (docs/tutorials/fetch.md)."""
    ls_iterations: int = 10
    """Line-search iterations per Newton iteration (Gymnasium-Robotics' model: 50)."""
    task_contacts: bool = True
    """Leave out the contacts these tasks never make: the two fingers with each other and the
    gripper with the floor (the table lies between); false keeps every contact of the model."""
    physics: str = "mjx"
    """The MJX backend: mjx (MJX's JAX implementation, any device) or mjx-warp (MuJoCo Warp, a CUDA
    GPU with warp-lang; refused elsewhere).  See envs/mjx_backend.py."""
    unroll_substeps: bool = False
    """Write the ``n_substeps`` physics steps of a control step out one after another instead of
    looping over one: on mjx-warp each is one opaque call, so this costs little compile and spares
    the loop's per-iteration round trip to the host (measured in results/fetch/FETCH.md); on the
    JAX backend it multiplies the compile by ``n_substeps``."""
    worlds: int = 4096
    """mjx-warp only: the most worlds (parallel envs, times seeds, times evaluation lanes) that one
    call steps at once.  Warp's contacts are one pool shared by a call's worlds, sized at this many
    times the most contacts one world can have (counted from the model); a step that still runs out
    stops the run with an error naming this setting."""


RANGES = {
    **dict.fromkeys(("distance_threshold",), POSITIVE),
    **dict.fromkeys(("target_range", "obj_range"), NONNEGATIVE),
    **dict.fromkeys(
        ("n_substeps", "max_steps", "num_eval_episodes", "solver_iterations", "ls_iterations", "worlds"), COUNT
    ),
}


def goal_distance(achieved_goal, desired_goal):
    return jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)


def compute_reward(achieved_goal, desired_goal, action, observation, config: FetchConfig = FetchConfig()):
    """Gymnasium-Robotics' reward: -1 until success, then 0 (sparse), or ``-d`` (dense).

    Gymnasium-Robotics writes the sparse reward ``-(d > threshold)`` and success ``d < threshold``,
    which disagree at ``d == threshold`` exactly (reward 0, no success), a distance float32 can
    hit; here the reward is the success rule's own negation, ``-(d >= threshold)``, so the two
    always agree (and match Gymnasium-Robotics everywhere else)."""
    d = goal_distance(achieved_goal, desired_goal)
    if config.reward_type == "dense":
        return -d
    return -(d >= config.distance_threshold).astype(jnp.float32)


def is_success(achieved_goal, desired_goal, config: FetchConfig = FetchConfig()):
    """The achieved goal within distance_threshold of the goal."""
    return goal_distance(achieved_goal, desired_goal) < config.distance_threshold


def is_failure(observation, config: FetchConfig = FetchConfig()):
    """Fetch episodes never fail."""
    return jnp.zeros(observation.shape[:-1], bool)


def mat2euler(mat):
    """Gymnasium-Robotics' ``rotations.mat2euler`` of a (3, 3) rotation matrix."""
    cy = jnp.sqrt(mat[2, 2] * mat[2, 2] + mat[1, 2] * mat[1, 2])
    regular = cy > EPS4
    z = jnp.where(regular, -jnp.arctan2(mat[0, 1], mat[0, 0]), -jnp.arctan2(-mat[1, 0], mat[1, 1]))
    y = -jnp.arctan2(-mat[0, 2], cy)
    x = jnp.where(regular, -jnp.arctan2(mat[1, 2], mat[2, 2]), 0.0)
    return jnp.stack([x, y, z])


WARP_CARRIED = ("qpos", "qvel", "act", "ctrl", "mocap_pos", "mocap_quat", "qacc_warmstart", "time")
"""The fields of MuJoCo's state that one control step hands the next on the warp backend (the
rest is recomputed by every step; MuJoCo's ``mjSTATE_INTEGRATION`` less what these models lack)."""


@struct.dataclass
class WarpPhysics:
    """A Fetch world between control steps on the warp backend: MuJoCo's state, what the next
    action and the observation read of it, and the buffers' overflow since the episode started.

    Warp's ``mjx.Data`` is not carried whole: its contacts are one pool shared by every world of a
    call, which the batch slicing, stacking and ``where`` of the training loop must not touch."""

    state: dict
    """The fields of :data:`WARP_CARRIED`."""
    gripper_pos: jax.Array
    gripper_quat: jax.Array
    observation: jax.Array
    achieved: jax.Array
    overflow: jax.Array
    """Warp's overflow bits of :data:`envs.mjx_backend.FATAL_OVERFLOW` raised since the episode
    started (0: every step was MuJoCo's)."""


class FetchEnv(GoalEnv):
    """A Fetch task on MJX; subclasses set the task's Gymnasium-Robotics constants."""

    config_ranges = RANGES
    config_choices = {"reward_type": REWARD_TYPES, "physics": mjx_backend.BACKENDS}

    rules = Rules(compute_reward, is_success, is_failure)
    terminates_on_success = False
    goal_size = 3
    action_size = 4
    task: str
    has_object: bool
    block_gripper: bool
    gripper_extra_height: float
    target_in_the_air: bool
    base_qpos: dict = fetch_model.BASE_QPOS

    def __init__(self, config: FetchConfig = FetchConfig()):
        validate(self.name, config, self.config_ranges, self.config_choices)
        mjx_backend.require(config.physics, self.name)
        self.config = config
        self.warp = config.physics == "mjx-warp"
        self.max_steps = int(config.max_steps)
        self.num_eval_episodes = int(config.num_eval_episodes)
        self.observation_size = 25 if self.has_object else 10
        excluded = fetch_model.UNUSED_CONTACTS if config.task_contacts else ()
        self.mj_model = fetch_model.build_model(self.task, self.base_qpos, excluded)
        self.mj_model.opt.iterations = int(config.solver_iterations)
        self.mj_model.opt.ls_iterations = int(config.ls_iterations)
        self.dt = float(self.mj_model.opt.timestep * config.n_substeps)
        settled = fetch_model.settle(self.mj_model, self.has_object, self.gripper_extra_height, config.n_substeps)
        self.settled = settled
        m = self.mj_model
        self._grip_site = m.site(fetch_model.GRIP_SITE).id
        self._gripper_body = m.body(fetch_model.GRIPPER_BODY).id
        self._finger_qpos = np.array([fetch_model.joint_slices(m, j)[0].start for j in fetch_model.FINGER_JOINTS])
        self._finger_qvel = np.array([fetch_model.joint_slices(m, j)[1].start for j in fetch_model.FINGER_JOINTS])
        self._finger_actuators = np.array(
            [i for i in range(m.nu) if m.actuator_trnid[i, 0] in [m.joint(j).id for j in fetch_model.FINGER_JOINTS]]
        )
        if self.has_object:
            self._object_site = m.site(fetch_model.OBJECT_SITE).id
            self._object_qpos = fetch_model.joint_slices(m, fetch_model.OBJECT_JOINT)[0].start
        with jax.ensure_compile_time_eval():
            self.mjx_model, self._warp_data = mjx_backend.put_model(m, config.physics, config.worlds)

    @functools.cached_property
    def _eval_starts(self) -> tuple:
        """(block x, y; goal) of each evaluation episode, drawn on first use: the draw runs op by
        op (about 3 s on CPU), which listing the envs or checking their settings need not pay."""
        with jax.ensure_compile_time_eval():
            keys = jax.random.split(jax.random.PRNGKey(self.config.eval_seed), self.num_eval_episodes)
            object_xy, goal = jax.vmap(self._sample)(keys)
        return np.asarray(object_xy), np.asarray(goal)

    @property
    def eval_goals(self) -> np.ndarray:
        return self._eval_starts[1].copy()

    def goal_marker(self, goal):
        return np.asarray(goal[:3])

    # ---- episode starts --------------------------------------------------------
    def _sample(self, key):
        """(block x, y, goal) of one episode start, as Gymnasium-Robotics draws them."""
        c, start = self.config, jnp.asarray(self.settled.gripper_xpos, jnp.float32)
        k_obj, k_goal, k_air, k_lift = jax.random.split(key, 4)
        # Gymnasium-Robotics redraws the block until it is 0.1 m from the gripper; the first
        # of 32 draws that is, the same distribution (all 32 fail with probability 2e-15)
        tries = start[:2] + jax.random.uniform(k_obj, (32, 2), minval=-c.obj_range, maxval=c.obj_range)
        far = jnp.linalg.norm(tries - start[:2], axis=-1) >= 0.1
        object_xy = tries[jnp.argmax(far)]
        goal = start + jax.random.uniform(k_goal, (3,), minval=-c.target_range, maxval=c.target_range)
        if self.has_object:
            lift = jax.random.uniform(k_lift, (), minval=0.0, maxval=0.45)
            in_air = jax.random.uniform(k_air, ()) < 0.5 if self.target_in_the_air else False
            goal = goal.at[2].set(self.settled.height_offset + jnp.where(in_air, lift, 0.0))
        return object_xy, goal

    def _start_data(self, object_xy):
        qpos = jnp.asarray(self.settled.qpos)  # float64 where JAX runs in x64 (the validation does)
        if self.has_object:
            qpos = qpos.at[self._object_qpos : self._object_qpos + 2].set(object_xy)
        return self._physics_from(qpos, self.settled.qvel)

    def _physics_from(self, qpos, qvel):
        """The physics state of a MuJoCo joint state, its positions computed, on the env's backend."""
        data = self._warp_data if self.warp else _mjx.load().make_data(self.mjx_model)
        data = data.replace(qpos=jnp.asarray(qpos, data.qpos.dtype), qvel=jnp.asarray(qvel, data.qvel.dtype))
        data = self._positions(data)
        return self._carry(data, jnp.zeros((), jnp.int32)) if self.warp else data

    def _positions(self, data):
        """``data`` with the positions of its ``qpos`` computed: what an observation reads (poses,
        and the com frames a site's Jacobian uses).  Gymnasium-Robotics calls ``mj_forward`` here;
        the rest of a forward pass (contacts, constraints, accelerations) is recomputed by the
        next ``mj_step`` before anything reads it, and leaves ``qacc_warmstart`` alone, so these
        two of its stages give the same observation and the same next step at a fraction of its
        cost (and of its compile)."""
        mjx = _mjx.load()
        return mjx.com_pos(self.mjx_model, mjx.kinematics(self.mjx_model, data))

    def start_from_state(self, qpos, qvel, goal, adviser=None):
        """An episode ``State`` from a given MuJoCo joint state and goal, on the env's own backend
        (how the validation starts both envs from Gymnasium-Robotics' reset)."""
        return self._start(self._physics_from(qpos, qvel), jnp.asarray(goal, jnp.float32), adviser)

    def _sample_initial(self, key):
        object_xy, goal = self._sample(key)
        return self._start_data(object_xy), goal

    def _eval_initial(self, index):
        object_xy, goal = self._eval_starts
        return self._start_data(jnp.asarray(object_xy)[index]), jnp.asarray(goal)[index]

    # ---- the warp backend's carried state -------------------------------------------
    def _carry(self, data, overflow) -> WarpPhysics:
        """What a warp world hands the next control step (:class:`WarpPhysics`)."""
        observation, achieved = self._observe_data(data)
        fatal = jnp.bitwise_and(data._impl.overflow.astype(jnp.int32), mjx_backend.FATAL_OVERFLOW)
        return WarpPhysics(
            state={k: getattr(data, k) for k in WARP_CARRIED},
            gripper_pos=data.xpos[self._gripper_body],
            gripper_quat=data.xquat[self._gripper_body],
            observation=observation,
            achieved=achieved,
            overflow=jnp.bitwise_or(overflow, fatal),
        )

    def physics_overflow(self, data) -> jax.Array:
        """The warp buffers' overflow bits raised in this world since its episode started (0 on
        the JAX backend, which has no such buffers)."""
        if not self.warp:
            return jnp.zeros((), jnp.int32)
        return data.overflow

    # ---- physics -----------------------------------------------------------------
    def _physics_step(self, data, action):
        if self.warp:
            physics = data
            # a fresh overflow mask each step (warp's own is sticky), OR'd into the episode's
            data = self._warp_data.replace(**physics.state)
            data = data.replace(_impl=data._impl.replace(overflow=jnp.zeros_like(data._impl.overflow)))
            gripper_pos, gripper_quat = physics.gripper_pos, physics.gripper_quat
        else:
            gripper_pos, gripper_quat = data.xpos[self._gripper_body], data.xquat[self._gripper_body]
        m = self.mjx_model
        pos = gripper_pos + 0.05 * action[:3].astype(data.xpos.dtype)
        quat = gripper_quat + jnp.asarray(fetch_model.GRIPPER_ROTATION, data.xquat.dtype)
        data = data.replace(mocap_pos=pos[None], mocap_quat=quat[None])
        if len(self._finger_actuators) and not self.block_gripper:
            # position actuators: the target is the finger's position plus the command
            data = data.replace(
                ctrl=data.ctrl.at[self._finger_actuators].set(
                    data.qpos[self._finger_qpos] + action[3].astype(data.qpos.dtype)
                )
            )
        mjx = _mjx.load()
        if self.config.unroll_substeps:
            for _ in range(self.config.n_substeps):
                data = mjx.step(m, data)
        else:
            data = jax.lax.fori_loop(0, self.config.n_substeps, lambda _, d: mjx.step(m, d), data)
        if self.block_gripper:
            data = self._positions(data.replace(qpos=data.qpos.at[self._finger_qpos].set(0.0)))
        return self._carry(data, physics.overflow) if self.warp else data

    def _site_velocity(self, data, site):
        """(linear, angular) world velocity of a site: its Jacobian times qvel."""
        jacp, jacr = _mjx.load().jac(self.mjx_model, data, data.site_xpos[site], self.mj_model.site_bodyid[site])
        return data.qvel @ jacp, data.qvel @ jacr

    def _observe(self, data):
        if self.warp:
            return data.observation, data.achieved
        return self._observe_data(data)

    def _site_rotation(self, data, site):
        """A site's world rotation matrix (warp's Data keeps quaternions only)."""
        if self.warp:
            return rotation_matrix(data._impl.site_xquat[site])
        return data.site_xmat[site]

    def _observe_data(self, data):
        """``(observation, achieved goal)`` of an ``mjx.Data``."""
        dt = self.dt
        grip_pos = data.site_xpos[self._grip_site]
        grip_velp = self._site_velocity(data, self._grip_site)[0] * dt
        gripper_state = data.qpos[self._finger_qpos]
        gripper_vel = data.qvel[self._finger_qvel] * dt
        if self.has_object:
            object_pos = data.site_xpos[self._object_site]
            object_rot = mat2euler(self._site_rotation(data, self._object_site))
            velp, velr = self._site_velocity(data, self._object_site)
            parts = [
                grip_pos,
                object_pos,
                object_pos - grip_pos,
                gripper_state,
                object_rot,
                velp * dt - grip_velp,
                velr * dt,
                grip_velp,
                gripper_vel,
            ]
            achieved = object_pos
        else:
            parts = [grip_pos, gripper_state, grip_velp, gripper_vel]
            achieved = grip_pos
        return jnp.concatenate(parts).astype(jnp.float32), achieved.astype(jnp.float32)


class FetchReach(FetchEnv):
    """Move the gripper to a goal in the air (FetchReach-v4)."""

    name = "fetch_reach"
    task = "reach"
    has_object = False
    block_gripper = True
    gripper_extra_height = 0.2
    target_in_the_air = True
    base_qpos = {**fetch_model.BASE_QPOS, "robot0:slide0": 0.4049}


class FetchPush(FetchEnv):
    """Push a block to a goal on the table (FetchPush-v4)."""

    name = "fetch_push"
    task = "push"
    has_object = True
    block_gripper = True
    gripper_extra_height = 0.0
    target_in_the_air = False


class FetchPickAndPlace(FetchEnv):
    """Grasp a block and carry it to a goal on the table or in the air (FetchPickAndPlace-v4)."""

    name = "fetch_pick_and_place"
    task = "pick_and_place"
    has_object = True
    block_gripper = False
    gripper_extra_height = 0.2
    target_in_the_air = True


GYMNASIUM_IDS = {
    "fetch_reach": "FetchReach-v4",
    "fetch_push": "FetchPush-v4",
    "fetch_pick_and_place": "FetchPickAndPlace-v4",
}
"""Each env's Gymnasium-Robotics counterpart, the reference its validation compares against."""
