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
