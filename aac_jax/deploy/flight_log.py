"""The flight log: one CSV row per bridge tick, written as it flies (a crash keeps what was
flown), a JSON summary at the end, and a plot."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from typing import Optional

import numpy as np

from aac_jax.errors import BadInput
from aac_jax.files import save_figure, write_json
from aac_jax.run import outputs

from .frames import FLIP

COLUMNS = (
    ["t", "phase", "mode", "armed", "fresh", "hold", "clipped"]
    + [f"v_ned_{a}" for a in "xyz"]
    + [f"euler_ned_{a}" for a in ("roll", "pitch", "yaw")]
    + [f"gyro_frd_{a}" for a in "xyz"]
    + [f"accel_frd_{a}" for a in "xyz"]
    + [f"obs_{i}" for i in range(12)]
    + [f"achieved_{a}" for a in "xyz"]
    + [f"goal_{a}" for a in "xyz"]
    + [f"synthetic_{a}" for a in "xyz"]
    + [f"integral_{a}" for a in "xyz"]
    + [f"action_{i}" for i in range(4)]
    + [f"q_{a}" for a in "wxyz"]
    + ["thrust"]
    + [f"v_sp_ned_{a}" for a in "xyz"]
)
NAN3, NAN4 = [math.nan] * 3, [math.nan] * 4


def check_folder(out_dir: str) -> str:
    """The flight log folder, checked before anything flies: not a file, empty if it exists, and
    creatable (its nearest existing folder writable)."""
    from aac_jax.files import check_out_text, check_writable

    check_out_text(out_dir, "--out")
    out_dir = os.path.abspath(os.path.expanduser(out_dir))
    if os.path.lexists(out_dir) and not os.path.isdir(out_dir):
        raise BadInput(f"flight log folder {out_dir!r} exists and is a file; pass another --out")
    if os.path.isdir(out_dir) and os.listdir(out_dir):
        raise BadInput(f"flight log folder {out_dir!r} is not empty; pass another --out")
    existing = out_dir
    while not os.path.isdir(existing):
        if os.path.lexists(existing):
            raise BadInput(f"flight log folder {out_dir!r}: {existing!r} is a file, not a folder; pass another --out")
        existing = os.path.dirname(existing)
    check_writable(existing, f"flight log folder {out_dir!r}")
    return out_dir


class FlightLog:
    """Rows go to ``<out>/flight.csv`` as they come; ``close`` writes flight.json and flight.png."""

    def __init__(self, out_dir: str):
        out_dir = check_folder(out_dir)
        try:
            os.makedirs(out_dir, exist_ok=True)
            outputs.mark(out_dir)
        except OSError as err:
            raise BadInput(f"cannot write flight log folder {out_dir!r} ({err.strerror or err})") from None
        self.out_dir = out_dir
        self._file = open(os.path.join(out_dir, "flight.csv"), "w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)
        self.rows = []

    def write(self, **row) -> None:
        values = []
        for name in COLUMNS:
            values.append(row.get(name, math.nan))
        self._csv.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in values])
        self._file.flush()
        self.rows.append(values)

    def close(self, summary: dict) -> None:
        self._file.close()
        write_json(os.path.join(self.out_dir, "flight.json"), strict_json(summary), allow_nan=False)
        if self.rows:
            plot(self.out_dir, self.rows, summary)


def strict_json(value):
    """``value`` with every non-finite float (NaN, inf) as None, so it dumps as strict JSON (``null``)."""
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def column(rows, name) -> np.ndarray:
    i = COLUMNS.index(name)
    return np.array([r[i] for r in rows], dtype=float if name not in ("phase", "mode") else object)


def plot(out_dir: str, rows, summary: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = column(rows, "t")
    phase = column(rows, "phase")
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i, axis in enumerate("xyz"):
        axes[0].plot(t, column(rows, f"v_ned_{axis}"), color=colours[i], label=f"v {'NED'[i]}")
        axes[0].plot(t, FLIP[i] * column(rows, f"goal_{axis}"), color=colours[i], ls="--", lw=1)  # sim -> NED
    axes[0].set_ylabel("velocity NED (m/s)\n(dashed: goal)")
    axes[0].legend(loc="upper right", fontsize=8)
    error = np.linalg.norm(np.stack([column(rows, f"achieved_{a}") - column(rows, f"goal_{a}") for a in "xyz"]), axis=0)
    axes[1].plot(t, error, color="k")
    axes[1].set_ylabel("|v - goal| (m/s)")
    axes[1].set_yscale("log")
    for i in range(4):
        axes[2].plot(t, column(rows, f"action_{i}"), label=("vz", "pitch", "roll", "yaw")[i])
    axes[2].plot(t, column(rows, "thrust"), color="k", lw=1, label="thrust")
    axes[2].set_ylabel("action / thrust")
    axes[2].set_xlabel("time since the bridge started (s)")
    axes[2].legend(loc="upper right", fontsize=8, ncol=5)
    for ax in axes:
        flight = t[phase == "flight"]
        if flight.size:
            ax.axvspan(flight[0], flight[-1], color="0.92", zorder=0)
    sse = summary.get("steady_state_error")
    fig.suptitle(
        f"{summary.get('mode', '')} flight, adviser {summary.get('adviser')}; steady-state |v - g| {sse:.3g} m/s"
        if isinstance(sse, float)
        else "flight"
    )
    save_figure(fig, os.path.join(out_dir, "flight.png"))


def percentiles(seconds: list) -> Optional[dict]:
    """p50, p99 and max of the policy's step times (None when it never acted)."""
    if not seconds:
        return None
    x = np.asarray(seconds)
    return {
        "p50": float(np.percentile(x, 50)),
        "p99": float(np.percentile(x, 99)),
        "max": float(x.max()),
        "steps": len(x),
    }


