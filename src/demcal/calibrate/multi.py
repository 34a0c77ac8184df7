"""The paper's chain on several measured responses at once (``[[responses]]``), as Design-Expert
does it: one response surface, screening and ANOVA per response, one combined measure to climb,
Derringer–Suich desirability with a target per response, a confirmation that checks every
response against its own band.

Order of work (:func:`run_multi_chain`, the ``Multi*`` classes of the stage modules in
:mod:`demcal.calibrate.stage` listed by
:func:`~demcal.calibrate.stage.chain.multi_response_chain`; stage names as in the
single-response chain, so the store, resume and the report's tables work unchanged; each stage
decision holds the *primary* response's values — the first ``[[responses]]`` table — under the
single-response keys, and every response's under ``per_response``)::

    single_factor   every level of every factor; each point runs every test the responses need
                    (one run per (point, test), same packing seed); per response the effects
                    and the crossing levels; screening levels = the span of every response's
    reach           each response's reach over the factor box before the main runs: from the
                    single-factor runs (additive estimate base + Σ_f (extreme_f − base)), or,
                    with single_factor skipped, from a small Latin-hypercube pre-design (linear fit,
                    b0 ± Σ|b_i|); a target outside it is a warning (with the numbers)
    screening       the two-level design; a first-order fit and Type III ANOVA per response;
                    significant = significant for any response (largest |t| first)
    steepest_ascent on the combined measure S(x) = Σ_j ((F_j(x) − y_j)/y_j)² (the sum of
                    squared relative errors): direction −∇S from the screening fits at the
                    start, steps until S rises; bracket = the steps either side of the least S
    box_behnken     the design over the bracket; a quadratic fit and ANOVA per response
    optimization    Derringer–Suich: a target goal per response, overall desirability the
                    geometric mean; among settings that meet every target (a surface when there
                    are more factors than responses) the one nearest the design centre
                    (min |x|² s.t. F̂_j(x) = y_j for all j); confirmation runs (replicates) on
                    every test; each response checked against its band
                    max(2 √(se_j² + s_j²/n), tolerance_j % · y_j)
    validation      as the single-response chain (the confirmation's runs are reused)
    responses       per response: measured, simulated (confirmation mean), n, relative error,
                    band, CV at the centre and at the confirmation, reach; and what the
                    responses determine (:func:`identifiability`)

Seeds: common random numbers as in the single-response chain; every test of a point uses the
same packing seed, so the responses at one point come from one packing.

This module holds what those stages share: the targets and their bands, the combined measure,
the reach, identifiability, the multi-target optimiser, and :class:`MultiChain`, the state one
campaign's multi-response stages pass along (fits, reach, search bounds) with its way of
measuring every response at a point.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from demcal.calibrate import stages as rules
from demcal.calibrate.config import CampaignConfig
from demcal.calibrate.stage.base import CampaignError, Point, _scatter

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign

COVERAGE = 2.0
#: a singular direction of the band-scaled Jacobian with a singular value below this (a move
#: across the whole factor box along it changes every response by less than its band) is free
FREE_BELOW = 1.0
#: a factor whose unit vector lies mostly (share of its square) in the free directions is
#: undetermined; mostly in the pinned ones, determined; in between, determined only together
#: with the factors it trades off against
UNDETERMINED_SHARE = 0.9
DETERMINED_SHARE = 0.1


@dataclass(frozen=True)
class Target:
    """One measured response: test, index, measured mean, its standard error, tolerance."""

    name: str
    test: str
    index: str
    unit: str
    measured: float
    std_error: float
    tolerance_percent: float

    def band(self, s_model: float | None, n: int) -> float:
        """max(COVERAGE √(se² + s²/n), tolerance % · measured)."""
        var = self.std_error**2 + ((s_model or 0.0) ** 2) / max(1, n)
        return max(COVERAGE * math.sqrt(var), self.tolerance_percent / 100.0 * self.measured)


def targets(cfg: CampaignConfig) -> list[Target]:
    """The campaign's ``[[responses]]`` as :class:`Target` objects (primary first)."""
    return [
        Target(
            r.name,
            r.test_name,
            r.index,
            r.unit,
            float(r.measured),
            r.standard_error,
            float(r.tolerance_percent),
        )
        for r in cfg.responses
    ]


