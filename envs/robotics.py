"""Gymnasium-Robotics' Fetch and Shadow-Hand envs under MuJoCo 4, for the authors' pretrained
policies (``examples/authors_policies``).

Under MuJoCo 4, gymnasium-robotics 1.4.2 fails every Fetch and Hand reset: its joint helpers
(``gymnasium_robotics.utils.mujoco_utils``) test ``joint_type in (mjtJoint.mjJNT_HINGE,
mjtJoint.mjJNT_SLIDE)`` with ``joint_type`` a NumPy int32, and MuJoCo 4's pybind enums no
longer compare equal to one from their side (``mjJNT_HINGE == np.int32(3)`` is False), so the
assertion fails for every hinge joint.  :func:`make` registers the envs and, only where the
installed MuJoCo shows that behaviour, replaces the four joint helpers by ones that address
the joint by name through MuJoCo's own named access (``data.joint(name).qpos``), which needs
no type test.  Nothing happens at import.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from aac_jax.errors import BadInput

_FIXED = []


def enum_compare_broken() -> bool:
    """True where a MuJoCo joint-type enum does not equal the NumPy int of its value."""
    import mujoco

    hinge = mujoco.mjtJoint.mjJNT_HINGE
    return not (hinge == np.int32(int(hinge)))


def _setter(field: str, what: str):
    """A joint helper that writes ``data.joint(name).<field>``, its size checked."""

    def set_joint(model, data, name, value):
        target = getattr(data.joint(name), field)
        value = np.asarray(value, np.float64).reshape(-1)
        if value.shape != target.shape:
            raise ValueError(f"joint {name!r} has {target.size} {what}, got {value.size}")
        target[:] = value

    return set_joint


_set_qpos, _set_qvel = _setter("qpos", "positions"), _setter("qvel", "velocities")


def _get_qpos(model, data, name):
    return data.joint(name).qpos.copy()


def _get_qvel(model, data, name):
    return data.joint(name).qvel.copy()


def fix_joint_helpers() -> bool:
    """Replace gymnasium-robotics' joint helpers where MuJoCo's enums need it; True if replaced."""
    if _FIXED:
        return True
    if not enum_compare_broken():
        return False
    from gymnasium_robotics.utils import mujoco_utils

    mujoco_utils.set_joint_qpos, mujoco_utils.set_joint_qvel = _set_qpos, _set_qvel
    mujoco_utils.get_joint_qpos, mujoco_utils.get_joint_qvel = _get_qpos, _get_qvel
    _FIXED.append(True)
    return True


def make(env_id: str, max_episode_steps: Optional[int] = None, **kwargs):
    """``gymnasium.make`` of a Gymnasium-Robotics env (``FetchReach-v4``, ``HandManipulateBlockRotateXYZ-v1``,
    ...), its joint helpers fixed first where needed; the ``compat`` (or ``dev``) extra installs it."""
    import contextlib
    import io

    try:
        import gymnasium

        # its import prints a notice about Adroit envs' rewards (no env of ours) on stderr
        with contextlib.redirect_stderr(io.StringIO()):
            import gymnasium_robotics
    except ImportError:
        raise BadInput("the Fetch and Hand envs need gymnasium-robotics: pip install -e '.[compat]'") from None
    fix_joint_helpers()
    gymnasium.register_envs(gymnasium_robotics)
    if env_id not in gymnasium.registry:
        known = sorted(k for k in gymnasium.registry if k.startswith(("Fetch", "HandManipulate")))
        raise BadInput(f"no Gymnasium-Robotics env {env_id!r}; e.g. {', '.join(known[:6])}")
    return gymnasium.make(env_id, max_episode_steps=max_episode_steps, **kwargs)
