"""Joint reach: can the factor box meet every measured response at once?

Each response's own reach (``multi.additive_reach``, the pre-design's linear fit) says whether
its target lies between the lowest and the highest value the box gives. Two targets can each lie
inside their reach while no single setting meets both: the flat-blade maximum wants strong bonds
where the compression rupture wants weak ones. This module searches the box for the setting
whose *worst* relative error is smallest,

    e*(x) = max_j |ŷ_j(x) / y_j − 1|,        e_min = min over the box of e*(x),

on a surrogate built from the runs already made, and reports e_min, the setting, each
response's error there and the ratio of the responses over the runs (the pair's own reach).
When e_min exceeds the largest tolerance the campaign warns before it spends the main runs.

Surrogates (no new runs):

single-factor tests
    log-additive over the measured levels: log ŷ_j(x) = log b_j + Σ_f [log Y_j(f, x_f) −
    log b_j], with log Y_j(f, ·) interpolated linearly in log x_f between the measured levels
    of f (a power law between neighbouring levels; linearly in x_f where a level is not
    positive) and held inside their span (no extrapolation beyond the levels). Forces of a
    bonded model scale as products of powers of its factors (docs/mechanism.md: flat ∝ σ^1.0,
    compression ∝ σ^1.4), so effects add in logs, not in newtons. The surrogate cannot see
    interactions: the check warns when even it misses, and a pass promises nothing.
pre-design
    the linear fits in coded units (the per-response reach's model) over the coded cube.

The search is a grid (``GRID`` values per factor, at most ``MAX_GRID`` points; a seeded random
subset beyond that) followed by a bounded Nelder–Mead polish from the best grid points.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

GRID = 9
MAX_GRID = 60_000


def _min_max_error(
    predict: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    measured: np.ndarray,
    seed: int = 0,
) -> tuple[float, np.ndarray, np.ndarray]:
    """min over the box [lo, hi] of max_j |ŷ_j/y_j − 1|; returns (e_min, x, ŷ(x))."""
    from scipy.optimize import minimize

    k = len(lo)
    axes = [np.linspace(a, b, GRID) if b > a else np.array([a]) for a, b in zip(lo, hi)]
    n = int(np.prod([len(a) for a in axes]))
    if n <= MAX_GRID:
        mesh = np.meshgrid(*axes, indexing="ij")
        X = np.stack([m.ravel() for m in mesh], axis=1)
    else:
        rng = np.random.default_rng(seed)
        X = lo + rng.random((MAX_GRID, k)) * (hi - lo)
    Y = predict(X)
    E = np.max(np.abs(Y / measured - 1.0), axis=1)
    E = np.where(np.isfinite(E), E, np.inf)

    span = np.where(hi > lo, hi - lo, 1.0)

    def f(u: np.ndarray) -> float:  # polished in the unit cube: factors differ by 1e12 in scale
        x = lo + np.clip(u, 0.0, 1.0) * span
        e = float(np.max(np.abs(predict(x[None, :])[0] / measured - 1.0)))
        return e if math.isfinite(e) else math.inf

    best_x, best_e = X[int(np.argmin(E))], float(np.min(E))
    for i in np.argsort(E)[:5]:
        if not math.isfinite(E[i]):
            continue
        r = minimize(
            f,
            (X[i] - lo) / span,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * k,
            options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 4000},
        )
        if r.fun < best_e:
            best_e, best_x = float(r.fun), lo + np.clip(r.x, 0.0, 1.0) * span
    return best_e, best_x, predict(best_x[None, :])[0]


def log_additive_predictor(
    levels: Mapping[str, Sequence[float]],
    responses: Sequence[Mapping[str, Sequence[float | None]]],
    base: Sequence[float],
) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray, np.ndarray, list[str]]:
    """The single-factor surrogate: (predict, lo, hi, factors) over the measured levels' span.

    ``levels[f]`` are factor f's levels, ``responses[j][f]`` response j at each level (None where
    the run failed), ``base[j]`` response j at the base point. A factor is used where every
    response has at least two finite positive values at its levels."""
    names = []
    tabs: list[list[tuple[np.ndarray, np.ndarray]]] = []
    for f, lv in levels.items():
        per = []
        for ys in responses:
            pts = [
                (float(x), math.log(float(v)))
                for x, v in zip(lv, ys.get(f, []))
                if v is not None and math.isfinite(float(v)) and float(v) > 0
            ]
            if len(pts) < 2:
                break
            pts.sort()
            per.append((np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
        else:
            names.append(f)
            tabs.append(per)
    logb = np.log(np.asarray(base, float))
    # the span every response was measured over
    lo = np.array([max(xs[0] for xs, _ in per) for per in tabs])
    hi = np.array([min(xs[-1] for xs, _ in per) for per in tabs])

    logx = [bool(np.all(per[0][0] > 0)) for per in tabs]  # power law between positive levels

    def predict(X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        out = np.tile(logb, (X.shape[0], 1))
        for i, per in enumerate(tabs):
            xi = np.log(X[:, i]) if logx[i] else X[:, i]
            for j, (xs, ls) in enumerate(per):
                out[:, j] += np.interp(xi, np.log(xs) if logx[i] else xs, ls) - logb[j]
        return np.exp(out)

    return predict, lo, hi, names


def linear_predictor(
    coefficients: Sequence[Mapping[str, float]], names: Sequence[str]
) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray, np.ndarray]:
    """The pre-design surrogate: ŷ_j = b0_j + Σ_i b_ij x_i over the coded cube [−1, 1]^k;
    ``coefficients[j]`` maps "Intercept" and each factor name to response j's coded term."""
    B0 = np.array([float(c.get("Intercept", 0.0)) for c in coefficients])
    B = np.array([[float(c.get(f, 0.0)) for f in names] for c in coefficients])  # (r, k)
    k = len(names)

    def predict(X: np.ndarray) -> np.ndarray:
        return B0 + np.atleast_2d(X) @ B.T

    return predict, -np.ones(k), np.ones(k)


