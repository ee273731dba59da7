"""Turning stacked ChunkMetrics into files people read: JSON, CSV, TensorBoard, tables."""

from __future__ import annotations

import csv
import json
import math
import os
from typing import Sequence

import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.core import evaluate as eval_lib
from aac_jax.errors import BadInput

RUN_FIELDS = ("train_return", "train_episodes", "train_success_rate", "value_scale")
"""The training metrics of every run, whatever its agent; the agent's own follow, by its names."""
OPTIONAL_FIELDS = ("train_return", "train_success_rate")
"""Training metrics that are NaN by design in a chunk where no training episode ended; every
other metric, the agent's and the evaluation's, is finite in every healthy chunk."""


def train_fields(arrays: dict) -> tuple[str, ...]:
    """The training metrics of ``arrays`` (as :func:`to_numpy` gives them), in order: the run's,
    then the agent's own."""
    return tuple(k for k in arrays if not k.startswith("eval_"))


def divergence_fields(arrays: dict) -> tuple[str, ...]:
    """The training metrics that must stay finite: all but :data:`OPTIONAL_FIELDS`."""
    return tuple(k for k in train_fields(arrays) if k not in OPTIONAL_FIELDS)


def _exploding(values: dict, value_scale, bounds) -> dict:
    """``{name: mask}``: where a metric the agent bounds (``bounds(value_scale) -> {name: bound}``)
    is finite but beyond its bound, in magnitude."""
    if bounds is None:
        return {}
    limits = bounds(np.asarray(value_scale, np.float64))
    out = {}
    for name, limit in limits.items():
        if name in values:
            v = np.asarray(values[name], np.float64)
            out[name] = np.isfinite(v) & (np.abs(v) > np.broadcast_to(limit, v.shape))
    return out


DIVERGED_EXIT = 3
"""``aac-jax train``'s exit status when it finished and wrote its outputs, but a run diverged."""


def nonfinite_fields(chunk, bounds=None) -> list[list[str]]:
    """Per run, the metrics of one chunk's ChunkMetrics (as NumPy, runs first) that are not finite,
    or (with the agent's ``bounds``) finite but exploding, named "NAME beyond its bound"."""
    checks = {k: np.asarray(v) for k, v in chunk.agent.items()}
    checks.update({"eval " + k: np.asarray(getattr(chunk.eval, k)) for k in eval_lib.METRICS})
    runs = next(iter(checks.values())).shape[0]
    bad = [[] for _ in range(runs)]
    for name, values in checks.items():
        for r in np.flatnonzero(~np.isfinite(values.reshape(runs, -1)).all(axis=1)):
            bad[r].append(name)
    agent = {k: np.asarray(v) for k, v in chunk.agent.items()}
    for name, mask in _exploding(agent, chunk.value_scale, bounds).items():
        for r in np.flatnonzero(mask.reshape(runs, -1).any(axis=1)):
            bad[r].append(f"{name} beyond its bound")
    return bad


def diverged_runs(arrays: dict, labels: Sequence, steps: Sequence[int], bounds=None) -> list[dict]:
    """Every run whose metrics became non-finite, or (with the agent's ``bounds``, see
    :func:`nonfinite_fields`) exploded: its label, the first step at which they did, and which."""
    out = []
    names = list(divergence_fields(arrays)) + ["eval_" + k for k in eval_lib.METRICS]
    scale = arrays.get("value_scale")
    exploding = _exploding(arrays, scale, bounds) if scale is not None else {}
    for r, label in enumerate(labels):
        first, fields = None, []
        for name in names:
            values = np.asarray(arrays[name][r]).reshape(len(steps), -1)
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size:
                fields.append(name)
                first = int(bad[0]) if first is None else min(first, int(bad[0]))
        for name, mask in exploding.items():
            bad = np.flatnonzero(np.asarray(mask[r]).reshape(len(steps), -1).any(axis=1))
            if bad.size:
                fields.append(f"{name} beyond its bound")
                first = int(bad[0]) if first is None else min(first, int(bad[0]))
        if fields:
            out.append({"run": label, "step": int(steps[first]), "fields": fields})
    return out


def diverged_text(diverged: list[dict]) -> str:
    """One line per diverged run, for summaries and warnings."""
    return "\n".join(
        f"diverged: run {d['run']} ({', '.join(reason(f) for f in d['fields'])} from step {d['step']:,})"
        for d in diverged
    )


def reason(field: str) -> str:
    return field if field.endswith("beyond its bound") else f"non-finite {field}"


