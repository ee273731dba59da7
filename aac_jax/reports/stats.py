"""Interval estimates over seeds, and the three-valued verdict rule of the sweep reports.

Percentile bootstrap over seeds (the runs of one cell are the strata's one stratum, as in
rliable's stratified bootstrap with one task), vectorised in NumPy and seeded, so a report
regenerated from the same metrics gives the same bytes.  Samples passed together are
resampled with the same indices: that is the paired bootstrap for runs that share seeds.

Why not rliable itself: its interval code is this same percentile bootstrap, but it reaches
it through ``arch`` (pinned below 8 by rliable), which fails at import under pandas 3; a
core dependency must install cleanly, so rliable is the test suite's oracle instead
(``tests/test_stats.py`` checks IQM and intervals against it, and the interval's coverage
against a known mean).

The verdict rule (stated in every RESULTS.md, with whether it was fixed before or after the runs
that report judges: it was committed on 2026-12-16, after the 5-seed paper sweeps):

* an interval at level ``1 - ALPHA / m`` (Bonferroni over the ``m`` strategies judged together);
* **held** when the whole interval lies above the threshold, **did not hold** when it lies
  below, **inconclusive** when it straddles it.

Diverged runs are counted, never dropped: a non-finite value (NaN or inf: a run whose error
blew up) in any sample makes the statistic's interval NaN, whatever its point says, so a
verdict over it is **inconclusive**, never held; :func:`diverged` counts such seeds for the
tables, which show them as "k diverged".
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

ALPHA = 0.05
"""Family-wise error rate of a verdict; an interval alone is at 1 - ALPHA = 95 %."""
REPS = 4000
"""Bootstrap resamples per interval.  A verdict whose interval ends at its threshold flips with the
bootstrap's seed at any number of resamples, so the reports mark those (:func:`reseed_verdicts`)
rather than raise this."""
SEED = 2025
"""Seed of the bootstrap's resampling (fixed: a regenerated report gives the same bytes)."""
RESEEDS = 200
"""Other bootstrap seeds (SEED + 1 ..) a verdict is tried under when its interval ends near its threshold."""
NOISE_WIDTHS = 5.0
"""An interval end further from its threshold than this many times the end's spread over a few
reseeds cannot flip: the RESEEDS are tried only for ends nearer than that."""
MIN_SEEDS = 5
"""Fewer seeds than this give no verdict ("too few seeds"): a percentile bootstrap over 2 or 3
seeds is their range, not an interval."""
HELD, NOT_HELD, INCONCLUSIVE = "held", "did not hold", "inconclusive"
TOO_FEW = "too few seeds"
BORDERLINE = "borderline"


class Interval(NamedTuple):
    """A point estimate and its bootstrap interval."""

    point: float
    low: float
    high: float
    level: float

    def as_dict(self) -> dict:
        return {"point": self.point, "low": self.low, "high": self.high, "level": self.level}

    @classmethod
    def of(cls, record: dict) -> "Interval":
        """The interval a report stored with :meth:`as_dict` (``level`` defaults to the reports' level)."""
        return cls(record["point"], record["low"], record["high"], record.get("level", 1 - ALPHA))

    def __format__(self, spec: str) -> str:
        """``f"{interval:+.0%}"`` is ``point [low, high]``, each in that format (see :func:`interval_text`)."""
        return interval_text(self, spec or "+.0%")


NO_INTERVAL = "no interval (diverged)"


def interval_text(interval, spec: str = "+.0%", unknown: str = NO_INTERVAL) -> str:
    """``point [low, high]``, each in the format ``spec``, of an :class:`Interval`, a ``(point, low,
    high)`` sequence or a stored dict; ``unknown`` (which may name ``{point}``) when a bound is not
    finite, as when a diverged seed leaves no interval."""
    if isinstance(interval, dict):
        point, low, high = interval["point"], interval["low"], interval["high"]
    else:
        point, low, high = tuple(interval)[:3]
    if not (np.isfinite(low) and np.isfinite(high)):
        return unknown.format(point=format(point, spec))
    return f"{point:{spec}} [{low:{spec}}, {high:{spec}}]"


def mean(x: np.ndarray) -> np.ndarray:
    return np.mean(x, axis=-1)


def median(x: np.ndarray) -> np.ndarray:
    return np.median(x, axis=-1)


