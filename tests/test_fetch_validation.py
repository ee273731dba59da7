"""The MJX Fetch envs against Gymnasium-Robotics on CPU (marked ``fetch``: minutes; make test-fetch).

Every paired episode starts our env from Gymnasium-Robotics' own reset (tests/fetch_reference.py).
The tolerances are the measured agreement with margin; docs/fetch.md states them and why the
trajectories are not identical: MJX steps in float32, and its constraint solution for the
mocap weld differs from MuJoCo's C solver by about 5e-4 relative at the same state (the
constraint Jacobian, position error and impedance agree to 1e-16).
"""

import numpy as np
import pytest
from fetch_reference import paired_episodes

pytestmark = [pytest.mark.fetch]
pytest.importorskip("gymnasium_robotics")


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
