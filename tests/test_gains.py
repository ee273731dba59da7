"""The Gains type: parsing, completion to four values, the identity test, the label, and the
configs that hold it."""

import json

import pytest

from aac_jax.advising.specs import DEFAULT_T, IDENTITY, Gains
from aac_jax.core.config import Hyperparameters, TrainConfig, from_dict, to_dict


@pytest.mark.parametrize("text", ["1,0", "a,b,c", "1,0,0,0", "1,nan,0", "", "1,,0", "1,0,0,-1", "1,0,0,0.1,5"])
def test_parse_rejects_bad_text(text):
    with pytest.raises(ValueError, match="adviser"):
        Gains.parse(text)


def test_parse_completes_T():
    assert Gains.parse("1.3,0.1,0.1") == Gains(1.3, 0.1, 0.1, DEFAULT_T)
    assert Gains.parse(" 1, 0 ,0,0.2") == (1.0, 0.0, 0.0, 0.2)


@pytest.mark.parametrize("value", [(1, 0, 0), [1.0, 0.0, 0.0, 0.1], Gains(1, 0, 0)])
def test_of_accepts_tuples_lists_and_gains(value):
    gains = Gains.of(value)
    assert isinstance(gains, Gains) and gains == (1.0, 0.0, 0.0, 0.1)
    assert all(isinstance(v, float) for v in gains)


@pytest.mark.parametrize("value", [(1, 0), (1, 0, 0, 0.1, 2), ("a", 0, 0)])
def test_of_rejects_wrong_shapes(value):
    with pytest.raises(ValueError):
        Gains.of(value)


def test_identity_is_kp_one_and_nothing_else_whatever_T():
    assert IDENTITY.is_identity and Gains(1, 0, 0, 0.5).is_identity
    assert not Gains(1.3, 0, 0).is_identity and not Gains(1, 0.01, 0).is_identity and not Gains(1, 0, 0.1).is_identity


def test_label():
    assert IDENTITY.label == "none (1,0,0)"
    assert Gains(1.3, 0.1, 0.1).label == "PID(1.3,0.1,0.1,T=0.1)"


def test_configs_hold_gains_and_round_trip_through_json():
    hyper = Hyperparameters(train_adviser=(1.3, 0.01, 0.01), eval_advisers=([1, 0, 0], (1.3, 0.1, 0.1, 0.2)))
    assert hyper.train_adviser == Gains(1.3, 0.01, 0.01, 0.1) and isinstance(hyper.train_adviser, Gains)
    assert all(isinstance(g, Gains) for g in hyper.eval_advisers)
    config = TrainConfig(hyper=hyper)
    loaded = from_dict(json.loads(json.dumps(to_dict(config))))
    assert loaded == config and hash(loaded) == hash(config)
    # a 3-tuple and its 4-tuple mean the same adviser, so the same program
    # a 3-tuple and the 4-tuple with the default T mean the same adviser, so the same config
    short = TrainConfig(hyper=Hyperparameters(train_adviser=(1.3, 0.01, 0.01), eval_advisers=hyper.eval_advisers))
    assert short == config and hash(short) == hash(config)


# ---- adviser specs beyond PID gains ---------------------------------------------------------------
def test_adaptive_specs_parse_round_trip_and_refuse_bad_text():
    from aac_jax.advising.specs import ADAPTIVE, AdaptiveGains, format_spec, parse_spec, spec_of

    spec = parse_spec("adaptive:1.3,0.1,0.1")
    assert spec == AdaptiveGains(ADAPTIVE, 1.3, 0.1, 0.1, 0.1, 1.0, 2.0)
    assert parse_spec(format_spec(spec)) == spec and spec_of(json.loads(json.dumps(spec))) == spec
    assert spec.pid == Gains(1.3, 0.1, 0.1) and not spec.is_identity
    assert spec.label == "adaptive(1.3,0.1,0.1,T=0.1,rate=1,max=2)"
    assert AdaptiveGains.from_gains(IDENTITY).is_identity and parse_spec("1,0,0") == IDENTITY
    for text, match in (
        ("pidx:1,0,0", "unknown adviser kind"),
        ("adaptive:1,0", "adaptive"),
        ("adaptive:1,0,0,0.1,-1", "rate >= 0"),
        ("adaptive:1,0,0,0,1", "T > 0"),
        ("adaptive:1,,0", "adaptive:kp"),
        ("adaptive:1,0,0,0.1,1,nan", "finite"),
    ):
        with pytest.raises(ValueError, match=match):
            parse_spec(text)
    with pytest.raises(ValueError, match="unknown adviser kind"):
        spec_of(["lqr", 1, 2])


def test_a_config_with_an_adaptive_adviser_survives_json():
    from aac_jax.advising.specs import parse_spec

    spec = parse_spec("adaptive:1.3,0.1,0.1,0.1,3,1")
    config = TrainConfig(hyper=Hyperparameters(train_adviser=spec, eval_advisers=((1, 0, 0), spec)))
    again = from_dict(json.loads(json.dumps(to_dict(config))))
    assert again == config and hash(again) == hash(config)
    assert again.hyper.train_adviser == spec
