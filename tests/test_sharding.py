"""The run axis sharded over 4 simulated CPU devices (a subprocess with
--xla_force_host_platform_device_count=4) gives the results of one device."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import run_script

TESTS = os.path.dirname(os.path.abspath(__file__))
SPECS = os.path.join(TESTS, "..", "experiments")


def _env(devices=4):
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={devices}").strip()
    return env


def _run(args, env, timeout=600):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, timeout=timeout)


@pytest.fixture(scope="module")
def sharded(tmp_path_factory):
    import pickle

    path = tmp_path_factory.mktemp("sharded") / "out.pkl"
    run_script("sharded_training.py", [str(path)], "sharded-ok", timeout=300, env=_env())
    with open(path, "rb") as f:
        return pickle.load(f)


def _assert_same(a, b):
    """Equal to float32 rounding.  Not bit for bit: XLA:CPU picks its matmul kernels by the
    per-device batch (4 runs on one device, 1 on each of four), so sums round differently."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape
        if x.dtype.kind in "biu":
            np.testing.assert_array_equal(x, y)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-3, atol=1e-5)


def test_four_devices_give_the_results_of_one(sharded):
    """5 runs over 4 devices (padded to 8, two a device) against the same 5 on one device."""
    params_1, metrics_1 = sharded["5-None"]
    params_4, metrics_4 = sharded["5-4"]
    _assert_same(params_1, params_4)
    _assert_same(metrics_1, metrics_4)
    assert not np.allclose(params_1[0][0], params_1[0][1])  # the seeds did differ


def test_five_runs_on_four_devices_are_padded_and_trimmed(sharded):
    params_4, metrics_4 = sharded["5-4"]
    assert all(np.asarray(x).shape[0] == 5 for x in params_4 + metrics_4)  # the padding is trimmed
    # the fifth is a run of its own (seed 5), not a copy of a padded one
    assert all(np.all(np.isfinite(np.asarray(x[4], np.float64))) for x in params_4)
    assert not any(np.allclose(params_4[0][4], params_4[0][i]) for i in range(4))


