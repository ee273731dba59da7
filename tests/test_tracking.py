"""aac_jax.run.tracking: Weights & Biases logging in its offline mode (no network), read back
from the run files with a reader of their record format written here, against the run's own
metrics.json; a sweep's cells grouped by setting; a clear error without wandb or with a bogus
WANDB_MODE; and a run kept, its W&B runs written offline, when W&B fails at the end."""

import json
import os
import shutil
import sys

import pytest

from aac_jax.errors import BadInput
from aac_jax.run import tracking

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLOCK = 32768  # the W&B transaction log is a LevelDB-style log: 32 KiB blocks of framed records


def wandb_records(path: str) -> list:
    """The protobuf Records of one ``run-<id>.wandb`` file: a 7-byte header, then records framed
    as CRC (4 bytes), length (2, little-endian), type (1: full, 2/3/4: first/middle/last)."""
    from wandb.proto import wandb_internal_pb2 as pb

    raw = open(path, "rb").read()
    assert raw[:4] == b":W&B"
    pos, pending, records = 7, b"", []
    while pos + 7 <= len(raw):
        left = BLOCK - pos % BLOCK
        if left < 7:  # a block's tail too short for a header is padding
            pos += left
            continue
        length, kind = int.from_bytes(raw[pos + 4 : pos + 6], "little"), raw[pos + 6]
        if kind == 0:  # zero padding to the block's end
            pos += left
            continue
        pending += raw[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):
            record = pb.Record()
            record.ParseFromString(pending)
            records.append(record)
            pending = b""
    return records


def read_run(folder: str) -> dict:
    """Name, group, config and history (step -> {key: value}) of one offline run folder."""
    logs = [os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".wandb")]
    if len(logs) != 1:
        raise _NotWritten(f"{folder} holds {len(logs)} .wandb logs")
    (path,) = logs
    run, history = None, {}
    for record in wandb_records(path):
        kind = record.WhichOneof("record_type")
        if kind == "run":
            run = record.run
        elif kind == "history":
            row = {}
            for item in record.history.item:
                key = item.key or "/".join(item.nested_key)
                row[key] = json.loads(item.value_json) if item.value_json else item.number
            history[int(row.pop("_step"))] = row
    if run is None:
        raise _NotWritten(f"{path} holds no run record")
    config = {u.key: json.loads(u.value_json) for u in run.config.update}
    return {"name": run.display_name, "group": run.run_group, "config": config, "history": history}


def offline_runs(directory: str, wait_s: float = 30.0) -> list:
    """Every offline run under ``directory``, by name. W&B's service process writes a run's log
    after ``finish`` returns; a log that lacks its run record yet is read again, up to ``wait_s``."""
    import time

    base = os.path.join(directory, "wandb")
    deadline = time.monotonic() + wait_s
    while True:
        try:
            runs = [read_run(os.path.join(base, d)) for d in os.listdir(base) if d.startswith("offline-run-")]
            return sorted(runs, key=lambda r: r["name"])
        except _NotWritten:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


class _NotWritten(AssertionError):
    """A run's log does not hold its run record (yet)."""


def test_train_logs_each_seed_offline_with_its_curves_and_config(cli, tmp_path, trained_run, tiny_args):
    out = tmp_path / "tracked"
    shared = trained_run[1].args  # train as the shared run does, so its compiled program is in the cache
    train = shared[shared.index("train") : shared.index("--out")]
    done = cli(
        *train, "--out", str(out), *tiny_args, "--wandb", "--wandb-mode", "offline", "--wandb-project", "aac-jax-test"
    )
    assert done.returncode == 0, done.stderr[-3000:]
    runs = offline_runs(str(out))
    metrics = json.loads((out / "metrics.json").read_text())
    assert [r["name"] for r in runs] == ["tracked-seed1", "tracked-seed2"] and {r["group"] for r in runs} == {"tracked"}
    for s, run in enumerate(runs):
        assert (
            run["config"]["train_config"]["env"] == "mass_spring_damper"
            and run["config"]["run_label"] == f"seed{s + 1}"
        )
        assert sorted(run["history"]) == metrics["steps"]
        for c, step in enumerate(metrics["steps"]):
            row = run["history"][step]
            for a, label in enumerate(["none(1,0,0)", "PID(1.3,0.1,0.1,T=0.1)"]):
                for k, values in metrics["eval"].items():
                    assert row[f"eval/{label}/{k}"] == pytest.approx(values[s][c][a], rel=1e-9, abs=1e-12)
            assert row["train/critic_loss"] == pytest.approx(metrics["train"]["critic_loss"][s][c], rel=1e-9)


