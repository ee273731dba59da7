"""Gymnasium-Robotics' Fetch models, adapted so that MJX steps them, and their settled start.

The assets are Gymnasium-Robotics' own (MIT licence), read from the installed package
(the ``compat`` or ``dev`` extra installs it): ``reach.xml``, ``push.xml`` and
``pick_and_place.xml`` with their shared ``robot.xml``.  What changes, and why:

* **The robot's mesh geoms collide with nothing** (``contype = conaffinity = 0``; they stay
  as visual geoms).  ``mjx.put_model`` refuses the originals ("(mjGEOM_PLANE, mjGEOM_MESH)
  margin/gap not implemented"), and MJX's convex-mesh collisions would dominate the step.
  In the three tasks the arm's links do not touch the table, the floor or the block in
  normal use; the contacts that matter are made by the two finger boxes (unchanged) and
  the gripper's palm.
* **The palm gets a box collider**: the bounding box of the ``robot0:gripper_link`` mesh,
  with that geom's contact parameters (margin 0.001, solimp, solref, condim 3), so that a
  palm pressed onto the block or the table still meets it.
* **The base is fixed** where Gymnasium-Robotics puts it: its three slide joints (damping 1e11,
  so they never move) are removed and the base placed at their initial positions.  MJX steps in
  float32, and at that precision a 1e-7 m/s rounding of a base velocity is a 1e4 N damping
  force: with the slides the gripper drifted 1.1 cm from Gymnasium-Robotics' in 50 random
  steps, with one substep agreeing to 1e-7.
* Nothing else: masses, joints, the mocap weld, the solver (Newton, pyramidal cone, warm
  start), ``timestep`` 0.002 and the finger actuators are the originals.  The env
  (:class:`.fetch.FetchConfig`) may cap the solver's iterations and leave out
  :data:`UNUSED_CONTACTS`; it does both by default.

:func:`settle` repeats Gymnasium-Robotics' ``_env_setup`` on CPU MuJoCo: the initial joint
positions, the weld reset, the gripper moved above the table by the mocap for 10 control
steps of ``n_substeps`` physics steps; the env's every episode starts from the state it
leaves, as Gymnasium-Robotics' ``reset`` does.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import mujoco
import numpy as np

from aac_jax.errors import BadInput

TASK_XML = {"reach": "reach.xml", "push": "push.xml", "pick_and_place": "pick_and_place.xml"}
GRIPPER_BODY = "robot0:gripper_link"
GRIP_SITE = "robot0:grip"
OBJECT_SITE = "object0"
OBJECT_JOINT = "object0:joint"
FINGER_JOINTS = ("robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint")
GRIPPER_ROTATION = np.array([1.0, 0.0, 1.0, 0.0])
"""The fixed end-effector orientation every Fetch action adds to the mocap's quaternion."""
BASE_BODY = "robot0:base_link"
BASE_SLIDES = ("robot0:slide0", "robot0:slide1", "robot0:slide2")
BASE_QPOS = {"robot0:slide0": 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
"""Gymnasium-Robotics' initial base pose for push and pick-and-place (reach: slide0 0.4049)."""
OBJECT_QPOS = (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0)
FINGER_BODIES = ("robot0:r_gripper_finger_link", "robot0:l_gripper_finger_link")
UNUSED_CONTACTS = (FINGER_BODIES, *(("world", body) for body in (GRIPPER_BODY, *FINGER_BODIES)))
"""Body pairs whose contacts these tasks never make (none in 30 random and 30 scripted episodes of
push and of pick-and-place on Gymnasium-Robotics' own env, at any substep: tests/test_fetch.py):
the fingers with each other, the gripper's palm and fingers with the floor.
Each is a box-box or plane-box pair MJX would test at every substep."""


def asset_dir() -> str:
    """The folder of Gymnasium-Robotics' Fetch XMLs in the installed package."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("gymnasium_robotics")
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.origin:
        raise BadInput(
            "the Fetch envs use Gymnasium-Robotics' assets (MIT): pip install -e '.[compat]' (make install does)"
        )
    return os.path.join(os.path.dirname(spec.origin), "envs", "assets", "fetch")


def _palm_box(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pos, quat, half sizes) in the gripper body's frame of its mesh geom's bounding box."""
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, GRIPPER_BODY)
    center, half = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:]
    quat = model.geom_quat[gid].copy()
    offset = np.zeros(3)
    mujoco.mju_rotVecQuat(offset, center, quat)
    return model.geom_pos[gid] + offset, quat, half.copy()


