"""experiments/stability_prereg.py: the registered rule is the committed one, an edited rule is
refused, the registered code is the code that scores (a changed module, or a first registration
that pins none, is refused), the three-valued result follows the registered order, the
confusion matrix counts what it should, and the script scores a real sweep."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RULE_V1 = os.path.join(ROOT, "experiments", "stability_rule.toml")
RULE_V2 = os.path.join(ROOT, "experiments", "stability_rule_v2.toml")


def _register(tmp_path, text: str) -> str:
    """A rule file in tmp_path with its hash registered beside it."""
    path = tmp_path / "rule.toml"
    path.write_text(text)
    (tmp_path / "rule.sha256").write_text(hashlib.sha256(text.encode()).hexdigest() + "\n")
    return str(path)


def _with_pins(text: str, pins_toml: str) -> str:
    """The rule's text with its [code] tables replaced."""
    return text[: text.index("\n[code]\n") + 1] + pins_toml


def test_the_committed_rules_are_the_registered_ones_and_an_edited_copy_is_refused(tmp_path, experiment):
    prereg = experiment("stability_prereg")
    for path in (RULE_V1, RULE_V2):
        rule, digest = prereg.load_rule(path)
        assert digest == hashlib.sha256(open(path, "rb").read()).hexdigest()
        assert rule["verdict"]["primary"] == "coupled" and rule["verdict"]["min_r2"] == 0.5
    edited = tmp_path / "stability_rule_v2.toml"
    shutil.copy(os.path.splitext(RULE_V2)[0] + ".sha256", tmp_path / "stability_rule_v2.sha256")
    edited.write_text(open(RULE_V2).read().replace("min_coverage = 0.5", "min_coverage = 0.3"))
    with pytest.raises(prereg.RuleError, match="changed after registration"):
        prereg.load_rule(str(edited))


def test_the_first_registration_pins_no_code_and_is_refused(experiment):
    prereg = experiment("stability_prereg")
    rule, _ = prereg.load_rule(RULE_V1)
    with pytest.raises(prereg.RuleError, match="pins no code"):
        prereg.check_code(rule)


def _git(*args) -> str:
    return subprocess.run(["git", "-C", ROOT, *args], check=True, capture_output=True, text=True).stdout


def _repo_path(module: str) -> str:
    parts = module.split(".")
    if parts[:2] == ["aac_jax", "envs"]:
        parts = ["envs", *parts[2:]]
    return "/".join(parts)


def test_the_second_registration_pins_every_file_of_its_commit(experiment):
    """Each pinned hash is the hash of that file at the registered commit, every module of the
    package at that commit is pinned, and the registration was committed before any 32-seed result."""
    rule = tomllib.load(open(RULE_V2, "rb"))
    code = rule["code"]
    commit = code["commit"]
    files = set(_git("ls-tree", "-r", "--name-only", commit, "aac_jax", "envs").split())

    def at_commit(path: str) -> str:
        blob = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:{path}"], check=True, capture_output=True).stdout
        return hashlib.sha256(blob).hexdigest()

    assert at_commit("experiments/stability_prereg.py") == code["scorer"]
    for module, digest in code["modules"].items():
        path = _repo_path(module)
        path = f"{path}/__init__.py" if f"{path}/__init__.py" in files else f"{path}.py"
        assert at_commit(path) == digest, module
    modules = {f[:-3].replace("/__init__", "").replace("/", ".") for f in files if f.endswith(".py")}
    modules = {("aac_jax.envs" + m[4:]) if m.startswith("envs") else m for m in modules}
    assert modules == set(code["modules"])
    assert {f"aac_jax.envs/{os.path.basename(f)}" for f in files if f.endswith(".xml")} == set(code["data"])
    # the registration's own commit came before any results/paper32 file
    registered = _git("log", "--diff-filter=A", "--format=%H", "--", "experiments/stability_rule_v2.toml").split()[-1]
    firsts = _git("log", "--diff-filter=A", "--format=%H", "--", "results/paper32").split()
    if firsts:
        assert _git("merge-base", "--is-ancestor", registered, firsts[-1]) == ""


