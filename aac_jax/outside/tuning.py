"""Gain tuning for an outside policy: advisers chosen on tuning episodes and judged on held-out
validation episodes (:func:`tune` over a given list, :func:`search` over a grid around a kind's
gains), each episode from :func:`aac_jax.outside.pretrained.evaluate`."""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from aac_jax.advising.specs import format_spec, parse_spec
from aac_jax.errors import BadInput
from aac_jax.outside import pretrained
from aac_jax.outside.summaries import best_against_baseline, summarise


class Tuned(NamedTuple):
    """The result of :func:`tune`."""

    chosen: Optional[str]
    """The candidate that beats no adviser most surely on the tuning episodes
    (:func:`best_against_baseline`); None when none beats it."""
    tuning: list
    """Every candidate and the baseline on the tuning episodes (Episode rows)."""
    validation: list
    """The baseline, the chosen adviser (if any) and any references on the validation episodes."""


def tune(
    env_id: str,
    policy: Callable,
    candidates: Sequence,
    tune_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    steps: int,
    window: int,
    jobs: int = 1,
    references: Sequence = (),
    progress: bool = True,
    stop_at_terminated: bool = False,
    imports: Sequence[str] = (),
) -> Tuned:
    """Choose among ``candidates`` on the tuning episodes by the paired interval of steady-state
    reduction against no adviser (:func:`best_against_baseline`), then run the baseline, the
    chosen one and ``references`` on the validation episodes, which share no seed with the tuning
    ones.  One set of workers serves both."""
    shared = sorted(set(tune_seeds) & set(validation_seeds))
    if shared:
        raise BadInput(f"the tuning and validation episodes share seeds {shared[:5]}; held-out means disjoint")
    baseline = format_spec(pretrained.NO_ADVISER)
    candidates = [c for c in candidates if format_spec(c) != baseline]
    if not candidates:
        raise BadInput("no candidate advisers to tune (other than no adviser)")
    pretrained.check_env(env_id, steps, [*candidates, *references], policy)
    jobs = max(1, min(jobs, max(len(tune_seeds), len(validation_seeds))))
    vec = pretrained.vector_env(env_id, steps, jobs, stop_at_terminated, imports)
    try:
        run = functools.partial(
            pretrained.evaluate, env_id, policy, steps=steps, window=window, progress=progress, vec=vec
        )
        tuning = run([pretrained.NO_ADVISER, *candidates], tune_seeds)
        chosen = best_against_baseline(summarise(tuning, baseline))
        picked = [c for c in candidates if format_spec(c) == chosen]
        others = [r for r in references if format_spec(r) not in (chosen, baseline)]
        validation = run([pretrained.NO_ADVISER, *picked, *others], validation_seeds)
    finally:
        vec.close()
    return Tuned(chosen, tuning, validation)


SEARCH_BOX = {"kp": (0.25, 3.0), "ki": (0.0, 2.0), "kd": (0.0, 1.0)}
"""The gain box ``tune-policy --search`` explores (per searched gain)."""
SEARCH_GRID = 4
"""Points per gain of the search's first, coarse grid."""


def searched_gains(base) -> tuple[str, ...]:
    """Which gains a search varies for the kind of ``base``: (kp, ki, kd) for the PID kinds, (kp, ki)
    for the others (their third number, sigma, is a setting of the kind, kept from ``base``)."""
    from aac_jax.advising.specs import AdaptiveGains, Gains

    return ("kp", "ki", "kd") if isinstance(base, (Gains, AdaptiveGains)) else ("kp", "ki")


def _with(base, point: dict):
    pid = base.pid
    return base.with_gains(
        point.get("kp", pid.kp), point.get("ki", pid.ki), point.get("kd", pid.kd), getattr(pid, "T", 0.1)
    )


