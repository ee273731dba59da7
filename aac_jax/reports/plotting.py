"""Figures people would rather look at than read."""

from __future__ import annotations

import warnings

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aac_jax.advising.specs import label_of, spec_of  # noqa: E402
from aac_jax.files import save_figure


def _band(ax, x, per_seed, label, log=False):
    with warnings.catch_warnings():  # a step where every seed diverged is drawn as a gap: no warning for it
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(per_seed, axis=0)
        std = np.nanstd(per_seed, axis=0)
    (line,) = ax.plot(x, mean, label=label)
    low = mean - std
    if log:
        low = np.maximum(low, mean * 0.1)
    ax.fill_between(x, low, mean + std, color=line.get_color(), alpha=0.2)


def training_curves(path: str, arrays: dict, steps, eval_gains, title: str = "") -> str:
    """Steady-state error (log) and return against training steps, mean +- std over seeds."""
    fig, (ax_err, ax_ret) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.asarray(steps) / 1000.0
    for a, gains in enumerate(eval_gains):
        label = spec_of(gains).label
        sse = np.mean(arrays["eval_steady_state_error"][:, :, a], axis=-1)
        _band(ax_err, x, sse, label, log=True)
        ret = np.mean(arrays["eval_episode_return"][:, :, a], axis=-1)
        _band(ax_ret, x, ret, "eval " + label)
    if np.any(np.isfinite(arrays["train_return"])):
        _band(ax_ret, x, arrays["train_return"], "training episodes")
    sse_all = np.asarray(arrays["eval_steady_state_error"])
    if np.any(np.isfinite(sse_all) & (sse_all > 0)):  # a diverged run (all NaN) still gets its figure
        ax_err.set_yscale("log")
    ax_err.set_xlabel("training steps (thousands)")
    ax_err.set_ylabel("steady-state error (mean of last N steps)")
    ax_err.set_title("Evaluation steady-state error")
    ax_ret.set_xlabel("training steps (thousands)")
    ax_ret.set_ylabel("episode return")
    ax_ret.set_title("Return")
    for ax in (ax_err, ax_ret):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def _distance_traces(ax, traces: dict) -> None:
    positive = True
    for adviser, distance in traces.items():
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a step no episode reached: all NaN
            mean, spread = np.nanmean(distance, axis=0), np.nanstd(distance, axis=0)
        steps = np.arange(1, distance.shape[1] + 1)
        (line,) = ax.plot(steps, mean, label=label_of(adviser), linewidth=1.2)
        ax.fill_between(steps, np.maximum(mean - spread, mean * 0.1), mean + spread, color=line.get_color(), alpha=0.15)
        positive &= bool(np.nanmin(mean) > 0) if np.isfinite(mean).any() else False
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("distance to the real goal (mean over episodes, ±1 sd)")
    ax.set_title("distance traces", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def adviser_errors(path: str, panels: list, title: str = "", traces: dict | None = None) -> str:
    """One horizontal bar chart per panel ``(name, summaries, highlight)``: each adviser's mean
    steady-state error with its 95 % interval (``aac_jax.outside.summaries.Summary`` rows), the highlighted
    adviser in another colour; with ``traces`` ({adviser: (episodes, steps) distances, NaN past an
    episode's end}), a last panel of each adviser's mean distance against the step, shaded over
    its spread (one standard deviation over episodes)."""
    count = len(panels) + (1 if traces else 0)
    height = max(0.45 * max(len(p[1]) for p in panels) + 1.6, 4.0 if traces else 0.0)
    fig, axes = plt.subplots(1, count, figsize=(5.5 * count, height))
    axes = np.atleast_1d(axes)
    if traces:
        _distance_traces(axes[-1], traces)
    for ax, (name, summaries, highlight) in zip(axes, panels):
        y = np.arange(len(summaries))
        point = np.array([s.steady_state_error["point"] for s in summaries])
        low = np.array([s.steady_state_error["low"] for s in summaries])
        high = np.array([s.steady_state_error["high"] for s in summaries])
        colours = ["tab:orange" if s.adviser == highlight else "tab:blue" for s in summaries]
        ax.barh(y, point, xerr=[point - low, high - point], color=colours, capsize=3)
        ax.set_yticks(y, [label_of(s.adviser) for s in summaries], fontsize=8)
        ax.invert_yaxis()
        if np.all(low > 0) and high.max() / max(low.min(), 1e-300) > 30:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # decades only: no crowded labels
        ax.set_xlabel("steady-state error (mean over episodes, 95 % CI)")
        ax.set_title(name, fontsize=10)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)