def combined_error(Y: np.ndarray, y: np.ndarray) -> np.ndarray:
    """S = Σ_j ((Y_j − y_j)/y_j)² per row of ``Y`` (n, r); NaN where a response is missing."""
    Y = np.atleast_2d(np.asarray(Y, float))
    return np.sum(((Y - y) / y) ** 2, axis=1)


def additive_reach(base: float, responses: dict[str, Sequence[float | None]]) -> list[float]:
    """[low, high] of an additive model over the single-factor levels: the base response plus,
    for each factor, its lowest (highest) response's difference from the base."""
    lo = hi = float(base)
    for ys in responses.values():
        ok = [float(v) for v in ys if v is not None and math.isfinite(float(v))]
        if ok:
            lo += min(0.0, min(ok) - base)
            hi += max(0.0, max(ok) - base)
    return [lo, hi]


def scatter(ys: Sequence[float | None]) -> dict[str, Any]:
    return _scatter([v for v in ys if v is not None])


def identifiability(
    jacobian: np.ndarray, names: Sequence[str], bands: Sequence[float]
) -> dict[str, Any]:
    """What the responses pin down, from the Jacobian ∂F_j/∂u_i (r, m) of the responses with
    respect to the factors in *range units* (u_i = (x_i − low_i)/(high_i − low_i): one unit =
    the whole allowed range).

    Each row is divided by the response's band, J̃ = diag(1/band) J, and decomposed,
    J̃ = U S Vᵀ. A right singular vector v_k with s_k >= :data:`FREE_BELOW` is a *pinned*
    combination (moving along it changes some response by more than its band within the box);
    the others, and the m − r directions beyond the rank, are *free*. Factor i's free share is
    φ_i = Σ_{k free} V_ik² (the part of a move of that factor alone that no response sees, once
    the other factors adjust): φ_i >= 0.9 undetermined, <= 0.1 determined, else determined only
    in combination with the factors that share its free directions."""
    J = np.asarray(jacobian, float)
    r, m = J.shape
    Js = J / np.asarray(bands, float)[:, None]
    _, s, vt = np.linalg.svd(Js, full_matrices=True)
    sv = np.zeros(m)
    sv[: s.size] = s
    free = [k for k in range(m) if sv[k] < FREE_BELOW]
    directions = []
    for k in range(m):
        v = vt[k]
        v = v * (1.0 if v[np.argmax(np.abs(v))] >= 0 else -1.0)
        directions.append(
            {
                "singular_value": float(sv[k]),
                "pinned": k not in free,
                "combination": {f: float(v[i]) for i, f in enumerate(names)},
            }
        )
    factors: dict[str, Any] = {}
    for i, f in enumerate(names):
        share = float(sum(vt[k, i] ** 2 for k in free))
        if share >= UNDETERMINED_SHARE:
            status = "undetermined"
            with_ = []
        elif share <= DETERMINED_SHARE:
            status = "determined"
            with_ = []
        else:
            status = "determined only in combination"
            with_ = sorted(
                {
                    g
                    for k in free
                    for j, g in enumerate(names)
                    if j != i and abs(vt[k, j]) > 0.2 and abs(vt[k, i]) > 0.2
                }
            )
        factors[f] = {"status": status, "free_share": share, "trades_off_with": with_}
    n_pinned = m - len(free)
    undet = [f for f, v in factors.items() if v["status"] == "undetermined"]
    why = (
        f"{r} response(s), {m} factor(s): {n_pinned} combination(s) pinned (singular value of "
        f"the band-scaled Jacobian >= {FREE_BELOW:g}), {len(free)} free"
    )
    if undet:
        why += "; undetermined (no response moves it beyond its band): " + ", ".join(undet)
    return {
        "factors": factors,
        "directions": directions,
        "singular_values": [float(v) for v in sv],
        "jacobian_range_units": J.tolist(),
        "bands": [float(b) for b in bands],
        "n_pinned": n_pinned,
        "why": why,
    }


