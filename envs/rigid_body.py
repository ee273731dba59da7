"""A lone free rigid body in scalars: its rotation, MuJoCo's Euler step, and rlschool's attitude
angles, for the quadcopter's closed-form integrator (:mod:`aac_jax.envs.quadcopter`).

Everything is written in tuples of scalar arrays (no small matmuls, no gathers): XLA then
fuses a whole internal step into a handful of kernels, where 3x3 dots and concatenations
would each cost a kernel launch on a GPU, 50 times per control step.
"""

from __future__ import annotations

import jax.numpy as jnp


def rotation_entries(qw, qx, qy, qz):
    """The body-to-world rotation of a unit quaternion, as three rows of three scalars."""
    return (
        (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)),
        (2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)),
        (2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)),
    )


def apply(r, v):
    """``r @ v`` for rows ``r`` and a vector ``v`` of scalars."""
    return tuple(r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3))


def apply_transpose(r, v):
    """``r.T @ v``: a world vector in the body frame."""
    return tuple(r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2] for i in range(3))


def cross(a, b):
    """``a x b`` of two vectors of scalars."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(v):
    """The Euclidean length of a vector of scalars."""
    return jnp.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def free_body_euler(qpos, qvel, wrench, mass, inertia, gravity, dt):
    """One step of MuJoCo's Euler integrator for a lone free body with its centre of mass at
    the body origin and a diagonal inertia: ``(qpos, qvel)`` after ``dt`` under the world
    ``wrench`` (force, torque) applied at the centre of mass. All arguments but the constants
    are tuples of scalars (7, 6 and 6 of them), and so are the results.

    As ``mj_Euler`` does: the velocity first (linear in the world frame, angular in the body
    frame, with the gyroscopic bias), then the position with the new velocity, the quaternion
    turned by the body rates and renormalised.
    """
    r = rotation_entries(*qpos[3:7])
    w = qvel[3:6]
    torque_body = apply_transpose(r, wrench[3:6])
    momentum = tuple(inertia[i] * w[i] for i in range(3))
    gyroscopic = cross(w, momentum)
    v_new = (
        qvel[0] + dt * wrench[0] / mass,
        qvel[1] + dt * wrench[1] / mass,
        qvel[2] + dt * (wrench[2] / mass - gravity),
    )
    w_new = tuple(w[i] + dt * (torque_body[i] - gyroscopic[i]) / inertia[i] for i in range(3))
    rate = norm(w_new)
    half = 0.5 * dt * rate
    # sin(half) / rate, finite at rate 0
    scale = jnp.where(rate > 0, jnp.sin(half) / jnp.where(rate > 0, rate, 1.0), 0.5 * dt)
    tw, tx, ty, tz = jnp.cos(half), scale * w_new[0], scale * w_new[1], scale * w_new[2]
    aw, ax, ay, az = qpos[3:7]
    quat = (
        aw * tw - ax * tx - ay * ty - az * tz,
        aw * tx + ax * tw + ay * tz - az * ty,
        aw * ty - ax * tz + ay * tw + az * tx,
        aw * tz + ax * ty - ay * tx + az * tw,
    )
    length = jnp.sqrt(sum(e * e for e in quat))
    position = tuple(qpos[i] + dt * v_new[i] for i in range(3))
    return position + tuple(e / length for e in quat), v_new + w_new


def attitude(rotation):
    """(pitch, roll, yaw) of a body-to-world rotation, as rlschool computes them."""
    r = rotation
    roll = jnp.arctan2(r[2, 1], r[2, 2])
    pitch = jnp.arctan2(-r[2, 0], jnp.sqrt(r[2, 1] ** 2 + r[2, 2] ** 2))
    yaw = jnp.arctan2(r[1, 0], r[0, 0])
    return pitch, roll, yaw
