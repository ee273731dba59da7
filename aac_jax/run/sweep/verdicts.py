"""The judging of a sweep: per env, algorithm and strategy, the statistics over seeds of its final
metrics against no adviser, and the verdict on each of the spec's claims, with the strategy that
decides it (the rule is :mod:`aac_jax.run.sweep.report`'s docstring). :mod:`aac_jax.run.sweep.report`
writes what this decides."""

from __future__ import annotations

import numpy as np

from aac_jax.advising.specs import Gains, spec_of
from aac_jax.errors import BadInput
from aac_jax.reports import stats
from aac_jax.run.sweep import claims as claims_lib
from aac_jax.run.sweep import spec as sweep_lib


def algorithm(algo: str, her: str) -> str:
    """The table's name of an agent with a HER setting: SAC, SAC+HER, TD3, TD3+HER, ... (the
    agent's registered label)."""
    from aac_jax import agents

    return agents.run_label(algo, her)


RETURN_MARGIN = claims_lib.RETURN_MARGIN
"""The return half: no lower return than the baseline's by more than this fraction of its magnitude."""
FINAL_EVALUATIONS = sweep_lib.FINAL_EVALUATIONS
DECIDING_RULE = (
    "the strategy quoted is the one that decides the verdict: where it held, the held strategy whose "
    "reduction interval has the highest lower end; where it was inconclusive, the inconclusive one with the "
    "highest lower end; where it did not hold, the one whose interval reaches highest (every one failed)"
)


DECIDING_RULE_FIXED = "2026-12-24T06:57:02Z d80ca8a"
"""When (and at which commit) :data:`DECIDING_RULE` was written: after the 5- and 32-seed paper runs,
whose pages say so (the rule picks which figure is quoted; it changes no verdict)."""


def strategy_name(train_gains, eval_gains) -> str:
    trained, evaluated = not spec_of(train_gains).is_identity, not spec_of(eval_gains).is_identity
    name = {
        (False, False): "no adviser",
        (False, True): "evaluate adviser",
        (True, False): "train adviser",
        (True, True): "train + evaluate adviser",
    }[(trained, evaluated)]
    return f"{name} [train {spec_of(train_gains).label}, eval {spec_of(eval_gains).label}]"


HALVED = 0.5
"""A seed counts as helped when a strategy leaves at most this fraction of no adviser's error."""


def same_adviser(a, b) -> bool:
    """One training strategy: PIDs of equal (Kp, Ki, Kd) (T aside), or equal specs of another kind."""
    a, b = spec_of(a), spec_of(b)
    if isinstance(a, Gains) and isinstance(b, Gains):
        return tuple(a[:3]) == tuple(b[:3])
    return a == b


def _stats(values) -> dict:
    values = np.asarray(values, np.float64)
    out = {"mean": float(np.mean(values)), "std": float(np.std(values)), "median": float(np.median(values))}
    for name, statistic in (("mean", stats.mean), ("median", stats.median), ("iqm", stats.iqm)):
        interval = stats.bootstrap(statistic, values)
        out[name + "_ci"] = [interval.low, interval.high]
    out["iqm"] = float(stats.iqm(values))
    out["per_seed"] = values.tolist()
    out["diverged"] = stats.diverged(values)
    return out


def seeds_halved(row: dict, baseline: dict) -> int:
    """Seeds on which ``row``'s steady-state error is at most half of ``baseline``'s on the same seed."""
    base = dict(zip(baseline["seeds"], baseline["steady_state_error"]["per_seed"]))
    return int(sum(v <= HALVED * base[s] for s, v in zip(row["seeds"], row["steady_state_error"]["per_seed"])))


