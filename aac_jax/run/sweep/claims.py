"""The questions a sweep's report answers: each sweep spec declares its own claims.

A claim is read from the spec's ``[[claims]]`` tables (or from the file its ``claims_file`` names,
relative to the spec, so several specs can share one list)::

    [[claims]]
    name = "reduces"
    question = "Does some adviser strategy reduce the steady-state error against no adviser, at no lower return?"
    threshold = 0.0             # the reduction of the metric that the interval must lie above
    return_margin = 0.05        # a lower return counts only beyond this fraction of no adviser's
    metric = "steady_state_error"
    source = "where the question and its threshold come from"
    fixed = "2026-12-16T14:38:27Z 7e99f3e"   # optional: when (and in which commit) it was fixed

The report states each claim's question, threshold and source, and the verdict per env and
algorithm (:mod:`aac_jax.run.sweep.report` has the rule).  A spec that declares none gets
:data:`DEFAULT`, a question of this tool's own that names no paper.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib

from aac_jax.errors import BadInput

METRICS = ("steady_state_error", "final_error")
"""The metrics a claim may be about: errors, where lower is better."""
RETURN_MARGIN = 0.05


@dataclasses.dataclass(frozen=True)
class Claim:
    """One question a sweep's report answers, with its threshold and where that comes from."""

    name: str
    """A short key (an identifier): the verdict's name in results.json."""
    question: str
    """The question, as the report prints it."""
    source: str
    """Where the question and its threshold come from (a paper's section, this project's rule, ...)."""
    threshold: float = 0.0
    """The reduction of ``metric`` against no adviser (1 - advised / none) that a strategy's whole
    interval must lie above to hold; 0: any reduction."""
    return_margin: float = RETURN_MARGIN
    """The return half: no lower return than no adviser's by more than this fraction of its magnitude."""
    metric: str = "steady_state_error"
    """The error the reduction is of: steady_state_error (sound) or final_error (the authors')."""
    fixed: str = ""
    """When the claim and its rule were fixed, as an ISO time and optionally a commit
    ("2026-12-16T14:38:27Z 7e99f3e"); empty: not recorded, and the report says nothing of it."""

    @property
    def fixed_at(self) -> str:
        return self.fixed.split()[0] if self.fixed else ""


DEFAULT = Claim(
    name="reduces",
    question="Does some adviser strategy reduce the steady-state error (sound) against no adviser, at no lower return?",
    source="aac-jax's default question, asked where a sweep's spec declares no [[claims]]",
)


def check(claim: Claim, where: str) -> Claim:
    """The claim, or BadInput naming the bad field."""

    def need(cond, msg):
        if not cond:
            raise BadInput(f"{where}: claim {claim.name!r}: {msg}")

    need(isinstance(claim.name, str) and claim.name.isidentifier(), f"name must be an identifier, got {claim.name!r}")
    need(isinstance(claim.question, str) and claim.question.strip(), "question must be non-empty text")
    need(isinstance(claim.source, str) and claim.source.strip(), "source must say where the claim comes from")
    for name, low, high in (("threshold", -math.inf, 1.0), ("return_margin", 0.0, math.inf)):
        value = getattr(claim, name)
        need(
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
            f"{name} must be a finite number, got {value!r}",
        )
        need(low <= value < high, f"{name} must be in [{low}, {high}), got {value!r}")
    need(claim.metric in METRICS, f"metric must be one of {', '.join(METRICS)}, got {claim.metric!r}")
    need(isinstance(claim.fixed, str), f"fixed must be text (an ISO time, then a commit), got {claim.fixed!r}")
    return dataclasses.replace(claim, threshold=float(claim.threshold), return_margin=float(claim.return_margin))


def of(records, where: str) -> tuple[Claim, ...]:
    """Claims from the tables of a spec (dicts, or the pairs a saved spec holds)."""
    known = {f.name for f in dataclasses.fields(Claim)}
    out = []
    for record in records:
        fields = dict(record)
        unknown = sorted(set(fields) - known)
        if unknown:
            raise BadInput(f"{where}: a claim has unknown keys {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        missing = [k for k in ("name", "question", "source") if k not in fields]
        if missing:
            raise BadInput(f"{where}: a claim lacks {', '.join(missing)}")
        out.append(check(Claim(**fields), where))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise BadInput(f"{where}: claim names must be distinct, got {names}")
    return tuple(out)


def from_file(path: str, spec_path: str) -> tuple[Claim, ...]:
    """The ``[[claims]]`` of the TOML file ``path`` (relative to the spec file ``spec_path``)."""
    full = path if os.path.isabs(path) else os.path.join(os.path.dirname(os.path.abspath(spec_path)), path)
    try:
        with open(full, "rb") as f:
            raw = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise BadInput(f"{spec_path}: claims_file {path!r} cannot be read ({type(err).__name__}: {err})") from None
    if set(raw) != {"claims"}:
        raise BadInput(f"{full}: a claims file holds [[claims]] tables and nothing else")
    return of(raw["claims"], full)


def declared(spec) -> tuple[Claim, ...]:
    """The claims a spec asks, or :data:`DEFAULT` when it declares none."""
    return tuple(spec.claims) or (DEFAULT,)