def joint_reach(
    predict: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    names: Sequence[str],
    measured: Mapping[str, float],
    tolerance_percent: Mapping[str, float],
    observed: Mapping[str, Sequence[float | None]],
    source: str,
    seed: int = 0,
    decode: Callable[[np.ndarray], np.ndarray] | None = None,
) -> dict[str, Any]:
    """Search the box for the setting with the smallest worst relative error.

    ``measured``, ``tolerance_percent`` and ``observed`` (each response's values over the runs,
    in the same run order) are keyed by response name, in the order of ``predict``'s columns.
    Returns a dict with ``min_max_error`` (fraction), ``at`` (the setting, by factor),
    ``errors`` (each response's relative error there), ``inside`` (e_min ≤ the largest
    tolerance), ``ratios`` (the second and later responses over the first, observed range per
    run and measured) and, when not inside, a ``warning`` whose message gives the numbers."""
    resp = list(measured)
    y = np.array([float(measured[r]) for r in resp])
    out: dict[str, Any] = {"source": source, "responses": resp, "factors": list(names)}
    if len(resp) < 2 or len(names) == 0:
        out.update(min_max_error=None, inside=True, why="fewer than two responses or no factor")
        return out
    e, x, yx = _min_max_error(predict, np.asarray(lo, float), np.asarray(hi, float), y, seed)
    tol = max(float(tolerance_percent[r]) for r in resp) / 100.0
    errs = {r: float(v / yr - 1.0) for r, v, yr in zip(resp, yx, y)}
    ratios = {}
    first = observed.get(resp[0]) or []
    for r in resp[1:]:
        rs = [
            float(b) / float(a)
            for a, b in zip(first, observed.get(r) or [])
            if a is not None and b is not None and float(a) > 0 and math.isfinite(float(b))
        ]
        if rs:
            ratios[f"{r}/{resp[0]}"] = {
                "observed": [min(rs), max(rs)],
                "n_runs": len(rs),
                "measured": float(measured[r]) / float(measured[resp[0]]),
            }
    out.update(
        min_max_error=float(e),
        at={f: float(v) for f, v in zip(names, decode(x) if decode else x)},
        predicted={r: float(v) for r, v in zip(resp, yx)},
        errors=errs,
        tolerance=tol,
        inside=bool(e <= tol),
        ratios=ratios,
    )
    if e > tol:
        parts = ", ".join(f"{r} {100 * errs[r]:+.1f} %" for r in resp)
        rtxt = "; ".join(
            f"{k} {v['observed'][0]:.3g} to {v['observed'][1]:.3g} over {v['n_runs']} runs, "
            f"measured {v['measured']:.3g}"
            for k, v in ratios.items()
        )
        out["warning"] = {
            "code": "targets_jointly_outside_reach",
            "message": (
                f"no setting of the factor box meets every response at once: the closest "
                f"({source}) misses by {100 * e:.1f} % at worst ({parts}), against a tolerance "
                f"of {100 * tol:.0f} %"
                + (f"; ratio {rtxt}" if rtxt else "")
                + ": the model lacks the structure to fit both, and the calibration is a "
                "compromise (docs/mechanism.md)"
            ),
            "min_max_error": float(e),
            "errors": errs,
            "at": out["at"],
        }
    return out
