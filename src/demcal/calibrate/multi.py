"""The paper's chain on several measured responses at once (``[[responses]]``), as Design-Expert
does it: one response surface, screening and ANOVA per response, one combined measure to climb,
Derringer–Suich desirability with a target per response, a confirmation that checks every
response against its own band.

Order of work (:func:`run_multi_chain`; stage names as in the single-response chain, so the
store, resume and the report's tables work unchanged; each stage decision holds the *primary*
response's values — the first ``[[responses]]`` table — under the single-response keys, and
every response's under ``per_response``)::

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
from demcal.results.factors import factor_order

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
    from demcal.calibrate.campaign import _scatter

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
    """The stages of the module doc on a :class:`~demcal.calibrate.campaign.Campaign`."""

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
        from demcal.calibrate.campaign import Point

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
        from demcal.calibrate.campaign import CampaignError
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
        camp = self.camp
        self.single_factor()
        if "single_factor" not in self.reach_done():
            self.pre_design()
        self.screening()
        self.steepest()
        self.box_behnken()
        self.optimization()
        camp._validation()
        self.responses_summary()

    def reach_done(self) -> set[str]:
        return set(self.reach.get("sources", []))

    def _warn_reach(self) -> None:
        for w in self.reach.get("warnings", []):
            self.camp.progress.message(f"warning: {w['message']}")

    def single_factor(self) -> None:
        c = self.cfg
        st = c.stages.single_factor
        camp = self.camp
        if not st.enabled:
            camp._decide("single_factor", "skipped", {"why": "skipped in the config"})
            return
        names = st.factors or c.factor_names
        seed = c.campaign.seed
        pts, where = [], []
        for f in names:
            for i, v in enumerate(c.factors[f].levels or []):
                pts.append((f"{f}=L{i + 1}", camp._point({f: v}), 0, seed))
                where.append((f, i))
        nb = camp._replicated("base")
        base = camp._point({})
        for r in range(1, nb):
            pts.append(("base", base, r, seed + r))
            where.append(("__base__", r))
        Y = self.measure("single_factor", pts)
        levels = {f: list(c.factors[f].levels) for f in names}
        b = st.base_level - 1
        per: dict[str, Any] = {}
        for j, tg in enumerate(self.targets):
            ys: dict[str, list[float | None]] = {f: [None] * len(levels[f]) for f in names}
            reps = []
            for (f, i), v in zip(where, Y[:, j]):
                if f == "__base__":
                    reps.append(_clean(v))
                else:
                    ys[f][i] = _clean(v)
            dj = rules.single_factor_decision(levels, ys, tg.measured, st.base_level)
            dj["responses"] = ys
            b0 = ys[names[0]][b]
            dj["base_replicates"] = [b0, *reps] if nb > 1 else None
            per[tg.name] = dj
        prim = per[self.targets[0].name]
        d = dict(prim)
        screen = {}
        why = {}
        for f in names:
            lows = [per[t.name]["screening_levels"][f][0] for t in self.targets]
            highs = [per[t.name]["screening_levels"][f][1] for t in self.targets]
            screen[f] = [min(lows), max(highs)]
            why[f] = "the span of every response's levels: " + "; ".join(
                f"{t.name}: {per[t.name]['why'][f]}" for t in self.targets
            )
        d.update(
            screening_levels=screen,
            why=why,
            levels=levels,
            base_point=base,
            per_response=per,
        )
        # reach over the box (additive estimate from the levels)
        rows = {}
        for t in self.targets:
            ys = per[t.name]["responses"]
            b0 = ys[names[0]][b]
            obs = [v for f in names for v in ys[f] if v is not None]
            if b0 is None or not obs:
                continue
            rows[t.name] = {
                "estimate": additive_reach(b0, ys),
                "observed": [min(obs), max(obs)],
                "n_runs": len(obs),
                "source": "single-factor tests (additive estimate over the levels)",
            }
        from demcal.calibrate.reach import joint_reach, log_additive_predictor

        bases = [per[t.name]["responses"][names[0]][b] for t in self.targets]
        joint = None
        if len(self.targets) > 1 and all(v is not None and v > 0 for v in bases):
            pred, lo, hi, used = log_additive_predictor(
                levels, [per[t.name]["responses"] for t in self.targets], bases
            )
            joint = joint_reach(
                pred,
                lo,
                hi,
                used,
                {t.name: t.measured for t in self.targets},
                {t.name: t.tolerance_percent for t in self.targets},
                {t.name: self._col(Y, j) for j, t in enumerate(self.targets)},
                "single-factor tests, log-additive over the levels",
                seed=seed,
            )
        self._set_reach(rows, "single_factor", joint)
        d["reach"] = rows
        d["joint_reach"] = joint
        camp._decide("single_factor", "done", d)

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

    def pre_design(self) -> None:
        """Single-factor stage skipped: a seeded Latin-hypercube pre-design of max(4, k + 2) points
        over the factor box, one linear fit per response, reach b0 ± Σ|b_i| (coded ±1)."""
        from scipy.stats import qmc

        c = self.cfg
        camp = self.camp
        names = c.factor_names
        k = len(names)
        n = max(4, k + 2)
        u = qmc.LatinHypercube(k, seed=c.campaign.seed).random(n)
        lo = np.array([c.factors[f].low for f in names])
        hi = np.array([c.factors[f].high for f in names])
        X = lo + u * (hi - lo)
        seed = c.campaign.seed
        pts = [
            (f"reach{i + 1}", camp._point(dict(zip(names, map(float, x)))), 0, seed)
            for i, x in enumerate(X)
        ]
        Y = self.measure("reach", pts)
        coding = {f: (float(c.factors[f].low), float(c.factors[f].high)) for f in names}
        fits = self._fit(
            "reach",
            {f: list(X[:, i]) for i, f in enumerate(names)},
            Y,
            names,
            model="linear",
            coding=coding,
        )
        rows = {}
        for j, (t, fr) in enumerate(zip(self.targets, fits)):
            b = fr.coefficients["coded"]
            b0 = float(b.loc["Intercept"])
            span = float(sum(abs(float(b.loc[f])) for f in names if f in b.index))
            obs = [float(v) for v in Y[:, j] if math.isfinite(v)]
            if not obs:
                continue
            rows[t.name] = {
                "estimate": [b0 - span, b0 + span],
                "observed": [min(obs), max(obs)],
                "n_runs": len(obs),
                "source": f"a {n}-point Latin-hypercube pre-design (linear fit over the box)",
            }
        joint = None
        if len(self.targets) > 1:
            from demcal.calibrate.reach import joint_reach, linear_predictor

            coefs = [{str(i): float(v) for i, v in fr.coefficients["coded"].items()} for fr in fits]
            pred, lo_c, hi_c = linear_predictor(coefs, names)
            joint = joint_reach(
                pred,
                lo_c,
                hi_c,
                names,
                {t.name: t.measured for t in self.targets},
                {t.name: t.tolerance_percent for t in self.targets},
                {t.name: self._col(Y, j) for j, t in enumerate(self.targets)},
                f"a {n}-point Latin-hypercube pre-design, linear fits",
                seed=seed,
                decode=lambda xc: lo + (np.asarray(xc) + 1.0) / 2.0 * (hi - lo),
            )
        self._set_reach(rows, "pre_design", joint)
        camp._decide(
            "reach",
            "done",
            {
                "points": [p[1] for p in pts],
                "responses": Y.tolist(),
                "reach": rows,
                "joint_reach": joint,
                "why": f"reach of each response from {n} space-filling runs",
            },
        )

    def screening(self) -> None:
        from demcal.calibrate.campaign import screening_design

        c = self.cfg
        sc = c.stages.screening
        camp = self.camp
        if not sc.enabled:
            sig = sc.significant or c.stages.steepest_ascent.factors
            camp._decide(
                "screening",
                "skipped",
                {"significant": list(sig or []), "why": "skipped; significant factors by hand"},
            )
            return
        levels = camp._screening_levels()
        names = c.factor_names
        fac = {f: (levels[f][0], levels[f][1]) for f in names}
        design = screening_design(c, fac)
        seed = c.campaign.seed
        act = design.actual
        pts = []
        for i in range(design.n_runs):
            vals = {f: float(act[f].iloc[i]) for f in names}
            pts.append((f"run{i + 1}", camp._point(vals), 0, seed))
        nc = sc.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        centre = {f: 0.5 * (levels[f][0] + levels[f][1]) for f in names}
        for r in range(nc):
            pts.append(("centre", camp._point(centre), r, seed + r))
        Y = self.measure("screening", pts)
        X = {f: [p[1][f] for p in pts] for f in names}
        fits = self._fit("screening", X, Y, names, model="linear", coding=fac)
        self.fits_screen = fits
        per: dict[str, Any] = {}
        best_t: dict[str, float] = {}
        sig_any: list[str] = []
        for j, (tg, fr) in enumerate(zip(self.targets, fits)):
            ct = fr.coefficients
            pv = {f: _num(ct.loc[f, "p"]) if f in ct.index else None for f in names}
            tv = {f: _num(ct.loc[f, "t"]) if f in ct.index else None for f in names}
            bv = {f: _num(ct.loc[f, "coded"]) if f in ct.index else None for f in names}
            sig_j, why_j = rules.significant_factors(pv, tv, sc.alpha, sc.fallback_count, None)
            for f in names:
                if tv[f] is not None:
                    best_t[f] = max(best_t.get(f, 0.0), abs(tv[f]))
            for f in sig_j:
                if f not in sig_any:
                    sig_any.append(f)
            y = self._col(Y, j)
            per[tg.name] = {
                "responses": y,
                "fit": fr.to_dict(),
                "p_values": pv,
                "t_values": tv,
                "coefficients_coded": bv,
                "significant": sig_j,
                "why": why_j,
                "centre_responses": [v for v in y[design.n_runs :] if v is not None],
                "warnings": list(fr.warnings),
            }
        if sc.significant is not None:
            sig, why = list(sc.significant), "significant factors given by hand"
        else:
            sig = sorted(sig_any, key=lambda f: -best_t.get(f, 0.0))
            why = "significant for any response (largest |t| first): " + "; ".join(
                f"{t.name}: {', '.join(per[t.name]['significant']) or 'none'}" for t in self.targets
            )
            if sc.max_significant is not None and len(sig) > sc.max_significant:
                why += f"; the {sc.max_significant} with the largest |t| go on"
                sig = sig[: sc.max_significant]
        p0 = per[self.targets[0].name]
        d = {
            "design": design.to_dict(),
            "levels": levels,
            "coded": np.vstack([design.coded, np.zeros((nc, len(names)))]).tolist(),
            "points": [p[1] for p in pts],
            "labels": [p[0] for p in pts],
            "seeds": [p[3] for p in pts],
            "responses": p0["responses"],
            "fit": p0["fit"],
            "p_values": p0["p_values"],
            "t_values": p0["t_values"],
            "coefficients_coded": p0["coefficients_coded"],
            "alpha": sc.alpha,
            "df_residual": int(fits[0].df_res),
            "significant": sig,
            "why": why,
            "centre": centre,
            "centre_responses": p0["centre_responses"],
            "warnings": p0["warnings"],
            "per_response": per,
        }
        camp._decide("screening", "done", d)

    def steepest(self) -> None:
        from demcal.doe.designs import Factor, steepest_path

        c = self.cfg
        sa = c.stages.steepest_ascent
        camp = self.camp
        if not sa.enabled:
            camp._decide("steepest_ascent", "skipped", {"why": "skipped; bracket by hand"})
            return
        scr = camp.decisions.get("screening", {})
        names = sa.factors or scr.get("significant") or c.stages.screening.significant
        names = factor_order(names)
        lv = scr.get("levels") or {f: [c.factors[f].low, c.factors[f].high] for f in names}
        factors = [Factor(f, lv[f][0], lv[f][1]) for f in names]
        if sa.start is not None:
            start = {f: float(sa.start.get(f, 0.5 * (lv[f][0] + lv[f][1]))) for f in names}
        elif scr.get("centre"):
            start = {f: float(scr["centre"][f]) for f in names}
        else:
            start = {f: float(c.factors[f].base) for f in names}
        seed = c.campaign.seed
        Ys: dict[int, np.ndarray] = {}
        pts_at: dict[int, dict[str, float]] = {}
        step_vec: dict[str, float] = {}

        def at(m: int) -> tuple[dict[str, float], bool]:
            raw = {f: start[f] + m * step_vec.get(f, 0.0) for f in names}
            cl = {f: min(max(v, c.factors[f].low), c.factors[f].high) for f, v in raw.items()}
            return cl, any(cl[f] != raw[f] for f in names)

        def run_steps(ms: list[int]) -> None:
            for m in ms:
                pts_at[m] = at(m)[0]
            order = sorted(pts_at)
            pts = [(f"step{m}", camp._point(pts_at[m]), 0, seed) for m in order]
            Y = self.measure("steepest_ascent", pts)
            for m, row in zip(order, Y):
                Ys[m] = row

        def S(m: int) -> float:
            v = float(combined_error(Ys[m][None, :], self.y)[0])
            return v if math.isfinite(v) else math.inf

        run_steps([0])
        if sa.step is not None:
            path_kw: dict[str, Any] = {"steps": {f: sa.step.get(f, 0.0) for f in names}}
            rule = "the user's step (actual units)"
            why_dir = "the user's step"
        else:
            per = scr["per_response"]
            y0 = Ys[0]
            grad = {}
            for f in names:
                g = 0.0
                for j, t in enumerate(self.targets):
                    pr = per[t.name]
                    f0 = (
                        y0[j]
                        if math.isfinite(y0[j])
                        else float(pr["fit"]["coefficients"]["coded"]["Intercept"])
                    )
                    g += (
                        2.0
                        * (f0 - t.measured)
                        / t.measured**2
                        * (pr["coefficients_coded"][f] or 0.0)
                    )
                grad[f] = g
            path_kw = {"coefficients": {f: -grad[f] for f in names}, "key_step": sa.key_step_coded}
            rule = (
                "descent of S = Σ_j ((F_j − y_j)/y_j)², dx_i = −g_i/|g_j|·dx_j with g = ∇S from "
                f"the screening fits at the start (coded units), key step {sa.key_step_coded:g}"
            )
            why_dir = f"S at the start = {S(0):.4g}; the path follows −∇S"
        if all(v == 0.0 for v in path_kw.get("coefficients", {"_": 1.0}).values()):
            path = None
            step_vec.update({f: 0.0 for f in names})
        else:
            path = steepest_path(factors, start=start, n_steps=2, **path_kw)
            step_vec.update({f: float(path.info["step_actual"][f]) for f in names})
        batch = sa.batch or max(1, camp.executor.workers)
        m_next, boundary, rose_at = 1, None, None
        while path is not None and m_next <= sa.max_steps and boundary is None:
            ms = []
            while len(ms) < batch and m_next <= sa.max_steps:
                ms.append(m_next)
                clipped = at(m_next)[1]
                m_next += 1
                if clipped:
                    boundary = ms[-1]
                    break
            run_steps(ms)
            done = sorted(m for m in Ys if m >= 0)
            best = min(done, key=lambda m: (S(m), m))
            later = [m for m in done if m > best]
            if later:
                rose_at = later[0]
                break
        done = sorted(m for m in Ys if m >= 0)
        cidx = min(done, key=lambda m: (S(m), m))
        need = [m for m in (cidx - 1, cidx + 1) if m not in Ys and path is not None]
        if boundary is not None:
            need = [m for m in need if m <= boundary]
        if need:
            run_steps(need)
        lo_m = cidx - 1 if (cidx - 1) in pts_at else cidx
        hi_m = cidx + 1 if (cidx + 1) in pts_at else cidx
        # the steps either side of the least S, widened in every factor to at least
        # ± key_step_coded (screening-coded units) around it: the path explores one direction,
        # and with several responses the point meeting all of them lies off the path
        bracket = {}
        widened = []
        for f in names:
            a, b2 = pts_at[lo_m][f], pts_at[hi_m][f]
            lo, hi = min(a, b2), max(a, b2)
            h = sa.key_step_coded * 0.5 * (float(lv[f][1]) - float(lv[f][0]))
            cf = pts_at[cidx][f]
            lo2 = max(min(lo, cf - h), float(c.factors[f].low))
            hi2 = min(max(hi, cf + h), float(c.factors[f].high))
            if (lo2, hi2) != (lo, hi):
                widened.append(f)
            lo, hi = lo2, hi2
            if not lo < hi:
                lo, hi = float(lv[f][0]), float(lv[f][1])
            bracket[f] = [lo, hi]
        order = sorted(Ys)
        if rose_at is not None:
            why = f"S is least at step {cidx} ({S(cidx):.4g}) and rises after it"
        else:
            why = f"S did not rise within {len([m for m in order if m > 0])} steps; step {cidx} "
            why += f"({S(cidx):.4g}) is the least"
        if boundary is not None:
            why += f"; the path reached the factor ranges' limit at step {boundary}"
        if widened:
            why += (
                f"; bracket widened to ± {sa.key_step_coded:g} (screening-coded) around step "
                f"{cidx} in {', '.join(widened)}"
            )
        d = {
            "factors": names,
            "start": start,
            "rule": rule,
            "direction": why_dir,
            "combined_measure": "S = sum over responses of ((F_j - y_j)/y_j)^2",
            "step_actual": step_vec,
            "step_coded": None if path is None else path.info.get("step_coded"),
            "step_numbers": order,
            "steps": [pts_at[m] for m in order],
            "responses": [_clean(Ys[m][0]) for m in order],
            "combined": [None if not math.isfinite(S(m)) else S(m) for m in order],
            "passed_at": rose_at,
            "centre_step": cidx,
            "why": why,
            "boundary_at_step": boundary,
            "bracket": bracket,
            "centre": pts_at[cidx],
            "per_response": {
                t.name: {"responses": [_clean(Ys[m][j]) for m in order]}
                for j, t in enumerate(self.targets)
            },
        }
        camp._decide("steepest_ascent", "done", d)

    def box_behnken(self) -> None:
        from demcal.calibrate.campaign import rsm_design

        c = self.cfg
        bb = c.stages.box_behnken
        camp = self.camp
        if not bb.enabled:
            camp._decide("box_behnken", "skipped", {"why": "skipped; optimum by hand"})
            return
        if bb.bracket is not None:
            bracket = {f: [float(v[0]), float(v[1])] for f, v in bb.bracket.items()}
            src = "given by hand"
        else:
            bracket = camp.decisions["steepest_ascent"]["bracket"]
            src = "from the steepest-ascent path"
        names = factor_order(bracket)
        fac = {f: (bracket[f][0], bracket[f][1]) for f in names}
        nc = bb.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        kind, coded = rsm_design(fac)
        edges = coded.shape[0]
        centre = {f: 0.5 * (bracket[f][0] + bracket[f][1]) for f in names}
        half = {f: 0.5 * (bracket[f][1] - bracket[f][0]) for f in names}
        seed = c.campaign.seed
        pts = []
        for i in range(edges):
            vals = {f: centre[f] + half[f] * float(coded[i, j]) for j, f in enumerate(names)}
            pts.append((f"run{i + 1}", camp._point(vals), 0, seed))
        for r in range(nc):
            pts.append(("centre", camp._point(centre), r, seed + r))
        Y = self.measure("box_behnken", pts)
        n_first = len(pts)
        X = {f: [p[1][f] for p in pts] for f in names}
        fits = self._fit("box_behnken", X, Y, names, model=bb.model, coding=fac, reduce=bb.reduce)
        # augmentation: a desirability optimum on the last design's edge that does not meet
        # every target -> one more design of the same size re-centred on it, fit on every run
        union = {f: list(bracket[f]) for f in names}
        last = {f: list(bracket[f]) for f in names}
        augmented: list[dict[str, Any]] = []
        op = c.stages.optimization
        reachable = all(r.get("inside", True) for r in (self.reach.get("responses") or {}).values())
        moves = bb.augment if (op.enabled and op.optimum is None and reachable) else 0
        for m in range(1, moves + 1):
            sol = optimize_to_targets(
                fits,
                list(self.y),
                starts=op.starts,
                seed=c.campaign.seed,
                bounds={f: tuple(last[f]) for f in names},
            )
            if sol["met_exactly"]:
                break
            opt = sol["optimum"]
            lc = {f: 0.5 * (last[f][0] + last[f][1]) for f in names}
            edge = [f for f in names if abs(opt[f] - lc[f]) >= 0.999 * half[f]]
            if not edge:
                break
            new = {}
            for f in names:
                lo_f, hi_f = float(c.factors[f].low), float(c.factors[f].high)
                a = min(max(opt[f] - half[f], lo_f), hi_f - 2 * half[f])
                new[f] = [max(a, lo_f), min(max(a, lo_f) + 2 * half[f], hi_f)]
            if all(np.allclose(new[f], last[f]) for f in names):
                break  # against the factor ranges: nowhere to go
            cen = {f: 0.5 * (new[f][0] + new[f][1]) for f in names}
            hm = {f: 0.5 * (new[f][1] - new[f][0]) for f in names}
            pm = [
                (
                    f"a{m}.run{i + 1}",
                    camp._point(
                        {f: cen[f] + hm[f] * float(coded[i, j]) for j, f in enumerate(names)}
                    ),
                    0,
                    seed,
                )
                for i in range(edges)
            ] + [(f"a{m}.centre", camp._point(cen), 0, seed)]
            Ym = self.measure("box_behnken", [*pts, *pm])[len(pts) :]
            pts += pm
            Y = np.vstack([Y, Ym])
            for f in names:
                union[f] = [min(union[f][0], new[f][0]), max(union[f][1], new[f][1])]
            X = {f: [p[1][f] for p in pts] for f in names}
            fits = self._fit(
                "box_behnken",
                X,
                Y,
                names,
                model=bb.model,
                coding={f: tuple(union[f]) for f in names},
                reduce=bb.reduce,
            )
            augmented.append(
                {
                    "bracket": new,
                    "edge": edge,
                    "why": (
                        f"the desirability optimum lay on the edge of the design in "
                        f"{', '.join(edge)} without meeting every target (D = "
                        f"{sol['desirability']:.3f}): {edges + 1} runs re-centred on it"
                    ),
                }
            )
            last = new
        self.fits_bbd = fits
        self.search_bounds = {f: tuple(last[f]) for f in names} if augmented else None
        coded_all = [
            [
                (p[1][f] - 0.5 * (union[f][0] + union[f][1])) / (0.5 * (union[f][1] - union[f][0]))
                for f in names
            ]
            for p in pts
        ]
        per = {}
        for j, (t, fr) in enumerate(zip(self.targets, fits)):
            y = self._col(Y, j)
            cy = [v for v in y[edges:n_first] if v is not None]
            per[t.name] = {
                "responses": y,
                "relative_error": [
                    None if v is None else abs(t.measured - v) / t.measured for v in y
                ],
                "fit": fr.to_dict(),
                "centre_responses": cy,
                "replicate_scatter": scatter(cy),
                "warnings": list(fr.warnings),
            }
        p0 = per[self.targets[0].name]
        d = {
            "kind": kind + (f", augmented {len(augmented)} time(s)" if augmented else ""),
            "bracket": union,
            "first_bracket": bracket,
            "bracket_source": src,
            "augmented": augmented,
            "factors": names,
            "coded": coded_all,
            "points": [p[1] for p in pts],
            "labels": [p[0] for p in pts],
            "seeds": [p[3] for p in pts],
            "responses": p0["responses"],
            "relative_error": p0["relative_error"],
            "fit": p0["fit"],
            "centre_responses": p0["centre_responses"],
            "replicate_scatter": p0["replicate_scatter"],
            "warnings": p0["warnings"],
            "per_response": per,
        }
        camp._decide("box_behnken", "done", d)

    def optimization(self) -> None:
        c = self.cfg
        op = c.stages.optimization
        camp = self.camp
        if not op.enabled:
            camp._decide("optimization", "skipped", {"why": "skipped; parameters by hand"})
            return
        t0 = self.targets[0]
        d: dict[str, Any] = {"target_N": t0.measured}
        if op.optimum is not None:
            opt = {f: float(v) for f, v in op.optimum.items()}
            d.update(optimum=opt, why="optimum given by hand", predicted_N=None)
            preds = None
        else:
            sol = optimize_to_targets(
                self.fits_bbd,
                list(self.y),
                starts=op.starts,
                seed=c.campaign.seed,
                bounds=self.search_bounds,
            )
            d.update(sol)
            opt = sol["optimum"]
            preds = sol["per_response_prediction"]
            d["predicted_N"] = preds[0]["predicted"]
            d["ci_N"] = preds[0]["ci"]
            d["pi_N"] = preds[0]["pi"]
        calibrated = camp._point(opt)
        d["calibrated"] = calibrated
        per: dict[str, Any] = {t.name: {} for t in self.targets}
        if preds is not None:
            for t, p in zip(self.targets, preds):
                per[t.name].update(predicted=p["predicted"], ci=p["ci"], pi=p["pi"])
        if op.confirm:
            n = camp._replicated("optimum")
            seed = c.campaign.seed
            pts = [("optimum", calibrated, r, seed + r) for r in range(n)]
            ahead = []
            if c.stages.validation.enabled and c.stages.validation.parameters is None:
                vp = sorted(
                    camp._validation_points(calibrated), key=lambda p: p.test != "compression"
                )
                ahead.append(("validation", vp))
            Y = self.measure("optimization", pts, ahead=ahead)
            for j, t in enumerate(self.targets):
                ys = self._col(Y, j)
                ok = [v for v in ys if v is not None]
                sc = scatter(ok)
                mean = sc["mean"]
                band = t.band(sc["std"], len(ok))
                per[t.name].update(
                    confirmation=ys,
                    simulated=mean,
                    confirmation_scatter=sc,
                    relative_error=None if mean is None else abs(mean - t.measured) / t.measured,
                    band=band,
                    within_band=mean is not None and abs(mean - t.measured) <= band,
                )
            p0 = per[t0.name]
            d["confirmation"] = p0["confirmation"]
            d["simulated_N"] = p0["simulated"]
            d["confirmation_scatter"] = p0["confirmation_scatter"]
            d["relative_error"] = p0["relative_error"]
        d["noise"] = camp._noise_floor(max(1, len(d.get("confirmation") or [])))
        d["per_response"] = per
        camp._decide("optimization", "done", d)

    # ------------------------------------------------------------------ the result
    def _jacobian(self) -> tuple[np.ndarray, list[str], str]:
        """∂F_j/∂u_i in range units at the calibrated point: Box–Behnken fits for the factors
        they hold (at the optimum), the screening fits (first order) for the others."""
        c = self.cfg
        names = c.factor_names
        J = np.zeros((len(self.targets), len(names)))
        src = []
        opt = self.camp.decisions.get("optimization") or {}
        if self.fits_bbd:
            fr0 = self.fits_bbd[0]
            x = np.asarray(opt.get("optimum_coded") or [0.0] * len(fr0.factors), float)
            for j, fr in enumerate(self.fits_bbd):
                g = fr.gradient(x[None, :], coded=True)[0]
                for i, f in enumerate(fr.factors):
                    rng = float(c.factors[f].high - c.factors[f].low)
                    J[j, names.index(f)] = g[i] * rng / float(fr.half[i])
            src.append("response-surface fits at the optimum: " + ", ".join(fr0.factors))
        if self.fits_screen:
            bbd = set(self.fits_bbd[0].factors) if self.fits_bbd else set()
            rest = [f for f in self.fits_screen[0].factors if f not in bbd]
            alpha = c.stages.screening.alpha
            for j, fr in enumerate(self.fits_screen):
                ct = fr.coefficients
                for f in rest:
                    i = list(fr.factors).index(f)
                    rng = float(c.factors[f].high - c.factors[f].low)
                    p = _num(ct.loc[f, "p"]) if f in ct.index else None
                    # a coefficient the screening cannot tell from noise is no evidence of an
                    # effect (extrapolated to the whole range it would be noise magnified)
                    coef = float(ct.loc[f, "coded"]) if (p is not None and p < alpha) else 0.0
                    J[j, names.index(f)] = coef * rng / float(fr.half[i])
            if rest:
                src.append(
                    f"screening fits (first order, effects with p < {alpha:g}): " + ", ".join(rest)
                )
        return J, names, "; ".join(src)

    def responses_summary(self) -> None:
        camp = self.camp
        dec = camp.decisions
        opt = dec.get("optimization") or {}
        per_opt = opt.get("per_response") or {}
        rows = []
        for t in self.targets:
            po = per_opt.get(t.name) or {}
            centre = None
            for stage in ("box_behnken", "screening"):
                cy = ((dec.get(stage) or {}).get("per_response") or {}).get(t.name, {})
                sc = scatter(cy.get("centre_responses") or [])
                if sc["std"] is not None:
                    centre = {"stage": stage, **sc}
                    break
            conf = po.get("confirmation_scatter") or {}
            rows.append(
                {
                    "name": t.name,
                    "test": t.test,
                    "index": t.index,
                    "unit": t.unit,
                    "measured": t.measured,
                    "std_error": t.std_error,
                    "tolerance_percent": t.tolerance_percent,
                    "predicted": po.get("predicted"),
                    "simulated": po.get("simulated"),
                    "n": conf.get("n", 0),
                    "relative_error": po.get("relative_error"),
                    "band": po.get("band"),
                    "within_band": bool(po.get("within_band")),
                    "confirmation": po.get("confirmation"),
                    "cv_confirmation_percent": conf.get("cv_percent"),
                    "cv_centre_percent": None if centre is None else centre["cv_percent"],
                    "centre_replicates": centre,
                    "reach": (self.reach.get("responses") or {}).get(t.name),
                }
            )
        ident = None
        if self.fits_screen or self.fits_bbd:
            J, names, src = self._jacobian()
            bands = [
                r["band"] or t.tolerance_percent / 100 * t.measured
                for r, t in zip(rows, self.targets)
            ]
            ident = identifiability(J, names, bands)
            ident["source"] = src
            ident["why"] += f" (from the {src})"
            for f, v in ident["factors"].items():
                if v["status"] == "undetermined":
                    camp.progress.message(
                        f"warning: {f} is undetermined by the responses (free share "
                        f"{v['free_share']:.2f}); its calibrated value is the base/centre value, "
                        "not an estimate"
                    )
        d = {
            "responses": rows,
            "all_within_band": all(r["within_band"] for r in rows),
            "combined_measure": "S = sum over responses of ((F_j - y_j)/y_j)^2",
            "reach_warnings": self.reach.get("warnings", []),
            "identifiability": ident,
            "why": (
                f"{sum(r['within_band'] for r in rows)} of {len(rows)} responses within their "
                "band at the confirmation"
            ),
        }
        camp._decide("responses", "done", d)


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