def _judge(row: dict, baseline: dict, strategies: int, claims: tuple) -> None:
    """The row's paired intervals against ``baseline`` and its verdict under each claim (the
    module's rule); the first claim's stay at the row's top level too."""
    if row["seeds"] != baseline["seeds"]:
        raise BadInput(f"{row['strategy']}: its seeds {row['seeds']} are not the baseline's {baseline['seeds']}")
    level = 1 - stats.ALPHA / max(strategies, 1)
    base_return, advised_return = (np.asarray(r["episode_return"]["per_seed"]) for r in (baseline, row))
    change = stats.bootstrap(stats.mean_difference, base_return, advised_return, level=level)
    cuts = {}
    for metric in dict.fromkeys(c.metric for c in claims):
        base, advised = (np.asarray(r[metric]["per_seed"]) for r in (baseline, row))
        cuts[metric] = stats.bootstrap(stats.reduction, base, advised, level=level)
    base, advised = (np.asarray(r["steady_state_error"]["per_seed"]) for r in (baseline, row))
    row["median_reduction_interval"] = stats.bootstrap(stats.median_reduction, base, advised).as_dict()
    row["return_change_interval"] = change.as_dict()
    row["probability_of_improvement"] = stats.probability_of_improvement(advised, base)
    row["claims"] = {}
    few = len(row["seeds"]) < stats.MIN_SEEDS
    for claim in claims:
        row["claims"][claim.name] = _claim_verdict(
            claim, cuts[claim.metric], change, level, few, baseline, row, (base_return, advised_return)
        )
    first = row["claims"][claims[0].name]
    row["reduction_interval"], row["return_margin"], row["verdict"] = (
        first["reduction_interval"],
        first["return_margin"],
        first["verdict"],
    )


def _claim_verdict(claim, cut, change, level, few, baseline, row, returns) -> dict:
    """One strategy's verdict under one claim: both halves, their combination, and how often that
    would differ under :data:`~aac_jax.reports.stats.RESEEDS` other bootstrap seeds (``_reseeded``:
    those verdicts, kept in memory for the claim's own flip rate; None where none can differ)."""
    margin = -claim.return_margin * abs(baseline["episode_return"]["mean"])
    if few:
        halves = {"error": stats.TOO_FEW, "return": stats.TOO_FEW, "both": stats.TOO_FEW}
        return {"reduction_interval": cut.as_dict(), "return_margin": margin, "verdict": halves, "flip_rate": 0.0,
                "_reseeded": None}  # fmt: skip
    error_half, return_half = stats.verdict(cut, claim.threshold), stats.verdict(change, margin)
    both = stats.combine(error_half, return_half)
    base, advised = (np.asarray(r[claim.metric]["per_seed"]) for r in (baseline, row))
    errors = stats.reseed_verdicts(stats.reduction, base, advised, level=level, threshold=claim.threshold)
    ups = stats.reseed_verdicts(stats.mean_difference, *returns, level=level, threshold=margin)
    reseeded = None
    if errors is not None or ups is not None:
        reseeded = [
            stats.combine(e, r)
            for e, r in zip(errors or [error_half] * stats.RESEEDS, ups or [return_half] * stats.RESEEDS)
        ]
    return {
        "reduction_interval": cut.as_dict(),
        "return_margin": margin,
        "verdict": {"error": error_half, "return": return_half, "both": both},
        "flip_rate": stats.flip_rate(both, reseeded),
        "_reseeded": reseeded,
        "_samples": (base, advised, level),
    }


def table(spec, cells, arrays: dict, k: int = FINAL_EVALUATIONS, claims=None) -> list[dict]:
    """One row per env x algorithm x strategy: the mean of the last ``k`` evaluations per seed
    (and the last one alone), with intervals over seeds, reductions and verdicts under each of
    ``claims`` (default: the spec's, :func:`aac_jax.run.sweep.claims.declared`)."""
    claims = tuple(claims) if claims is not None else claims_lib.declared(spec)
    rows = []
    for program in sweep_lib.groups(spec):
        a, env = arrays[program.name], program.env
        for her in spec.her:
            group, baseline = [], None
            for train_gains in spec.train_advisers:
                index = [i for i, c in enumerate(cells) if c.her == her and same_adviser(c.train_adviser, train_gains)]
                for e, eval_gains in enumerate(spec.eval_advisers):
                    final = lambda m: np.mean(stats.last_k_mean(a["eval_" + m][index, :, e], k), axis=-1)  # noqa: E731
                    row = {
                        "env": env,
                        "algorithm": algorithm(program.algo, her),
                        "strategy": strategy_name(train_gains, eval_gains),
                        "train_adviser": list(train_gains),
                        "eval_adviser": list(eval_gains),
                        "seeds": [cells[i].seed for i in index],
                        "final_evaluations": int(min(k, a["eval_steady_state_error"].shape[1])),
                        "eval_episodes": int(a["eval_steady_state_error"].shape[-1]),
                        "steady_state_error": _stats(final("steady_state_error")),
                        "steady_state_error_snapshot": _stats(
                            np.mean(a["eval_steady_state_error"][index, -1, e], axis=-1)
                        ),
                        "final_error": _stats(final("final_error")),
                        "success_rate": _stats(final("success_rate")),
                        "episode_return": _stats(final("episode_return")),
                    }
                    if spec_of(train_gains).is_identity and spec_of(eval_gains).is_identity:
                        baseline = row
                    group.append(row)
            if baseline is not None:
                advised = [r for r in group if r is not baseline]
                for row in group:
                    for m in ("steady_state_error", "final_error", "steady_state_error_snapshot"):
                        row[m + "_reduction"] = 1.0 - row[m]["mean"] / max(baseline[m]["mean"], 1e-12)
                for row in advised:
                    row["seeds_halved"] = seeds_halved(row, baseline)
                    _judge(row, baseline, len(advised), claims)
            rows += group
    return rows


