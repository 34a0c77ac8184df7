"""Single-factor tests (paper 2.5.2, 3.1): every level of every factor with the others at the
base point.

Decides each factor's effect (max − min of its responses), the levels between which the response
crosses the target, and the screening levels (rule:
:func:`~demcal.calibrate.stages.single_factor_decision`); and, before the main runs, the
target's reach over the factor box (additive estimate from the levels), warned when outside.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from demcal.calibrate import stages as rules
from demcal.calibrate.multi import _clean, additive_reach
from demcal.calibrate.stage.base import Point, Stage, per_test

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


class SingleFactor(Stage):
    """One response: effects, crossing levels, screening levels, reach (module doc)."""

    name = "single_factor"

    def enabled(self, ctx: Campaign) -> bool:
        return ctx.cfg.stages.single_factor.enabled

    def plan(self, ctx: Campaign) -> int | None:
        c = ctx.cfg
        st = c.stages.single_factor
        if not st.enabled:
            return None
        names = st.factors or c.factor_names
        n = sum(len(c.factors[f].levels or []) for f in names) - (len(names) - 1)
        if "base" in c.campaign.replicate_at:
            n += c.campaign.replicates - 1
        return n

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        c = ctx.cfg
        st = c.stages.single_factor
        names = st.factors or c.factor_names
        seed = c.campaign.seed
        pts: list[Point] = []
        where: list[tuple[str, int]] = []
        for f in names:
            for i, v in enumerate(c.factors[f].levels or []):
                pts.append(Point(f"{f}=L{i + 1}", ctx._point({f: v}), ctx.calib_test, 0, seed))
                where.append((f, i))
        base = ctx._point({})
        nb = ctx._replicated("base")
        for r in range(1, nb):
            pts.append(Point("base", base, ctx.calib_test, r, seed + r))
            where.append(("__base__", r))
        res = ctx.evaluate("single_factor", pts)
        ys: dict[str, list[float | None]] = {f: [None] * len(c.factors[f].levels) for f in names}
        base_reps = []
        for (f, i), ind in zip(where, res):
            y = ctx._response(ind)
            if f == "__base__":
                base_reps.append(y)
            else:
                ys[f][i] = y
        levels = {f: list(c.factors[f].levels) for f in names}
        d = rules.single_factor_decision(levels, ys, ctx.target, st.base_level)
        d["levels"] = levels
        d["responses"] = ys
        d["base_point"] = base
        b0 = ys[names[0]][st.base_level - 1]
        d["base_replicates"] = [b0, *base_reps] if nb > 1 else None
        if b0 is not None:  # the target's reach over the box, before the main runs
            lo, hi = additive_reach(b0, ys)
            obs = [v for f in names for v in ys[f] if v is not None]
            d["reach"] = {
                "estimate": [lo, hi],
                "observed": [min(obs), max(obs)],
                "n_runs": len(obs),
                "inside": lo <= ctx.target <= hi,
                "source": "single-factor tests (additive estimate over the levels)",
            }
            if not d["reach"]["inside"]:
                ctx.progress.message(
                    f"warning: the target {ctx.target:.4g} N lies outside the reach over the "
                    f"factor box, {lo:.4g} to {hi:.4g} N (additive estimate from the single-"
                    "factor tests): the chain goes on, but within these ranges the model is "
                    "unlikely to meet it"
                )
        return d


class MultiSingleFactor(SingleFactor):
    """Several responses (``[[responses]]``): each point runs every test the responses need;
    per response the effects and the crossing levels; screening levels = the span of every
    response's; each response's reach over the box (additive estimate) and, with two or more
    responses, their joint reach (:mod:`demcal.calibrate.reach`)."""

    def __init__(self, chain: MultiChain):
        self.chain = chain

    def plan(self, ctx: Campaign) -> int | None:
        return per_test(ctx, super().plan(ctx))

    def decide(self, ctx: Campaign) -> dict[str, Any]:
        camp, ch = ctx, self.chain
        c = ch.cfg
        st = c.stages.single_factor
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
        Y = ch.measure("single_factor", pts)
        levels = {f: list(c.factors[f].levels) for f in names}
        b = st.base_level - 1
        per: dict[str, Any] = {}
        for j, tg in enumerate(ch.targets):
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
        prim = per[ch.targets[0].name]
        d = dict(prim)
        screen = {}
        why = {}
        for f in names:
            lows = [per[t.name]["screening_levels"][f][0] for t in ch.targets]
            highs = [per[t.name]["screening_levels"][f][1] for t in ch.targets]
            screen[f] = [min(lows), max(highs)]
            why[f] = "the span of every response's levels: " + "; ".join(
                f"{t.name}: {per[t.name]['why'][f]}" for t in ch.targets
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
        for t in ch.targets:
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

        bases = [per[t.name]["responses"][names[0]][b] for t in ch.targets]
        joint = None
        if len(ch.targets) > 1 and all(v is not None and v > 0 for v in bases):
            pred, lo, hi, used = log_additive_predictor(
                levels, [per[t.name]["responses"] for t in ch.targets], bases
            )
            joint = joint_reach(
                pred,
                lo,
                hi,
                used,
                {t.name: t.measured for t in ch.targets},
                {t.name: t.tolerance_percent for t in ch.targets},
                {t.name: ch._col(Y, j) for j, t in enumerate(ch.targets)},
                "single-factor tests, log-additive over the levels",
                seed=seed,
            )
        ch._set_reach(rows, "single_factor", joint)
        d["reach"] = rows
        d["joint_reach"] = joint
        return d