def test_the_scorer_refuses_code_that_differs_from_the_registered_code(tmp_path, experiment):
    prereg = experiment("stability_prereg")
    now = prereg.pins_toml(prereg.code_pins(), "0" * 40)
    text = _with_pins(open(RULE_V2).read(), now)
    rule, _ = prereg.load_rule(_register(tmp_path, text))
    prereg.check_code(rule)  # the code as it is: accepted
    stats_hash = rule["code"]["modules"]["aac_jax.reports.stats"]
    for altered, named in [
        (text.replace(stats_hash, "1" * 64), "aac_jax.reports.stats"),
        (text.replace(f'scorer = "{rule["code"]["scorer"]}"', f'scorer = "{"2" * 64}"'), "the scorer"),
        (text.replace(f'"aac_jax.reports.stats" = "{stats_hash}"\n', ""), "aac_jax.reports.stats (not registered)"),
    ]:
        path = _register(tmp_path, altered)
        with pytest.raises(prereg.RuleError, match="differs from the registered code") as err:
            prereg.check_code(prereg.load_rule(path)[0])
        assert named in str(err.value) and "0" * 40 in str(err.value)
        # and the script refuses before scoring anything, writing nothing
        out = tmp_path / "out"
        assert prereg.main(["--sweep", str(tmp_path), "--rule", path, "--out", str(out)]) == 2
        assert not out.exists()


def _matrix(tp, fp, tn, fn, nv_worse=0, nv_not=0):
    prereg_confusion = {"tp": tp, "fp": fp, "tn": tn, "fn": fn}
    from aac_jax.reports import stats

    rate = lambda k, n: stats.wilson(k, n, 0.95).as_dict()  # noqa: E731
    return {
        **prereg_confusion,
        "actors": tp + fp + tn + fn + nv_worse + nv_not,
        "sensitivity": rate(tp, tp + fn),
        "specificity": rate(tn, tn + fp),
    }


def test_the_result_is_no_verdict_below_coverage_or_class_minimum_then_the_wilson_rule(experiment):
    prereg = experiment("stability_prereg")
    score = tomllib.load(open(RULE_V2, "rb"))["score"]
    assert score["primary_group"] == "pooled" and score["min_coverage"] == 0.5
    # a perfect call on the few actors it judged, but most abstained: no verdict, not success
    assert prereg.decide(_matrix(10, 0, 10, 0, nv_worse=30, nv_not=30), score)[0] == "no verdict"
    # enough coverage, but only 4 made-worse actors judged: no verdict
    result, why = prereg.decide(_matrix(4, 0, 60, 0), score)
    assert result == "no verdict" and "4 made-worse" in why
    assert prereg.decide(_matrix(30, 2, 30, 2), score)[0] == "informative"
    assert prereg.decide(_matrix(10, 10, 10, 10), score)[0] == "not informative"


def test_the_pooled_result_is_primary_and_replication_is_reported(experiment):
    prereg = experiment("stability_prereg")
    score = tomllib.load(open(RULE_V2, "rb"))["score"]
    good, poor = _matrix(30, 2, 30, 2), _matrix(10, 10, 10, 10)
    tables = [
        {"env": "e", "seed_set": s, "primary": True, **m} for s, m in [("a", good), ("b", poor), ("pooled", good)]
    ] + [{"env": "e", "seed_set": "pooled", "primary": False, **poor}]
    (r,) = prereg.results(tables, score)
    assert r["result"] == "informative" and r["group"] == "pooled" and not r["replicated"]
    assert r["per_set"]["b"]["result"] == "not informative"