def _claim_of(row: dict, claim):
    """The row's record under ``claim`` (its name; None: the row's first)."""
    if claim is None:
        return {k: row[k] for k in ("reduction_interval", "return_margin", "verdict")}
    return row["claims"][claim]


def deciding(advised: list, verdict: str, claim=None) -> dict:
    """The strategy that decides ``verdict`` among the ``advised`` rows (:data:`DECIDING_RULE`)."""

    def ends(r):
        return _finite_or_lowest(_claim_of(r, claim)["reduction_interval"])

    if verdict == stats.TOO_FEW:
        return max(advised, key=ends)
    if verdict == stats.NOT_HELD:
        return max(advised, key=lambda r: _finite_or_lowest(_claim_of(r, claim)["reduction_interval"], "high"))
    pool = [r for r in advised if _claim_of(r, claim)["verdict"]["both"] == verdict] or advised
    return max(pool, key=ends)


def claims(rows: list[dict], claim=None) -> list[dict]:
    """Per env and algorithm, the verdict under ``claim`` (its name; None: the first the rows were
    judged under) and the strategy that decides it, with its intervals."""
    verdicts = []
    for env in dict.fromkeys(r["env"] for r in rows):
        for algorithm in dict.fromkeys(r["algorithm"] for r in rows if r["env"] == env):
            group = [r for r in rows if r["env"] == env and r["algorithm"] == algorithm]
            base = next((r for r in group if r["strategy"].startswith("no adviser")), None)
            advised = [r for r in group if r is not base and "verdict" in r]
            if base is None or not advised:
                continue
            boths = [_claim_of(r, claim)["verdict"]["both"] for r in advised]
            verdict = stats.TOO_FEW if stats.TOO_FEW in boths else stats.any_held(boths)
            best = deciding(advised, verdict, claim)
            judged = _claim_of(best, claim)
            verdicts.append(
                {
                    "env": env,
                    "algorithm": algorithm,
                    "verdict": verdict,
                    "held": verdict == stats.HELD,
                    "best": best["strategy"],
                    "reduction": best["steady_state_error_reduction"],
                    "reduction_interval": judged["reduction_interval"],
                    "strategy_verdict": judged["verdict"],
                    "return_change": best["episode_return"]["mean"] - base["episode_return"]["mean"],
                    "return_change_interval": best["return_change_interval"],
                    "strategies_judged": len(advised),
                    "seeds": len(best["seeds"]),
                    "flip_rate": _claim_flip_rate(verdict, [_claim_of(r, claim) for r in advised]),
                    **_pick_rate(verdict, advised, best, claim),
                }
            )
    return verdicts


