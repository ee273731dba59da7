"""aac_jax.reports.stats against known answers: interval coverage in a seeded simulation, rliable's
IQM and intervals as the oracle, the paired bootstrap, and the three-valued verdict rule."""

import numpy as np
import pytest

from aac_jax.reports import stats


def test_the_interval_of_the_mean_covers_a_known_mean_at_about_its_nominal_rate():
    rng = np.random.default_rng(7)
    trials, covered = 200, 0
    for trial in range(trials):
        sample = rng.lognormal(0.0, 0.5, 32)  # skewed, like errors; the true mean is exp(0.125)
        interval = stats.bootstrap(stats.mean, sample, reps=1000, seed=trial)
        covered += interval.low <= np.exp(0.125) <= interval.high
    assert 0.89 <= covered / trials <= 0.99, covered / trials


def test_iqm_and_intervals_match_rliable():
    from rliable import library as rly
    from rliable import metrics

    scores = np.random.default_rng(3).gamma(2.0, 1.0, (32, 1))
    assert stats.iqm(scores[:, 0]) == pytest.approx(metrics.aggregate_iqm(scores))
    ours = stats.bootstrap(stats.iqm, scores[:, 0], reps=4000)
    _, theirs = rly.get_interval_estimates({"x": scores}, metrics.aggregate_iqm, reps=4000)
    low, high = theirs["x"][:, 0] if theirs["x"].ndim == 2 else theirs["x"]
    width = high - low
    assert abs(ours.low - low) < 0.15 * width and abs(ours.high - high) < 0.15 * width


def test_the_paired_bootstrap_keeps_seeds_together():
    rng = np.random.default_rng(0)
    seed_effect = rng.normal(0.0, 1.0, 20)  # shared by both arms: pairing removes it
    baseline = 5.0 + seed_effect + rng.normal(0, 0.05, 20)
    advised = 4.0 + seed_effect + rng.normal(0, 0.05, 20)
    paired = stats.bootstrap(stats.mean_difference, baseline, advised)
    unpaired_low = stats.bootstrap(stats.mean, advised, seed=1).low - stats.bootstrap(stats.mean, baseline).high
    assert paired.high < 0 and paired.high - paired.low < 0.1  # tight around -1
    assert paired.point == pytest.approx(-1.0, abs=0.05) and unpaired_low < -1.5
    cut = stats.bootstrap(stats.reduction, baseline, advised)
    assert cut.point == pytest.approx(1 - advised.mean() / baseline.mean())


def test_probability_of_improvement_known_answers():
    assert stats.probability_of_improvement([0.1, 0.2], [0.3, 0.4]) == 1.0
    assert stats.probability_of_improvement([0.5, 0.5], [0.5, 0.5]) == 0.5
    assert stats.probability_of_improvement([0.1, 0.9], [0.5]) == 0.5


def test_the_verdict_rule_has_three_values():
    rule = stats.verdict
    assert rule(stats.Interval(0.7, 0.6, 0.8, 0.95), 0.5) == stats.HELD
    assert rule(stats.Interval(0.3, 0.2, 0.4, 0.95), 0.5) == stats.NOT_HELD
    assert rule(stats.Interval(0.5, 0.4, 0.6, 0.95), 0.5) == stats.INCONCLUSIVE
    assert stats.combine(stats.HELD, stats.HELD) == stats.HELD
    assert stats.combine(stats.HELD, stats.INCONCLUSIVE) == stats.INCONCLUSIVE
    assert stats.combine(stats.INCONCLUSIVE, stats.NOT_HELD) == stats.NOT_HELD
    assert stats.any_held([stats.NOT_HELD, stats.HELD]) == stats.HELD
    assert stats.any_held([stats.NOT_HELD, stats.NOT_HELD]) == stats.NOT_HELD
    assert stats.any_held([stats.NOT_HELD, stats.INCONCLUSIVE]) == stats.INCONCLUSIVE


def test_the_final_metric_is_the_mean_of_the_last_k_evaluations():
    per_eval = np.arange(2 * 10 * 3, dtype=float).reshape(2, 10, 3)  # (runs, evaluations, episodes)
    np.testing.assert_allclose(stats.last_k_mean(per_eval, 5), per_eval[:, 5:].mean(axis=1))
    np.testing.assert_allclose(stats.last_k_mean(per_eval, 50), per_eval.mean(axis=1))  # fewer than K: all


def test_a_bootstrap_is_reproducible():
    sample = np.random.default_rng(1).normal(size=16)
    assert stats.bootstrap(stats.median, sample) == stats.bootstrap(stats.median, sample)


