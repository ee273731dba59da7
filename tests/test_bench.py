"""experiments/bench.py measures and writes JSON; bench_report.py renders BENCHMARKS.md tables from it."""

import json
import os
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_with_deadline

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_brax_adapter_steps_our_env(experiment):
    bench = experiment("bench")
    env, episode_length = bench.brax_env()
    assert episode_length == 1000 and env.observation_size == 12 and env.action_size == 2
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    nxt = jax.jit(env.step)(state, jnp.array([1.0, -1.0]))
    o = nxt.pipeline_state.obs
    np.testing.assert_allclose(
        nxt.obs, np.concatenate([o.observation, o.achieved_goal, o.achieved_goal - o.desired_goal])
    )
    assert float(nxt.reward) == float(nxt.pipeline_state.reward)


def test_bench_writes_its_measurements(tmp_path):
    out = tmp_path / "bench.json"
    bench = os.path.join(ROOT, "experiments", "bench.py")
    args = ["--seeds", "1", "--chunks", "1", "--brax-steps", "0", "--no-grid", "--floor-seeds", "1",
            "--rejax-seeds", "--num-envs", "16", "--memory-limit-gib", "0.05", "--out", str(out)]  # fmt: skip
    proc = run_with_deadline([sys.executable, bench, *args], timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "wrote" in proc.stdout, proc.stdout[-2000:]
    result = json.loads(out.read_text())
    (row,) = result["ours"]
    assert row["seeds"] == 1 and row["env_steps_per_s_per_seed"] > 0 and row["compile_s"] > 0
    # 0.05 GiB cannot hold a 1e6-row buffer: it is cut to fit and says so
    assert row["buffer_reduced"] and 2000 < row["buffer_size_per_seed"] < 1_000_000
    assert row["hlo"]["whiles"] >= 1 and row["hlo"]["per_step"]["total"] > 0
    # the roofline: measured ceilings, and a byte count from shapes that XLA's own count bounds from above
    ceilings, cost = result["ceilings"], result["update_cost"]
    assert ceilings["copy_bytes_per_s"] > 0 and ceilings["launch"]["seconds_per_kernel"] > 0
    assert 0 < cost["bytes"] <= result["xla_update_cost"]["1"]["bytes"]
    assert 0.8 < cost["flops"] / result["xla_update_cost"]["1"]["flops"] <= 1.0  # XLA adds the elementwise work
    (floor,) = result["floor"]
    assert floor["update_cost"] == cost and floor["kernels_per_update"]["total"] > 0
    # 16 envs per seed: 16 env steps per update at updates_per_step 1
    (envs,) = result["num_envs"]
    assert envs["changes"]["num_envs"] == 16
    assert np.isclose(envs["env_steps_per_s_per_seed"], 16 * envs["updates_per_s_per_seed"])
    # rendered into BENCHMARKS.md's update-limit blocks from that JSON alone
    doc = tmp_path / "doc.md"
    doc.write_text(
        "".join(
            f"<!-- bench:{n} -->\nSTALE BLOCK\n<!-- /bench:{n} -->\n" for n in ("roofline", "num_envs", "update_goals")
        )
    )
    report = os.path.join(ROOT, "experiments", "bench_report.py")
    proc = run_with_deadline([sys.executable, report, "--update-limit", str(out), "--doc", str(doc)], timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = doc.read_text()
    assert "STALE BLOCK" not in text and "| bare update | 1 |" in text and "| 16 | 1 |" in text
    assert "compile of one training program <= 10 s" in text


def test_report_renders_tables_from_json(tmp_path):
    doc = tmp_path / "BENCHMARKS.md"
    shutil.copy(os.path.join(ROOT, "BENCHMARKS.md"), doc)
    gpu = os.path.join(ROOT, "results", "bench_gpu.json")
    before = os.path.join(ROOT, "results", "bench_gpu_before_speedups.json")
    profile = os.path.join(ROOT, "results", "profile_gpu.json")
    second = os.path.join(ROOT, "results", "bench_gpu_lease2.json")
    args = [sys.executable, os.path.join(ROOT, "experiments", "bench_report.py"), gpu, "--before", before,
            "--profile", profile, "--second", second, "--doc", str(doc)]  # fmt: skip
    first = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert first.returncode == 0, first.stderr
    once = doc.read_text()
    subprocess.run(args, check=True, capture_output=True, timeout=60)
    assert doc.read_text() == once  # regenerating changes nothing
    with open(gpu) as f:
        result = json.load(f)
    assert f"{result['brax']['env_steps_per_s']:,.0f} env steps/s" in once
    assert f"{result['ours'][0]['env_steps_per_s_per_seed']:,.0f}" in once
    with open(before) as f:
        start = json.load(f)
    assert f"{start['brax']['env_steps_per_s']:,.0f} env steps/s" in once  # the starting point, its own table
    step_us = 1e6 / result["ours"][0]["env_steps_per_s_per_seed"]
    assert f"takes {step_us:,.0f} us of wall time" in once  # the bounds, computed from the same run
    with open(profile) as f:
        traced = json.load(f)
    assert f"| {traced['runs'][0]['kernels_per_chunk']:,.0f} |" in once  # the profile, its own table
    with open(second) as f:
        lease = json.load(f)
    goals = once.split("<!-- bench:second_goals -->")[1].split("<!-- /bench:second_goals -->")[0]
    for row in lease["sweep"]:  # each sweep of the later lease; each cold one a goal, with its spec's eval mode
        assert f"| `aac-jax sweep {row['spec']}` |" in once
        assert (f"{row['process_wall_s']:.1f} s (`{row['spec']}`" in goals) == (row["cache"] == "cold")
    assert "eval_mode lockstep" in goals and "eval_mode auto, separate then" in goals
    assert "s in lockstep** (" in once  # the two modes' sweeps side by side, from the same rows
    assert len(lease["parts"]) == 3  # the merged lease lists its three commands


def test_merged_parts_keep_their_commands_and_append_sweeps(tmp_path, experiment):
    report = experiment("bench_report")
    device = {"device_kind": "card", "platform": "gpu"}
    a = {"device": device, "argv": ["bench.py", "a"], "ours": [{"seeds": 1}], "sweep": [{"spec": "x"}]}
    b = {"device": device, "argv": ["bench.py", "b"], "ours": [], "sweep": [{"spec": "y"}]}
    paths = []
    for name, part in (("a", a), ("b", b)):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(part))
    merged = report.merge_parts(paths, concatenate=("sweep",))
    assert merged["parts"] == ["bench.py a", "bench.py b"] and merged["ours"] == [{"seeds": 1}]
    assert [r["spec"] for r in merged["sweep"]] == ["x", "y"]
    (tmp_path / "m.json").write_text(json.dumps(merged))
    assert report.merge_parts([tmp_path / "m.json"])["parts"] == merged["parts"]  # a merged file keeps its list
    assert [r["spec"] for r in report.merge_parts(paths)["sweep"]] == ["y"]  # otherwise later keys win
    other = tmp_path / "c.json"
    other.write_text(json.dumps(dict(b, device={"device_kind": "another card"})))
    with pytest.raises(SystemExit, match="must share a card"):
        report.merge_parts([paths[0], other])


def test_profile_summary_counts_device_stream_kernels(experiment):
    """The profile's reduction of a trace: only kernels on device streams count, summed per name."""
    profile = experiment("profile_gpu")
    processes = {1: "/device:GPU:0 (pid 1)", 2: "/host:CPU"}
    threads = {(1, 7): "Stream #7(Compute)", (1, 8): "XLA Ops", (2, 3): "python"}
    events = [
        {"pid": 1, "tid": 7, "name": "gemm", "dur": 30.0},
        {"pid": 1, "tid": 7, "name": "gemm", "dur": 10.0},
        {"pid": 1, "tid": 7, "name": "add_fusion", "dur": 20.0},
        {"pid": 1, "tid": 8, "name": "gemm", "dur": 500.0},  # the op view of the same kernel: not counted
        {"pid": 2, "tid": 3, "name": "PjitFunction", "dur": 900.0},  # host time: not counted
    ]
    row = profile.summarise(events, processes, threads, chunks=2, wall_s=120e-6, top=5)
    assert row["source"] == "device streams" and row["kernels_per_chunk"] == 1.5
    assert abs(row["device_busy_s"] - 60e-6) < 1e-12 and abs(row["busy_fraction"] - 0.5) < 1e-9
    assert [t["name"] for t in row["top"]] == ["gemm", "add_fusion"] and row["top"][0]["count_per_chunk"] == 1.0
    assert abs(row["top"][0]["mean_us"] - 20.0) < 1e-9
    cpu = profile.summarise(events[-1:], {2: "/host:CPU"}, {(2, 3): "python"}, chunks=1, wall_s=1e-3, top=5)
    assert cpu["kernels_per_chunk"] == 0 and cpu["source"].startswith("none")


def test_the_committed_update_limit_tables_are_what_their_json_gives(tmp_path):
    """BENCHMARKS.md's roofline, variants, command-buffer, envs-per-seed, peers and goals blocks
    re-render from results/update_limit/bench_h200.json, and its learning check from learning_cpu.json,
    to the same bytes; a rejax row timed across a
    compile is never a peer row nor decides a goal."""
    doc = tmp_path / "BENCHMARKS.md"
    shutil.copy(os.path.join(ROOT, "BENCHMARKS.md"), doc)
    measured = os.path.join(ROOT, "results", "update_limit", "bench_h200.json")
    args = [
        sys.executable,
        os.path.join(ROOT, "experiments", "bench_report.py"),
        "--update-limit",
        measured,
        "--learning",
        os.path.join(ROOT, "results", "update_limit", "learning_cpu.json"),
        "--doc",
        str(doc),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = doc.read_text()
    with open(os.path.join(ROOT, "BENCHMARKS.md")) as f:
        assert text == f.read()
    with open(measured) as f:
        result = json.load(f)
    assert result["rejax"] and not any(row.get("compiled_once") for row in result["rejax"])
    assert "| rejax 0.1.3 SAC |" not in text and "one seed >= 2x rejax | not measured" in text
    floor = result["floor"][1]
    assert f"| bare update | {floor['seeds']} | {1e6 / floor['updates_per_s_per_seed']:,.1f} |" in text


@pytest.mark.parametrize("missing", ["doc", "json"])
def test_the_report_refuses_a_missing_input_in_one_line_and_leaves_the_document(tmp_path, missing):
    doc = tmp_path / "BENCHMARKS.md"
    shutil.copy(os.path.join(ROOT, "BENCHMARKS.md"), doc)
    learning = os.path.join(ROOT, "results", "update_limit", "learning_cpu.json")
    args = ["--learning", learning if missing == "doc" else str(tmp_path / "none.json"),
            "--doc", str(tmp_path / "none.md") if missing == "doc" else str(doc)]  # fmt: skip
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "experiments", "bench_report.py"), *args],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "error:" in lines[0], proc.stderr
    with open(os.path.join(ROOT, "BENCHMARKS.md")) as f:
        assert doc.read_text() == f.read()