def build_model(task: str, base_qpos: dict, exclude: tuple = ()) -> mujoco.MjModel:
    """The task's Gymnasium-Robotics model with the collision changes of the module docstring;
    ``exclude``: body pairs whose contacts are left out (``<exclude>`` elements)."""
    if task not in TASK_XML:
        raise BadInput(f"unknown Fetch task {task!r}; valid tasks: {', '.join(TASK_XML)}")
    path = os.path.join(asset_dir(), TASK_XML[task])
    original = mujoco.MjModel.from_xml_path(path)
    pos, quat, half = _palm_box(original)
    palm = original.geom(GRIPPER_BODY)
    spec = mujoco.MjSpec.from_file(path)
    base = spec.body(BASE_BODY)
    base.pos = np.asarray(base.pos) + [base_qpos[name] for name in BASE_SLIDES]
    for name in BASE_SLIDES:
        spec.delete(spec.joint(name))
    for geom in spec.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            geom.contype = 0
            geom.conaffinity = 0
    spec.body(GRIPPER_BODY).add_geom(
        name="robot0:palm_collider",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=pos,
        quat=quat,
        size=half,
        rgba=[0, 0, 0, 0],
        mass=0.0,
        condim=int(palm.condim[0]),
        margin=float(palm.margin[0]),
        solimp=palm.solimp.copy(),
        solref=palm.solref.copy(),
        friction=palm.friction.copy(),
    )
    for body1, body2 in exclude:
        spec.add_exclude(bodyname1=body1, bodyname2=body2)
    return spec.compile()


class Settled(NamedTuple):
    """The state every episode starts from, and the two points goals are drawn around."""

    qpos: np.ndarray
    qvel: np.ndarray
    gripper_xpos: np.ndarray
    """Gymnasium-Robotics' ``initial_gripper_xpos``: the grip site after settling."""
    height_offset: float
    """The block's settled height (the table-top goal height); 0 without a block."""


def joint_slices(model: mujoco.MjModel, name: str) -> tuple[slice, slice]:
    """(qpos slice, qvel slice) of a joint."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    kind = int(model.jnt_type[jid])
    width = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}.get(kind, (1, 1))
    qadr, vadr = int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])
    return slice(qadr, qadr + width[0]), slice(vadr, vadr + width[1])


def settle(model: mujoco.MjModel, has_object: bool, gripper_extra_height: float, n_substeps: int):
    """Gymnasium-Robotics' ``_env_setup`` on CPU MuJoCo (float64), from a fresh ``MjData``."""
    data = mujoco.MjData(model)
    for name, value in ({OBJECT_JOINT: OBJECT_QPOS} if has_object else {}).items():
        data.qpos[joint_slices(model, name)[0]] = value
    model = _reset_welds(model)
    mujoco.mj_forward(model, data)
    grip = data.site(GRIP_SITE).xpos.copy()
    data.mocap_pos[0] = np.array([-0.498, 0.005, -0.431 + gripper_extra_height]) + grip
    data.mocap_quat[0] = GRIPPER_ROTATION
    for _ in range(10):
        mujoco.mj_step(model, data, nstep=n_substeps)
    height = float(data.site(OBJECT_SITE).xpos[2]) if has_object else 0.0
    return Settled(data.qpos.copy(), data.qvel.copy(), data.site(GRIP_SITE).xpos.copy(), height)


def _reset_welds(model: mujoco.MjModel) -> mujoco.MjModel:
    """Gymnasium-Robotics' ``reset_mocap_welds``: every weld's relative pose set to identity."""
    for i in range(model.neq):
        if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            model.eq_data[i, :7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    return model
