"""experiments/stability_prereg.py: the registered rule is the committed one, an edited rule is
refused, the confusion matrix counts what it should, and the script scores a real sweep."""

import hashlib
import json
import os
import shutil

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RULE = os.path.join(ROOT, "experiments", "stability_rule.toml")


def test_the_committed_rule_is_the_registered_one_and_an_edited_copy_is_refused(tmp_path, experiment):
    prereg = experiment("stability_prereg")
    rule, digest = prereg.load_rule(RULE)
    assert digest == hashlib.sha256(open(RULE, "rb").read()).hexdigest()
    assert rule["verdict"]["primary"] == "coupled" and rule["verdict"]["min_r2"] == 0.5
    edited = tmp_path / "stability_rule.toml"
    shutil.copy(os.path.splitext(RULE)[0] + ".sha256", tmp_path / "stability_rule.sha256")
    edited.write_text(open(RULE).read().replace("min_r2 = 0.5", "min_r2 = 0.3"))
    with pytest.raises(prereg.RuleError, match="changed after registration"):
        prereg.load_rule(str(edited))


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
    out_dir, _ = smoke_run
    assert experiment("stability_prereg").main(["--sweep", str(out_dir), "--out", str(tmp_path)]) == 0
    report = json.load(open(tmp_path / "prereg.json"))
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
    assert "SHA-256" in open(tmp_path / "PREREG.md").read()
