"""Routh-Hurwitz on the paper's error model, and the verdicts it gives on an identified model.

Per goal dimension ``i`` (decoupled, ``b = B_ii``), under the PID adviser
``eps = -Kp e - Ki int(e) - Kd e'`` the closed loop's characteristic polynomial is
``s^3 + (b Kd - a1) s^2 + (b Kp - a0) s + b Ki``, which is the paper's ``s^3 + Kd' s^2 + Kp' s + Ki``
for ``b = 1``: stable iff ``b Kd - a1 > 0``, ``b Ki > 0`` and ``(b Kd - a1)(b Kp - a0) > b Ki``.
The appendix's MIMO condition for command tracking is ``rho(I - B) < 1`` (docs/method.md, the
adviser).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.design.identify import PROBE, ErrorModel, judged_dims
from aac_jax.errors import BadInput

STABLE, MARGINAL, UNSTABLE, UNKNOWN = "stable", "marginal", "unstable", "no verdict"
CONDITIONS = ("Kd' > 0", "Ki > 0", "Kd' Kp' > Ki")
"""The paper's three Routh-Hurwitz conditions, in the order ``RouthResult.margins`` holds them."""
"""Where ``aac-jax stability`` saves the identified model of a run (read back by ``aac-jax eval``)."""


class RouthResult(NamedTuple):
    """Routh-Hurwitz on ``s^3 + c2 s^2 + c1 s + c0``; every field has the gains' broadcast shape."""

    verdict: np.ndarray
    """stable / marginal / unstable (strings)."""
    violated: np.ndarray
    """The first condition that fails (``CONDITIONS``), '' when none fails; for a marginal
    verdict, the condition that holds with equality."""
    margins: np.ndarray
    """(..., 3): ``Kd'``, ``Ki`` and ``Kd' Kp' - Ki`` (all > 0 means stable)."""
    poles: np.ndarray
    """(..., 3) complex closed-loop poles."""
    coefficients: np.ndarray
    """(..., 3): ``c2, c1, c0``."""


def characteristic(kp, ki, kd, a0, a1, b=1.0):
    """``(c2, c1, c0)`` of ``s^3 + c2 s^2 + c1 s + c0``, broadcast over the arguments."""
    kp, ki, kd, a0, a1, b = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (kp, ki, kd, a0, a1, b)))
    return b * kd - a1, b * kp - a0, b * ki


def routh_hurwitz(kp, ki, kd, a0, a1, b=1.0, tol: float = 1e-9) -> RouthResult:
    """The stable / marginal / unstable verdict of the PID loop on the error model, vectorised.

    A margin within ``tol`` (relative to the coefficients' scale) of zero with none negative
    is marginal: a pole on the imaginary axis.
    """
    c2, c1, c0 = characteristic(kp, ki, kd, a0, a1, b)
    margins = np.stack([c2, c0, c2 * c1 - c0], axis=-1)
    scale = 1.0 + np.abs(np.stack([c2, c0, np.abs(c2 * c1) + np.abs(c0)], axis=-1))
    negative = margins < -tol * scale
    zero = np.abs(margins) <= tol * scale
    names = np.asarray(CONDITIONS + ("",))
    first_negative = np.where(negative.any(-1), np.argmax(negative, axis=-1), 3)
    first_zero = np.where(zero.any(-1), np.argmax(zero, axis=-1), 3)
    verdict = np.where(negative.any(-1), UNSTABLE, np.where(zero.any(-1), MARGINAL, STABLE))
    violated = np.where(negative.any(-1), names[first_negative], names[first_zero])
    companion = np.zeros(c2.shape + (3, 3))
    companion[..., 0, :] = np.stack([-c2, -c1, -c0], axis=-1)
    companion[..., 1, 0] = 1.0
    companion[..., 2, 1] = 1.0
    poles = np.linalg.eigvals(companion)
    order = np.lexsort((poles.imag, poles.real), axis=-1)
    poles = np.take_along_axis(poles, order, axis=-1)
    return RouthResult(verdict, violated, margins, poles, np.stack([c2, c1, c0], axis=-1))


def command_tracking(B) -> tuple[float, bool]:
    """``(rho(I - B), rho < 1)``: the appendix's MIMO condition that advising reduces the error.

    ``B`` is the steady-state gain from a shift of the shown error to the error (for an
    identified model, ``ErrorModel.tracking_gain()``)."""
    B = np.asarray(B, np.float64)
    if B.ndim != 2 or B.shape[0] != B.shape[1]:
        raise BadInput(f"B must be a square matrix, got shape {B.shape}")
    rho = float(np.max(np.abs(np.linalg.eigvals(np.eye(B.shape[0]) - B))))
    return rho, rho < 1.0


