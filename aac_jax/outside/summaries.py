"""What :func:`aac_jax.outside.pretrained.evaluate`'s episodes say, adviser by adviser: paired
bootstrap intervals of the final distance, the steady-state error and success against the
baseline adviser on the same episodes, pooled over policies where there are several, and the
table the commands print."""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence

import numpy as np

from aac_jax.advising.specs import label_of
from aac_jax.errors import BadInput
from aac_jax.outside.pretrained import Episode
from aac_jax.reports import stats


class Summary(NamedTuple):
    """One adviser's episodes, summarised with 95 % intervals (``stats.Interval`` dicts)."""

    adviser: str
    episodes: int
    final_distance: dict
    steady_state_error: dict
    success: dict
    final_reduction: Optional[dict]
    """1 - mean(adviser) / mean(baseline) of the final distance, paired by episode; None for the baseline."""
    steady_state_reduction: Optional[dict]
    """The same ratio of means of the steady-state error: the figure the ranking and choice use."""
    steady_state_median_reduction: Optional[dict] = None
    """The per-episode picture: the median over episodes of 1 - adviser / baseline on the same episode."""
    diverged: int = 0
    """Episodes whose distance was not finite (they leave the intervals NaN)."""
    terminated: int = 0
    """Episodes in which the env said ``terminated`` at some step."""
    steps_past_termination: int = 0
    """Steps measured after the env first said ``terminated``, summed over the episodes."""
    shortest: int = 0
    """The fewest steps any episode ran (below the steps asked when episodes stopped early)."""


def summarise(rows: Sequence[Episode], baseline: str) -> list[Summary]:
    """Per adviser (in the order first met): bootstrap intervals over episodes, Wilson intervals of
    success, and the reductions against ``baseline`` paired on the episodes both ran."""
    order = list(dict.fromkeys(r.adviser for r in rows))
    per = {a: {r.seed: r for r in rows if r.adviser == a} for a in order}
    if baseline not in per:
        raise BadInput(f"the baseline {baseline!r} has no episodes")
    out = []
    for a in order:
        seeds = sorted(per[a])
        episodes = [per[a][s] for s in seeds]
        final = np.array([e.final_distance for e in episodes])
        steady = np.array([e.steady_state_error for e in episodes])
        wins = sum(e.success for e in episodes)
        reductions = (None, None, None)
        if a != baseline:
            shared = [s for s in seeds if s in per[baseline]]
            if len(shared) != len(seeds):
                raise BadInput(f"{a} ran episodes the baseline did not; the reductions are paired by episode")
            base_final = np.array([per[baseline][s].final_distance for s in shared])
            base_steady = np.array([per[baseline][s].steady_state_error for s in shared])
            reductions = _reductions(base_final, base_steady, final, steady)
        out.append(_summary(a, len(seeds), final, steady, stats.wilson(wins, len(seeds)), reductions, episodes))
    return out


def _reductions(base_final, base_steady, final, steady) -> tuple:
    """Against the baseline, paired: final-distance and steady-state reductions (means), and the
    median steady-state reduction."""
    return (
        stats.bootstrap(stats.reduction, base_final, final).as_dict(),
        stats.bootstrap(stats.reduction, base_steady, steady).as_dict(),
        stats.bootstrap(stats.median_reduction, base_steady, steady).as_dict(),
    )


def _summary(adviser, samples, final, steady, success, reductions, episodes) -> "Summary":
    """One adviser's :class:`Summary` from its samples (episodes or policies) and its episodes."""
    ended = [e for e in episodes if e.terminated_at is not None]
    return Summary(
        adviser,
        samples,
        stats.bootstrap(stats.mean, final).as_dict(),
        stats.bootstrap(stats.mean, steady).as_dict(),
        success.as_dict(),
        *reductions,
        diverged=stats.diverged(final, steady),
        terminated=len(ended),
        steps_past_termination=int(sum(e.steps - e.terminated_at for e in ended)),
        shortest=int(min(e.steps for e in episodes)),
    )


