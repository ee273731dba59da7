"""The scalar free-body step against MuJoCo's own Euler integrator, and the attitude angles
against the rotation they came from."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from aac_jax.envs import rigid_body

MASS, INERTIA, GRAVITY, DT = 0.7, (0.0135, 0.017, 0.024), 9.81, 0.001
XML = f"""<mujoco><option timestep="{DT}" integrator="Euler" gravity="0 0 -{GRAVITY}"/>
<worldbody><body><freejoint/><inertial pos="0 0 0" mass="{MASS}" diaginertia="{" ".join(map(str, INERTIA))}"/>
</body></worldbody></mujoco>"""


@pytest.mark.parametrize("seed", range(5))
def test_one_step_is_mujocos_euler_step_of_a_free_body(seed):
    rng = np.random.default_rng(seed)
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    quat = rng.normal(size=4)
    data.qpos[:] = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat)])
    data.qvel[:] = rng.normal(size=6) * [1, 1, 1, 5, 5, 5]
    wrench = rng.normal(size=6) * [5, 5, 5, 0.05, 0.05, 0.05]  # world force and torque at the centre of mass
    data.xfrc_applied[1] = wrench
    qpos, qvel = rigid_body.free_body_euler(
        tuple(data.qpos), tuple(data.qvel), tuple(wrench), MASS, INERTIA, GRAVITY, DT
    )
    mujoco.mj_step(model, data)
    np.testing.assert_allclose(np.array(qpos), data.qpos, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.array(qvel), data.qvel, rtol=1e-5, atol=1e-5)


def test_the_rotation_and_its_angles_agree_with_mujoco():
    rng = np.random.default_rng(7)
    for _ in range(5):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, quat)
        rotation = np.array(rigid_body.rotation_entries(*quat), dtype=np.float64)
        np.testing.assert_allclose(rotation, expected.reshape(3, 3), atol=1e-12)
        pitch, roll, yaw = (float(a) for a in rigid_body.attitude(rotation))
        cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
        rebuilt = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        rebuilt = rebuilt @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])  # yaw, then pitch, then roll (ZYX)
        np.testing.assert_allclose(rebuilt, rotation, atol=1e-5)