def vector_fields(prefix, names, values) -> dict:
    """``values`` as log columns ``prefix + name``, one per name."""
    return {f"{prefix}{n}": float(v) for n, v in zip(names, np.asarray(values).ravel())}


def target_row(target) -> dict:
    """An attitude setpoint (``policy.AttitudeTarget``) as log columns."""
    return {**vector_fields("q_", "wxyz", target.q), "thrust": float(target.thrust)}


def flight_summary(bridge, exit_code: int, message: str = "") -> dict:
    """What ``flight.json`` holds of a flight of ``bridge`` (:class:`aac_jax.deploy.bridge.Bridge`)
    that ended with ``exit_code``: its goal, adviser and policy, the steady-state error over its
    last ``steady_window`` s, the counts, latencies, messages and events."""
    from .policy import steady_state_error

    rows = [r for r in bridge.log.rows if r[1] == "flight"]
    t = column(rows, "t") if rows else np.zeros(0)
    v = np.stack([column(rows, f"achieved_{a}") for a in "xyz"], axis=-1) if rows else np.zeros((0, 3))
    flight_s = float(t[-1] - t[0]) if rows else 0.0
    sse = steady_state_error(t, v, bridge.goal_sim, bridge.options.steady_window) if rows else math.nan
    return {
        "exit_code": exit_code,
        "message": message,
        "mode": bridge.options.mode,
        "goal_ned": list(map(float, bridge.options.goal_ned)),
        "goal_sim": bridge.goal_sim.tolist(),
        "adviser": None if bridge.policy is None or bridge.policy.spec is None else list(bridge.policy.spec),
        "policy": None if bridge.policy is None else bridge.policy.label,
        "flight_seconds": round(flight_s, 3),
        "steady_state_window_s": bridge.options.steady_window,
        "steady_state_error": sse,
        "final_velocity_sim": v[-1].tolist() if len(v) else None,
        "counts": {**bridge.counts, "late_hover": bridge.link.late_held},
        "policy_latency_s": percentiles(bridge.latency),
        "messages": bridge.counters.as_dict(),
        "acks": bridge.acks,
        "vehicle_texts": bridge.texts,
        "events": bridge.events,
        "options": dataclasses.asdict(bridge.options),
    }
