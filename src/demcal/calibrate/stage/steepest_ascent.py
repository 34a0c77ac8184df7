"""Steepest ascent (paper 2.5.4, 3.3): the bracket the response surface is fitted on.

From the start (default the screening centre) along Δx_i = b_i/|b_j|·Δx_j (coded; j the factor
with the largest |b|), or the user's step; ascent when the response at the start is below the
target, descent when above, until a step passes the target. Decides the centre step (of that
step and the one before, the one nearer the target: rule
:func:`~demcal.calibrate.stages.find_bracket`) and the bracket, the step before to the step
after it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from demcal.calibrate import stages as rules
from demcal.calibrate.multi import _clean, combined_error
from demcal.calibrate.stage.base import Point, Stage, per_test
from demcal.results.factors import factor_order

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


def _path_setup(c: Any, decisions: dict[str, Any]) -> tuple[Any, ...]:
    """The path's factors and start, shared by both chains: the screening decision, the
    factors (the user's, else the significant ones), their levels, :class:`Factor` objects and
    the start (the user's, else the screening centre, else the base point)."""
    from demcal.doe.designs import Factor

    sa = c.stages.steepest_ascent
    scr = decisions.get("screening", {})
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
    return scr, names, lv, factors, start


def _next_batch(
    m_next: int, batch: int, max_steps: int, at: Any
) -> tuple[list[int], int, int | None]:
    """The next path steps to run together: up to ``batch`` from ``m_next`` on, ending early at
    the first step ``at(m)`` clips to the factor ranges (returned as the boundary)."""
    ms: list[int] = []
    boundary = None
    while len(ms) < batch and m_next <= max_steps:
        ms.append(m_next)
        clipped = at(m_next)[1]
        m_next += 1
        if clipped:
            boundary = ms[-1]
            break
    return ms, m_next, boundary


class SteepestAscent(Stage):
    """One response: the path, the step that passes the target, the bracket."""

    name = "steepest_ascent"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.steepest_ascent.enabled

    def skipped(self, ctx: Campaign) -> dict[str, Any]:
        return {"why": "skipped; bracket by hand"}

    def plan(self, ctx: Campaign) -> int | None:
        sa = ctx.cfg.stages.steepest_ascent
        return sa.max_steps + 1 if sa.enabled else None

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        from demcal.doe.designs import steepest_path

        c = ctx.cfg
        sa = c.stages.steepest_ascent
        scr, names, lv, factors, start = _path_setup(c, ctx.decisions)
        seed = c.campaign.seed
        ys: dict[int, float | None] = {}
        pts_at: dict[int, dict[str, float]] = {}

        def run_steps(ms: list[int]) -> None:
            for m in ms:
                pts_at[m] = at(m)[0]
            order = sorted(pts_at)
            pts = [Point(f"step{m}", ctx._point(pts_at[m]), ctx.calib_test, 0, seed) for m in order]
            for m, r in zip(order, ctx.evaluate("steepest_ascent", pts)):
                ys[m] = ctx._response(r)

        step_vec: dict[str, float] = {}

        def at(m: int) -> tuple[dict[str, float], bool]:
            raw = {f: start[f] + m * step_vec.get(f, 0.0) for f in names}
            cl = {f: min(max(v, c.factors[f].low), c.factors[f].high) for f, v in raw.items()}
            return cl, any(cl[f] != raw[f] for f in names)

        # the start first: which side of the target it is on sets ascent or descent
        run_steps([0])
        y0 = ys[0]
        if sa.step is not None:
            path_kw: dict[str, Any] = {"steps": {f: sa.step.get(f, 0.0) for f in names}}
            rule = "the user's step (actual units)"
            descent = False
            why_dir = "the user's step"
        else:
            b = {f: scr["coefficients_coded"][f] or 0.0 for f in names}
            path_kw = {"coefficients": b, "key_step": sa.key_step_coded}
            rule = (
                f"dx_i = b_i/|b_j|*dx_j from the screening fit (coded units of the screening "
                f"design), key step {sa.key_step_coded:g} coded"
            )
            if y0 is None:
                y0p = float(scr["fit"]["coefficients"]["coded"]["Intercept"])
                descent = y0p > ctx.target
                why_dir = f"the start failed; the screening fit's mean {y0p:.4g} N decides"
            else:
                descent = y0 > ctx.target
                why_dir = f"the response at the start is {y0:.4g} N"
            why_dir += (
                f", {'above' if descent else 'below'} the target {ctx.target:g} N: "
                f"{'descent' if descent else 'ascent'}"
            )
        path = steepest_path(factors, start=start, n_steps=2, descent=descent, **path_kw)
        step_vec.update({f: float(path.info["step_actual"][f]) for f in names})
        batch = sa.batch or max(1, ctx.executor.workers)
        m_next, boundary = 1, None
        k, cidx, why = rules.find_bracket([ys[0]], ctx.target)
        while m_next <= sa.max_steps and boundary is None:
            ms, m_next, boundary = _next_batch(m_next, batch, sa.max_steps, at)
            run_steps(ms)
            k, cidx, why = rules.find_bracket([ys[m] for m in range(m_next)], ctx.target)
            if k is not None and cidx + 1 < m_next:
                break
        # the steps either side of the centre step
        need = [m for m in (cidx - 1, cidx + 1) if m not in ys]
        if boundary is not None:
            need = [m for m in need if m <= boundary]
        if need:
            run_steps(need)
        lo_m = cidx - 1
        hi_m = cidx + 1 if (cidx + 1) in pts_at else cidx
        bracket = {}
        for f in names:
            a, b2 = pts_at[lo_m][f], pts_at[hi_m][f]
            lo, hi = min(a, b2), max(a, b2)
            if not lo < hi:
                lo, hi = float(lv[f][0]), float(lv[f][1])
            bracket[f] = [lo, hi]
        order = sorted(ys)
        d = {
            "factors": names,
            "start": start,
            "rule": rule,
            "direction": why_dir,
            "step_actual": step_vec,
            "step_coded": path.info.get("step_coded"),
            "step_numbers": order,
            "steps": [pts_at[m] for m in order],
            "responses": [ys[m] for m in order],
            "passed_at": k,
            "centre_step": cidx,
            "why": why,
            "boundary_at_step": boundary,
            "bracket": bracket,
            "centre": pts_at[cidx],
        }
        if boundary is not None and k is None:
            d["why"] += f"; the path reached the factor ranges' limit at step {boundary}"
        return d


class MultiSteepestAscent(SteepestAscent):
    """Several responses: descent of the combined measure S(x) = Σ_j ((F_j(x) − y_j)/y_j)²
    (direction −∇S from the screening fits at the start), steps until S rises; bracket = the
    steps either side of the least S, widened to ± key_step_coded in every factor."""

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        return per_test(ctx, super().plan(ctx))

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        from demcal.doe.designs import steepest_path

        c = ch.cfg
        sa = c.stages.steepest_ascent
        scr, names, lv, factors, start = _path_setup(c, camp.decisions)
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
            Y = ch.measure("steepest_ascent", pts)
            for m, row in zip(order, Y):
                Ys[m] = row

        def S(m: int) -> float:
            v = float(combined_error(Ys[m][None, :], ch.y)[0])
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
                for j, t in enumerate(ch.targets):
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
            ms, m_next, boundary = _next_batch(m_next, batch, sa.max_steps, at)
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
                for j, t in enumerate(ch.targets)
            },
        }
        return d