def iqm(x: np.ndarray) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean at 0.25, as rliable)."""
    from scipy import stats

    return stats.trim_mean(x, 0.25, axis=-1)


def bootstrap(statistic: Callable, *samples, level: float = 1 - ALPHA, reps: int = REPS, seed: int = SEED) -> Interval:
    """``statistic(*samples)`` and its percentile interval at ``level``.

    ``samples`` are arrays of one length n (one value per seed), resampled together (paired);
    ``statistic`` maps arrays of shape (..., n) to (...), so all resamples go in one call.
    """
    arrays = [np.asarray(s, np.float64) for s in samples]
    n = arrays[0].shape[-1]
    if n < 1 or any(a.shape != arrays[0].shape for a in arrays):
        raise ValueError(f"samples must be non-empty and of one length, got {[a.shape for a in arrays]}")
    with np.errstate(invalid="ignore", divide="ignore"):
        point = float(statistic(*arrays))
    if diverged(*arrays):
        # a resample that happens to miss the diverged seed says nothing about it: no interval
        return Interval(point, float("nan"), float("nan"), float(level))
    index = np.random.default_rng(seed).integers(0, n, size=(reps, n))
    values = np.asarray(statistic(*[a[..., index] for a in arrays]), np.float64)
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return Interval(point, float(low), float(high), float(level))


def bootstrap_by_seed(statistic: Callable, seeds, *samples, level: float = 1 - ALPHA, reps: int = REPS,
                      seed: int = SEED) -> Interval:  # fmt: skip
    """:func:`bootstrap` of values of actors that share seeds (a sweep's cells trained on one seed):
    ``samples`` hold one value per actor and ``seeds`` each actor's seed; a resample draws seeds
    with replacement and takes every actor of each, so actors of one seed are never counted as
    independent draws.  ``statistic`` sees each resample's actors pooled along the last axis (as
    :func:`bootstrap` passes seeds).  Every seed must hold the same number of actors."""
    seeds = [int(s) for s in seeds]
    groups = [[i for i, s in enumerate(seeds) if s == k] for k in sorted(set(seeds))]
    if len({len(g) for g in groups}) != 1:
        raise ValueError(f"every seed must hold as many actors as the others, got {sorted({len(g) for g in groups})}")
    grid = np.asarray(groups).T  # (actors per seed, seeds): the seed is the resampled last axis
    arrays = [np.asarray(x, np.float64)[grid] for x in samples]

    def pooled(*xs):
        return statistic(*[np.moveaxis(x, 0, -2).reshape(x.shape[1:-1] + (-1,)) for x in xs])

    return bootstrap(pooled, *arrays, level=level, reps=reps, seed=seed)


def diverged(*samples) -> int:
    """Seeds (positions along the last axis) holding a non-finite value in any of ``samples``."""
    bad = np.zeros(np.shape(samples[0])[-1], bool)
    for s in samples:
        s = np.asarray(s, np.float64)
        bad |= ~np.isfinite(s).reshape(-1, s.shape[-1]).all(axis=0)
    return int(bad.sum())


def reduction(baseline: np.ndarray, advised: np.ndarray) -> np.ndarray:
    """The fraction of the baseline's mean error an adviser removes: 1 - mean(advised) / mean(baseline)."""
    return 1.0 - np.mean(advised, axis=-1) / np.maximum(np.mean(baseline, axis=-1), 1e-12)


def median_reduction(baseline: np.ndarray, advised: np.ndarray) -> np.ndarray:
    """The per-seed picture: the median over seeds of 1 - advised / baseline on the same seed (a
    ratio of means is moved by the seeds of largest error, this by none)."""
    return np.median(1.0 - advised / np.maximum(baseline, 1e-12), axis=-1)


def mean_difference(baseline: np.ndarray, advised: np.ndarray) -> np.ndarray:
    """Mean of the per-seed differences advised - baseline (paired)."""
    return np.mean(advised - baseline, axis=-1)


def probability_of_improvement(errors_x, errors_y) -> float:
    """P(X < Y) + P(X = Y) / 2 for a random run of each: how often X leaves the lower error
    (the Mann-Whitney statistic over n m pairs, as rliable's probability of improvement on
    scores, with lower errors as higher scores)."""
    x, y = np.asarray(errors_x, np.float64)[:, None], np.asarray(errors_y, np.float64)[None, :]
    return float(np.mean((x < y) + 0.5 * (x == y)))


