"""Two-level screening (paper 2.5.3, 3.2): which factors matter.

A two-level design at the screening levels (default: a resolution-IV 2^(6−2) with minimum
aberration, 16 runs, plus centre points) and a first-order model in coded units. Decides the
significant factors (p < α; when none is, the ``fallback_count`` with the largest |t|: rule
:func:`~demcal.calibrate.stages.significant_factors`), or takes them from the config.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from demcal.calibrate import stages as rules
from demcal.calibrate.config import CampaignConfig
from demcal.calibrate.stage.base import Point, Stage, _fit_or_explain, _num, per_test

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


def screening_levels(ctx: Campaign) -> dict[str, list[float]]:
    """Each factor's (low, high) for the screening design: the config's levels, the factor
    ranges, or the single-factor stage's screening levels."""
    c = ctx.cfg
    sc = c.stages.screening
    if isinstance(sc.levels, dict):
        lv = {f: list(v) for f, v in sc.levels.items()}
    elif sc.levels == "ranges":
        lv = {}
    else:
        lv = dict(ctx.decisions["single_factor"]["screening_levels"])
    out = {}
    for f in c.factor_names:
        if f in lv:
            out[f] = [float(lv[f][0]), float(lv[f][1])]
        else:
            out[f] = [float(c.factors[f].low), float(c.factors[f].high)]
    return out


def screening_design(cfg: CampaignConfig, fac: dict[str, tuple[float, float]]) -> Any:
    """The two-level screening design of ``[stages.screening]`` over ``fac`` (factor ->
    (low, high)): full, Plackett–Burman, or the fractional factorial (the user's generators or
    the minimum-aberration default)."""
    from demcal.doe.designs import fractional_factorial, full_factorial, plackett_burman

    sc = cfg.stages.screening
    k = len(fac)
    if sc.design == "full" or (
        sc.design == "fractional" and rules.default_fraction(k) == 0 and not sc.generators
    ):
        return full_factorial(fac)
    if sc.design == "plackett_burman":
        return plackett_burman(fac)
    if sc.generators:
        return fractional_factorial(fac, sc.generators)
    return fractional_factorial(fac, n_fraction=rules.default_fraction(k))


def _design_runs(ctx: Campaign) -> tuple[Any, ...]:
    """The screening design of both chains: the factors, their two levels, the design and its
    runs as (label, full parameter point) in design order."""
    c = ctx.cfg
    levels = screening_levels(ctx)
    names = c.factor_names
    fac = {f: (levels[f][0], levels[f][1]) for f in names}
    design = screening_design(c, fac)
    act = design.actual
    runs = [
        (f"run{i + 1}", ctx._point({f: float(act[f].iloc[i]) for f in names}))
        for i in range(design.n_runs)
    ]
    return names, levels, fac, design, runs


class Screening(Stage):
    """One response: the design, a first-order fit and its ANOVA, the significant factors."""

    name = "screening"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.screening.enabled

    def skipped(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        sig = c.stages.screening.significant or c.stages.steepest_ascent.factors
        return {"significant": list(sig or []), "why": "skipped; significant factors by hand"}

    def plan(self, ctx: Campaign) -> int | None:
        c = ctx.cfg
        sc = c.stages.screening
        if not sc.enabled:
            return None
        k_screen = len(c.factor_names)
        p = rules.default_fraction(k_screen) if sc.design == "fractional" else 0
        if sc.design == "plackett_burman":
            n = 4 * (k_screen // 4 + 1)
        else:
            n = 2 ** (k_screen - p)
        nc = sc.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        return n + nc

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        sc = c.stages.screening
        names, levels, fac, design, runs = _design_runs(ctx)
        seed = c.campaign.seed
        pts = [Point(lab, pt, ctx.calib_test, 0, seed) for lab, pt in runs]
        nc = sc.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        centre = {f: 0.5 * (levels[f][0] + levels[f][1]) for f in names}
        for r in range(nc):
            pts.append(Point("centre", ctx._point(centre), ctx.calib_test, r, seed + r))
        res = ctx.evaluate("screening", pts)
        y = [ctx._response(r) for r in res]
        coded = np.vstack([design.coded, np.zeros((nc, len(names)))])
        rows = pd.DataFrame(
            {f: [p.values[f] for p in pts] for f in names}
            | {"F": [np.nan if v is None else v for v in y]}
        )
        fitres = _fit_or_explain("screening", rows, names, model="linear", coding=fac)
        ct = fitres.coefficients
        pv = {f: _num(ct.loc[f, "p"]) if f in ct.index else None for f in names}
        tv = {f: _num(ct.loc[f, "t"]) if f in ct.index else None for f in names}
        bv = {f: _num(ct.loc[f, "coded"]) if f in ct.index else None for f in names}
        if sc.significant is not None:
            sig, why = list(sc.significant), "significant factors given by hand"
        else:
            sig, why = rules.significant_factors(
                pv, tv, sc.alpha, sc.fallback_count, sc.max_significant
            )
        centre_y = [v for v in y[design.n_runs :] if v is not None]
        d = {
            "design": design.to_dict(),
            "levels": levels,
            "coded": coded.tolist(),
            "points": [p.values for p in pts],
            "labels": [p.label for p in pts],
            "seeds": [p.seed for p in pts],
            "responses": y,
            "fit": fitres.to_dict(),
            "p_values": pv,
            "t_values": tv,
            "coefficients_coded": bv,
            "alpha": sc.alpha,
            "df_residual": int(fitres.df_res),
            "significant": sig,
            "why": why,
            "centre": centre,
            "centre_responses": centre_y,
            "warnings": list(fitres.warnings),
        }
        return d


class MultiScreening(Screening):
    """Several responses: a first-order fit and Type III ANOVA per response; significant =
    significant for any response (largest |t| first)."""

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        return per_test(ctx, super().plan(ctx))

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        c = ch.cfg
        sc = c.stages.screening
        names, levels, fac, design, runs = _design_runs(camp)
        seed = c.campaign.seed
        pts = [(lab, pt, 0, seed) for lab, pt in runs]
        nc = sc.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        centre = {f: 0.5 * (levels[f][0] + levels[f][1]) for f in names}
        for r in range(nc):
            pts.append(("centre", camp._point(centre), r, seed + r))
        Y = ch.measure("screening", pts)
        X = {f: [p[1][f] for p in pts] for f in names}
        fits = ch._fit("screening", X, Y, names, model="linear", coding=fac)
        ch.fits_screen = fits
        per: dict[str, Any] = {}
        best_t: dict[str, float] = {}
        sig_any: list[str] = []
        for j, (tg, fr) in enumerate(zip(ch.targets, fits)):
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
            y = ch._col(Y, j)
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
                f"{t.name}: {', '.join(per[t.name]['significant']) or 'none'}" for t in ch.targets
            )
            if sc.max_significant is not None and len(sig) > sc.max_significant:
                why += f"; the {sc.max_significant} with the largest |t| go on"
                sig = sig[: sc.max_significant]
        p0 = per[ch.targets[0].name]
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
        return d