def nearest_on_targets(
    predicts: Sequence[Any],
    x0: Sequence[float],
    goal: Sequence[float],
    tol: float = 1e-7,
    bounds: Sequence[tuple[float, float]] | None = None,
) -> np.ndarray | None:
    """The point of {F̂_j(x) = y_j for every j} inside the coded cube (or the coded ``bounds``)
    nearest the centre (SLSQP from ``x0``); None when the solver does not meet every target
    within ``tol`` (relative)."""
    from scipy.optimize import minimize

    b = list(bounds) if bounds is not None else [(-1.0, 1.0)] * len(x0)
    lo, hi = np.array([v[0] for v in b]), np.array([v[1] for v in b])
    x0 = np.clip(np.asarray(x0, float), lo, hi)
    g = np.asarray(goal, float)

    def h(x: np.ndarray) -> np.ndarray:
        return np.array([float(p(x[None, :])[0]) for p in predicts]) - g

    res = minimize(
        lambda x: float(x @ x),
        x0,
        jac=lambda x: 2.0 * x,
        method="SLSQP",
        bounds=b,
        constraints=[{"type": "eq", "fun": h}],
        options={"ftol": 1e-14, "maxiter": 300},
    )
    x = np.clip(res.x, lo, hi)
    if np.any(np.abs(h(x)) > tol * np.maximum(np.abs(g), 1.0)):
        return None
    return x


def optimize_to_targets(
    fits: Sequence[Any],
    goal: Sequence[float],
    *,
    starts: int,
    seed: int,
    bounds: dict[str, tuple[float, float]] | None = None,
):
    """Derringer–Suich optimisation of several fits (same factors and coding) with a target
    goal each (limits: the observed range, widened by 25 % of the target around a target
    outside it), then the point nearest the centre that meets every target when one exists;
    ``bounds``: the search range per factor (actual units; default the coded cube)."""
    from scipy.optimize import OptimizeWarning

    from demcal.doe.optimize import Goal
    from demcal.doe.optimize import optimize as doe_optimize

    names = list(fits[0].factors)
    goals, notes = [], []
    for fr, t in zip(fits, goal):
        ymin, ymax = float(np.min(fr.y)), float(np.max(fr.y))
        if ymin < t < ymax:
            goals.append(Goal(fr.response, "target", t))
        else:
            lo, hi = min(ymin, t) - 0.25 * abs(t), max(ymax, t) + 0.25 * abs(t)
            goals.append(Goal(fr.response, "target", t, low=lo, high=hi))
            notes.append(
                f"{fr.response}: the target {t:.4g} lies outside the observed responses "
                f"({ymin:.4g} to {ymax:.4g}); desirability limits widened to {lo:.4g} to {hi:.4g}"
            )
    with warnings.catch_warnings():
        # with bounds, design points outside them are starting points too (clipped by scipy)
        warnings.simplefilter("ignore", OptimizeWarning)
        res = doe_optimize(list(fits), goals, n_starts=starts, seed=seed, bounds=bounds)
    cb = None
    if bounds:
        f0 = fits[0]
        cb = [
            tuple(sorted(((bounds[f][0] - c) / h, (bounds[f][1] - c) / h)))
            if f in bounds
            else (-1.0, 1.0)
            for f, c, h in zip(f0.factors, f0.centre, f0.half)
        ]
    sols = [
        {
            "coded": [float(row[f"coded_{f}"]) for f in names],
            "desirability": float(row["desirability"]),
            "predicted": [float(row[fr.response]) for fr in fits],
        }
        for _, row in res.solutions.iterrows()
    ]
    notes.append(res.message)
    i, why = rules.choose_optimum(sols)
    best = dict(sols[i])
    near = nearest_on_targets(
        [fr.predict_coded for fr in _Coded.wrap(fits)], best["coded"], goal, bounds=cb
    )
    if near is not None:
        best["coded"] = [float(v) for v in near]
        why += (
            "; then the point nearest the design centre at which every fitted response equals "
            "its target (min |x|² subject to F̂_j = y_j)"
        )
    else:
        why += "; no setting in the design region meets every target exactly"
    x = np.asarray(best["coded"], float)[None, :]
    opt = {f: float(v) for f, v in zip(names, fits[0].to_actual(x)[0])}
    per = []
    for fr in fits:
        iv = fr.interval(x, coded=True).iloc[0]
        per.append(
            {
                "predicted": float(iv["predicted"]),
                "ci": [_num(iv["ci_low"]), _num(iv["ci_high"])],
                "pi": [_num(iv["pi_low"]), _num(iv["pi_high"])],
            }
        )
    intervals: dict[str, list[float] | None] = {}
    for j, f in enumerate(names):
        lo_all, hi_all = -1.0, 1.0
        for fr, t in zip(fits, goal):

            def ci(X: np.ndarray, fr: Any = fr) -> tuple[np.ndarray, np.ndarray]:
                tb = fr.interval(X, coded=True)
                return tb["ci_low"].to_numpy(), tb["ci_high"].to_numpy()

            lo, hi = rules.calibration_interval(ci, best["coded"], j, t)
            if lo is None:
                lo_all = None  # type: ignore[assignment]
                break
            lo_all, hi_all = max(lo_all, lo), min(hi_all, hi)
        if lo_all is None:
            intervals[f] = None
        else:
            c, h = fits[0].centre[j], fits[0].half[j]
            intervals[f] = [float(c + h * lo_all), float(c + h * hi_all)]
    return {
        "optimum": opt,
        "optimum_coded": best["coded"],
        "desirability": float(best["desirability"]),
        "met_exactly": near is not None,
        "n_solutions": len(sols),
        "solutions": sols[:10],
        "why": why,
        "per_response_prediction": per,
        "intervals": intervals,
        "surface": bool(res.surface),
        "optimizer_notes": notes,
    }