@pytest.fixture(scope="module")
def four_device_run(tmp_path_factory, tiny_args):
    """``aac-jax train --seeds 4 --devices all`` in one process with 4 simulated devices."""
    run = tmp_path_factory.mktemp("four") / "run"
    proc = _run(
        ["-m", "aac_jax.cli", "train", "--seeds", "4", "--devices", "all", "--out", str(run), *tiny_args],
        _env(),
        timeout=400,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run


def test_checkpoint_from_four_devices_restores_on_one_and_too_many_devices_are_refused(
    tmp_path, tiny_args, four_device_run, cli_in_process
):
    run = four_device_run
    assert json.load(open(run / "config.json"))["devices"] == 4
    proc = _run(["-m", "aac_jax.cli", "eval", "--run", str(run), "--eval-adviser", "1.3,0.1,0.1"], dict(os.environ))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "SAC+HER, train none (1,0,0)" in proc.stdout and "4" in proc.stdout  # the agent names the rows
    proc = cli_in_process("train", "--devices", "2", "--out", str(tmp_path / "two"), *tiny_args)  # this process: 1
    assert proc.returncode == 2 and "only 1 device" in proc.stderr, proc.stderr[-2000:]
    assert not (tmp_path / "two").exists()


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5", ""])
def test_bad_devices_values(value):
    from aac_jax.xla import sharding

    with pytest.raises(ValueError, match="'all' or a positive integer"):
        sharding.parse_devices(value)


def test_devices_all_and_a_count():
    import jax

    from aac_jax.xla import sharding

    assert sharding.parse_devices(None) is None
    assert sharding.parse_devices("all") == jax.device_count()
    assert sharding.parse_devices("1") == 1


def test_sharded_sweep_matches_the_unsharded_one(smoke_run, tmp_path):
    """8 cells on 3 devices (padded to 9), in a 4-device process, against the 1-device smoke sweep."""
    out = tmp_path / "smoke"
    proc = _run(
        [
            "-m",
            "aac_jax.cli",
            "sweep",
            os.path.join(SPECS, "smoke"),
            "--out",
            str(out),
            "--no-progress",
            "--devices",
            "3",
        ],
        _env(),
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    sharded = json.load(open(out / "results.json"))["rows"]
    single = json.load(open(smoke_run[0] / "results.json"))["rows"]
    assert len(sharded) == len(single)
    for a, b in zip(sharded, single):
        assert {k: v for k, v in a.items() if not isinstance(v, (dict, float))} == {
            k: v for k, v in b.items() if not isinstance(v, (dict, float))
        }
        for key in (k for k, v in a.items() if isinstance(v, float)):
            assert a[key] == pytest.approx(b[key], rel=1e-4, abs=1e-6), key
        for key in ("steady_state_error", "final_error", "success_rate", "episode_return"):
            # float32 rounding only (see _assert_same): about 1e-6 relative
            np.testing.assert_allclose(a[key]["per_seed"], b[key]["per_seed"], rtol=1e-4, atol=1e-6)
    assert json.load(open(out / "config.json"))["devices"] == 3


def test_sharded_gain_search_matches(tmp_path, trained_run, cli_in_process):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained_run[0], run)
    grid = ["--kp", "1:1.5:0.25", "--ki", "0:0.2:0.1", "--kd", "0.1", "--horizon", "40"]
    one = cli_in_process("tune", "--run", str(run), *grid, "--json", str(tmp_path / "one.json"))  # one device
    assert one.returncode == 0, one.stderr[-3000:]
    four = _run(
        [
            "-m",
            "aac_jax.cli",
            "tune",
            "--run",
            str(run),
            *grid,
            "--devices",
            "4",
            "--json",
            str(tmp_path / "four.json"),
        ],
        _env(),
    )
    assert four.returncode == 0, four.stderr[-3000:]
    a, b = json.load(open(tmp_path / "one.json")), json.load(open(tmp_path / "four.json"))
    assert len(b["kp"]) == 3 * 3 + 1
    for key in a["metrics"]:
        np.testing.assert_allclose(a["metrics"][key], b["metrics"][key], rtol=1e-5, atol=1e-7)


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_write_once_and_match_one_process(tmp_path, tiny_args, four_device_run):
    """Two processes on this machine, joined by jax.distributed through the coordinator
    variables, train the 4 seeds over their 2 + 2 simulated devices: only process 0 writes,
    and its checkpoint and metrics match the one-process, 4-device run."""
    from aac_jax.run import checkpoint

    port = _free_tcp_port()
    args = ["-m", "aac_jax.cli", "train", "--seeds", "4", "--devices", "all", *tiny_args]
    procs = [
        subprocess.Popen(
            [sys.executable, *args, "--out", str(tmp_path / f"host{i}")],
            env={
                **_env(2),
                "JAX_COORDINATOR_ADDRESS": f"127.0.0.1:{port}",
                "JAX_NUM_PROCESSES": "2",
                "JAX_PROCESS_ID": str(i),
            },
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    try:
        outputs = [p.communicate(timeout=400) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, (_, err) in zip(procs, outputs):
        assert p.returncode == 0, err[-3000:]
    assert "process 1 of 2: process 0 writes the outputs" in outputs[1][0]
    assert not (tmp_path / "host1").exists()
    two = checkpoint.load_run(str(tmp_path / "host0"))[2].actor_params
    one = checkpoint.load_run(str(four_device_run))[2].actor_params
    _assert_same(jax_leaves(two), jax_leaves(one))
    metrics_two = json.load(open(tmp_path / "host0" / "metrics.json"))
    metrics_one = json.load(open(four_device_run / "metrics.json"))
    for group in ("train", "eval"):
        for key, value in metrics_one[group].items():
            np.testing.assert_allclose(metrics_two[group][key], value, rtol=1e-3, atol=1e-5, err_msg=key)


def jax_leaves(tree):
    import jax

    return [np.asarray(x) for x in jax.tree.leaves(tree)]
