"""The reach of each response over the factor box when the single-factor stage is skipped
(multi-response chain only): a seeded Latin-hypercube pre-design of max(4, k + 2) points, one
linear fit per response, reach b0 ± Σ|b_i| (coded ±1); a measured value outside it is a
warning, with its numbers, before the main runs; with two or more responses, the joint reach
(:mod:`demcal.calibrate.reach`, which holds its numerics) of those fits.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from demcal.calibrate.stage.base import Stage, per_test

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


class Reach(Stage):
    """Runs only when the single-factor tests did not give the reach already."""

    name = "reach"

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        c = ctx.cfg
        if c.stages.single_factor.enabled:
            return None
        return per_test(ctx, max(4, len(c.factor_names) + 2))

    def run(self, ctx: Campaign) -> None:
        if "single_factor" in self.chain.reach_done():
            return
        super().run(ctx)

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        """Single-factor stage skipped: a seeded Latin-hypercube pre-design of max(4, k + 2) points
        over the factor box, one linear fit per response, reach b0 ± Σ|b_i| (coded ±1)."""
        from scipy.stats import qmc

        camp, ch = ctx, self.chain
        c = ch.cfg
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
        Y = ch.measure("reach", pts)
        coding = {f: (float(c.factors[f].low), float(c.factors[f].high)) for f in names}
        fits = ch._fit(
            "reach",
            {f: list(X[:, i]) for i, f in enumerate(names)},
            Y,
            names,
            model="linear",
            coding=coding,
        )
        rows = {}
        for j, (t, fr) in enumerate(zip(ch.targets, fits)):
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
        if len(ch.targets) > 1:
            from demcal.calibrate.reach import joint_reach, linear_predictor

            coefs = [{str(i): float(v) for i, v in fr.coefficients["coded"].items()} for fr in fits]
            pred, lo_c, hi_c = linear_predictor(coefs, names)
            joint = joint_reach(
                pred,
                lo_c,
                hi_c,
                names,
                {t.name: t.measured for t in ch.targets},
                {t.name: t.tolerance_percent for t in ch.targets},
                {t.name: ch._col(Y, j) for j, t in enumerate(ch.targets)},
                f"a {n}-point Latin-hypercube pre-design, linear fits",
                seed=seed,
                decode=lambda xc: lo + (np.asarray(xc) + 1.0) / 2.0 * (hi - lo),
            )
        ch._set_reach(rows, "pre_design", joint)
        return {
            "points": [p[1] for p in pts],
            "responses": Y.tolist(),
            "reach": rows,
            "joint_reach": joint,
            "why": f"reach of each response from {n} space-filling runs",
        }
