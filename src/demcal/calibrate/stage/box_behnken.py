"""The response surface (paper 2.5.5, 3.4): a Box–Behnken design on the bracket.

Coded ±1 = the bracket's ends, with centre points (face-centred central composite for two
factors, three levels for one); decides the fitted model (quadratic by default, reduced as the
config asks) and the centre replicates' scatter, the model's own noise.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from demcal.calibrate.config import CampaignConfig
from demcal.calibrate.multi import optimize_to_targets, scatter
from demcal.calibrate.stage.base import Point, Stage, _fit_or_explain, _scatter, per_test
from demcal.results.factors import factor_order

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


def rsm_design(fac: dict[str, tuple[float, float]]) -> tuple[str, np.ndarray]:
    """The response-surface design's kind and coded edge points (no centre points) over
    ``fac``: Box–Behnken for 3+ factors, face-centred central composite for 2, three levels
    (the ends here; the centre runs are added by the caller) for 1."""
    from demcal.doe.designs import box_behnken, central_composite

    k = len(fac)
    if k >= 3:
        return "Box–Behnken", np.asarray(box_behnken(fac, n_center=0).coded, float)
    if k == 2:
        return (
            "face-centred central composite (a Box–Behnken design needs 3 factors)",
            np.asarray(central_composite(fac, face="faced", n_center=0).coded, float),
        )
    return "three-level design (one factor)", np.array([[-1.0], [1.0]])


def _design_size(cfg: CampaignConfig) -> tuple[int, int]:
    """Edge points and centre runs of the response-surface design, before anything runs."""
    st = cfg.stages
    if st.box_behnken.bracket is not None:
        k = len(st.box_behnken.bracket)
    elif st.steepest_ascent.factors is not None:
        k = len(st.steepest_ascent.factors)
    elif st.screening.significant is not None:
        k = len(st.screening.significant)
    else:
        k = min(st.screening.max_significant or 3, len(cfg.factor_names))
    edges = {1: 2, 2: 8}.get(k, 2 * k * (k - 1) if k != 3 else 12)
    nc = st.box_behnken.center_points
    if "center" in cfg.campaign.replicate_at:
        nc = max(nc, cfg.campaign.replicates)
    return edges, nc


def _bracket_setup(c: Any, decisions: dict[str, Any]) -> tuple[Any, ...]:
    """The design's bracket, shared by both chains: the user's or the steepest-ascent path's,
    where it came from, its factors, their (low, high) and the centre points (at least the
    campaign's replicates when it replicates at the centre)."""
    bb = c.stages.box_behnken
    if bb.bracket is not None:
        bracket = {f: [float(v[0]), float(v[1])] for f, v in bb.bracket.items()}
        src = "given by hand"
    else:
        bracket = decisions["steepest_ascent"]["bracket"]
        src = "from the steepest-ascent path"
    names = factor_order(bracket)
    fac = {f: (bracket[f][0], bracket[f][1]) for f in names}
    nc = bb.center_points
    if "center" in c.campaign.replicate_at:
        nc = max(nc, c.campaign.replicates)
    return bracket, src, names, fac, nc


class BoxBehnken(Stage):
    """One response: the design over the bracket, its fit (kept for the optimisation)."""

    name = "box_behnken"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.box_behnken.enabled

    def skipped(self, ctx: Campaign) -> dict[str, Any]:
        return {"why": "skipped; optimum by hand"}

    def plan(self, ctx: Campaign) -> int | None:
        if not self.enabled(ctx):
            return None
        edges, nc = _design_size(ctx.cfg)
        return edges + nc

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        bb = c.stages.box_behnken
        bracket, src, names, fac, nc = _bracket_setup(c, ctx.decisions)
        k = len(names)
        kind, coded = rsm_design(fac)
        edges = coded.shape[0]
        centre = {f: 0.5 * (bracket[f][0] + bracket[f][1]) for f in names}
        half = {f: 0.5 * (bracket[f][1] - bracket[f][0]) for f in names}
        seed = c.campaign.seed
        pts = []
        for i in range(edges):
            vals = {f: centre[f] + half[f] * float(coded[i, j]) for j, f in enumerate(names)}
            pts.append(Point(f"run{i + 1}", ctx._point(vals), ctx.calib_test, 0, seed))
        for r in range(nc):
            pts.append(Point("centre", ctx._point(centre), ctx.calib_test, r, seed + r))
        res = ctx.evaluate("box_behnken", pts)
        y = [ctx._response(r) for r in res]
        all_coded = np.vstack([coded, np.zeros((nc, k))])
        rows = pd.DataFrame(
            {f: [p.values[f] for p in pts] for f in names}
            | {"F": [np.nan if v is None else v for v in y]}
        )
        fitres = _fit_or_explain(
            "box_behnken", rows, names, model=bb.model, coding=fac, reduce=bb.reduce
        )
        e = [None if v is None else abs(ctx.target - v) / ctx.target for v in y]
        centre_y = [v for v in y[edges:] if v is not None]
        d = {
            "kind": kind,
            "bracket": bracket,
            "bracket_source": src,
            "factors": names,
            "coded": all_coded.tolist(),
            "points": [p.values for p in pts],
            "labels": [p.label for p in pts],
            "seeds": [p.seed for p in pts],
            "responses": y,
            "relative_error": e,
            "fit": fitres.to_dict(),
            "centre_responses": centre_y,
            "replicate_scatter": _scatter(centre_y),
            "warnings": list(fitres.warnings),
        }
        ctx._fit_bbd = fitres
        return d


class MultiBoxBehnken(BoxBehnken):
    """Several responses: a quadratic fit and ANOVA per response; when the desirability optimum
    lies on the design's edge without meeting every target, up to ``augment`` more designs
    re-centred on it (docs/campaign.md §2b), every fit on all runs."""

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        if not self.enabled(ctx):
            return None
        edges, nc = _design_size(ctx.cfg)
        # at most: the augmented designs (docs/campaign.md §2b)
        return per_test(ctx, edges + nc + ctx.cfg.stages.box_behnken.augment * (edges + 1))

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        c = ch.cfg
        bb = c.stages.box_behnken
        bracket, src, names, fac, nc = _bracket_setup(c, camp.decisions)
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
        Y = ch.measure("box_behnken", pts)
        n_first = len(pts)
        X = {f: [p[1][f] for p in pts] for f in names}
        fits = ch._fit("box_behnken", X, Y, names, model=bb.model, coding=fac, reduce=bb.reduce)
        # augmentation: a desirability optimum on the last design's edge that does not meet
        # every target -> one more design of the same size re-centred on it, fit on every run
        union = {f: list(bracket[f]) for f in names}
        last = {f: list(bracket[f]) for f in names}
        augmented: list[dict[str, Any]] = []
        op = c.stages.optimization
        reachable = all(r.get("inside", True) for r in (ch.reach.get("responses") or {}).values())
        moves = bb.augment if (op.enabled and op.optimum is None and reachable) else 0
        for m in range(1, moves + 1):
            sol = optimize_to_targets(
                fits,
                list(ch.y),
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
            Ym = ch.measure("box_behnken", [*pts, *pm])[len(pts) :]
            pts += pm
            Y = np.vstack([Y, Ym])
            for f in names:
                union[f] = [min(union[f][0], new[f][0]), max(union[f][1], new[f][1])]
            X = {f: [p[1][f] for p in pts] for f in names}
            fits = ch._fit(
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
        ch.fits_bbd = fits
        ch.search_bounds = {f: tuple(last[f]) for f in names} if augmented else None
        coded_all = [
            [
                (p[1][f] - 0.5 * (union[f][0] + union[f][1])) / (0.5 * (union[f][1] - union[f][0]))
                for f in names
            ]
            for p in pts
        ]
        per = {}
        for j, (t, fr) in enumerate(zip(ch.targets, fits)):
            y = ch._col(Y, j)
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
        p0 = per[ch.targets[0].name]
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
        return d
