"""Sweeps: spec files, one program per env over every cell, outputs, RESULTS.md regenerated from files."""

import json
import os
import shutil

import numpy as np
import pytest

from aac_jax.advising.specs import spec_of
from aac_jax.run.sweep import report as sweep_report
from aac_jax.run.sweep import spec as sweep
from aac_jax.run.sweep import verdicts as sweep_verdicts

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPECS = os.path.join(ROOT, "experiments")


@pytest.mark.parametrize(
    "name, cells",
    [
        ("paper", 20),
        ("paper_lockstep", 20),
        ("paper32_a", 128),
        ("paper32_b", 128),
        ("authors_grid", 30),
        ("smoke", 8),
        ("smoke_b", 8),
    ],
)
def test_shipped_specs_load_and_name_every_cell(name, cells):
    if name.startswith("paper32"):  # the two seed sets are disjoint
        a, b = (set(sweep.load_spec(os.path.join(SPECS, f"paper32_{s}")).seeds) for s in "ab")
        assert len(a) == len(b) == 32 and not a & b
    spec = sweep.load_spec(os.path.join(SPECS, name))
    grid = sweep.cells(spec)
    assert len(grid) == cells == len(set(grid))  # no cell twice
    keys, hparams = sweep.batch(spec, sweep.program_config(spec, spec.envs[0]))
    assert keys.shape == (cells, 2) and hparams.her_relabel_prob.shape == (cells,)
    relabel = {c.her: float(p) for c, p in zip(grid, np.asarray(hparams.her_relabel_prob))}
    assert relabel == {"none": 0.0, "future": pytest.approx(0.8)}


