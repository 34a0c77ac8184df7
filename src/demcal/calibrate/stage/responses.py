"""What the responses say at the end of the multi-response chain: per response measured,
simulated (confirmation mean), n, relative error, band, CV at the centre and at the
confirmation, reach; and what the responses determine
(:func:`~demcal.calibrate.multi.identifiability`), with a warning for each factor none of them
determines.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from demcal.calibrate.multi import _num, identifiability, scatter
from demcal.calibrate.stage.base import Stage

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


class Responses(Stage):
    """The multi-response chain's last stage: the per-response table, identifiability."""

    name = "responses"

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        dec = camp.decisions
        opt = dec.get("optimization") or {}
        per_opt = opt.get("per_response") or {}
        rows = []
        for t in ch.targets:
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
                    "reach": (ch.reach.get("responses") or {}).get(t.name),
                }
            )
        ident = None
        if ch.fits_screen or ch.fits_bbd:
            J, names, src = self._jacobian(camp)
            bands = [
                r["band"] or t.tolerance_percent / 100 * t.measured
                for r, t in zip(rows, ch.targets)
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
            "reach_warnings": ch.reach.get("warnings", []),
            "identifiability": ident,
            "why": (
                f"{sum(r['within_band'] for r in rows)} of {len(rows)} responses within their "
                "band at the confirmation"
            ),
        }
        return d

    def _jacobian(self, camp: Campaign) -> tuple[np.ndarray, list[str], str]:
        """∂F_j/∂u_i in range units at the calibrated point: Box–Behnken fits for the factors
        they hold (at the optimum), the screening fits (first order) for the others."""
        ch = self.chain
        c = ch.cfg
        names = c.factor_names
        J = np.zeros((len(ch.targets), len(names)))
        src = []
        opt = camp.decisions.get("optimization") or {}
        if ch.fits_bbd:
            fr0 = ch.fits_bbd[0]
            x = np.asarray(opt.get("optimum_coded") or [0.0] * len(fr0.factors), float)
            for j, fr in enumerate(ch.fits_bbd):
                g = fr.gradient(x[None, :], coded=True)[0]
                for i, f in enumerate(fr.factors):
                    rng = float(c.factors[f].high - c.factors[f].low)
                    J[j, names.index(f)] = g[i] * rng / float(fr.half[i])
            src.append("response-surface fits at the optimum: " + ", ".join(fr0.factors))
        if ch.fits_screen:
            bbd = set(ch.fits_bbd[0].factors) if ch.fits_bbd else set()
            rest = [f for f in ch.fits_screen[0].factors if f not in bbd]
            alpha = c.stages.screening.alpha
            for j, fr in enumerate(ch.fits_screen):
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