def _pick_rate(verdict: str, advised: list, best: dict, claim=None) -> dict:
    """How often :data:`DECIDING_RULE` would quote another strategy than ``best`` under the
    :data:`~aac_jax.reports.stats.RESEEDS` other bootstrap seeds (each strategy's reduction interval and
    verdict, and so the claim's verdict, recomputed under each), and the one it quotes most often
    then: ``{"pick_rate", "pick_other"}``.  Zero where the deciding end of ``best``'s interval is
    further than :data:`~aac_jax.reports.stats.NOISE_WIDTHS` spreads from every other strategy's."""
    none = {"pick_rate": 0.0, "pick_other": ""}
    records = [_claim_of(r, claim) for r in advised]
    if verdict == stats.TOO_FEW or len(advised) < 2 or not stats.RESEEDS or any("_samples" not in x for x in records):
        return none
    end = "high" if verdict == stats.NOT_HELD else "low"
    others = [r for r in advised if r is not best]
    runner = max(others, key=lambda r: _finite_or_lowest(_claim_of(r, claim)["reduction_interval"], end))
    gap = _claim_of(best, claim)["reduction_interval"][end] - _claim_of(runner, claim)["reduction_interval"][end]
    if not np.isfinite(gap):
        return none
    probe = [
        [getattr(i, end) for i in stats.reseeded(stats.reduction, *_claim_of(r, claim)["_samples"][:2],
                                                 level=_claim_of(r, claim)["_samples"][2],
                                                 seeds=range(stats.SEED + 1, stats.SEED + 11))]
        for r in (best, runner)
    ]  # fmt: skip
    if abs(gap) > stats.NOISE_WIDTHS * max(float(np.std(probe[0])), float(np.std(probe[1])), 1e-12):
        return none
    seeds = range(stats.SEED + 1, stats.SEED + 1 + stats.RESEEDS)
    intervals = [
        stats.reseeded(stats.reduction, base, adv, level=level, seeds=seeds)
        for base, adv, level in (x["_samples"] for x in records)
    ]
    verdicts = [x["_reseeded"] or [x["verdict"]["both"]] * stats.RESEEDS for x in records]
    picks = []
    for k in range(stats.RESEEDS):
        alike = [
            {"strategy": r["strategy"], "claims": {"_": {"reduction_interval": intervals[i][k].as_dict(),
                                                         "verdict": {"both": verdicts[i][k]}}}}
            for i, r in enumerate(advised)
        ]  # fmt: skip
        picks.append(deciding(alike, stats.any_held([v[k] for v in verdicts]), "_")["strategy"])
    instead = [p for p in picks if p != best["strategy"]]
    if not instead:
        return none
    return {"pick_rate": len(instead) / stats.RESEEDS, "pick_other": max(set(instead), key=instead.count)}


def pick_text(v: dict, short: bool = False) -> str:
    """Beside a deciding strategy: how often other bootstrap seeds quote another, and which
    (``short``: the strategy's name without its advisers, as a compact table writes it)."""
    if not v.get("pick_rate"):
        return ""
    n = round(v["pick_rate"] * stats.RESEEDS)
    other = v["pick_other"].split(" [")[0] if short else v["pick_other"]
    minority = "; the strategy quoted is the minority pick" if v["pick_rate"] > 0.5 else ""
    return f" ({other} is quoted instead under {n} of {stats.RESEEDS} other bootstrap seeds{minority})"


def _claim_flip_rate(verdict: str, judged: list) -> float:
    """How often the claim's verdict would differ under the other bootstrap seeds (from its
    strategies' verdicts under each, where they were kept; each strategy's own otherwise)."""
    lists = [j.get("_reseeded") for j in judged]
    if all(v is None for v in lists):
        return 0.0
    per_seed = zip(*[v if v is not None else [j["verdict"]["both"]] * stats.RESEEDS for v, j in zip(lists, judged)])
    return stats.flip_rate(verdict, [stats.any_held(list(k)) for k in per_seed])


def verdict_text(verdict: str, flip_rate: float) -> str:
    """A verdict as printed: with its flip rate and "borderline" where other bootstrap seeds move it."""
    if flip_rate > 0:
        flips = round(flip_rate * stats.RESEEDS)
        return f"{verdict} ({stats.BORDERLINE}: another under {flips} of {stats.RESEEDS} other bootstrap seeds)"
    return verdict


def all_claims(rows: list[dict], spec) -> list[dict]:
    """:func:`claims` under every claim of the spec, each verdict naming its claim."""
    return [{"claim": c.name, **v} for c in claims_lib.declared(spec) for v in claims(rows, c.name)]


def _finite_or_lowest(interval: dict, end: str = "low") -> tuple:
    """Order intervals by one end (the lower by default) then point; a NaN one (diverged seeds) comes last."""
    return tuple(v if np.isfinite(v) else -np.inf for v in (interval[end], interval["point"]))
