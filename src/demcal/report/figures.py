"""The campaign report's figures (matplotlib, Agg backend), each returned as PNG bytes.

Figure numbers follow the paper: Fig. 9 single-factor responses, Fig. 10 Pareto chart of the
screening effects, Fig. 11 response surfaces of the force and of the relative error
E = |F1 − F2|/F1, Figs. 13/15/17 measured and simulated force curves. Functions take plain data
(lists, arrays, a fitted :class:`demcal.doe.models.FitResult`) so they can be used outside a
campaign too.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

DPI = 110


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _grid(n: int) -> tuple[int, int]:
    cols = min(3, n)
    return math.ceil(n / cols), cols


def single_factor_figure(
    levels: Mapping[str, Sequence[float]],
    responses: Mapping[str, Sequence[float | None]],
    target: float,
    labels: Mapping[str, str] | None = None,
) -> bytes:
    """Fig. 9: the response (N) against each factor's levels, the target as a dashed line."""
    names = list(levels)
    r, c = _grid(len(names))
    fig, axes = plt.subplots(r, c, figsize=(4.0 * c, 3.0 * r), squeeze=False)
    for ax, f in zip(axes.flat, names):
        x = np.asarray(levels[f], float)
        y = np.array([np.nan if v is None else v for v in responses[f]], float)
        ax.plot(x, y, "o-", color="C0")
        ax.axhline(target, ls="--", color="C3", lw=1, label=f"measured {target:g} N")
        if x.min() > 0 and x.max() / x.min() > 20:
            ax.set_xscale("log")
        ax.set_xlabel((labels or {}).get(f, f))
        ax.set_ylabel("max. shear force (N)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Single-factor tests (cf. paper Fig. 9)")
    fig.tight_layout()
    return _png(fig)


def pareto_figure(t_values: Mapping[str, float | None], df_res: int, alpha: float) -> bytes:
    """Fig. 10: Pareto chart of |t| of the screening effects with the t limit
    t_{1−α/2, df} and the Bonferroni limit t_{1−α/(2m), df} (m effects)."""
    items = [(k, abs(v)) for k, v in t_values.items() if v is not None and math.isfinite(v)]
    items.sort(key=lambda kv: -kv[1])
    fig, ax = plt.subplots(figsize=(7.0, 0.5 * max(3, len(items)) + 1.2))
    names = [k for k, _ in items]
    vals = [v for _, v in items]
    ax.barh(range(len(vals)), vals, color="C0")
    ax.set_yticks(range(len(vals)), names)
    ax.invert_yaxis()
    if df_res > 0 and items:
        m = len(items)
        t_lim = float(stats.t.ppf(1 - alpha / 2, df_res))
        b_lim = float(stats.t.ppf(1 - alpha / (2 * m), df_res))
        ax.axvline(t_lim, color="C1", ls="--", label=f"t limit {t_lim:.3f}")
        ax.axvline(b_lim, color="C3", ls=":", label=f"Bonferroni limit {b_lim:.3f}")
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel("|t| of the effect")
    ax.set_title("Screening: Pareto chart (cf. paper Fig. 10)")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return _png(fig)