def to_numpy(metrics) -> dict:
    """Stacked metrics of shape (seeds, chunks, ...) as a dict of NumPy arrays."""
    out = {name: np.asarray(getattr(metrics, name)) for name in RUN_FIELDS}
    for name, values in metrics.agent.items():
        if name in out or name.startswith("eval_"):
            raise BadInput(f"an agent metric may not be named {name!r} (a name of the trainer's own)")
        out[name] = np.asarray(values)
    for name in eval_lib.METRICS:
        out["eval_" + name] = np.asarray(getattr(metrics.eval, name))  # (seeds, chunks, advisers, episodes)
    return out


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_metrics(
    directory: str,
    arrays: dict,
    seeds: Sequence[int],
    steps: Sequence[int],
    eval_gains: Sequence[Sequence[float]],
    bounds=None,
) -> None:
    """metrics.json, train_metrics.csv and eval_metrics.csv (one row per seed x chunk [x adviser])."""
    n_seeds, n_chunks = arrays["train_return"].shape[:2]
    fields = train_fields(arrays)
    payload = {
        "seeds": list(seeds),
        "steps": list(map(int, steps)),
        "diverged": diverged_runs(arrays, list(seeds), steps, bounds),
        "eval_advisers": [list(spec_of(g)) for g in eval_gains],
        "train": {k: np.where(np.isfinite(arrays[k]), arrays[k], np.nan).tolist() for k in fields},
        "eval": {k: np.mean(arrays["eval_" + k], axis=-1).tolist() for k in eval_lib.METRICS},
        "eval_per_episode": {k: arrays["eval_" + k].tolist() for k in eval_lib.METRICS},
    }
    text = json.dumps(payload, allow_nan=True).replace("NaN", "null")
    with open(os.path.join(directory, "metrics.json"), "w") as f:
        f.write(text)
    with open(os.path.join(directory, "train_metrics.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("seed", "chunk", "step") + fields)
        for s in range(n_seeds):
            for c in range(n_chunks):
                w.writerow([seeds[s], c, steps[c]] + [_clean(float(arrays[k][s, c])) for k in fields])
    with open(os.path.join(directory, "eval_metrics.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("seed", "chunk", "step", "adviser", "kp", "ki", "kd", "T") + eval_lib.METRICS)
        for s in range(n_seeds):
            for c in range(n_chunks):
                for a, gains in enumerate(eval_gains):
                    row = [seeds[s], c, steps[c], spec_of(gains).label] + [float(g) for g in spec_of(gains).pid]
                    row += [float(np.mean(arrays["eval_" + k][s, c, a])) for k in eval_lib.METRICS]
                    w.writerow(row)


def read_arrays(directory: str) -> tuple[dict, list]:
    """The arrays (as :func:`to_numpy` gives them) and steps of a ``metrics.json`` that
    :func:`write_metrics` wrote (NaN where it wrote null)."""
    from aac_jax.files import field, read_json

    path = os.path.join(directory, "metrics.json")
    saved = read_json(path, "metrics file")
    as_array = lambda v: np.array(v, dtype=np.float64)  # noqa: E731  (None -> NaN)
    arrays = {k: as_array(v) for k, v in field(saved, "train", path, "metrics file").items()}
    for k, v in field(saved, "eval_per_episode", path, "metrics file").items():
        arrays["eval_" + k] = as_array(v)
    return arrays, list(field(saved, "steps", path, "metrics file"))


def write_tensorboard(directory: str, arrays: dict, steps: Sequence[int], eval_gains) -> None:
    """Scalars averaged over seeds, one series per metric and evaluation adviser."""
    from aac_jax.reports.tfevents import ScalarWriter

    with ScalarWriter(os.path.join(directory, "tensorboard")) as writer:
        for c, step in enumerate(steps):
            for k in train_fields(arrays):
                value = np.nanmean(arrays[k][:, c]) if np.any(np.isfinite(arrays[k][:, c])) else float("nan")
                writer.add_scalar(f"train/{k}", float(value), int(step))
            for a, gains in enumerate(eval_gains):
                label = spec_of(gains).label.replace(" ", "")
                for k in eval_lib.METRICS:
                    writer.add_scalar(f"eval/{label}/{k}", float(np.mean(arrays["eval_" + k][:, c, a])), int(step))


def final_summary(arrays: dict, eval_gains) -> list[dict]:
    """Per evaluation adviser, mean and std over seeds of the last evaluation."""
    rows = []
    for a, gains in enumerate(eval_gains):
        row = {"adviser": spec_of(gains).label, "gains": list(spec_of(gains))}
        for k in eval_lib.METRICS:
            per_seed = np.mean(arrays["eval_" + k][:, -1, a], axis=-1)
            row[k] = {"mean": float(np.mean(per_seed)), "std": float(np.std(per_seed)), "per_seed": per_seed.tolist()}
        rows.append(row)
    return rows


def format_table(rows: list[dict]) -> str:
    """The final table: steady-state error per evaluation adviser, mean +- std over seeds."""
    head = ("evaluation adviser", "steady-state err (sound)", "final err (authors)", "success", "return")
    lines = [head]
    for r in rows:
        f = lambda k, p=4: f"{r[k]['mean']:.{p}f} ± {r[k]['std']:.{p}f}"  # noqa: E731
        lines.append(
            (r["adviser"], f("steady_state_error"), f("final_error"), f("success_rate", 2), f("episode_return", 1))
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
    fmt = lambda line: "  ".join(cell.ljust(w) for cell, w in zip(line, widths))  # noqa: E731
    rule = "  ".join("-" * w for w in widths)
    return "\n".join([fmt(lines[0]), rule] + [fmt(line) for line in lines[1:]])
