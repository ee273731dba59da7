"""The authors' attitude and pose advisers (authors_attitude, authors_pose): step for step a NumPy
reading of the controller in their 2025 code, the wrong goal of their "no adviser" included, and
unlike the sound attitude adviser there."""

import jax
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising import specs as gains_lib
from aac_jax.errors import BadInput

DT = 0.04


def hamilton(p, q):
    """The quaternion product p q, (w, x, y, z), written out."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def their_attitude(kp, ki, sigma, achieved, desired, dt=DT):
    """Their quaternion PI as their code reads, in float64: error a d^-1 as it comes (no sign
    choice), an integral of its vector part while that is under sigma/2 (bounded by sigma/2), and
    the goal (sqrt(max(1 - |u|^2, 0)), u) a for u = -kp v - ki I, neither normalised nor flipped."""
    integral, shown = np.zeros(3), []
    for a, d in zip(np.asarray(achieved, np.float64), np.asarray(desired, np.float64)):
        v = hamilton(a, d * np.array([1, -1, -1, -1]))[1:]
        if np.linalg.norm(v) < sigma / 2:
            integral = np.clip(integral + v * dt, -sigma / 2, sigma / 2)
        u = -kp * v - ki * integral
        shown.append(hamilton(np.concatenate([[np.sqrt(max(1 - np.sum(u**2), 0.0))], u]), a))
    return np.array(shown)


def their_position(kp, ki, sigma, achieved, desired, dt=DT):
    """Their position PI: err = a - d, integrated while |err| < sigma within +-sigma; shown a - (kp err + ki I)."""
    integral, shown = np.zeros(3), []
    for a, d in zip(np.asarray(achieved, np.float64), np.asarray(desired, np.float64)):
        err = a - d
        if np.linalg.norm(err) < sigma:
            integral = np.clip(integral + err * dt, -sigma, sigma)
        shown.append(a - (kp * err + ki * integral))
    return np.array(shown)


def _show_all(adviser, achieved, desired):
    def body(state, ad):
        shown, state = adviser.show(state, ad[0], ad[1], DT)
        return state, shown

    return np.asarray(jax.jit(lambda: jax.lax.scan(body, adviser.init(achieved.shape[-1]), (achieved, desired))[1])())


def _trajectory(seed, n=60):
    """An achieved attitude closing in on a fixed goal, its sign flipped on every other step (the
    same attitude), so the error's real part is negative half the time."""
    rng = np.random.default_rng(seed)
    goal = rng.normal(size=4)
    goal /= np.linalg.norm(goal)
    desired = np.repeat(goal[None], n, axis=0)
    delta = Rotation.from_rotvec(np.linspace(2.0, 0.02, n)[:, None] * rng.normal(size=(1, 3)))
    achieved = np.roll((delta * Rotation.from_quat(np.roll(goal, -1))).as_quat(), 1, axis=1)
    achieved *= np.where(np.arange(n) % 2, -1, 1)[:, None]
    return achieved.astype(np.float32), desired.astype(np.float32)


@pytest.mark.parametrize("gains", [(1.0, 0.0, 0.1), (1.0, 0.3, 0.1), (1.0, 1.0, 0.3), (1.5, 0.5, 0.2)])
def test_the_authors_attitude_adviser_is_their_controller_step_for_step(gains):
    achieved, desired = _trajectory(0)
    shown = _show_all(adviser_lib.build(("authors_attitude", *gains)), achieved, desired)
    np.testing.assert_allclose(shown, their_attitude(*gains, achieved, desired), atol=1e-5)


def test_their_no_adviser_shows_a_wrong_goal_when_the_error_real_part_is_negative_and_ours_does_not():
    achieved, desired = _trajectory(1)
    theirs = _show_all(adviser_lib.build(gains_lib.parse_spec("authors_attitude:1,0,0.1")), achieved, desired)
    ours = _show_all(adviser_lib.build(gains_lib.parse_spec("attitude:1,0,0.1")), achieved, desired)
    np.testing.assert_allclose(ours, desired, atol=2e-5)  # the sound one shows the real goal
    error = np.array([hamilton(a, d * [1, -1, -1, -1]) for a, d in zip(achieved, desired)])
    as_rotation = np.abs(np.sum(theirs * desired, axis=1))  # 1 when the same attitude as the goal
    assert np.all(as_rotation[error[:, 0] >= 0] > 1 - 1e-5)
    # the real part negative and the error not tiny: a different rotation, the wrong goal
    wrong = (error[:, 0] < 0) & (np.linalg.norm(error[:, 1:], axis=1) > 0.05)
    assert wrong.sum() > 10 and np.all(as_rotation[wrong] < 1 - 1e-3)
    assert gains_lib.parse_spec("authors_attitude:1,0,0.1").is_identity is False


def test_the_authors_pose_adviser_is_their_combined_controller():
    rng = np.random.default_rng(3)
    achieved_q, desired_q = _trajectory(2, 30)
    achieved = np.concatenate([rng.normal(size=(30, 3)) * 0.05, achieved_q], axis=1).astype(np.float32)
    desired = np.concatenate([np.zeros((30, 3)), desired_q], axis=1).astype(np.float32)
    spec = gains_lib.parse_spec("authors_pose:1,0.5,0.2/1,0.3,0.1")
    assert gains_lib.format_spec(spec) == "authors_pose:1,0.5,0.2/1,0.3,0.1"
    shown = _show_all(adviser_lib.build(spec), achieved, desired)
    np.testing.assert_allclose(shown[:, :3], their_position(1.0, 0.5, 0.2, achieved[:, :3], desired[:, :3]), atol=2e-5)
    np.testing.assert_allclose(shown[:, 3:], their_attitude(1.0, 0.3, 0.1, achieved[:, 3:], desired[:, 3:]), atol=1e-5)


def test_the_authors_kinds_refuse_bad_input():
    with pytest.raises(BadInput, match="sigma > 0"):
        gains_lib.parse_spec("authors_attitude:1,0.3,0")
    with pytest.raises(BadInput, match="authors_pose"):
        gains_lib.parse_spec("authors_pose:1,0,0.1")
    with pytest.raises(BadInput, match="4 entries"):
        adviser_lib.build(gains_lib.parse_spec("authors_attitude:1,0.3,0.1")).init(7)
