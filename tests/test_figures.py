"""The sweep's explanatory figures: the PID error model's verdicts hold in its own simulation."""

import numpy as np
import pytest

from aac_jax.design import figures


@pytest.mark.parametrize(
    "kp, ki, kd, a0, a1",
    [
        (1.3, 0.1, 0.1, -0.5, -1.0),
        (1.3, 1.98, 0.1, -0.5, -1.0),
        (1.3, 2.5, 0.1, -0.5, -1.0),
        (0.2, 0.3, 0.0, 0.0, 0.0),
        (2.0, 0.5, 1.0, 0.3, -0.2),
    ],
)
def test_verdict_agrees_with_numpy_roots_and_the_simulation(kp, ki, kd, a0, a1):
    roots = np.roots([1.0, kd - a1, kp - a0, ki])
    verdict = figures.routh_verdict(kp, ki, kd, a0, a1)
    largest = np.max(roots.real)
    if verdict == "stable":
        assert largest < 0
    elif verdict == "marginal":
        assert abs(largest) < 1e-6
    else:
        assert largest > 0
    e = figures.error_response(kp, ki, kd, a0, a1, seconds=60.0)
    tail = np.max(np.abs(e[-1000:]))
    if verdict == "stable":
        assert tail < 0.05
    elif verdict == "marginal":
        assert 0.1 < tail < 2.0  # a sustained oscillation, neither decaying nor growing
    else:
        assert tail > 2.0


def test_pid_response_figure_is_written(tmp_path):
    path = figures.pid_error_response(str(tmp_path / "pid.png"))
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_error_response_is_the_closed_loop_solution():
    """Against SciPy's adaptive integrator of e'' = (a1 - Kd) e' + (a0 - Kp) e - Ki int e."""
    from scipy.integrate import solve_ivp

    kp, ki, kd, a0, a1 = 1.3, 0.4, 0.1, -0.5, -1.0
    e = figures.error_response(kp, ki, kd, a0, a1, dt=0.01, seconds=10.0)
    t = np.arange(len(e)) * 0.01

    def loop(_, s):
        integral, err, derr = s
        return [err, derr, a1 * derr + a0 * err - (kp * err + ki * integral + kd * derr)]

    reference = solve_ivp(loop, (0.0, t[-1]), [0.0, 1.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12).y[1]
    np.testing.assert_allclose(e, reference, atol=1e-7)
