"""What ``aac-jax stability`` and ``aac-jax tune`` show: the error-model table, the verdict of
each adviser, the ranking of a gain search, its agreement with simulation, and its heatmap.

The runs they are computed on are loaded by :mod:`aac_jax.run.saved`.
"""

from __future__ import annotations

import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.design import stability as st
from aac_jax.files import save_figure


def format_model(model: st.ErrorModel, dims, min_r2: float) -> str:
    head = ("dim", "a0", "a1", "B_ii", "mean d", "R^2", "residual rms", "fit")
    rows = [head]
    for i in range(len(model.a0)):
        fit = "ok" if model.r2[i] >= min_r2 else f"poor (R^2 < {min_r2:g})"
        used = "" if i in dims else " (not judged)"
        rows.append(
            (
                str(i),
                f"{model.a0[i]:.4g}",
                f"{model.a1[i]:.4g}",
                f"{model.B[i, i]:.4g}",
                f"{model.disturbance[:, i].mean():.4g}",
                f"{model.r2[i]:.3f}",
                f"{model.residual_rms[i]:.4g}",
                fit + used,
            )
        )
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    table = "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)) for r in rows)
    rho, ok = st.command_tracking(model.tracking_gain())
    return (
        table + f"\n\ncommand tracking (appendix): rho(I - B_dc) = {rho:.3f} "
        f"({'< 1: advising reduces the error' if ok else '>= 1: advising need not reduce the error'})\n"
        f"fitted on {model.samples} samples per dimension, dt = {model.dt:g} s"
    )


def verdict_lines(model: st.ErrorModel, gains: list, dims, min_r2: float) -> list[str]:
    lines = []
    for g in gains:
        kp, ki, kd, _ = spec_of(g).pid
        overall, per_dim = st.model_verdict(model, kp, ki, kd, min_r2, dims)
        coupled, growth = st.coupled_verdict(model, kp, ki, kd, min_r2, dims)
        detail = "; ".join(
            f"dim {i}: {per_dim.verdict[i]}" + (f" ({per_dim.violated[i]})" if per_dim.violated[i] else "")
            for i in dims
        )
        poles = ", ".join(f"{p:.3g}" for p in per_dim.poles[dims[0]])
        lines.append(
            f"{spec_of(g).label}: {overall} [{detail}]; poles of dim {dims[0]}: {poles}; "
            f"coupled through the full B: {coupled} (growth rate {growth:.3g}/s)"
        )
    return lines