def test_a_sweep_logs_one_run_per_cell_grouped_by_setting(smoke_run, tmp_path):
    from aac_jax.run.sweep import run as sweep_run
    from aac_jax.run.sweep import spec as sweep_lib

    env_dir = tmp_path / "mass_spring_damper"
    shutil.copytree(os.path.join(smoke_run[0], "mass_spring_damper"), env_dir)
    spec = sweep_lib.load_spec(os.path.join(ROOT, "experiments", "smoke"))
    config, cells = sweep_lib.program_config(spec, "mass_spring_damper"), sweep_lib.cells(spec)
    settings = tracking.Settings(project="aac-jax-test", mode="offline")
    sweep_run._log_env(settings, str(env_dir), "smoke", "mass_spring_damper", config, cells, "aac-jax sweep smoke")
    runs = offline_runs(str(env_dir))
    assert len(runs) == len(cells) == 8
    groups = {}
    for run in runs:
        groups.setdefault(run["group"], []).append(run["name"])
    assert len(groups) == 4 and all(len(names) == 2 for names in groups.values())  # 2 HER x 2 advisers, 2 seeds each
    assert "mass_spring_damper|future|PID(1.3,0.01,0.01,T=0.1)" in groups
    per_episode = json.loads((env_dir / "metrics.json").read_text())["eval"]["steady_state_error"]
    first = next(r for r in runs if r["name"] == "smoke-" + sweep_run_label(cells[0]))
    last_step = max(first["history"])
    assert first["history"][last_step]["eval/none(1,0,0)/steady_state_error"] == pytest.approx(per_episode[0][-1][0])


def sweep_run_label(cell) -> str:
    from aac_jax.advising.specs import spec_of

    return f"mass_spring_damper|{cell.her}|{spec_of(cell.train_adviser).label}|seed{cell.seed}"


def test_without_wandb_the_flag_is_one_clear_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb now raises ImportError
    with pytest.raises(BadInput, match=r"pip install -e '\.\[tracking\]'"):
        tracking.check(tracking.Settings())
    tracking.check(None)  # not asked for: nothing imported, nothing checked
    with pytest.raises(BadInput, match="must not be empty"):
        monkeypatch.delitem(sys.modules, "wandb")
        tracking.check(tracking.Settings(project=" "))


def test_a_wandb_mode_that_is_none_is_refused_before_training(cli_in_process, tmp_path, tiny_args, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "bogus")
    out = tmp_path / "run"
    done = cli_in_process("train", *tiny_args, "--out", str(out), "--wandb")
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "WANDB_MODE='bogus' is not a W&B mode" in lines[0]
    assert not out.exists()


def test_a_wandb_failure_keeps_the_run_and_its_curves_go_offline(cli_in_process, tmp_path, tiny_args, monkeypatch):
    """W&B failing at the end (no API key, no network; a whole train was once thrown away):
    the run's folder is written, and its runs are written offline for a later wandb sync."""
    logged = tracking.log_runs

    def online_fails(settings, *args):
        if settings.mode != "offline":
            raise RuntimeError("api_key not configured (no-tty)")
        return logged(settings, *args)

    monkeypatch.setattr(tracking, "log_runs", online_fails)
    out = tmp_path / "run"
    done = cli_in_process("train", *tiny_args, "--out", str(out), "--wandb", "--wandb-project", "aac-jax-test")
    assert done.returncode == 0, done.stderr[-3000:]
    assert "warning: W&B logging failed (api_key not configured (no-tty)); the runs are written offline" in done.stderr
    assert (out / "summary.txt").is_file() and (out / "metrics.json").is_file() and (out / "curves.png").is_file()
    assert [r["name"] for r in offline_runs(str(out))] == ["run-seed1"]