def test_the_confusion_matrix_counts_and_abstains(experiment):
    prereg = experiment("stability_prereg")
    # predicted: +1 made worse, 0 not, -1 no verdict
    predicted = prereg.classify(
        ["unstable", "marginal", "stable", "stable", "no verdict", "stable"], ["unstable", "marginal"]
    )
    np.testing.assert_array_equal(predicted, [1, 1, 0, 0, -1, 0])
    worse = np.array([True, False, False, True, True, False])
    c = prereg.confusion(predicted, worse, 0.95)
    assert (c["tp"], c["fp"], c["tn"], c["fn"]) == (1, 1, 2, 1)
    assert (c["no_verdict_worse"], c["no_verdict_not_worse"], c["made_worse"], c["actors"]) == (1, 0, 3, 6)
    assert c["sensitivity"]["point"] == 0.5 and c["specificity"]["point"] == 2 / 3 and c["coverage"]["point"] == 5 / 6
    assert not prereg.informative(c, 0.5)
    sure = prereg.confusion(np.array([1] * 40 + [0] * 40), np.array([True] * 40 + [False] * 40), 0.95)
    assert prereg.informative(sure, 0.5)


def test_the_script_scores_a_real_sweep(smoke_run, tmp_path, experiment):
    """On the code as it is (a registration of today's code, in tmp_path)."""
    prereg = experiment("stability_prereg")
    out_dir, _ = smoke_run
    text = _with_pins(open(RULE_V2).read(), prereg.pins_toml(prereg.code_pins(), "0" * 40))
    rule = _register(tmp_path, text)
    assert prereg.main(["--sweep", str(out_dir), "--rule", rule, "--out", str(tmp_path / "out")]) == 0
    report = json.load(open(tmp_path / "out" / "prereg.json"))
    actors = report["actors"][f"{os.path.basename(out_dir)}/mass_spring_damper"]
    assert len(actors["actors"]) == 8 and len(actors["verdicts"]) == 4
    # "made worse" is the last-5 mean with the rule's adviser above no adviser's, per actor
    sse = np.asarray(json.load(open(out_dir / "mass_spring_damper" / "metrics.json"))["eval"]["steady_state_error"])
    worse = sse[:, -5:, 1].mean(axis=1) > sse[:, -5:, 0].mean(axis=1)
    assert actors["made_worse"] == worse.tolist()
    primary = [t for t in report["tables"] if t["primary"]]
    assert len(primary) == 2 and all(
        t["tp"] + t["fp"] + t["tn"] + t["fn"] + t["no_verdict_worse"] + t["no_verdict_not_worse"] == 8 for t in primary
    )
    # 8 actors cannot reach 5 judged of each outcome class and coverage: the rule says no verdict or not
    (result,) = report["results"]
    assert result["env"] == "mass_spring_damper" and result["result"] in ("no verdict", "not informative")
    text = open(tmp_path / "out" / "PREREG.md").read()
    assert "SHA-256" in text and "no verdict" in text


def test_the_committed_score_is_what_the_registered_code_gives_on_the_committed_actors(tmp_path):
    """Rescoring the mass-spring-damper actors of set a with experiments/score_registered.sh (the
    registered commit's scorer and modules, on the committed weights) gives the committed verdicts."""
    committed = os.path.join(ROOT, "results", "beyond", "stability_prereg", "prereg.json")
    report = json.load(open(committed))
    assert report["rule_sha256"] == open(RULE_V2.replace(".toml", ".sha256")).read().split()[0]
    assert report["rule_content"]["code"] == tomllib.load(open(RULE_V2, "rb"))["code"]
    assert {tuple(k.split("/")) for k in report["actors"]} == {
        (s, e) for s in ("paper32_a", "paper32_b") for e in ("mass_spring_damper", "quadcopter", "robot_arm")
    }
    sweep = tmp_path / "paper32_a"
    sweep.mkdir()
    os.symlink(
        os.path.join(ROOT, "results", "paper32", "paper32_a", "mass_spring_damper"), sweep / "mass_spring_damper"
    )
    proc = subprocess.run(
        [
            "bash",
            os.path.join(ROOT, "experiments", "score_registered.sh"),
            "--sweep",
            str(sweep),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "PY": sys.executable},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = json.load(open(tmp_path / "out" / "prereg.json"))["actors"]["paper32_a/mass_spring_damper"]
    assert again == report["actors"]["paper32_a/mass_spring_damper"]
