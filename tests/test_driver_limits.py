"""Ranges that mean what they say: seed numbers in [0, 2^32) and distinct, in the CLI and the
Python API alike; a run that could not finish in MAX_RUN_DAYS refused before it compiles; a huge
--seeds refused by its memory estimate, not killed; '~' expanded in an output path."""

import glob
import json
import os

import pytest
from helpers import TINY_CLI, tiny_config

from aac_jax.errors import BadInput
from aac_jax.run import driver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_fastest_rate_bound_is_above_every_committed_benchmark():
    rates = []
    for path in glob.glob(os.path.join(ROOT, "results", "**", "*.json"), recursive=True):
        text = open(path).read()
        if "env_steps_per_s_per_seed" not in text:
            continue

        def collect(node):
            if isinstance(node, dict):
                envs = (node.get("changes") or {}).get("num_envs", 1) if isinstance(node.get("changes"), dict) else 1
                for k, v in node.items():
                    if k == "env_steps_per_s_per_seed" and isinstance(v, (int, float)):
                        rates.append(v / envs)  # collection steps: each steps num_envs envs
                    collect(v)
            elif isinstance(node, list):
                for v in node:
                    collect(v)

        collect(json.loads(text))
    assert rates and max(rates) < driver.FASTEST_STEP_RATE


def test_the_duration_bound_counts_collection_steps():
    """Several envs per seed step together: 10^12 env steps at 1,000 envs per seed are 10^9 collection
    steps (under a day at the bound), where one env per seed is refused."""
    driver.check_duration(10**12, "train", num_envs=1000)
    with pytest.raises(BadInput, match="days even at"):
        driver.check_duration(10**12, "train")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--seed", "4294967297"], "must lie in \\[0, 2\\^32\\)"),  # once the same run as --seed 1
        (["--seed", "-1"], "must lie in \\[0, 2\\^32\\)"),
        (["--total-steps", "1000000000000"], "take at least .* days even at"),
        (["--seeds", "1000000000"], "need about .* GiB of state"),  # refused, not OOM-killed
    ],
)
def test_out_of_range_runs_are_refused_in_one_line_before_compiling(tmp_path, cli_in_process, flags, message):
    import re

    done = cli_in_process("train", *TINY_CLI, *flags, "--out", str(tmp_path / "run"))
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and re.search(message, lines[0]), done.stderr
    assert not (tmp_path / "run").exists()


def test_the_python_api_refuses_repeated_and_out_of_range_seeds(tmp_path):
    with pytest.raises(BadInput, match="distinct"):
        driver.run(tiny_config(), [1, 1], show_progress=False)
    with pytest.raises(BadInput, match="2\\^32"):
        driver.run(tiny_config(), [2**32], show_progress=False)


def test_a_tilde_output_path_is_the_home_folder_not_a_folder_named_tilde(tmp_path, monkeypatch):
    from aac_jax.run import outputs

    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    partial = outputs.begin("~/runs/x")
    assert partial.startswith(str(tmp_path / "runs")) and not (tmp_path / "~").exists()
    assert outputs.publish(partial, "~/runs/x") == str(tmp_path / "runs" / "x")