def test_the_committed_fetch_backend_tables_are_what_their_json_gives(tmp_path):
    """BENCHMARKS.md's two Fetch blocks re-render from results/fetch/gpu/bench_envs_h200.json to the
    same bytes, and each goal line is the verdict of its own row."""
    doc = tmp_path / "BENCHMARKS.md"
    shutil.copy(os.path.join(ROOT, "BENCHMARKS.md"), doc)
    measured = os.path.join(ROOT, "results", "fetch", "gpu", "bench_envs_h200.json")
    report = os.path.join(ROOT, "experiments", "bench_report.py")
    proc = subprocess.run(
        [sys.executable, report, "--fetch", measured, "--doc", str(doc)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    with open(os.path.join(ROOT, "BENCHMARKS.md")) as f:
        assert doc.read_text() == f.read()
    with open(measured) as f:
        runs = json.load(f)["runs"]
    (push,) = [
        r
        for r in runs
        if (r["env"], r["physics"], r["kind"], r["parallel_envs"]) == ("fetch_push", "mjx-warp", "env", 4096)
    ]
    verdict = "met" if push["env_steps_per_s"] >= 200_000 else "missed"
    assert f"{push['env_steps_per_s']:,.0f} env steps/s, against the goal of 200,000 ({verdict}" in doc.read_text()


def test_bench_envs_times_the_whole_step_and_the_physics_alone(tmp_path):
    """experiments/bench_envs.py --bare: a row of each kind per (env, parallel envs) and backend,
    each a measured rate."""
    out = tmp_path / "bench_envs.json"
    script = os.path.join(ROOT, "experiments", "bench_envs.py")
    argv = [sys.executable, script, "--names", "mass_spring_damper", "--envs", "4", "--steps", "5", "--bare"]
    proc = subprocess.run(
        [*argv, "--set", "physics=mjx", "--out", str(out)], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(out.read_text())["runs"]
    assert [(r["kind"], r["physics"], r["parallel_envs"]) for r in rows] == [("env", "mjx", 4), ("bare", "mjx", 4)]
    assert all(r["env_steps_per_s"] > 0 and r["run_s"] > 0 for r in rows)
    proc = subprocess.run([*argv, "--out", str(out), "--merge"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(out.read_text())["runs"]
    assert [(r["kind"], r["physics"]) for r in rows] == [("env", "mjx"), ("bare", "mjx"), ("env", "closed_form"),
                                                         ("bare", "closed_form")]  # fmt: skip


def test_bench_envs_profiles_the_parts_of_the_step(tmp_path):
    """--profile: the parts of the step beside the whole step and the physics, compiled two at a time
    before any is timed, and the whole step's trace (a CPU trace holds no device kernels: it says so)."""
    out = tmp_path / "bench_envs.json"
    script = os.path.join(ROOT, "experiments", "bench_envs.py")
    argv = [sys.executable, script, "--names", "mass_spring_damper", "--envs", "3", "--steps", "4"]
    argv += ["--set", "physics=mjx", "--bare", "--profile", "--compile-threads", "2", "--out", str(out)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(out.read_text())["runs"]
    assert [r["kind"] for r in rows] == ["env", "bare", "hook", "step", "reset"]
    assert all(r["env_steps_per_s"] > 0 and r["compile_threads"] == 2 and r["graph_mode"] is None for r in rows)
    trace = rows[0]["trace"]
    assert trace["source"].startswith("none") and trace["kernels_per_env_step"] == 0 and trace["wall_s"] > 0
    assert all(r["trace"]["wall_s"] > 0 for r in rows)  # every part traced ("substeps" is MuJoCo-state envs' only)
    proc = subprocess.run(argv + ["--graph-mode", "sometimes"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2 and "unknown --graph-mode ['sometimes']" in proc.stderr