@pytest.mark.parametrize(
    "text, message",
    [
        ('name = "x"\nseeds = [1]\n', "missing 'envs'"),
        ('name = "x"\nenvs = ["cartpole"]\nseeds = [1]\n', "unknown env 'cartpole'; valid envs"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1, 1]\n', "distinct"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1]\nher = ["final"]\n', "her must be among"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1]\nbogus = 1\n', "unknown keys bogus"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1]\n[train]\ntotal_steps = 1001\n', "multiple of eval_interval"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1]\n[train]\ntotal_stepz = 1000\n', "total_stepz"),
        ('name = "x"\nenvs = [\n', "not valid TOML"),
        ('name = "x"\nenvs = ["robot_arm"]\nseeds = [1]\nfinal_evaluations = 0\n', "final_evaluations must be"),
    ],
)
def test_bad_spec_is_refused_with_its_reason(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        sweep.load_spec(str(path))


def test_smoke_sweep_writes_everything(smoke_run):
    out, proc = smoke_run
    for name in (
        "config.json",
        "RESULTS.md",
        "results.json",
        "curves.png",
        "pid_response.png",
        "fake_goals.png",
        "mass_spring_damper/metrics.json",
        "mass_spring_damper/eval_metrics.csv",
        "mass_spring_damper/checkpoint_meta.json",
    ):
        assert (out / name).is_file(), name
    assert any((out / "mass_spring_damper" / "tensorboard").iterdir())
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta = json.loads((out / "config.json").read_text())
    assert len(meta["cells"]) == 8 and meta["wall_time_s"] > 0
    results = json.loads((out / "results.json").read_text())
    assert len(results["rows"]) == 8 and {c["algorithm"] for c in results["claims"]} == {"SAC", "SAC+HER"}
    assert "(the paper's claim)" in proc.stdout and "(this project's stricter test)" in proc.stdout


def test_every_cell_evaluates_its_advisers_on_the_same_weights(smoke_run):
    """Each cell's metrics carry every evaluation adviser: one set of weights, several advisers."""
    out, _ = smoke_run
    saved = json.loads((out / "mass_spring_damper" / "metrics.json").read_text())
    sse = np.asarray(saved["eval_per_episode"]["steady_state_error"])
    assert sse.shape[:3] == (8, 4, 2)  # cells, episodes, evaluation advisers
    assert not np.allclose(sse[:, :, 0], sse[:, :, 1])  # the advisers act on the same policy differently


def test_results_regenerate_deterministically(smoke_run, tmp_path):
    copy = tmp_path / "copy"  # the sweep is shared by every worker: regenerate a copy
    shutil.copytree(smoke_run[0], copy)
    sweep_report.regenerate(str(copy))
    assert (copy / "RESULTS.md").read_text() == (smoke_run[0] / "RESULTS.md").read_text()


def test_sweep_that_cannot_fit_is_refused_before_it_starts(tmp_path, cli):
    spec = tmp_path / "huge.toml"
    spec.write_text(
        'name = "huge"\nenvs = ["mass_spring_damper"]\nseeds = [1, 2, 3, 4, 5, 6, 7, 8]\n'
        "[train]\nbuffer_size = 2000000000\n"
    )
    out = tmp_path / "out"
    proc = cli("sweep", str(spec), "--out", str(out), timeout=300)
    assert proc.returncode == 2 and "split the seeds" in proc.stderr and "GiB" in proc.stderr
    assert not out.exists() and os.listdir(tmp_path) == ["huge.toml"]


def test_eval_of_saved_weights_gives_the_sweeps_own_numbers(smoke_run, cli, tmp_path):
    """aac-jax eval restores every cell's checkpoint and re-evaluates: the sweep's final table comes back."""
    out, _ = smoke_run
    rows_file = tmp_path / "eval.json"
    proc = cli("eval", "--run", str(out), "--eval-adviser", "1,0,0", "--eval-adviser", "1.3,0.1,0.1",
               "--json", str(rows_file), timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = {
        (r["runs"], r["eval_label"]): r["steady_state_error"]["mean"] for r in json.loads(rows_file.read_text())["rows"]
    }
    table = json.loads((out / "results.json").read_text())["rows"]
    assert len(again) == len(table) == 8
    for row in table:
        algorithm_and_train = f"{row['algorithm']}, train {spec_of(row['train_adviser']).label}"
        key = (algorithm_and_train, spec_of(row["eval_adviser"]).label)
        assert again[key] == pytest.approx(row["steady_state_error_snapshot"]["mean"], rel=1e-4, abs=1e-6)


def test_eval_refuses_what_is_not_a_run(tmp_path, cli):
    proc = cli("eval", "--run", str(tmp_path), "--eval-adviser", "1,0,0", timeout=120)
    assert proc.returncode == 2 and "not an aac-jax run directory" in proc.stderr and "Traceback" not in proc.stderr


PAPER_CLAIMS = {(e, a) for e in ("mass_spring_damper", "robot_arm", "quadcopter") for a in ("SAC", "SAC+HER")}
TD3_CLAIMS = {("mass_spring_damper", a) for a in ("SAC", "SAC+HER", "TD3", "TD3+HER")}


@pytest.mark.parametrize(
    "where, claimed",
    [
        ("paper", PAPER_CLAIMS),
        ("beyond/sweeps/paper", PAPER_CLAIMS),
        ("td3_msd", TD3_CLAIMS),
        ("fetch/reach_cpu", {("fetch_reach", "SAC+HER")}),
        ("fetch/push_cpu", {("fetch_push", "SAC+HER")}),
        ("fetch/push_gpu", {("fetch_push", "SAC+HER")}),
        ("fetch/push_gpu_normalised", {("fetch_push", "SAC+HER")}),
        ("fetch/push_gpu_update_heavy", {("fetch_push", "SAC+HER")}),
        ("fetch/push_gpu_8_seeds", {("fetch_push", "SAC+HER")}),
        ("fetch/pick_and_place_gpu_update_heavy", {("fetch_pick_and_place", "SAC+HER")}),
        ("beyond/sweeps/arm_budget", {("robot_arm", "SAC")}),
        ("beyond/sweeps/quad_longer", set()),
    ],
)
def test_committed_sweep_results_regenerate_byte_for_byte(tmp_path, where, claimed):
    """results/paper and results/beyond/sweeps/paper (two GPU runs of experiments/paper.toml) and
    results/td3_msd (SAC and TD3 on the mass-spring-damper grid) hold their saved metrics: each
    RESULTS.md is what the report code makes of them, not an edited copy."""
    from aac_jax.run.sweep import report as sweep_report

    source = os.path.join(os.path.dirname(__file__), "..", "results", *where.split("/"))
    copy = tmp_path / "sweep"
    shutil.copytree(source, copy)
    sweep_report.regenerate(str(copy))
    with open(os.path.join(source, "RESULTS.md")) as a, open(copy / "RESULTS.md") as b:
        assert a.read() == b.read()
    with open(copy / "results.json") as f:
        results = json.load(f)
    assert {(c["env"], c["algorithm"]) for c in results["claims"]} == claimed
    k = json.loads((copy / "config.json").read_text())["spec"].get("final_evaluations", sweep.FINAL_EVALUATIONS)
    assert {r["final_evaluations"] for r in results["rows"]} == {k}  # the spec's window is the table's


def test_a_sweep_of_pid_and_adaptive_advisers_batches_as_one_kind_and_reports_each(tmp_path):
    from aac_jax.advising import adviser as adviser_lib
    from aac_jax.advising.specs import AdaptiveGains

    path = tmp_path / "mixed.toml"
    path.write_text(
        'name = "mixed"\nenvs = ["mass_spring_damper"]\nseeds = [1, 2]\nher = ["none"]\n'
        'train_advisers = [[1, 0, 0], ["adaptive", 1.3, 0.01, 0.01, 0.1, 3.0, 2.0]]\n'
        'eval_advisers = [[1, 0, 0], ["adaptive", 1.3, 0.1, 0.1, 0.1, 1.0, 2.0]]\n'
        "[train]\ntotal_steps = 400\neval_interval = 200\neval_horizon = 200\n"
    )
    spec = sweep.load_spec(str(path))
    config = sweep.program_config(spec, "mass_spring_damper")
    keys, hparams = sweep.batch(spec, config)
    assert keys.shape == (4, 2) and isinstance(hparams.train_adviser, adviser_lib.AdaptivePIDAdviser)
    np.testing.assert_array_equal(np.asarray(hparams.train_adviser.rate), [0.0, 0.0, 3.0, 3.0])
    np.testing.assert_array_equal(np.asarray(hparams.eval_advisers.rate), [[0.0, 1.0]] * 4)
    cells = sweep.cells(spec)
    assert isinstance(cells[2].train_adviser, AdaptiveGains)
    # (cells, chunks, eval advisers, episodes): the report groups the adaptive cells as their own strategy
    arrays = {
        "mass_spring_damper": {
            "eval_" + k: np.arange(4 * 2 * 2 * 3, dtype=float).reshape(4, 2, 2, 3) + 1.0
            for k in ("steady_state_error", "final_error", "success_rate", "episode_return")
        }
    }
    rows = sweep_verdicts.table(spec, cells, arrays)
    assert [r["seeds"] for r in rows] == [[1, 2]] * 4
    assert "adaptive(1.3,0.01,0.01,T=0.1,rate=3,max=2)" in rows[2]["strategy"]


def test_resume_with_nothing_to_resume_is_refused_before_any_work(tmp_path):
    from aac_jax.errors import BadInput
    from aac_jax.run.sweep import run as sweep_run
    from aac_jax.run.sweep import spec as sweep_spec

    spec = sweep_spec.load_spec(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "experiments", "smoke"))
    with pytest.raises(BadInput, match="nothing to resume"):
        sweep_run.run_sweep(spec, str(tmp_path / "never"), resume=True, show_progress=False)
    assert os.listdir(tmp_path) == []


def test_damaged_sweep_outputs_are_one_line_naming_the_file(smoke_run, tmp_path):
    from aac_jax.errors import BadInput
    from aac_jax.run.sweep import report

    out, _ = smoke_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    metrics = copy / "mass_spring_damper" / "metrics.json"
    metrics.write_text(metrics.read_text()[:1000])
    with pytest.raises(BadInput, match="metrics.json: this metrics file is damaged") as err:
        report.regenerate(str(copy))
    assert "\n" not in str(err.value)
    (copy / "config.json").write_text("{")
    with pytest.raises(BadInput, match="config.json: this sweep config is damaged"):
        report.regenerate(str(copy))


def test_a_diverged_seed_shows_in_the_table_and_its_strategy_cannot_hold(smoke_run, tmp_path, monkeypatch):
    """One seed of an advised strategy blown up to NaN: the table says '1 diverged', the strategy
    gets no interval and is inconclusive, though its other seed is 99 % better than no adviser
    (the smoke sweep's 2 seeds are let through the minimum for a verdict, for this test only)."""
    from aac_jax.reports import stats
    from aac_jax.run.sweep import report

    monkeypatch.setattr(stats, "MIN_SEEDS", 2)
    out, _ = smoke_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    path = copy / "mass_spring_damper" / "metrics.json"
    metrics = json.loads(path.read_text())
    sse = np.asarray(metrics["eval_per_episode"]["steady_state_error"], np.float64)
    # (cells, evaluations, eval advisers, episodes): make the evaluate adviser's seeds far better, one diverged
    sse[:, :, 1] = sse[:, :, 0] * 0.01
    sse[0, :, 1] = np.nan
    metrics["eval_per_episode"]["steady_state_error"] = sse.tolist()
    path.write_text(json.dumps(metrics))
    report.regenerate(str(copy))
    rows = json.loads((copy / "results.json").read_text())["rows"]
    hit = next(r for r in rows if r["strategy"].startswith("evaluate adviser") and r["seeds"][0] == 1)
    assert hit["steady_state_error"]["diverged"] == 1
    assert np.isnan(hit["reduction_interval"]["low"]) and hit["verdict"]["error"] == "inconclusive"
    text = (copy / "RESULTS.md").read_text()
    assert "(1 diverged)" in text and "no interval (diverged seeds)" in text
    assert "When the rule was fixed" in text
    monkeypatch.setattr(stats, "MIN_SEEDS", 5)
    report.regenerate(str(copy))
    assert "no verdict, too few seeds** (2; a verdict needs 5)" in (copy / "RESULTS.md").read_text()


def test_a_sweep_over_an_env_file_keeps_everything_in_its_folder_and_keys_cells_by_what_ran(tmp_path):
    """An env given by its file's absolute path: the group folder is a slug inside the sweep's folder
    (os.path.join with an absolute name once dropped the sweep's folder), nothing lands beside the
    file, and a second sweep with other seeds trains them (a finished cell is known by its identity,
    not by a file's presence) and reports them."""
    from helpers import TINY_TOML

    from aac_jax.run import progress
    from aac_jax.run.sweep import run as sweep_run

    source = tmp_path / "mine"
    source.mkdir()
    shutil.copy(os.path.join(SPECS, "..", "examples", "plugin", "aac_plugin_example", "env.py"), source / "line.py")
    env = f"{source / 'line.py'}:PointLine"
    before = sorted(os.listdir(source))
    outs = {}
    for seeds in ([1, 2], [3, 4]):
        spec_file = tmp_path / f"line{seeds[0]}.toml"
        spec_file.write_text(
            f'name = "line"\nenvs = ["{env}"]\nseeds = {seeds}\nher = ["future"]\nfinal_evaluations = 1\n'
            f"eval_advisers = [[1.0, 0.0, 0.0, 0.1], [1.3, 0.1, 0.0, 0.1]]\n[train]\n{TINY_TOML}\n"
        )
        spec = sweep.load_spec(str(spec_file))
        assert [g.name for g in sweep.groups(spec)] == ["line-PointLine"]
        out = tmp_path / "out"
        sweep_run.run_sweep(spec, str(out), overwrite=True, show_progress=False)
        outs[seeds[0]] = json.loads((out / "results.json").read_text())
        assert set(os.listdir(source)) - set(before) <= {"__pycache__"}  # Python's own bytecode at most
        assert f"Seeds {seeds[0]}, {seeds[1]} (2 per cell)" in (out / "RESULTS.md").read_text()
        assert json.loads((out / "line-PointLine" / "checkpoint_meta.json").read_text())["cells"][0]["seed"] == seeds[0]
        assert "paper" not in (out / "RESULTS.md").read_text().lower()  # a user's sweep: the default question
        plugin = json.loads((out / "config.json").read_text())["plugins"]["line-PointLine"][
            "env"
        ]  # the sweep records it
        assert plugin["module"] and plugin["origin"] and len(plugin["source_sha256"] or "") == 64, plugin
    assert [r["seeds"] for r in outs[1]["rows"]] == [[1, 2]] * 2 and [r["seeds"] for r in outs[3]["rows"]] == [
        [3, 4]
    ] * 2
    first, second = (outs[k]["rows"][0]["steady_state_error"]["per_seed"] for k in (1, 3))
    assert first != second
    group = tmp_path / "out" / "line-PointLine"
    identity = progress.recorded(str(group))
    assert identity["cells"][0]["seed"] == 3 and sweep_run.finished(str(group), identity)
    other = {**identity, "cells": [dict(c, seed=c["seed"] + 10) for c in identity["cells"]]}
    assert not sweep_run.finished(str(group), other)  # its timing record is there, but of other cells


def test_env_slugs_are_safe_distinct_folder_names():
    assert sweep.env_slug("mass_spring_damper") == "mass_spring_damper"
    assert sweep.env_slug("/abs/path/my env.py:Thing") == "my-env-Thing"
    assert sweep.env_slug("pkg.module:Env") == "pkg.module-Env"
    assert sweep.env_slug("../x.py:E") == "x-E"
    slugs = sweep.env_slugs(["/a/env.py:E", "/b/env.py:E", "robot_arm"])
    assert slugs["robot_arm"] == "robot_arm" and len(set(slugs.values())) == 3
    assert all(s.startswith("env-E-") for s in (slugs["/a/env.py:E"], slugs["/b/env.py:E"]))


COMMITTED_SWEEPS = ["paper", "beyond/sweeps/paper", "beyond/sweeps/arm_budget", "beyond/sweeps/quad_longer",
                    "td3_msd", "paper32/paper32_a", "paper32/paper32_b", "fetch/reach_cpu", "fetch/push_cpu"]  # fmt: skip


@pytest.mark.parametrize("where", COMMITTED_SWEEPS)
def test_every_committed_report_asks_its_questions_and_quotes_the_deciding_interval(where):
    """Each question with its source and level; each quoted strategy is the one that decides its
    verdict, so a reader can check the verdict against the printed interval."""
    folder = os.path.join(ROOT, "results", *where.split("/"))
    meta = json.load(open(os.path.join(folder, "config.json")))
    results = json.load(open(os.path.join(folder, "results.json")))
    text = open(os.path.join(folder, "RESULTS.md")).read()
    questions = meta["spec"].get("claims") or [{"name": "reduces", "question": None}]
    if where.startswith(("paper", "beyond", "td3")):  # the paper's grid: the paper's question, then the stricter one
        assert [q["name"] for q in questions] == ["reduces", "halves"]
        assert "(the paper's claim)" in text and "(this project's stricter test)" in text
    assert text.count("\nSource: ") == len(questions) and "**What the intervals cover:**" in text
    thresholds = {q["name"]: q.get("threshold", 0.0) for q in questions}
    rows = {(r["env"], r["algorithm"], r["strategy"]): r for r in results["rows"]}
    for c in results["claims"]:
        quoted = rows[(c["env"], c["algorithm"], c["best"])]["claims"][c["claim"]]
        assert quoted["reduction_interval"] == c["reduction_interval"]
        low, threshold = c["reduction_interval"]["low"], thresholds[c["claim"]]
        if c["verdict"] == "held":
            assert quoted["verdict"]["both"] == "held" and low > threshold
        elif c["verdict"] == "inconclusive":
            assert quoted["verdict"]["both"] == "inconclusive"
        elif c["verdict"] == "did not hold":
            assert quoted["verdict"]["both"] == "did not hold"
            assert all(
                r["claims"][c["claim"]]["verdict"]["both"] == "did not hold"
                for k, r in rows.items()
                if k[:2] == (c["env"], c["algorithm"]) and "claims" in r
            )
        else:
            assert c["verdict"] == "too few seeds" and c["seeds"] < 5
        assert sweep_report.level_text(c["reduction_interval"]["level"], c["strategies_judged"]) in text


def test_the_next_env_compiles_while_one_trains_and_gives_the_same_numbers(tmp_path):
    """A two-env sweep compiles the second env's chunk in a thread while the first trains: its
    timing record says so, and its metrics are those of a sweep of that env alone, to the bit."""
    text = open(os.path.join(SPECS, "smoke.toml")).read()
    text = text.replace('"claims/paper.toml"', repr(os.path.join(SPECS, "claims", "paper.toml")))
    # the smoke grid cut to one HER setting and two chunks: what is checked is the order of compiles
    text = text.replace('her = ["none", "future"]', 'her = ["future"]').replace(
        "total_steps = 800", "total_steps = 400"
    )
    both, alone = tmp_path / "both.toml", tmp_path / "alone.toml"
    both.write_text(text.replace('envs = ["mass_spring_damper"]', 'envs = ["mass_spring_damper", "robot_arm"]'))
    alone.write_text(text.replace('envs = ["mass_spring_damper"]', 'envs = ["robot_arm"]'))
    from aac_jax.run.sweep import run as sweep_run

    runs = {}
    for name, spec in (("both", both), ("alone", alone)):
        out = tmp_path / name
        sweep_run.run_sweep(sweep.load_spec(str(spec)), str(out), show_progress=False)
        runs[name] = out
    timing = json.loads((runs["both"] / "robot_arm" / "timing.json").read_text())
    assert timing["compiled_ahead"] is True
    assert "compiled while the env before it trained" in (runs["both"] / "RESULTS.md").read_text()
    first = json.loads((runs["both"] / "mass_spring_damper" / "timing.json").read_text())
    assert first["compiled_ahead"] is True  # the first env's compile is waited for, through the same path
    got = json.loads((runs["both"] / "robot_arm" / "metrics.json").read_text())
    want = json.loads((runs["alone"] / "robot_arm" / "metrics.json").read_text())
    assert got["eval_per_episode"] == want["eval_per_episode"] and got["train"] == want["train"]


SWEEP_SPECS = sorted(f for f in os.listdir(SPECS) if f.endswith(".toml") and not f.startswith("stability_rule"))


@pytest.mark.parametrize("name", SWEEP_SPECS)
def test_every_committed_sweep_spec_loads(name):
    """A spec committed for a device call is valid here first: a mistake costs no device time."""
    loaded = sweep.load_spec(os.path.join(SPECS, name))
    assert loaded.name and loaded.envs


@pytest.mark.parametrize(
    "name, num_envs, seeds",
    [
        ("fetch_push_gpu.toml", 128, 8),
        ("fetch_push_gpu_normalised.toml", 128, 8),
        ("fetch_pick_and_place_gpu.toml", 128, 8),
        ("fetch_push_gpu_8_seeds.toml", 64, 8),
        ("fetch_pick_and_place_gpu_update_heavy.toml", 64, 4),
        ("fetch_pick_and_place_gpu_8_seeds.toml", 64, 8),
    ],
)
def test_the_fetch_gpu_specs_hold_the_authors_grid_in_their_command(name, num_envs, seeds):
    """The authors' anti-windup grid (kp 1; ki 0.3, 1; sigma 0.1, 0.2, 0.3) is another kind than the
    sweep's PIDs, so each spec's header command evaluates it on the saved weights: every one parses."""
    import re

    text = open(os.path.join(SPECS, name)).read()
    header = " ".join(line.lstrip("# ") for line in text.splitlines() if line.startswith("#"))
    grid = re.search(r'EVAL_ADVISERS="([^"]+)"', header).group(1).split()
    kinds = {(spec_of(a).kp, spec_of(a).ki, spec_of(a).sigma) for a in grid}
    assert kinds == {(1.0, ki, s) for ki in (0.3, 1.0) for s in (0.1, 0.2, 0.3)}
    loaded = sweep.load_spec(os.path.join(SPECS, name))
    assert dict(loaded.train)["num_envs"] == num_envs and len(loaded.seeds) == seeds


def test_each_verdict_shows_every_strategy_and_the_deciding_rule_is_dated():
    """Record point 2: the deciding-strategy rule came after the paper runs, and the page says so; a
    verdict is "some one of the strategies held", so each verdict line gives every strategy's figure."""
    text = open(os.path.join(os.path.dirname(__file__), "..", "results", "paper", "RESULTS.md")).read()
    assert "The rule that picks which strategy is quoted beside a verdict was written after these runs" in text
    verdicts = [line for line in text.splitlines() if line.startswith("- **") and "Decided by" in line]
    assert len(verdicts) == 12  # 6 env x algorithm pairs, 2 questions
    for line in verdicts:
        every = line.split("Every strategy judged: ", 1)[1]
        assert every.count("adviser [train") == 3, line