def test_wilson_intervals_match_known_answers_and_cover_at_about_their_rate():
    # Known answers (Wilson 1927; e.g. Newcombe 1998, table I, and R's prop.test(correct=FALSE)):
    # 0/10 -> [0, 0.2775], 5/10 -> [0.2366, 0.7634], 81/263 -> [0.2553, 0.3662]
    for (k, n), (low, high) in {(0, 10): (0.0, 0.2775), (5, 10): (0.2366, 0.7634), (81, 263): (0.2553, 0.3662)}.items():
        interval = stats.wilson(k, n)
        assert interval.point == k / n
        assert abs(interval.low - low) < 5e-4 and abs(interval.high - high) < 5e-4
    assert np.isnan(stats.wilson(0, 0).point)
    with pytest.raises(ValueError):
        stats.wilson(3, 2)
    # coverage: at p = 0.2, n = 30 the 95 % interval covers p in about 95 % of draws (Wilson's
    # actual coverage there is 0.94-0.96; a normal interval's falls to about 0.93)
    draws = np.random.default_rng(0).binomial(30, 0.2, size=4000)
    covered = np.mean([stats.wilson(int(k), 30).low <= 0.2 <= stats.wilson(int(k), 30).high for k in draws])
    assert 0.93 <= covered <= 0.97


def test_mean_pm_std_counts_what_diverged():
    from aac_jax.reports.stats import mean_pm_std

    values = np.array([1.0, 2.0, 3.0, np.nan, np.inf])
    assert mean_pm_std(values, 2) == f"2.00 ± {np.std([1.0, 2.0, 3.0]):.2f} (2 diverged)"
    assert mean_pm_std([np.nan]) == "diverged"


def test_a_diverged_seed_is_counted_and_never_leaves_a_held_verdict():
    """The audit's case: one NaN seed among five. Resamples that miss it must not make an interval."""
    from aac_jax.reports import stats

    base = np.array([0.5, 0.6, 0.55, 0.52, 0.58])
    advised = np.array([0.018, 0.084, 0.058, 0.017, np.nan])
    cut = stats.bootstrap(stats.reduction, base, advised)
    assert np.isnan(cut.low) and np.isnan(cut.high)
    assert stats.verdict(cut, 0.5) == stats.INCONCLUSIVE
    assert stats.diverged(base, advised) == 1
    # an infinite baseline seed would make the reduction look perfect: no interval either
    assert np.isnan(stats.bootstrap(stats.reduction, np.r_[base[:4], np.inf], advised[:5].clip(0, 1)).low)
    # the same seed finite and bad: a finite interval, and the rule decides on it
    finite = stats.bootstrap(stats.reduction, base, np.r_[advised[:4], 0.9])
    assert np.isfinite(finite.low) and stats.verdict(finite, 0.5) != stats.HELD


def test_the_median_per_seed_reduction_is_the_median_of_each_seeds_own_ratio():
    from aac_jax.reports import stats

    base = np.array([1.0, 2.0, 4.0])
    advised = np.array([0.5, 3.0, 1.0])
    # per seed: 1 - 0.5, 1 - 1.5, 1 - 0.25 -> 0.5, -0.5, 0.75; median 0.5; ratio of means 1 - 4.5/7
    assert stats.median_reduction(base, advised) == 0.5
    assert np.isclose(stats.reduction(base, advised), 1 - 4.5 / 7)


def test_the_seed_bootstrap_resamples_seeds_with_all_their_actors():
    """Against a NumPy loop of the cluster bootstrap (same draws of seeds): 3 actors on each of 12
    seeds; and actors identical within a seed give the one-actor-per-seed interval exactly."""
    from aac_jax.reports import stats

    rng = np.random.default_rng(5)
    seeds = np.repeat(np.arange(100, 112), 3)
    base, advised = rng.uniform(1, 2, 36), rng.uniform(0.2, 1.5, 36)
    got = stats.bootstrap_by_seed(stats.reduction, seeds, base, advised, reps=500)
    draws = np.random.default_rng(stats.SEED).integers(0, 12, size=(500, 12))
    values = []
    for row in draws:
        pick = np.concatenate([np.flatnonzero(seeds == 100 + k) for k in row])
        values.append(1 - advised[pick].mean() / base[pick].mean())
    low, high = np.percentile(values, [2.5, 97.5])
    assert got.point == pytest.approx(1 - advised.mean() / base.mean())
    assert (got.low, got.high) == pytest.approx((low, high))
    same = stats.bootstrap_by_seed(stats.mean, seeds, np.repeat(base[::3], 3), reps=500)
    one = stats.bootstrap(stats.mean, base[::3], reps=500)
    assert (same.point, same.low, same.high) == pytest.approx((one.point, one.low, one.high))
    with pytest.raises(ValueError, match="as many actors"):
        stats.bootstrap_by_seed(stats.mean, [1, 1, 2], [0.1, 0.2, 0.3])