class Searched(NamedTuple):
    """The result of :func:`search`."""

    chosen: Optional[str]
    """The candidate that beats no adviser most surely on the tuning episodes; None if none does."""
    tuning: list
    """No adviser and every candidate tried, on the tuning episodes (Episode rows)."""
    validation: list
    """No adviser, the chosen one and any references on the held-out episodes."""
    rounds: list
    """Per round: the candidates tried, and the centre the next round refines around."""
    episodes_run: int
    """The search's cost: tuning and validation episodes run, no adviser's included."""
    traces: list
    """Every episode's per-step distance, tuning rows then validation rows."""


def search(
    env_id: str,
    policy: Callable,
    base,
    tune_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    steps: int,
    window: int,
    jobs: int = 1,
    rounds: int = 2,
    references: Sequence = (),
    progress: bool = True,
    stop_at_terminated: bool = False,
    imports: Sequence[str] = (),
) -> Searched:
    """A gain search for an outside policy: a coarse grid of :data:`SEARCH_GRID` points per searched
    gain over :data:`SEARCH_BOX`, then ``rounds`` refinements, each trying the neighbours of the
    lowest mean steady-state error so far at half the previous spacing (clipped to the box), all on
    the tuning episodes; the choice among everything tried follows :func:`best_against_baseline`,
    and only it is quoted on the held-out episodes."""
    import itertools

    shared = sorted(set(tune_seeds) & set(validation_seeds))
    if shared:
        raise BadInput(f"the tuning and validation episodes share seeds {shared[:5]}; held-out means disjoint")
    if rounds < 0:
        raise BadInput(f"--search-rounds must be >= 0, got {rounds}")
    names = searched_gains(base)
    grids = {g: np.linspace(*SEARCH_BOX[g], SEARCH_GRID) for g in names}
    spacing = {g: float(grids[g][1] - grids[g][0]) for g in names}
    points = [dict(zip(names, p)) for p in itertools.product(*(grids[g] for g in names))]
    baseline = format_spec(pretrained.NO_ADVISER)
    pretrained.check_env(env_id, steps, [_with(base, points[0]), *references], policy)
    jobs = max(1, min(jobs, max(len(tune_seeds), len(validation_seeds))))
    vec = pretrained.vector_env(env_id, steps, jobs, stop_at_terminated, imports)
    tried, tuning, record, traces = {}, [], [], []
    try:
        run = functools.partial(
            pretrained.evaluate, env_id, policy, steps=steps, window=window, progress=progress, vec=vec, traces=traces
        )
        tuning += run([pretrained.NO_ADVISER], tune_seeds)
        for r in range(rounds + 1):
            fresh = []
            for p in points:
                spec = _with(base, {g: float(np.round(v, 6)) for g, v in p.items()})
                if format_spec(spec) not in tried and format_spec(spec) != baseline:
                    tried[format_spec(spec)] = p
                    fresh.append(spec)
            if fresh:
                tuning += run(fresh, tune_seeds)
            means = {}
            for row in tuning:
                if row.adviser != baseline:
                    means.setdefault(row.adviser, []).append(row.steady_state_error)
            centre = min(means, key=lambda a: float(np.mean(means[a])))
            record.append({"round": r, "tried": [format_spec(s) for s in fresh], "centre": centre})
            spacing = {g: s / 2 for g, s in spacing.items()}
            around = tried[centre]
            points = [
                {g: float(np.clip(around[g] + d * spacing[g], *SEARCH_BOX[g])) for g, d in zip(names, offsets)}
                for offsets in itertools.product((-1, 0, 1), repeat=len(names))
            ]
        chosen = best_against_baseline(summarise(tuning, baseline))
        picked = [parse_spec(chosen)] if chosen else []
        others = [s for s in references if format_spec(s) not in (chosen, baseline)]
        validation = run([pretrained.NO_ADVISER, *picked, *others], validation_seeds)
    finally:
        vec.close()
    return Searched(chosen, tuning, validation, record, len(tuning) + len(validation), traces)