# ---- identification -------------------------------------------------------------------
def model_verdict(model: ErrorModel, kp, ki, kd, min_r2: float = PROBE.min_r2, dims=None):
    """Routh-Hurwitz per dimension under ``model``, and the overall verdict of each gain set.

    Returns ``(overall, per_dim)``: ``overall`` has the gains' broadcast shape (the worst of
    ``dims`` (default all) wins; 'no verdict' when one of them was fitted with R^2 below
    ``min_r2``), and ``per_dim`` is a RouthResult with a trailing axis over every dimension.
    """
    dims = judged_dims(len(model.a0), dims)
    kp, ki, kd = (np.asarray(v, np.float64)[..., None] for v in (kp, ki, kd))
    per_dim = routh_hurwitz(kp, ki, kd, model.a0, model.a1, np.diag(model.B))
    rank = {STABLE: 0, MARGINAL: 1, UNSTABLE: 2}
    worst = np.vectorize(rank.get, otypes=[int])(per_dim.verdict[..., dims]).max(axis=-1)
    overall = np.asarray([STABLE, MARGINAL, UNSTABLE])[worst]
    if np.any(model.r2[dims] < min_r2):
        overall = np.full(overall.shape, UNKNOWN)
    return overall, per_dim


def coupled_verdict(model: ErrorModel, kp, ki, kd, min_r2: float = PROBE.min_r2, dims=None, tol: float = 1e-9):
    """The PID loop on the judged dimensions *with their full input matrix*: ``(verdict, growth)``.

    :func:`model_verdict` judges each dimension alone on ``B_ii``; the fitted ``B`` also couples
    dimensions (an arm's joints move every coordinate of its tip), and a loop stable per
    dimension can be unstable coupled.  The state ``[int e, e, e']`` of the ``k`` judged dimensions
    has the closed-loop matrix ``[[0, I, 0], [0, 0, I], [-Ki B, diag(a0) - Kp B, diag(a1) - Kd B]]``;
    ``growth`` is its largest eigenvalue real part (1/s), stable when negative.  With a diagonal
    ``B`` this is Routh-Hurwitz per dimension.  'no verdict' below ``min_r2`` in a judged dimension.
    """
    dims = judged_dims(len(model.a0), dims)
    B = np.asarray(model.B, np.float64)[np.ix_(dims, dims)]
    a0, a1 = np.asarray(model.a0, np.float64)[dims], np.asarray(model.a1, np.float64)[dims]
    k = len(dims)
    eye, zero = np.eye(k), np.zeros((k, k))
    closed = np.block([[zero, eye, zero], [zero, zero, eye], [-ki * B, np.diag(a0) - kp * B, np.diag(a1) - kd * B]])
    growth = float(np.max(np.linalg.eigvals(closed).real))
    if np.any(np.asarray(model.r2)[dims] < min_r2):
        return UNKNOWN, growth
    scale = 1.0 + float(np.max(np.abs(closed)))
    verdict = STABLE if growth < -tol * scale else UNSTABLE if growth > tol * scale else MARGINAL
    return verdict, growth


def stable_region(model: ErrorModel) -> list[str]:
    """The Routh-Hurwitz conditions on (Kp, Ki, Kd) of each dimension, in words."""
    lines = []
    for i in range(len(model.a0)):
        b, a0, a1 = model.B[i, i], model.a0[i], model.a1[i]
        if abs(b) < 1e-12:
            lines.append(f"dim {i}: B_ii = 0, the adviser has no effect on this dimension")
            continue
        rel = ">" if b > 0 else "<"
        lines.append(
            f"dim {i}: Kd {rel} {a1 / b:.4g}, Ki {rel} 0, and "
            f"({b:.4g} Kd {-a1:+.4g}) ({b:.4g} Kp {-a0:+.4g}) > {b:.4g} Ki"
        )
    return lines


def unstable_warnings(model: ErrorModel, gains: list, min_r2: float = PROBE.min_r2, dims=None) -> list[str]:
    """A warning line for every adviser (Kp, Ki, Kd[, T]) that ``model`` predicts unstable or marginal."""
    dims = judged_dims(len(model.a0), dims)
    lines = []
    for g in gains:
        spec = spec_of(g)
        kp, ki, kd, _ = spec.pid
        if spec.is_identity:  # no adviser: eps = -e, no loop added
            continue
        overall, per_dim = model_verdict(model, kp, ki, kd, min_r2, dims)
        if overall in (UNSTABLE, MARGINAL):
            bad = [f"dim {i}: {per_dim.violated[i]}" for i in dims if per_dim.verdict[i] != STABLE]
            lines.append(
                f"warning: adviser {spec.label} is predicted {overall} under the identified "
                f"error model ({'; '.join(bad)}); it is used as given"
            )
    return lines


# ---- gain search -------------------------------------------------------------------------
