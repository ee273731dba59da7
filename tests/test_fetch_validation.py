"""The MJX Fetch envs against Gymnasium-Robotics on CPU (marked ``fetch``: minutes; make test-fetch).

Every paired episode starts our env from Gymnasium-Robotics' own reset (tests/fetch_reference.py).
The tolerances are the measured agreement with margin; docs/tutorials/fetch.md states them and why
the trajectories are not identical: once the arm moves, MuJoCo's C solver computes the mocap
weld's reference acceleration other than by the formula MJX implements (about 1e-3 relative,
results/fetch/dynamics.json; the first test below asserts it in float64).
"""

import numpy as np
import pytest
from fetch_reference import paired_episodes

pytestmark = [pytest.mark.fetch]
pytest.importorskip("gymnasium_robotics")


def test_the_reach_residual_is_mujocos_weld_reference_acceleration(tmp_path):
    """The measured account of the reach gap (experiments/fetch_dynamics.py, float64 MJX): the model
    changes cost under 2 mm over 50 random steps (MuJoCo's C solver on this model against
    Gymnasium-Robotics); from one identical state both solvers agree to 1e-6; one substep later
    the state still agrees to 1e-6, MJX's weld reference acceleration is MuJoCo's documented
    ``-b J qvel - k imp pos`` to the last bit, and C's departs from that formula by over 1e-4:
    the acceleration the trajectories part on."""
    import json
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "dynamics.json"
    script = os.path.join(root, "experiments", "fetch_dynamics.py")
    proc = subprocess.run([sys.executable, script, "--x64", "--episodes", "1", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(out.read_text())
    assert result["mjx_precision"] == "float64"
    assert result["gaps_m"]["c_ours_vs_gymnasium"]["max"] < 2e-3
    fresh, moved = result["one_state"][0], result["one_state"][1]
    assert fresh["qacc"]["rel"] < 1e-6 and fresh["weld_aref_mjx_vs_c"]["rel"] < 1e-6
    assert moved["efc_pos"]["rel"] < 1e-6 and moved["efc_vel"]["rel"] < 1e-6
    assert moved["weld_aref_mjx_vs_documented"]["rel"] < 1e-12
    assert moved["weld_aref_c_vs_documented"]["rel"] > 1e-4
    assert moved["qacc"]["rel"] > 1e-4  # and that is where the accelerations part


@pytest.mark.parametrize("name", ["fetch_push", "fetch_pick_and_place"])
@pytest.mark.parametrize("policy", ["random", "scripted"])
def test_push_and_pick_match_gymnasium_robotics_over_100_episodes(name, policy):
    """100 paired episodes (the same starts, and for "random" the same actions): the 95 % bootstrap
    intervals of the paired differences, ours minus Gymnasium-Robotics', in success rate and in
    return hold 0."""
    from fetch_reference import paired_batch

    from aac_jax.reports import stats

    paired = paired_batch(name, episodes=100, policy=policy)
    mean_diff = lambda a, b: np.mean(a - b, axis=-1)  # noqa: E731
    success = stats.bootstrap(mean_diff, paired.ours_success.astype(float), paired.theirs_success.astype(float))
    returns = stats.bootstrap(mean_diff, paired.ours_return, paired.theirs_return)
    assert success.low <= 0 <= success.high, success
    assert returns.low <= 0 <= returns.high, returns


def test_reach_follows_gymnasium_robotics_under_the_same_random_actions():
    paired = paired_episodes("fetch_reach", episodes=3, policy="random")
    gap = np.linalg.norm(paired.ours - paired.theirs, axis=-1)
    assert gap[:, 0].max() < 2e-3  # one step: within 2 mm
    assert gap.max() < 0.025  # 50 random steps: within 2.5 cm (measured 1.4 cm)


@pytest.mark.parametrize("name", ["fetch_push", "fetch_pick_and_place"])
def test_random_actions_give_gymnasium_robotics_success_and_reward(name):
    paired = paired_episodes(name, episodes=6, policy="random")
    assert abs(paired.ours_success.mean() - paired.theirs_success.mean()) <= 1 / 3
    assert abs(paired.ours_return.mean() - paired.theirs_return.mean()) <= 10.0
    # the block starts where Gymnasium-Robotics puts it
    np.testing.assert_allclose(paired.ours[:, 0], paired.theirs[:, 0], atol=5e-3)


def test_a_scripted_pick_and_place_succeeds_in_both():
    paired = paired_episodes("fetch_pick_and_place", episodes=6, policy="scripted")
    assert paired.theirs_success.mean() >= 5 / 6  # the script works on the reference
    assert paired.ours_success.mean() >= paired.theirs_success.mean() - 1 / 6
    assert abs(paired.ours_return.mean() - paired.theirs_return.mean()) <= 5.0