def summarise_over_policies(rows: Sequence[Episode], baseline: str) -> list[Summary]:
    """Per adviser, with each *policy* (a training seed, say) as one sample: its mean over its own
    episodes.  Intervals are over policies, reductions paired by policy; ``episodes`` counts the
    policies, and the success rate is the mean of the policies' rates."""
    policies = list(dict.fromkeys(r.policy for r in rows))
    order = list(dict.fromkeys(r.adviser for r in rows))

    def per_policy(adviser, field):
        return np.array(
            [np.mean([getattr(r, field) for r in rows if r.adviser == adviser and r.policy == p]) for p in policies]
        )

    out = []
    for a in order:
        final, steady = per_policy(a, "final_distance"), per_policy(a, "steady_state_error")
        success = per_policy(a, "success")
        reductions = (None, None, None)
        if a != baseline:
            base_final, base_steady = per_policy(baseline, "final_distance"), per_policy(baseline, "steady_state_error")
            reductions = _reductions(base_final, base_steady, final, steady)
        episodes = [r for r in rows if r.adviser == a]
        out.append(
            _summary(a, len(policies), final, steady, stats.bootstrap(stats.mean, success), reductions, episodes)
        )
    return out


def best_against_baseline(summaries: Sequence[Summary]) -> Optional[str]:
    """The adviser that beats the baseline most surely: of those whose paired interval of
    steady-state reduction lies wholly above 0, the one whose interval's lower end is highest
    (then its point); None when none beats the baseline."""
    beating = [
        s
        for s in summaries
        if s.steady_state_reduction is not None
        and np.isfinite(s.steady_state_reduction["low"])
        and s.steady_state_reduction["low"] > 0
    ]
    if not beating:
        return None
    return max(beating, key=lambda s: (s.steady_state_reduction["low"], s.steady_state_reduction["point"])).adviser


RANKING = (
    "* the adviser whose paired 95 % interval of steady-state reduction against no adviser lies highest, "
    "of those wholly above 0 (the ratio of means; the per-episode median beside it decides nothing)"
)
NO_WINNER = (
    "no adviser beat no adviser (no paired interval of steady-state reduction lies wholly above 0): none starred"
)


def episode_lengths(summaries: Sequence[Summary], steps: int, episodes: Optional[int] = None) -> str:
    """One line on how long the episodes ran and what was measured past termination; ``episodes``:
    how many episodes the summaries hold (their samples may be policies, each a mean of episodes)."""
    ended = sum(s.terminated for s in summaries)
    total = episodes if episodes is not None else sum(s.episodes for s in summaries)
    shortest = min(s.shortest for s in summaries)
    past = sum(s.steps_past_termination for s in summaries)
    text = (
        f"Episode lengths: every episode ran {steps} steps"
        if shortest == steps
        else (f"Episode lengths: **some episodes ended before {steps} steps** (the shortest ran {shortest})")
    )
    if ended:
        text += (
            f"; in {ended} of {total} episodes the env said terminated, and {past} steps in all were measured "
            "past that point (holding the goal, not approaching it)"
        )
    else:
        text += "; no env said terminated"
    diverged = sum(s.diverged for s in summaries)
    return text + (f"; **{diverged} diverged**" if diverged else "") + "."


def interval_text(i: dict, digits: int = 4) -> str:
    """A measured quantity's interval, in ``digits`` significant digits."""
    return stats.interval_text(i, f".{digits}g", "{point} [no interval: diverged]")


def reduction_text(i: Optional[dict]) -> str:
    """A reduction against the baseline, in per cent; the baseline's own row says so."""
    return "baseline" if i is None else stats.interval_text(i)


def format_summaries(summaries: Sequence[Summary], highlight: Optional[str] = None) -> str:
    """A Markdown table of :func:`summarise`'s rows; ``highlight`` is marked with a star."""
    lines = [
        "| adviser | episodes | final distance [95 % CI] | reduction | steady-state error [95 % CI] | "
        "reduction (ratio of means) | median per-episode reduction | success [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        star = " *" if s.adviser == highlight else ""
        count = f"{s.episodes}" + (f" ({s.diverged} diverged)" if s.diverged else "")
        median = "" if s.steady_state_reduction is None else reduction_text(s.steady_state_median_reduction)
        lines.append(
            f"| {label_of(s.adviser)}{star} | {count} | {interval_text(s.final_distance)} | {reduction_text(s.final_reduction)} | "
            f"{interval_text(s.steady_state_error)} | {reduction_text(s.steady_state_reduction)} | {median} | {interval_text(s.success, 2)} |"
        )
    return "\n".join(lines)
