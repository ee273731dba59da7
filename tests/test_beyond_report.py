"""results/beyond/REPORT.md is what the committed metrics give, and its per-seed counts are right."""

import numpy as np
from helpers import assert_page_current, load_experiment


def test_the_report_regenerates_from_the_committed_metrics():
    assert_page_current("beyond_report", "REPORT.md")


def test_per_seed_rows_count_halved_and_worse_seeds():
    beyond_report = load_experiment("beyond_report")
    cells = [{"her": "none", "train_adviser": [1, 0, 0, 0.1], "seed": s} for s in (1, 2, 3, 4)]
    # (cells, chunks, eval advisers): none, PID at the last chunk
    sse = np.ones((4, 2, 2))
    sse[:, -1, 0] = [1.0, 1.0, 1.0, 1.0]
    sse[:, -1, 1] = [0.1, 0.5, 0.9, 2.0]
    (row,) = beyond_report.per_seed_rows(cells, sse)
    assert (row["halved"], row["worse"]) == (2, 1)
    np.testing.assert_allclose(row["cut"], [0.9, 0.5, 0.1, -1.0])
    (first,) = beyond_report.per_seed_rows(cells, sse, chunk=0)
    assert first["halved"] == 0 and first["worse"] == 0
