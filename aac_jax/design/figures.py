"""The sweep's explanatory figures: the adviser's fake goals, and PID error responses.

* :func:`fake_goal_picture` (figure b): a trained actor on the mass-spring-damper from
  (0, 0) to the goal (1.2, 1.2), with and without the adviser; the real trajectory and
  the fake goal the actor is shown, ``g_fake = g_a - eps``, over time.
* :func:`pid_error_response` (figure c): the paper's second-order error model
  ``e'' = a1 e' + a0 e - (Kp e + Ki int e + Kd e')`` under stable, marginal and
  unstable gains (Routh-Hurwitz on ``s^3 + (Kd - a1) s^2 + (Kp - a0) s + Ki``),
  integrated with RK4 in NumPy.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aac_jax.advising.specs import spec_of  # noqa: E402
from aac_jax.files import save_figure


def fake_goal_picture(
    path: str, env, policy_of, actor_params, adviser, no_adviser, episode: int = 0, horizon: int = 400
) -> str:
    """Real trajectory and fake goals of one evaluation episode, without and with ``adviser``
    (``policy_of``: the agent's policy, actor parameters -> policy)."""
    import jax

    from aac_jax.core import evaluate

    fig, (ax_plane, ax_time) = plt.subplots(1, 2, figsize=(11, 4.5))
    goal = np.asarray(env.eval_reset(episode).obs.desired_goal)[:2]
    for gains_adviser, style in ((no_adviser, "--"), (adviser, "-")):
        first, trace = jax.jit(lambda p, a: evaluate.rollout(env, policy_of(p), a, episode, horizon))(
            actor_params, gains_adviser
        )
        position = np.concatenate(
            [np.asarray(first.obs.achieved_goal)[None, :2], np.asarray(trace.achieved_goal)[:, :2]]
        )
        fake = np.asarray(trace.achieved_goal)[:, :2] - np.asarray(trace.synthetic_error)[:, :2]
        gains = [float(np.asarray(getattr(gains_adviser, k))) for k in ("kp", "ki", "kd", "T")]
        label = spec_of(gains).label
        (line,) = ax_plane.plot(position[:, 0], position[:, 1], style, label=f"trajectory, {label}")
        if not spec_of(gains).is_identity:
            ax_plane.plot(
                fake[::10, 0],
                fake[::10, 1],
                ".",
                color=line.get_color(),
                alpha=0.5,
                label="fake goal (every 10th step)",
            )
        t = np.arange(1, horizon + 1) * env.dt
        ax_time.plot(
            t, np.linalg.norm(position[1:] - goal, axis=1), style, color=line.get_color(), label=f"|x - g|, {label}"
        )
        if not spec_of(gains).is_identity:
            ax_time.plot(t, np.linalg.norm(fake - goal, axis=1), ":", color=line.get_color(), label="|fake goal - g|")
    ax_plane.plot(*goal, "*", color="green", markersize=14, label="goal")
    ax_plane.plot(0, 0, "ko", label="start")
    ax_plane.set_xlabel("x")
    ax_plane.set_ylabel("y")
    ax_plane.set_aspect("equal", adjustable="datalim")
    ax_plane.set_title("Mass-spring-damper: trajectory and fake goals")
    ax_time.set_yscale("symlog", linthresh=1e-3)
    ax_time.set_xlabel("time (s)")
    ax_time.set_title("Distance to the real goal")
    for ax in (ax_plane, ax_time):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=100)


def routh_verdict(kp, ki, kd, a0, a1) -> str:
    """stable / marginal / unstable for s^3 + (Kd - a1) s^2 + (Kp - a0) s + Ki (``stability.routh_hurwitz``)."""
    from aac_jax.design import stability

    return str(stability.routh_hurwitz(kp, ki, kd, a0, a1).verdict)


def error_response(kp, ki, kd, a0, a1, e0=1.0, dt=0.01, seconds=40.0) -> np.ndarray:
    """e(t) of the closed loop from e(0) = e0, e'(0) = 0, sampled every ``dt``: the loop is linear
    in (int e, e, e'), so each sample is the last one times the exact transition matrix expm(A dt)."""
    from scipy.linalg import expm

    loop = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, a0 - kp, a1 - kd]])
    transition = expm(loop * dt)
    s = np.array([0.0, e0, 0.0])
    out = [s[1]]
    for _ in range(int(seconds / dt)):
        s = transition @ s
        out.append(s[1])
    return np.asarray(out)


def pid_error_response(path: str, a0: float = -0.5, a1: float = -1.0, kp: float = 1.3, kd: float = 0.1) -> str:
    """Figure (c): the error model under a stable, the marginal and an unstable Ki."""
    marginal_ki = (kd - a1) * (kp - a0)
    cases = [(0.1, "stable"), (marginal_ki, "marginal"), (1.25 * marginal_ki, "unstable")]
    fig, ax = plt.subplots(figsize=(7, 4))
    t = None
    for ki, expected in cases:
        verdict = routh_verdict(kp, ki, kd, a0, a1)
        e = error_response(kp, ki, kd, a0, a1)
        t = np.arange(e.size) * 0.01
        ax.plot(t, e, label=f"Kp={kp:g}, Ki={ki:.3g}, Kd={kd:g}: {verdict}")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylim(-3, 3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error e(t), e(0) = 1")
    ax.set_title(f"Second-order error model a0={a0:g}, a1={a1:g} under PID gains (Routh-Hurwitz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=100)