def heatmap(
    path: str, result: st.SearchResult, size: int, kp, ki, kd, model: st.ErrorModel, dims, min_r2: float
) -> str:
    """Steady-state error over (Kp, Ki) at the best Kd, with the predicted stability boundary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    kp, ki, kd = (np.asarray(v, np.float64) for v in (kp, ki, kd))
    best = result.best()
    k = int(np.argmin(np.abs(kd - result.kd[best])))  # the grid's Kd nearest the best gains' (the paper's too)
    sse = result.metrics["steady_state_error"][:size].reshape(len(kp), len(ki), len(kd))[:, :, k]
    fig, ax = plt.subplots(figsize=(7, 5.2))
    finite = sse[np.isfinite(sse) & (sse > 0)]
    floor = max(float(finite.min()) if finite.size else 1e-6, 1e-6)
    norm = LogNorm(vmin=floor, vmax=max(float(finite.max()) if finite.size else 1.0, floor * 10))
    extent = (kp[0] - 0.5 * _step(kp), kp[-1] + 0.5 * _step(kp), ki[0] - 0.5 * _step(ki), ki[-1] + 0.5 * _step(ki))
    image = ax.imshow(
        np.clip(sse, floor, None).T, origin="lower", aspect="auto", extent=extent, norm=norm, cmap="viridis"
    )
    fig.colorbar(image, ax=ax, label="steady-state error (evaluation episodes, mean)")
    fine_kp = np.linspace(extent[0], extent[1], 200)
    fine_ki = np.linspace(extent[2], extent[3], 200)
    KP, KI = np.meshgrid(fine_kp, fine_ki, indexing="ij")
    _, per_dim = st.model_verdict(model, KP, KI, np.full(KP.shape, kd[k]), min_r2, dims)
    margin = np.min(per_dim.margins[..., dims, :], axis=(-1, -2))
    if np.nanmin(margin) < 0 < np.nanmax(margin):
        ax.contour(KP, KI, margin, levels=[0.0], colors="red", linewidths=2)
        ax.plot([], [], color="red", label="predicted stability boundary (Routh-Hurwitz)")
    else:
        verdict = "stable" if np.nanmin(margin) > 0 else "unstable"
        ax.plot([], [], color="none", label=f"predicted {verdict} over the whole plane")
    ax.plot(
        result.kp[best],
        result.ki[best],
        marker="*",
        color="white",
        markersize=16,
        markeredgecolor="black",
        linestyle="none",
        label=f"best stable: {spec_of((result.kp[best], result.ki[best], result.kd[best])).label}",
    )
    ax.set_xlabel("Kp")
    ax.set_ylabel("Ki")
    fit = "" if np.all(model.r2[dims] >= min_r2) else " (poor fit: boundary not trusted)"
    ax.set_title(f"steady-state error at Kd = {kd[k]:g}, T = {result.T:g}{fit}")
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, path, signed=True)


def _step(values: np.ndarray) -> float:
    return float(values[1] - values[0]) if values.size > 1 else 1.0


def agreement(result: st.SearchResult, size: int) -> str:
    """How the grid's predictions fared in simulation."""
    verdict, unsettled = result.verdict[:size], result.metrics["unsettled"][:size]
    parts = []
    for name, mask in (
        ("predicted stable", verdict == st.STABLE),
        ("predicted unstable or marginal", np.isin(verdict, (st.UNSTABLE, st.MARGINAL))),
    ):
        n = int(mask.sum())
        if n:
            settled = float(np.mean(unsettled[mask] == 0.0))
            parts.append(f"{name}: {n} gain sets, {settled:.0%} of them settled in every episode")
    if np.any(verdict == st.UNKNOWN):
        parts.append(f"no verdict: {int(np.sum(verdict == st.UNKNOWN))} gain sets (poor fit)")
    return "prediction against simulation: " + "; ".join(parts)


def format_search(
    result: st.SearchResult, size: int, top: int, validation: st.SearchResult = None, baseline: str = ""
) -> str:
    """The ranking on ``result`` (best stable first, the paper's gains last, named ``baseline``:
    default the paper's evaluation gains), with the same gain sets' figures on ``validation``
    beside it when given."""
    sse = result.metrics["steady_state_error"]
    order = [i for i in np.argsort(np.where(np.isfinite(sse), sse, np.inf)[:size]) if result.verdict[i] == st.STABLE]
    if not order:
        order = list(np.argsort(np.where(np.isfinite(sse), sse, np.inf)[:size]))
    head = ("Kp", "Ki", "Kd", "steady-state err", "ITAE", "overshoot", "unsettled")
    if validation is not None:
        head += ("validation: steady-state err", "ITAE", "overshoot", "unsettled")
    head += ("prediction",)

    def figures(m, i):
        return (
            f"{m['steady_state_error'][i]:.4g}",
            f"{m['itae'][i]:.4g}",
            f"{m['overshoot'][i]:.3f}",
            f"{m['unsettled'][i]:.2f}",
        )

    def row(i, tag=""):
        cells = (f"{result.kp[i]:.4g}", f"{result.ki[i]:.4g}", f"{result.kd[i]:.4g}") + figures(result.metrics, i)
        if validation is not None:
            cells += figures(validation.metrics, i)
        return cells + (result.verdict[i] + tag,)

    rows = (
        [head]
        + [row(i) for i in order[:top]]
        + [row(len(sse) - 1, f" ({baseline or 'the paper' + chr(39) + 's evaluation gains'})")]
    )
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)) for r in rows)
