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


def test_a_finite_blow_up_is_caught_before_it_is_nan(tmp_path, cli_in_process):
    """The audit's run, shortened: learning rates of 10 blow the critic and the temperature up while
    every metric stays finite; the agent's bounds (a multiple of max |r| / (1 - gamma)) call it
    diverged, with exit 3, where it once passed as a good run."""
    out = tmp_path / "run"
    args = [*TINY_CLI, "--total-steps", "2000", "--q-lr", "10", "--actor-lr", "10", "--agent-hyper", "alpha_lr=10"]
    done = cli_in_process("train", *args, "--out", str(out))
    assert done.returncode == 3, done.stderr[-2000:]
    assert "beyond its bound" in done.stderr and "non-finite" not in done.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert all(np.all(np.isfinite(metrics["train"][k])) for k in ("critic_loss", "q_value", "alpha"))
    (diverged,) = metrics["diverged"]
    assert "alpha beyond its bound" in diverged["fields"]
    assert "beyond its bound" in (out / "summary.txt").read_text()


def test_a_healthy_run_stays_within_every_bound(small_run):
    """The small run the suite trains (3 seeds, SAC+HER): no metric comes near its bound."""
    from aac_jax.agents import base
    from aac_jax.run import results

    arrays = results.to_numpy(small_run.metrics)
    bounds = lambda v: {**base.value_bounds(v, "huber"), "alpha": base.TEMPERATURE_BOUND}  # noqa: E731  (SAC's)
    steps = list(range(arrays["train_return"].shape[1]))
    assert results.diverged_runs(arrays, [7, 8, 9], steps, bounds) == []
    assert np.all(arrays["value_scale"] > 0)


def test_a_resumed_diverged_run_names_the_step_its_files_give(tmp_path, cli, tiny_args):
    """kill -9 after progress checkpoints of a run that diverged early, then --resume: the warning
    names the chunk where it diverged (restored from the checkpoint), the step summary.json gives,
    not the first chunk trained after the resume."""
    from helpers import kill_train_after_checkpoint

    out, partial = tmp_path / "run", tmp_path / ".run.partial"
    args = [*tiny_args, "--total-steps", "2000", "--checkpoint-every", "1", "--q-lr", "1e30", "--out", str(out)]
    kill_train_after_checkpoint(args, partial, chunk=3)
    resumed = cli("train", *args, "--resume", timeout=600)
    assert resumed.returncode == 3, resumed.stderr[-3000:]
    (diverged,) = json.loads((out / "summary.json").read_text())["diverged"]
    lines = [line for line in resumed.stderr.splitlines() if "diverged in the chunk ending at step" in line]
    assert len(lines) == 1 and f"at step {diverged['step']:,} " in lines[0], (lines, diverged)
    assert json.loads((out / "config.json").read_text())["resumed_from_chunk"] >= 4