class _Coded:
    """A fit's prediction in coded units as a one-argument callable."""

    def __init__(self, fr: Any):
        self.fr = fr

    def predict_coded(self, X: np.ndarray) -> np.ndarray:
        return self.fr.predict(X, coded=True)

    @classmethod
    def wrap(cls, fits: Sequence[Any]) -> list[_Coded]:
        return [cls(f) for f in fits]


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _clean(v: Any) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


class MultiChain:
    """What the multi-response stages of a :class:`~demcal.calibrate.campaign.Campaign` share:
    the targets, the reach, the screening and response-surface fits, the optimiser's search
    range; :meth:`run` runs the stages of the module doc on it."""

    def __init__(self, camp: Campaign):
        self.camp = camp
        self.cfg = camp.cfg
        self.targets = targets(self.cfg)
        self.y = np.array([t.measured for t in self.targets])
        # the whole-bulb compression (the longest run) first, so it does not end a batch alone
        tests = list(dict.fromkeys(t.test for t in self.targets))
        self.tests = sorted(tests, key=lambda t: t != "compression")
        self.reach: dict[str, Any] = {}
        self.fits_screen: list[Any] = []
        self.fits_bbd: list[Any] = []
        #: the optimiser's search range after an augmented response surface (the last design)
        self.search_bounds: dict[str, tuple[float, float]] | None = None

    # ------------------------------------------------------------------ runs
    def measure(
        self,
        stage: str,
        pts: Sequence[tuple[str, dict[str, float], int, int]],
        ahead: Sequence[tuple[str, Sequence[Any]]] = (),
    ) -> np.ndarray:
        """(label, values, replicate, seed) points -> responses (n, r), NaN where a run failed;
        each point runs every test the responses need (grouped by test, compression first)."""
        runs = [
            Point(label, vals, t, rep, seed) for t in self.tests for label, vals, rep, seed in pts
        ]
        res = self.camp.evaluate(stage, runs, ahead=ahead)
        Y = np.full((len(pts), len(self.targets)), np.nan)
        n = len(pts)
        for i in range(n):
            for j, tg in enumerate(self.targets):
                ind = res[self.tests.index(tg.test) * n + i]
                v = (ind or {}).get(tg.index)
                if v is not None and math.isfinite(float(v)):
                    Y[i, j] = float(v)
        return Y

    def _fit(self, stage: str, X: dict[str, list[float]], Y: np.ndarray, names, **kw) -> list:
        from demcal.doe.models import fit as doe_fit
        from demcal.errors import DemcalError

        out = []
        for j, tg in enumerate(self.targets):
            col = f"y{j + 1}"
            rows = pd.DataFrame({f: X[f] for f in names} | {col: Y[:, j]})
            try:
                out.append(doe_fit(rows, names, col, **kw))
            except DemcalError as exc:
                n_ok = int(np.isfinite(Y[:, j]).sum())
                raise CampaignError(
                    f"{stage}: {n_ok} of {len(rows)} runs gave {tg.name}, too few to fit the "
                    f"{kw.get('model', '')} model ({exc}); see `demcal status DIR`"
                ) from None
        return out

    @staticmethod
    def _col(Y: np.ndarray, j: int) -> list[float | None]:
        return [_clean(v) for v in Y[:, j]]

    # ------------------------------------------------------------------ stages
    def run(self) -> None:
        """The multi-response stages (:func:`demcal.calibrate.stage.chain.multi_response_chain`)
        on this state's campaign."""
        from demcal.calibrate.stage.chain import multi_response_chain, run_chain

        run_chain(self.camp, multi_response_chain(self))

    def reach_done(self) -> set[str]:
        return set(self.reach.get("sources", []))

    def _warn_reach(self) -> None:
        for w in self.reach.get("warnings", []):
            self.camp.progress.message(f"warning: {w['message']}")

    def _set_reach(
        self, rows: dict[str, Any], source: str, joint: dict[str, Any] | None = None
    ) -> None:
        warns = []
        for t in self.targets:
            r = rows.get(t.name)
            if r is None:
                continue
            lo, hi = r["estimate"]
            inside = lo <= t.measured <= hi
            r.update(measured=t.measured, inside=inside, unit=t.unit)
            if not inside:
                side = "below" if t.measured < lo else "above"
                warns.append(
                    {
                        "code": "target_outside_reach",
                        "message": (
                            f"{t.name}: the measured {t.measured:.4g} {t.unit} lies {side} the "
                            f"response's reach over the factor box, {lo:.4g} to {hi:.4g} {t.unit} "
                            f"({r['source']}; observed {r['observed'][0]:.4g} to "
                            f"{r['observed'][1]:.4g} {t.unit} over {r['n_runs']} runs): within "
                            "these ranges the model cannot meet it"
                        ),
                        "response": t.name,
                        "measured": t.measured,
                        "reach_low": lo,
                        "reach_high": hi,
                        "observed_low": r["observed"][0],
                        "observed_high": r["observed"][1],
                    }
                )
        if joint is not None and joint.get("warning"):
            warns.append(joint["warning"])
        self.reach = {"responses": rows, "warnings": warns, "sources": [source], "joint": joint}
        self._warn_reach()


