"""The decision rules of the stages, as plain functions of numbers.

Each function takes the responses a stage measured and returns what the stage decides, with the
reason in words, so the rules can be tested against functions whose answer is known and the
report can quote them. The statistics (designs, fits, p-values, paths, optimisation) come from
:mod:`demcal.doe`; nothing here simulates.

Rules (paper section in brackets):

single factor (2.5.2, 3.1)
    Each factor runs through its levels with the others at the base level (level 3). Its effect
    is the range max − min of the responses. Screening levels for a factor, when taken from this
    stage: the adjacent pair of levels between which the response crosses the target (the
    crossing nearest the base level); without a crossing, the base level and whichever of its
    two neighbours has the response nearer the target (a factor that never reaches the target
    is screened around the base point, where the other stages work).
screening (2.5.3, 3.2)
    A two-level design at those levels (default: a resolution-IV 2^(6−2) with minimum
    aberration, 16 runs, plus centre points); a first-order model in coded units; a factor is
    significant when the p-value of its term is < α. When none is, the ``fallback_count`` with the
    largest |t| are taken, and the decision says so.
steepest ascent (2.5.4, 3.3)
    From the start (default the screening centre) along Δx_i = b_i/|b_j|·Δx_j (coded; j the
    factor with the largest |b|), or the user's step; ascent when the response at the start is
    below the target, descent when above. It stops at the first step whose response has passed
    the target. The centre of the next design is whichever of that step and the one before is
    nearer the target; the bracket is the step before to the step after the centre.
Box–Behnken and optimisation (2.5.5, 3.4)
    A Box–Behnken design on the bracket (coded ±1 = the bracket's ends) with centre points; a
    quadratic model of the force; the setting in the coded cube whose predicted force equals the
    target (E = |F1 − F2|/F1 = 0) — when the target is met on a surface, its point nearest
    the design centre (min |x|² subject to F̂(x) = F1 in coded units).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def single_factor_decision(
    levels: Mapping[str, Sequence[float]],
    responses: Mapping[str, Sequence[float | None]],
    target: float,
    base_level: int,
) -> dict[str, Any]:
    """What the single-factor stage concludes.

    Parameters
    ----------
    levels:
        ``{factor: [level values]}`` (increasing).
    responses:
        ``{factor: [mean response at each level or None (failed)]}``, N.
    target:
        Measured target, N.
    base_level:
        1-based level the other factors were held at.

    Returns
    -------
    dict with ``effects`` (factor → range, N), ``effects_rel`` (range / target), ``ranking``
    (largest effect first), ``crossings`` (factor → list of [low, high] level pairs between which
    the response crosses the target), ``screening_levels`` (factor → [low, high]) and ``why``
    (factor → sentence).
    """
    effects: dict[str, float | None] = {}
    crossings: dict[str, list[list[float]]] = {}
    screen: dict[str, list[float]] = {}
    why: dict[str, str] = {}
    b = base_level - 1
    for f, lv in levels.items():
        ys = [None if y is None or not math.isfinite(y) else float(y) for y in responses[f]]
        ok = [y for y in ys if y is not None]
        effects[f] = (max(ok) - min(ok)) if len(ok) >= 2 else None
        cr = []
        for i in range(len(lv) - 1):
            a, c = ys[i], ys[i + 1]
            if a is not None and c is not None and (a - target) * (c - target) <= 0.0:
                cr.append(i)
        crossings[f] = [[float(lv[i]), float(lv[i + 1])] for i in cr]
        if cr:
            i = min(cr, key=lambda i: (min(abs(i - b), abs(i + 1 - b)), i))
            screen[f] = [float(lv[i]), float(lv[i + 1])]
            why[f] = (
                f"the response crosses the target {target:g} N between levels {i + 1} and {i + 2}"
            )
            continue
        nbrs = [j for j in (b - 1, b + 1) if 0 <= j < len(lv) and ys[j] is not None]
        if ys[b] is None or not nbrs:
            i0 = min(max(b, 0), len(lv) - 2)
            screen[f] = [float(lv[i0]), float(lv[i0 + 1])]
            why[f] = (
                "the base level or its neighbours failed; the base level and the next one are used"
            )
            continue
        j = min(nbrs, key=lambda j: (abs(ys[j] - target), j))
        lo, hi = sorted((b, j))
        screen[f] = [float(lv[lo]), float(lv[hi])]
        why[f] = (
            f"the response does not cross the target {target:g} N; the base level {b + 1} and "
            f"its neighbour level {j + 1}, whose response ({ys[j]:.4g} N) is nearer the target"
        )
    ranked = sorted((f for f in levels if effects[f] is not None), key=lambda f: -float(effects[f]))
    return {
        "target_N": target,
        "effects": effects,
        "effects_rel": {f: (None if e is None else e / target) for f, e in effects.items()},
        "ranking": ranked,
        "crossings": crossings,
        "screening_levels": screen,
        "why": why,
    }


def default_fraction(k: int) -> int:
    """Number p of generators of the default screening design for k factors: a full factorial
    for k ≤ 4, a 16-run 2^(k−p) for 5 ≤ k ≤ 8 (resolution V for 5, IV for 6–8), 32 runs above."""
    if k <= 4:
        return 0
    if k <= 8:
        return k - 4
    return k - 5


def significant_factors(
    p_values: Mapping[str, float | None],
    t_values: Mapping[str, float | None],
    alpha: float,
    fallback_count: int,
    max_count: int | None = None,
) -> tuple[list[str], str]:
    """Factors with p < α (ordered by |t|, largest first) and the reason; when none reaches α,
    the ``fallback_count`` with the largest |t|; at most ``max_count`` (the largest |t|)."""
    finite_t = {f: abs(t) for f, t in t_values.items() if t is not None and math.isfinite(t)}
    order = sorted(finite_t, key=lambda f: -finite_t[f])
    sig = [f for f in order if p_values.get(f) is not None and p_values[f] < alpha]
    if sig:
        why = f"p < alpha = {alpha:g} in the first-order fit of the screening design"
        if max_count is not None and len(sig) > max_count:
            held = sig[max_count:]
            sig = sig[:max_count]
            why += (
                f"; the {max_count} with the largest |t| go on (screening.max_significant), "
                f"{', '.join(held)} also significant but held at the base level"
            )
        return sig, why
    fb = order[:fallback_count]
    return fb, (
        f"no factor reached p < alpha = {alpha:g}; the {len(fb)} with the largest |t| were taken"
    )


def find_bracket(responses: Sequence[float | None], target: float) -> tuple[int | None, int, str]:
    """Where a steepest-ascent path passes the target.

    Parameters
    ----------
    responses:
        Response at steps 0, 1, ... (None for a failed step).

    Returns
    -------
    ``(k, c, why)``: k the first step whose response is on the other side of the target than
    step 0 (None if none yet), c the centre step (of k − 1 and k, the one nearer the target; when
    the path never passes, the step nearest the target) and the reason.
    """
    ys = [None if y is None or not math.isfinite(y) else float(y) for y in responses]
    if not ys or ys[0] is None:
        ok = [i for i, y in enumerate(ys) if y is not None]
        if not ok:
            return None, 0, "no step of the path succeeded"
        first = ok[0]
    else:
        first = 0
    s0 = math.copysign(1.0, ys[first] - target) if ys[first] != target else 0.0
    if s0 == 0.0:
        return first, first, f"step {first} hits the target exactly"
    prev = first
    for i in range(first + 1, len(ys)):
        y = ys[i]
        if y is None:
            continue
        if (y - target) * s0 <= 0.0:
            c = i if abs(y - target) < abs(ys[prev] - target) else prev
            return (
                i,
                c,
                (
                    f"the response passes the target {target:g} N between step {prev} "
                    f"({ys[prev]:.4g} N) and step {i} ({y:.4g} N); step {c} is nearer"
                ),
            )
        prev = i
    ok = [i for i, y in enumerate(ys) if y is not None]
    c = min(ok, key=lambda i: abs(ys[i] - target))
    return (
        None,
        c,
        (
            f"the path did not pass the target {target:g} N within {len(ys)} steps; "
            f"step {c} ({ys[c]:.4g} N) is the nearest"
        ),
    )


def choose_optimum(solutions: Sequence[Mapping[str, Any]], tol: float = 1e-3) -> tuple[int, str]:
    """Index of the chosen solution among optimiser results.

    Each solution has ``desirability`` and ``coded`` (settings in coded units). Among solutions
    whose desirability is within ``tol`` of the best, the one nearest the design centre (the
    smallest coded norm) is taken: the target is usually met on a whole surface, and the centre
    is where the fit is best supported by runs.
    """
    if not solutions:
        raise ValueError("no solutions")
    best = max(float(s["desirability"]) for s in solutions)
    ties = [i for i, s in enumerate(solutions) if float(s["desirability"]) >= best - tol]
    i = min(ties, key=lambda i: float(np.linalg.norm(np.asarray(solutions[i]["coded"], float))))
    why = (
        f"{len(ties)} setting(s) reach desirability {best:.4f}; the one nearest the design centre "
        "was taken"
        if len(ties) > 1
        else f"the best desirability {best:.4f}"
    )
    return i, why


def calibration_interval(
    predict_ci: Any,
    optimum_coded: Sequence[float],
    axis: int,
    target: float,
    n: int = 401,
) -> tuple[float | None, float | None]:
    """One-factor calibration interval (coded units) of factor ``axis``.

    The set of coded values u in [−1, 1] (others at the optimum) for which the target lies inside
    the 95 % confidence interval of the mean predicted response, taken as the connected piece
    that contains the optimum: the values of this factor the fitted model cannot tell apart from
    the optimum given the scatter of the runs (inverse prediction, Fieller-style).

    ``predict_ci(X)`` maps an (m, k) coded array to arrays (ci_low, ci_high).
    """
    x0 = np.asarray(optimum_coded, dtype=float)
    u = np.linspace(-1.0, 1.0, n)
    X = np.repeat(x0[None, :], n, axis=0)
    X[:, axis] = u
    lo, hi = predict_ci(X)
    inside = (np.asarray(lo) <= target) & (target <= np.asarray(hi))
    if not np.any(np.isfinite(lo)):
        return None, None
    i0 = int(np.argmin(np.abs(u - x0[axis])))
    if not inside[i0]:
        return None, None
    a = i0
    while a > 0 and inside[a - 1]:
        a -= 1
    b = i0
    while b < n - 1 and inside[b + 1]:
        b += 1
    return float(u[a]), float(u[b])


def nearest_on_target(
    predict: Any, x0: Sequence[float], target: float, tol: float = 1e-9
) -> np.ndarray | None:
    """The point of the surface ŷ(x) = target inside the coded cube nearest the centre:
    minimise |x|² subject to ŷ(x) = target, −1 ≤ x ≤ 1 (SLSQP from ``x0``, a point on the
    surface). Returns None when the solver does not reach the surface within ``tol`` (relative)
    or does not get nearer than ``x0``."""
    from scipy.optimize import minimize

    x0 = np.asarray(x0, dtype=float)
    k = x0.size

    def g(x: np.ndarray) -> float:
        return float(predict(x[None, :])[0]) - target

    res = minimize(
        lambda x: float(x @ x),
        x0,
        jac=lambda x: 2.0 * x,
        method="SLSQP",
        bounds=[(-1.0, 1.0)] * k,
        constraints=[{"type": "eq", "fun": g}],
        options={"ftol": 1e-12, "maxiter": 200},
    )
    x = np.clip(res.x, -1.0, 1.0)
    if abs(g(x)) > tol * max(abs(target), 1.0) or float(x @ x) > float(x0 @ x0) + 1e-12:
        return None
    return x