def steepest_figure(
    steps: Sequence[int], responses: Sequence[float | None], target: float, centre: int
) -> bytes:
    """Table 6 as a plot: the response along the path, the target and the centre step."""
    fig, ax = plt.subplots(figsize=(6.0, 3.5))
    y = np.array([np.nan if v is None else v for v in responses], float)
    ax.plot(steps, y, "o-", color="C0", label="simulated")
    ax.axhline(target, ls="--", color="C3", lw=1, label=f"measured {target:g} N")
    if centre in steps:
        i = list(steps).index(centre)
        ax.plot([centre], [y[i]], "s", ms=11, mfc="none", mec="C2", label="centre of the BBD")
    ax.set_xlabel("step")
    ax.set_ylabel("max. shear force (N)")
    ax.set_title("Steepest ascent (cf. paper Table 6)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def surface_figures(
    fit: Any, optimum_coded: Sequence[float], target: float, n: int = 41
) -> list[tuple[str, bytes]]:
    """Fig. 11: for each pair of factors (the others at the optimum), filled contours of the
    fitted force F̂ (left) and of E = |T − F̂|/T (right), in actual units, with the optimum and
    the design points. Returns ``[(title, png)]``."""
    names = list(fit.factors)
    k = len(names)
    out = []
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    if k == 1:
        u = np.linspace(-1, 1, 201)[:, None]
        y = fit.predict(u, coded=True)
        x = fit.to_actual(u)[:, 0]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
        axes[0].plot(x, y)
        axes[0].axhline(target, ls="--", color="C3")
        axes[1].plot(x, 100 * np.abs(target - y) / target)
        for ax, lab in zip(axes, ("fitted force (N)", "relative error E (%)")):
            ax.set_xlabel(names[0])
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        return [(f"{names[0]}", _png(fig))]
    x0 = np.asarray(optimum_coded, float)
    for i, j in pairs:
        u = np.linspace(-1, 1, n)
        U, V = np.meshgrid(u, u)
        X = np.repeat(x0[None, :], n * n, axis=0)
        X[:, i] = U.ravel()
        X[:, j] = V.ravel()
        F = fit.predict(X, coded=True).reshape(n, n)
        E = 100.0 * np.abs(target - F) / target
        A = fit.to_actual(X)
        XA = A[:, i].reshape(n, n)
        YA = A[:, j].reshape(n, n)
        fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.2))
        c0 = axes[0].contourf(XA, YA, F, levels=15, cmap="viridis")
        cs = axes[0].contour(XA, YA, F, levels=[target], colors="w", linewidths=1.5)
        axes[0].clabel(cs, fmt=lambda v: f"{v:g} N", fontsize=8)
        fig.colorbar(c0, ax=axes[0], label="fitted max. shear force (N)")
        c1 = axes[1].contourf(XA, YA, E, levels=15, cmap="magma_r")
        fig.colorbar(c1, ax=axes[1], label="relative error E (%)")
        opt = fit.to_actual(x0[None, :])[0]
        pts = fit.to_actual(fit.coded_data)
        for ax in axes:
            ax.plot(pts[:, i], pts[:, j], "k.", ms=5, label="design points")
            ax.plot(opt[i], opt[j], "r*", ms=14, label="optimum")
            ax.set_xlabel(names[i])
            ax.set_ylabel(names[j])
        axes[0].legend(fontsize=7, loc="upper left")
        others = [names[m] for m in range(k) if m not in (i, j)]
        note = f" ({', '.join(others)} at the optimum)" if others else ""
        fig.suptitle(f"Response surfaces: {names[i]} × {names[j]}{note} (cf. paper Fig. 11)")
        fig.tight_layout()
        out.append((f"{names[i]} × {names[j]}", _png(fig)))
    return out


#: force at which travel is counted from in curve figures (N): the texture analyzer's usual
#: 5 gf trigger, as in ``demcal.experiments.indices``
TRIGGER_N = 0.049


def _travel_mm(cv: Mapping[str, np.ndarray]) -> tuple[np.ndarray, bool]:
    """Tool travel (mm) from the trigger point, or time (s) from the first sample when the curve
    has no displacement; the flag says which."""
    f = np.asarray(cv["force_N"], float)
    d = cv.get("displacement_m")
    if d is None:
        t = np.asarray(cv.get("time_s", np.arange(f.size)), float)
        return t - t[0], False
    d = np.asarray(d, float)
    hit = np.flatnonzero(f >= TRIGGER_N)
    return (d - d[hit[0] if hit.size else 0]) * 1e3, True