def run_multi_chain(camp: Campaign) -> None:
    """The multi-response chain of the module doc on ``camp`` (its store, executor, resume)."""
    MultiChain(camp).run()


def summary_keys(cfg: CampaignConfig, stages: dict[str, Any]) -> dict[str, Any]:
    """What ``summary.json`` gains with ``[[responses]]``: ``responses`` (one entry each:
    ``name, test, index, measured, simulated, n, relative_error, band, within_band,
    cv_centre_percent, cv_confirmation_percent, reach``), ``target_reached`` (every response
    within its band), ``identifiability`` and ``undetermined`` (factors no response
    determines), and for those factors an interval over their whole range."""
    d = (stages.get("responses") or (None, None))[1] or {}
    if not d:
        return {}
    keep = (
        "name",
        "test",
        "index",
        "unit",
        "measured",
        "std_error",
        "simulated",
        "predicted",
        "n",
        "relative_error",
        "band",
        "within_band",
        "cv_centre_percent",
        "cv_confirmation_percent",
        "reach",
    )
    out: dict[str, Any] = {
        "responses": [{k: r.get(k) for k in keep} for r in d.get("responses") or []],
        "target_reached": bool(d.get("all_within_band")),
    }
    ident = d.get("identifiability")
    if ident:
        out["identifiability"] = {
            "factors": ident["factors"],
            "directions": ident["directions"],
            "why": ident["why"],
        }
        out["undetermined"] = [
            f for f, v in ident["factors"].items() if v["status"] == "undetermined"
        ]
    return out
