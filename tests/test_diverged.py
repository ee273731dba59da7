"""Diverged training is loud (issue: --q-lr 1e30 used to train to a nan table and exit 0): a
warning at the chunk where it happens, 'diverged' in the summary and metrics, and exit status 3;
results.diverged_runs against a hand-made case."""

import json

import numpy as np
from helpers import TINY_CLI


def test_a_run_that_diverges_warns_records_it_and_exits_3(tmp_path, cli_in_process):
    out = tmp_path / "run"
    done = cli_in_process("train", *TINY_CLI, "--q-lr", "1e30", "--out", str(out))
    assert done.returncode == 3, done.stderr[-2000:]
    assert "warning: run 1 diverged in the chunk ending at step" in done.stderr
    assert "runs diverged" in done.stderr and "exit status 3" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [d["run"] for d in summary["diverged"]] == [1] and summary["diverged"][0]["step"] > 0
    assert json.loads((out / "metrics.json").read_text())["diverged"] == summary["diverged"]
    assert "diverged: run 1 (non-finite" in (out / "summary.txt").read_text()


def test_diverged_runs_names_the_run_the_first_step_and_the_fields():
    from aac_jax.core import evaluate as eval_lib
    from aac_jax.run import results

    runs, chunks = 3, 4
    arrays = {k: np.zeros((runs, chunks)) for k in results.RUN_FIELDS + ("critic_loss", "alpha")}
    arrays.update({"eval_" + k: np.zeros((runs, chunks, 2, 3)) for k in eval_lib.METRICS})
    arrays["train_return"][:] = np.nan  # no episode ended: not a divergence
    arrays["critic_loss"][1, 2:] = np.inf
    arrays["eval_steady_state_error"][1, 3, 0, 1] = np.nan
    found = results.diverged_runs(arrays, [10, 11, 12], [100, 200, 300, 400])
    assert found == [{"run": 11, "step": 300, "fields": ["critic_loss", "eval_steady_state_error"]}]
