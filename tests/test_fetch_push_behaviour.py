"""experiments/fetch_push_behaviour.py: its per-episode counts, against a NumPy loop."""

import numpy as np
from helpers import load_experiment


def test_closest_approach_and_block_displacement_are_what_a_loop_gives():
    script = load_experiment("fetch_push_behaviour")
    rng = np.random.default_rng(0)
    steps, episodes = 7, 5
    grip = rng.normal(size=(steps, episodes, 3))
    block = rng.normal(size=(steps, episodes, 3)) * 0.01
    start_block = rng.normal(size=(episodes, 3)) * 0.01
    obs = np.concatenate([grip, block, block - grip, rng.normal(size=(steps, episodes, 16))], axis=-1)
    start = np.concatenate([grip[0], start_block, start_block - grip[0], np.zeros((episodes, 16))], axis=-1)
    closest, moved = script.episode_stats(obs, start)
    for e in range(episodes):
        assert np.isclose(closest[e], min(np.linalg.norm(block[t, e] - grip[t, e]) for t in range(steps)))
        assert np.isclose(moved[e], max(np.linalg.norm(block[t, e] - start_block[e]) for t in range(steps)))
    stats = script.summary(np.array([0.01, 0.2]), np.array([0.0, 0.5]), np.array([True, False]))
    assert stats["reached_block"] == 0.5 and stats["block_moved"] == 0.5 and stats["success"] == 0.5
