"""PX4's frames (NED world, FRD body) against the simulator's (z-up world, FLU body).

The quadcopter env's world frame has z up and its body frame has x forward and z up; which
way its x and y point on the ground does not matter to the physics. We fix them as x north,
y west, z up (NWU), so that one sign flip ``D = diag(1, -1, -1)`` maps NED to the sim world
*and* FRD to the sim body (FLU):

* vectors: ``v_sim = D v_ned`` and ``v_flu = D v_frd`` (D is its own inverse);
* rotations: ``R_sim = D R_ned D`` (body-to-world), so roll is unchanged, pitch and yaw flip
  sign: sim pitch > 0 is nose *down*, sim yaw > 0 is turning *left* (west of north);
* the accelerometer: PX4 reports the specific force in FRD (about (0, 0, -9.8) at rest).
  The ``px4_1400g`` variant's observation is the true specific force in FLU, ``D a_frd``;
  the ``paper`` variant's is rlschool's quirk, gravity rotated into the body frame,
  ``R_sim^T (0, 0, -g)``, which the bridge computes from the attitude, as the simulator did.

Everything here is NumPy on single samples: the bridge and the vehicle call it once per
message, where a jitted call would cost more than it saves.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

FLIP = np.array([1.0, -1.0, -1.0])
"""The diagonal of D: NED <-> sim world, FRD <-> FLU."""


def ned_to_sim(vector) -> np.ndarray:
    """A NED world vector (or FRD body vector) in the sim's world (or FLU body) frame."""
    return FLIP * np.asarray(vector, np.float64)


sim_to_ned = ned_to_sim  # D is its own inverse; the second name says which way a call goes


def rotation_from_euler(roll, pitch, yaw) -> np.ndarray:
    """Body-to-world rotation of ZYX Euler angles (yaw, then pitch, then roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_from_rotation(rotation) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a body-to-world rotation (the inverse of rotation_from_euler,
    and the formula the quadcopter env's ``attitude`` uses)."""
    r = np.asarray(rotation)
    return (
        float(np.arctan2(r[2, 1], r[2, 2])),
        float(np.arctan2(-r[2, 0], np.hypot(r[2, 1], r[2, 2]))),
        float(np.arctan2(r[1, 0], r[0, 0])),
    )


def quaternion_from_euler(roll, pitch, yaw) -> np.ndarray:
    """(w, x, y, z) of ZYX Euler angles: MAVLink's attitude quaternion when the angles are
    NED/FRD ones (SET_ATTITUDE_TARGET.q rotates FRD into NED)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def rotation_from_quaternion(q) -> np.ndarray:
    """Body-to-world rotation of a (w, x, y, z) quaternion (normalised first)."""
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_ned_to_sim(roll, pitch, yaw) -> tuple[float, float, float]:
    """NED/FRD Euler angles as the sim's (roll, pitch, yaw): ``R_sim = D R_ned D``."""
    return float(roll), -float(pitch), -float(yaw)


euler_sim_to_ned = euler_ned_to_sim  # the same flip both ways


class Telemetry(NamedTuple):
    """What PX4 reports of its state, in its frames (the fields of LOCAL_POSITION_NED,
    ATTITUDE and HIGHRES_IMU that the policy needs)."""

    position_ned: np.ndarray
    """(x, y, z) m, NED."""
    velocity_ned: np.ndarray
    """(vx, vy, vz) m/s, NED."""
    euler_ned: np.ndarray
    """(roll, pitch, yaw) rad of FRD in NED."""
    gyro_frd: np.ndarray
    """Body rates (p, q, r) rad/s about FRD axes."""
    accel_frd: np.ndarray
    """Specific force m/s^2 in FRD (about (0, 0, -g) at rest)."""


def telemetry_from_sim(qpos, qvel, specific_force) -> Telemetry:
    """PX4's view of a sim physics state: ``qpos`` (position, MuJoCo quaternion (w, x, y, z)
    body-to-world), ``qvel`` (world velocity, body rates) and the body specific force (FLU)."""
    qpos, qvel = np.asarray(qpos, np.float64), np.asarray(qvel, np.float64)
    roll, pitch, yaw = euler_from_rotation(rotation_from_quaternion(qpos[3:7]))
    return Telemetry(
        position_ned=sim_to_ned(qpos[:3]),
        velocity_ned=sim_to_ned(qvel[:3]),
        euler_ned=np.array(euler_sim_to_ned(roll, pitch, yaw)),
        gyro_frd=sim_to_ned(qvel[3:6]),
        accel_frd=sim_to_ned(specific_force),
    )


def observation_from_telemetry(telemetry: Telemetry, true_accelerometer: bool, gravity: float = 9.8):
    """The quadcopter env's 12-D observation and achieved goal from PX4 telemetry.

    Observation order, as the env builds it: body velocity (FLU), accelerometer, body rates
    (FLU), then sim pitch, roll, yaw. The achieved goal is the world velocity (sim frame).
    ``true_accelerometer`` is the variant's (``px4_1400g``: the IMU's specific force;
    ``paper``: gravity rotated into the body frame, computed from the attitude).
    """
    roll, pitch, yaw = euler_ned_to_sim(*telemetry.euler_ned)
    rotation = rotation_from_euler(roll, pitch, yaw)
    velocity = ned_to_sim(telemetry.velocity_ned)
    body_velocity = rotation.T @ velocity
    if true_accelerometer:
        accelerometer = ned_to_sim(telemetry.accel_frd)
    else:
        accelerometer = rotation.T @ np.array([0.0, 0.0, -gravity])
    observation = np.concatenate([body_velocity, accelerometer, ned_to_sim(telemetry.gyro_frd), [pitch, roll, yaw]])
    return observation.astype(np.float32), velocity.astype(np.float32)