def curves_figure(
    curves: Sequence[tuple[str, dict[str, np.ndarray]]],
    measured_curves: Sequence[tuple[str, dict[str, np.ndarray]]] = (),
    measured_values: Mapping[str, float] | None = None,
    title: str = "",
    marks: Sequence[tuple[float, float] | None] | None = None,
    mark_label: str = "",
) -> bytes:
    """Figs. 13/15/17: force against tool travel (mm, from each curve's trigger point, 0.049 N)
    of the simulated runs and of the measured curves when the config names them (measured
    indices as dashed lines). ``marks``: per simulated curve, where its index lands (absolute
    displacement in m, force in N), drawn as a square on the curve. Curves are dicts with
    ``force_N`` and ``displacement_m`` (m); a curve without displacement is drawn against time
    from its first sample (s) — time at a speed factor k is not the lab's time, so travel is
    the abscissa whenever it is known."""
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    all_travel = True
    for i, (label, cv) in enumerate(curves):
        x, ok = _travel_mm(cv)
        all_travel &= ok
        ax.plot(x, cv["force_N"], color=f"C{i}", label=f"simulated: {label}")
        m = marks[i] if marks and i < len(marks) else None
        if m is not None and ok:
            f = np.asarray(cv["force_N"], float)
            d = np.asarray(cv["displacement_m"], float)
            hit = np.flatnonzero(f >= TRIGGER_N)
            xm = (m[0] - d[hit[0] if hit.size else 0]) * 1e3
            ax.plot(
                xm, m[1], "s", color=f"C{i}", ms=7, mec="k",
                label=f"{mark_label or 'index'}: {m[1]:.3g} N at {xm:.2f} mm" if mark_label
                else None,
            )  # fmt: skip
    for i, (label, cv) in enumerate(measured_curves):
        if "band_low" in cv:  # a trial set: min-max band and mean, aligned at the onset
            n = int(cv["n_trials"])
            ax.fill_between(
                cv["band_x_mm"], cv["band_low"], cv["band_high"], color=f"C{i}", alpha=0.2,
                label=f"measured: {label}, {n} trials (min–max)",
            )  # fmt: skip
            ax.plot(cv["band_x_mm"], cv["band_mean"], color=f"C{i}", ls=":", lw=1.5)
            continue
        x, ok = _travel_mm(cv)
        all_travel &= ok
        ax.plot(x, cv["force_N"], color=f"C{i}", ls=":", lw=1.5, label=f"measured: {label}")
    for i, (label, v) in enumerate((measured_values or {}).items()):
        ax.axhline(v, color=f"C{i}", ls="--", lw=0.8, label=f"measured index {label}: {v:g} N")
    ax.set_xlabel(
        "tool travel from the trigger point (mm)"
        if all_travel
        else "travel (mm) or, for curves without it, time from the first sample (s)"
    )
    ax.set_ylabel("force (N)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _png(fig)


def validation_figure(rows: Mapping[str, Mapping[str, float | None]]) -> bytes:
    """Table 9 as bars: simulated and measured index of each validation test."""
    names = list(rows)
    x = np.arange(len(names))
    sim = [np.nan if rows[n]["simulated"] is None else rows[n]["simulated"] for n in names]
    mea = [np.nan if rows[n]["measured"] is None else rows[n]["measured"] for n in names]
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    ax.bar(x - 0.2, sim, 0.4, label="simulated", color="C0")
    ax.bar(x + 0.2, mea, 0.4, label="measured", color="C1")
    ax.set_xticks(x, names)
    ax.set_ylabel("force (N)")
    ax.set_title("Validation (cf. paper Table 9)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def replicate_figure(groups: Mapping[str, Sequence[float]], fit_sd: float | None) -> bytes:
    """Replicate responses (different packing seeds) at each replicated point, with ±1 fit
    standard deviation around their mean for comparison."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    for i, ys in enumerate(groups.values()):
        ys = [v for v in ys if v is not None]
        ax.plot([i] * len(ys), ys, "o", color="C0", alpha=0.8)
        if ys:
            m = float(np.mean(ys))
            ax.plot([i - 0.25, i + 0.25], [m, m], color="k")
            if fit_sd:
                ax.fill_between(
                    [i - 0.25, i + 0.25],
                    m - fit_sd,
                    m + fit_sd,
                    color="C1",
                    alpha=0.25,
                    label="±1 std. dev. of the BBD fit" if i == 0 else None,
                )
    ax.set_xticks(range(len(groups)), list(groups))
    ax.set_ylabel("max. shear force (N)")
    ax.set_title("Replicates with different packing seeds")
    ax.grid(alpha=0.3, axis="y")
    if fit_sd:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)
