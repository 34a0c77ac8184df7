"""Optimisation and confirmation (paper 2.5.5, 3.4): the calibrated parameters.

Decides the setting in the coded cube whose predicted force equals the target (Derringer–Suich
'target' goal; when the target is met on a surface, its point nearest the design centre), its
prediction and calibration intervals, the confirmation runs' mean and scatter at it, and what
the replicate packings say the optimisation can resolve (the noise floor).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from demcal.calibrate import stages as rules
from demcal.calibrate.multi import optimize_to_targets, scatter
from demcal.calibrate.stage.base import Point, Stage, _num, _scatter, per_test
from demcal.calibrate.stage.validation import validation_points

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


def optimize_to_target(fitres: Any, target: float, *, starts: int = 20, seed: int = 0) -> dict:
    """Settings in the coded cube whose predicted response equals ``target`` (Derringer–Suich
    'target' goal through :func:`demcal.doe.optimize`), the one nearest the centre among ties,
    with the prediction's confidence and prediction intervals and one-factor calibration
    intervals (see :func:`demcal.calibrate.stages.calibration_interval`)."""
    from demcal.doe.optimize import Goal
    from demcal.doe.optimize import optimize as doe_optimize

    names = list(fitres.factors)
    ymin, ymax = float(np.min(fitres.y)), float(np.max(fitres.y))
    notes = []
    if ymin < target < ymax:
        goal = Goal(fitres.response, "target", target)
    else:
        lo, hi = min(ymin, target) - 0.25 * target, max(ymax, target) + 0.25 * target
        goal = Goal(fitres.response, "target", target, low=lo, high=hi)
        notes.append(
            f"the target {target:g} N lies outside the observed responses ({ymin:.4g} to "
            f"{ymax:.4g} N); the desirability limits were widened to {lo:.4g} to {hi:.4g} N"
        )
    res = doe_optimize(fitres, goal, n_starts=starts, seed=seed)
    sols = [
        {
            "coded": [float(row[f"coded_{f}"]) for f in names],
            "actual": [float(row[f]) for f in names],
            "desirability": float(row["desirability"]),
            "predicted_N": float(row[fitres.response]),
        }
        for _, row in res.solutions.iterrows()
    ]
    notes.append(res.message)
    i, why = rules.choose_optimum(sols)
    best = dict(sols[i])
    if best["desirability"] > 1.0 - 1e-6 and len(names) > 1:
        # the target is met on a surface: take its point nearest the design centre
        near = rules.nearest_on_target(
            lambda X: fitres.predict(X, coded=True), best["coded"], target
        )
        if near is not None:
            best["coded"] = list(near)
            why += "; then moved along the target surface to its point nearest the design centre"
    x = np.asarray(best["coded"], float)[None, :]
    iv = fitres.interval(x, coded=True).iloc[0]
    act = fitres.to_actual(x)[0]
    opt = {f: float(v) for f, v in zip(names, act)}

    def ci(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = fitres.interval(X, coded=True)
        return t["ci_low"].to_numpy(), t["ci_high"].to_numpy()

    intervals = {}
    for j, f in enumerate(names):
        lo, hi = rules.calibration_interval(ci, best["coded"], j, target)
        if lo is None:
            intervals[f] = None
        else:
            a = fitres.centre[j] + fitres.half[j] * lo
            b = fitres.centre[j] + fitres.half[j] * hi
            intervals[f] = [float(a), float(b)]
    return {
        "optimum": opt,
        "optimum_coded": [float(v) for v in best["coded"]],
        "predicted_N": float(iv["predicted"]),
        "ci_N": [_num(iv["ci_low"]), _num(iv["ci_high"])],
        "pi_N": [_num(iv["pi_low"]), _num(iv["pi_high"])],
        "desirability": float(best["desirability"]),
        "n_solutions": len(sols),
        "solutions": sols[:10],
        "why": why,
        "intervals": intervals,
        "surface": bool(res.surface),
        "optimizer_notes": notes,
    }


def noise_floor(ctx: Campaign, n_confirm: int) -> dict[str, Any]:
    """What the replicate packings say the optimisation can resolve: the model's scatter s
    (replicates at the Box–Behnken centre, else the screening centre), the least difference
    between two single runs that is not noise, 2 √2 s, and the target band the confirmation
    mean of ``n_confirm`` packings allows, 2 s / √n (diagnostics.COVERAGE = 2)."""
    from demcal.calibrate.diagnostics import COVERAGE

    for stage in ("box_behnken", "screening"):
        ys = [v for v in (ctx.decisions.get(stage) or {}).get("centre_responses") or []]
        sc = _scatter(ys)
        if sc["std"] is not None:
            s = float(sc["std"])
            return {
                "source": f"{stage} centre replicates",
                "n": sc["n"],
                "std_N": s,
                "cv_percent": sc["cv_percent"],
                "least_difference_N": COVERAGE * math.sqrt(2.0) * s,
                "target_band_N": COVERAGE * s / math.sqrt(n_confirm),
                "n_confirm": n_confirm,
            }
    return {"source": None, "std_N": None, "least_difference_N": None, "target_band_N": None}


class Optimization(Stage):
    """One response: the optimum of the Box–Behnken fit at the target, its confirmation."""

    name = "optimization"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.optimization.enabled

    def skipped(self, ctx: Campaign) -> dict[str, Any]:
        return {"why": "skipped; parameters by hand"}

    def plan(self, ctx: Campaign) -> int | None:
        c = ctx.cfg
        if not (c.stages.optimization.enabled and c.stages.optimization.confirm):
            return None
        return c.campaign.replicates if "optimum" in c.campaign.replicate_at else 1

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        op = c.stages.optimization
        d: dict[str, Any] = {"target_N": ctx.target}
        if op.optimum is not None:
            opt = {f: float(v) for f, v in op.optimum.items()}
            d.update(optimum=opt, why="optimum given by hand", predicted_N=None)
        else:
            fitres = ctx._fit_bbd
            sol = optimize_to_target(fitres, ctx.target, starts=op.starts, seed=c.campaign.seed)
            d.update(sol)
            opt = sol["optimum"]
        calibrated = ctx._point(opt)
        d["calibrated"] = calibrated
        if op.confirm:
            n = ctx._replicated("optimum")
            seed = c.campaign.seed
            pts = [Point("optimum", calibrated, ctx.calib_test, r, seed + r) for r in range(n)]
            ahead = []
            if c.stages.validation.enabled and c.stages.validation.parameters is None:
                # the validation runs need only the calibrated point: run them with these
                vp = sorted(
                    validation_points(ctx, calibrated), key=lambda p: p.test != "compression"
                )
                ahead.append(("validation", vp))  # the long whole-bulb compression first
            res = ctx.evaluate("optimization", pts, ahead=ahead)
            ys = [ctx._response(r) for r in res]
            ok = [v for v in ys if v is not None]
            d["confirmation"] = ys
            d["simulated_N"] = float(np.mean(ok)) if ok else None
            d["confirmation_scatter"] = _scatter(ok)
            d["relative_error"] = abs(ctx.target - d["simulated_N"]) / ctx.target if ok else None
        d["noise"] = noise_floor(ctx, max(1, len(d.get("confirmation") or [])))
        return d


class MultiOptimization(Optimization):
    """Several responses: Derringer–Suich with a target goal per response (overall
    desirability the geometric mean); among settings that meet every target the one nearest the
    design centre; confirmation runs on every test, each response checked against its band
    max(2 √(se_j² + s_j²/n), tolerance_j % · y_j)."""

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        return per_test(ctx, super().plan(ctx))

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        c = ch.cfg
        op = c.stages.optimization
        t0 = ch.targets[0]
        d: dict[str, Any] = {"target_N": t0.measured}
        if op.optimum is not None:
            opt = {f: float(v) for f, v in op.optimum.items()}
            d.update(optimum=opt, why="optimum given by hand", predicted_N=None)
            preds = None
        else:
            sol = optimize_to_targets(
                ch.fits_bbd,
                list(ch.y),
                starts=op.starts,
                seed=c.campaign.seed,
                bounds=ch.search_bounds,
            )
            d.update(sol)
            opt = sol["optimum"]
            preds = sol["per_response_prediction"]
            d["predicted_N"] = preds[0]["predicted"]
            d["ci_N"] = preds[0]["ci"]
            d["pi_N"] = preds[0]["pi"]
        calibrated = camp._point(opt)
        d["calibrated"] = calibrated
        per: dict[str, Any] = {t.name: {} for t in ch.targets}
        if preds is not None:
            for t, p in zip(ch.targets, preds):
                per[t.name].update(predicted=p["predicted"], ci=p["ci"], pi=p["pi"])
        if op.confirm:
            n = camp._replicated("optimum")
            seed = c.campaign.seed
            pts = [("optimum", calibrated, r, seed + r) for r in range(n)]
            ahead = []
            if c.stages.validation.enabled and c.stages.validation.parameters is None:
                vp = sorted(
                    validation_points(camp, calibrated), key=lambda p: p.test != "compression"
                )
                ahead.append(("validation", vp))
            Y = ch.measure("optimization", pts, ahead=ahead)
            for j, t in enumerate(ch.targets):
                ys = ch._col(Y, j)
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
        d["noise"] = noise_floor(camp, max(1, len(d.get("confirmation") or [])))
        d["per_response"] = per
        return d
