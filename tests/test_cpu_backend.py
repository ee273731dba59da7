"""cpu_backend.configure() starts XLA:CPU with one intra-op worker and gives every thread its affinity back;
importing aac_jax or aac_jax.envs changes nothing in the process."""

import json
import os
import subprocess
import sys

import pytest

from aac_jax.xla import cpu_backend

PROGRAMS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "programs")


def probe(**env):
    proc = subprocess.run(
        [sys.executable, os.path.join(PROGRAMS, "cpu_probe.py")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "XLA_FLAGS": "", **env},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def changed(seen) -> dict:
    """What the API changed in the process: each environment variable whose value differs, and the affinity."""
    before, after = seen["before"], seen["after"]
    names = set(before["environ"]) | set(after["environ"])
    out = {n: (before["environ"].get(n), after["environ"].get(n)) for n in names
           if before["environ"].get(n) != after["environ"].get(n)}  # fmt: skip
    if before["affinity"] != after["affinity"]:
        out["affinity"] = (before["affinity"], after["affinity"])
    return out


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores to tell one worker from the default")
def test_one_worker_and_full_affinity_restored():
    full = sorted(os.sched_getaffinity(0))
    seen = probe(AAC_JAX_CPU_BACKEND="")
    assert seen["workers"] == 1
    assert all(mask == full for mask in seen["masks"].values()), seen["masks"]
    assert "--xla_cpu_use_xnnpack=false" in seen["flags"]


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores to tell one worker from the default")
def test_opt_out_leaves_jax_alone():
    seen = probe(AAC_JAX_CPU_BACKEND="default")
    assert seen["workers"] == len(os.sched_getaffinity(0))
    assert "xla_cpu_use_xnnpack" not in seen["flags"]


def api_probe(mode):
    # MUJOCO_GL=egl makes MuJoCo's own import set PYOPENGL_PLATFORM: a user's display choice, not ours
    dropped = ("XLA_FLAGS", "AAC_JAX_CPU_BACKEND", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    proc = subprocess.run(
        [sys.executable, os.path.join(PROGRAMS, "api_probe.py"), mode],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_python_api_leaves_the_process_alone():
    """Loading and checking a sweep spec makes no JAX array (the backend stays unstarted, so a script
    may still configure it), and make_train changes neither the environment nor the CPU affinity; on
    a CPU left unconfigured it warns once, naming the public call that configures it."""
    seen = api_probe("first")
    assert changed(seen) == {}  # every environment variable, XLA_FLAGS included, and the affinity
    assert not seen["started_by_load"]
    hangs = [w for w in seen["warnings"] if "aac_jax.configure_cpu()" in w]
    assert len(hangs) == 1, seen["warnings"]


def test_a_backend_started_unconfigured_gets_one_warning_naming_the_fix():
    seen = api_probe("late")
    assert changed(seen) == {}
    hangs = [w for w in seen["warnings"] if "aac_jax.configure_cpu()" in w]
    assert len(hangs) == 1, seen["warnings"]


def test_configuring_after_jax_started_warns_and_changes_nothing():
    """configure_cpu() once JAX's CPU backend runs cannot pin it: it says so, adds no flags, and a
    second, early-enough call in another process still configures (returns True)."""
    code = (
        "import json, os, warnings, jax; jax.devices(); import aac_jax\n"
        "before = os.environ.get('XLA_FLAGS', '')\n"
        "with warnings.catch_warnings(record=True) as seen:\n"
        "    warnings.simplefilter('always'); started = aac_jax.configure_cpu()\n"
        "print(json.dumps({'started': started, 'same_flags': os.environ.get('XLA_FLAGS', '') == before,\n"
        "                  'warnings': [str(w.message) for w in seen]}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "AAC_JAX_CPU_BACKEND", "JAX_PLATFORMS")}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert seen["started"] is False and seen["same_flags"]
    assert len(seen["warnings"]) == 1 and "came after JAX started its CPU backend" in seen["warnings"][0]
    early = subprocess.run(
        [sys.executable, "-c", "import aac_jax; print(aac_jax.configure_cpu())"], capture_output=True, text=True,
        timeout=120, env=env,
    )  # fmt: skip
    assert early.returncode == 0 and early.stdout.strip().splitlines()[-1] == "True", early.stderr[-2000:]


@pytest.mark.parametrize("platforms, expected", [("cuda", True), ("cpu", False), ("cpu,cuda", True), ("tpu", True)])
def test_requested_accelerator_is_left_alone(monkeypatch, platforms, expected):
    monkeypatch.setenv("JAX_PLATFORMS", platforms)
    assert cpu_backend.accelerator_expected() is expected


def test_flags_keep_what_the_user_set():
    environ = {"XLA_FLAGS": "--xla_cpu_use_xnnpack=true --xla_dump_to=/tmp/x"}
    flags = cpu_backend.add_flags(environ)
    assert "--xla_cpu_use_xnnpack=true" in flags and "--xla_cpu_use_xnnpack=false" not in flags
    assert "--xla_dump_to=/tmp/x" in flags and "--xla_cpu_multi_thread_eigen=false" in flags


@pytest.mark.parametrize("flags", ["", "--xla_dump_to=/tmp/nowhere"])
def test_importing_changes_nothing(flags):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "XLA_FLAGS")}
    if flags:
        env["XLA_FLAGS"] = flags
    proc = subprocess.run(
        [sys.executable, os.path.join(PROGRAMS, "import_probe.py")],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert seen["before"] == seen["after_envs"] == seen["after"]  # affinity, XLA_FLAGS, MUJOCO_GL, every variable
    assert seen["learner"] == []  # the physics does not import the learner
    assert not seen["backend_started"]
    # MJX is imported only where an MJX model is built: not by an import, nor by the closed-form envs
    assert not seen["mjx_after_import"] and not seen["mjx_after_closed_form_envs"]


def test_the_compile_cache_folder_follows_its_variable_then_xdg(monkeypatch, tmp_path):
    from aac_jax.xla import compile_cache

    monkeypatch.setenv(compile_cache.ENV, str(tmp_path / "mine"))
    assert compile_cache.default_dir() == str(tmp_path / "mine")
    monkeypatch.delenv(compile_cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.default_dir() == str(tmp_path / "xdg" / "aac-jax" / "xla")


def test_the_instruction_set_is_pinned_on_x86_unless_lifted(monkeypatch):
    import platform

    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    assert "--xla_cpu_max_isa=AVX2" in cpu_backend.flags({})
    assert not any("max_isa" in f for f in cpu_backend.flags({cpu_backend.ISA_ENV: "native"}))
    mine = {"XLA_FLAGS": "--xla_cpu_max_isa=SSE4_2"}
    assert "--xla_cpu_max_isa=SSE4_2" in cpu_backend.add_flags(mine) and "AVX2" not in mine["XLA_FLAGS"]
    assert cpu_backend.configured(mine)  # the user's own value of our flag counts
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    assert not any("max_isa" in f for f in cpu_backend.flags({}))
    model = cpu_backend.cpu_model()
    assert set(model) == {"model", "machine", "vector_isa"} and isinstance(model["vector_isa"], list)
