"""Validation (paper 3.5, Table 9): the calibrated parameters in the other tests.

Shear with each blade and compression at the calibrated point (from the optimisation or given by
hand); decides nothing new but records, per test, the simulated index beside the measured one
with the relative error (and, with ``validation.replicates`` > 1, the replicate packings'
intervals), and the compression's modulus and deformation at rupture.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from demcal.calibrate.config import validation_tests
from demcal.calibrate.stage.base import Point, Stage, _intervals, _mean_or_none

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign

#: validation.fresh_packings: the validation's seeds start this far above the campaign seed, away
#: from every replicate seed a campaign uses (seed ... seed + replicates - 1)
VALIDATION_SEED_OFFSET = 1000


def validation_points(ctx: Campaign, calibrated: dict[str, float]) -> list[Point]:
    """``validation.replicates`` runs per validation test at the calibrated parameters:
    seeds from the campaign seed, or (``fresh_packings``) from campaign.seed +
    VALIDATION_SEED_OFFSET, packings no other stage uses."""
    va = ctx.cfg.validation
    seed0 = ctx.cfg.campaign.seed + (VALIDATION_SEED_OFFSET if va.fresh_packings else 0)
    return [
        Point(t, calibrated, t, k, seed0 + k)
        for t in validation_tests(ctx.cfg)
        for k in range(va.replicates)
    ]


class Validation(Stage):
    """Both chains: every validation test at the calibrated parameters (the optimisation's
    confirmation already ran them when it could)."""

    name = "validation"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.validation.enabled

    def plan(self, ctx: Campaign) -> int | None:
        c = ctx.cfg
        if not c.stages.validation.enabled:
            return None
        return len(validation_tests(c)) * c.validation.replicates

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        va = c.stages.validation
        if va.parameters is not None:
            calibrated = ctx._point(va.parameters)
            src = "given by hand"
        else:
            calibrated = ctx.decisions["optimization"]["calibrated"]
            src = "from the optimisation"
        tests = validation_tests(c)
        pts = validation_points(ctx, calibrated)
        res = ctx.evaluate("validation", pts)
        meas = c.validation.measured
        table = {}
        for t in tests:
            inds = [ind for p, ind in zip(pts, res) if p.test == t]
            sims = [ctx._response(ind, t) for ind in inds]
            sim = sims[0] if len(sims) == 1 else _mean_or_none(sims)
            key = "compression_rupture_N" if t == "compression" else f"{t}_N"
            m = getattr(meas, key, None)
            if m is None:  # [[responses]]: a response of this test gives its measured value
                m = next((r.measured for r in c.responses if r.test_name == t), None)
            table[t] = {
                "simulated": sim,
                "measured": m,
                "rel_error": (abs(sim - m) / m) if (sim is not None and m) else None,
                "index": ctx.resolver.index(t),
            }
            if len(sims) > 1:
                table[t].update(_intervals(sims))
                table[t]["seeds"] = [p.seed for p in pts if p.test == t]
        decision = {"parameters": calibrated, "source": src, "tests": table}
        if "compression" in tests:
            decision["compression_details"] = self._compression_details(
                ctx, next(ind for p, ind in zip(pts, res) if p.test == "compression"), calibrated
            )
        return decision

    def _compression_details(
        self, ctx: Campaign, ind: dict[str, Any] | None, calibrated: dict[str, float]
    ) -> dict[str, dict[str, Any]]:
        """The calibrated model's compression beyond its index: the elastic modulus by the lab's
        Eq. 2 reduction and the deformation at rupture, each beside its measured value (the
        modulus defaults to the specimen material's, the lab's measurement)."""
        meas = ctx.cfg.validation.measured
        e_meas = meas.elastic_modulus_MPa
        if e_meas is None:
            exp = ctx.resolver.task("compression", calibrated, ctx.cfg.campaign.seed)[2]
            cfg = exp.get("experiment") or {}
            mat = (cfg.get("materials") or {}).get((cfg.get("specimen") or {}).get("material"))
            e_meas = None if not mat else mat.get("elastic_modulus_MPa")
        ind = ind or {}
        d_rup = ind.get("deformation_at_rupture_m")
        rows = {
            "elastic_modulus": (ind.get("virtual_elastic_modulus_MPa"), e_meas, "MPa"),
            "elastic_modulus_slope": (ind.get("virtual_elastic_modulus_slope_MPa"), e_meas, "MPa"),
            "deformation_at_rupture": (
                None if d_rup is None else 1e3 * float(d_rup),
                meas.compression_deformation_mm,
                "mm",
            ),
        }
        out = {}
        for k, (sim, m, unit) in rows.items():
            out[k] = {
                "simulated": None if sim is None else float(sim),
                "measured": m,
                "unit": unit,
                "rel_error": (abs(sim - m) / m) if (sim is not None and m) else None,
            }
        return out
