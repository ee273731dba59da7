"""Joint-space physics for the envs whose MJCF model is a chain of 1-DoF joints.

:class:`JointState` is the whole physics state of such a model (no contacts, no
activations): its joint positions and velocities.  An env steps it in one of two ways,
chosen by its config's ``physics`` field:

* ``closed_form``: the model's equation of motion written out per joint and integrated
  with classic RK4 (:func:`rk4`), all elementwise, so XLA fuses a whole control step
  into a handful of kernels;
* ``mjx``: :func:`mjx_step` builds an ``mjx.Data`` from the state and calls
  ``mjx.step`` (the reference the closed form is tested against);
* ``mjx-warp``: the same on MuJoCo Warp (a CUDA GPU with warp-lang; envs/mjx_backend.py).  These
  models have no contacts, so no buffer of warp's can run out.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from . import _mjx

PHYSICS = ("closed_form", "mjx", "mjx-warp")


@struct.dataclass
class JointState:
    """Joint positions and velocities: the physics state of a contact-free joint chain."""

    qpos: jax.Array
    qvel: jax.Array


def rk4(acceleration, state: JointState, dt: float, steps: int = 1) -> JointState:
    """``steps`` classic RK4 steps of ``q'' = acceleration(q, q')`` of length ``dt``.

    This is the tableau of MuJoCo's RK4 integrator for hinge and slide joints, whose
    positions integrate linearly.  A Python loop, not a scan: the steps unroll into one
    elementwise expression that fuses.
    """
    q, v = state.qpos, state.qvel
    for _ in range(steps):
        a1 = acceleration(q, v)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = acceleration(q2, v2)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3 = acceleration(q3, v3)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = acceleration(q4, v4)
        q = q + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return JointState(q, v)


def mjx_step(mjx_model, state: JointState, ctrl, substeps: int = 1, warp_data=None) -> JointState:
    """``substeps`` calls of ``mjx.step`` from ``state`` under a held ``ctrl`` (``warp_data``: the
    warp backend's one-world data, :func:`envs.mjx_backend.put_model`)."""
    mjx = _mjx.load()
    data = (mjx.make_data(mjx_model) if warp_data is None else warp_data).replace(
        qpos=state.qpos, qvel=state.qvel, ctrl=ctrl
    )
    if substeps == 1:
        data = mjx.step(mjx_model, data)
    else:
        data = jax.lax.fori_loop(0, substeps, lambda _, d: mjx.step(mjx_model, d), data)
    return JointState(data.qpos.astype(jnp.float32), data.qvel.astype(jnp.float32))