def verdict(interval: Interval, threshold: float) -> str:
    """held: the interval lies above ``threshold``; did not hold: below; else inconclusive (a NaN
    interval, over a diverged seed, too)."""
    if not (np.isfinite(interval.low) and np.isfinite(interval.high)):
        return INCONCLUSIVE
    if interval.low > threshold:
        return HELD
    if interval.high < threshold:
        return NOT_HELD
    return INCONCLUSIVE


def reseeded(statistic: Callable, *samples, level: float, seeds, reps: int = REPS) -> list[Interval]:
    """:func:`bootstrap` of the same samples under each bootstrap seed of ``seeds``."""
    return [bootstrap(statistic, *samples, level=level, reps=reps, seed=int(s)) for s in seeds]


def reseed_verdicts(statistic: Callable, *samples, level: float, threshold: float, reps: int = REPS):
    """The verdicts of ``statistic``'s interval against ``threshold`` under the :data:`RESEEDS` bootstrap
    seeds after :data:`SEED`, or None where none can differ from the one at SEED: no interval
    (diverged seeds), or ends further than :data:`NOISE_WIDTHS` spreads (over 10 reseeds) from the
    threshold."""
    if not RESEEDS:
        return None
    main = bootstrap(statistic, *samples, level=level, reps=reps)
    if not (np.isfinite(main.low) and np.isfinite(main.high)):
        return None
    probe = reseeded(statistic, *samples, level=level, seeds=range(SEED + 1, SEED + 11), reps=reps)
    spread = max(float(np.std([i.low for i in probe])), float(np.std([i.high for i in probe])), 1e-12)
    if min(abs(main.low - threshold), abs(main.high - threshold)) > NOISE_WIDTHS * spread:
        return None
    others = reseeded(statistic, *samples, level=level, seeds=range(SEED + 1, SEED + 1 + RESEEDS), reps=reps)
    return [verdict(i, threshold) for i in others]


def flip_rate(main: str, verdicts) -> float:
    """The fraction of ``verdicts`` (under other bootstrap seeds; None: all equal to ``main``) that differ from ``main``."""
    return 0.0 if verdicts is None else float(np.mean([v != main for v in verdicts]))


def combine(*verdicts: str) -> str:
    """Both halves of a claim: held only if all held, did not hold if any did not, else inconclusive."""
    if any(v == NOT_HELD for v in verdicts):
        return NOT_HELD
    return HELD if all(v == HELD for v in verdicts) else INCONCLUSIVE


def any_held(verdicts: list[str]) -> str:
    """Claims about "some strategy": held if one held, did not hold if every one did not, else inconclusive."""
    if any(v == HELD for v in verdicts):
        return HELD
    return NOT_HELD if verdicts and all(v == NOT_HELD for v in verdicts) else INCONCLUSIVE


def last_k_mean(per_evaluation: np.ndarray, k: int) -> np.ndarray:
    """The mean over the last ``k`` evaluations (axis 1 of (runs, evaluations, ...)), so a
    verdict does not hang on which snapshot is read; all of them if there are fewer."""
    return np.mean(np.asarray(per_evaluation)[:, -k:], axis=1)


def wilson(successes: int, trials: int, level: float = 1 - ALPHA) -> Interval:
    """The Wilson score interval of a binomial proportion (NaN for no trials): unlike the
    normal approximation it stays inside [0, 1] and keeps its coverage at 0 or n successes,
    which small confusion-matrix cells often are."""
    from scipy import stats as scipy_stats

    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise ValueError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return Interval(float("nan"), float("nan"), float("nan"), float(level))
    z = float(scipy_stats.norm.ppf(0.5 + level / 2))
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z / (1 + z * z / trials) * np.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    return Interval(float(p), float(max(centre - half, 0.0)), float(min(centre + half, 1.0)), float(level))


def mean_pm_std(values, digits: int = 4) -> str:
    """``mean ± std`` of the finite values, with how many were not finite ("diverged")."""
    values = np.asarray(values, np.float64)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return "diverged"
    text = f"{finite.mean():.{digits}f} ± {finite.std():.{digits}f}"
    if finite.size < values.size:
        text += f" ({values.size - finite.size} diverged)"
    return text
