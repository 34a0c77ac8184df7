"""``demcal design``: a designed experiment over blade factors on the calibrated bulb.

Order of work (each step resumes from ``DIR/runs``, :mod:`demcal.design.runs`):

1. the design (:func:`demcal.design.analysis.make_design`): centre points on packings
   ``seed, seed+1, …``, other points on ``replicates`` packings;
2. the reference blades (the paper's flat, arc and oblique, as the experiment file has them) on
   the centre packings;
3. the runs of 1 and 2 (in parallel);
4. one response surface per response (max and mean force, work, damage, specific cutting
   energy), main effects with 95 % bands, the Pareto front of maximum force against damage;
5. the Derringer–Suich optimum (:func:`demcal.doe.optimize.optimize`) of the goals (default:
   minimise the maximum force and the damage) → the recommended blade with the 95 % interval
   of a mean of the confirmation's packings for each response;
6. the confirmation: the recommended blade on ``confirmation.packings`` fresh packings;
7. ``DIR/summary.json``, ``DIR/recommended_blade.stl`` (mm), ``DIR/report/index.html``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from demcal import __version__
from demcal.design import analysis
from demcal.design.config import GEOMETRY_FACTORS, RESPONSES, DesignConfig, GoalSpec
from demcal.design.runs import RunFolder, RunSpec, _jsonable, execute, reference_geometry
from demcal.errors import DemcalError

log = logging.getLogger(__name__)

SUMMARY = "summary.json"
#: the four responses whose intervals the recommendation states (and the confirmation checks)
CONFIRMED = ("max_force_N", "mean_force_N", "work_J", "damage_bonds")


def design_specs(cfg: DesignConfig) -> tuple[Any, list[RunSpec]]:
    """The design and its runs (module docstring, step 1)."""
    d = cfg.design
    factors = {n: (f.low, f.high) for n, f in cfg.factors.items()}
    design = analysis.make_design(d.kind, factors, d.n_center, d.seed, d.lhs_points)
    actual = design.actual
    specs: list[RunSpec] = []
    c = 0
    for i in range(design.n_runs):
        point = {n: float(actual[n].iloc[i]) for n in factors}
        if np.all(design.coded[i] == 0.0):
            seeds = [d.seed + c]
            c += 1
        else:
            seeds = [d.seed + r for r in range(d.replicates)]
        for s in seeds:
            specs.append(RunSpec("design", d.blade, point, s, std=i + 1, label=f"std {i + 1}"))
    return design, specs


def reference_specs(cfg: DesignConfig) -> list[RunSpec]:
    """The reference blades on the centre packings (step 2)."""
    d = cfg.design
    return [
        RunSpec("reference", b, {}, d.seed + c, label=f"paper {b}")
        for b in cfg.reference_blades
        for c in range(d.n_center)
    ]


def _frame(records: list[dict[str, Any]], factors: list[str]) -> pd.DataFrame:
    rows = []
    for r in records:
        s = r["spec"]
        row = {n: s["point"].get(n) for n in factors}
        row.update({"seed": s["seed"], "std": s["std"], "blade": s["blade"], "key": r["key"]})
        row.update({k: r["indices"].get(k) for k in RESPONSES})
        row.update(
            {
                "stroke_stopped_at_m": r["indices"].get("stroke_stopped_at_m"),
                "cut_area_m2": r["indices"].get("cut_area_m2"),
                "fragments": r["indices"].get("fragments"),
                "wall_time_s": r.get("wall_time_s"),
            }
        )
        rows.append(row)
    df = pd.DataFrame(rows)
    for k in RESPONSES:
        if k in df:
            df[k] = pd.to_numeric(df[k], errors="coerce")
    return df


def _stats(values: Any) -> dict[str, Any]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": None, "sd": None, "n": 0, "values": []}
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else None,
        "n": int(v.size),
        "values": v.tolist(),
    }


def recommended_geometry(cfg: DesignConfig, x: dict[str, float]) -> dict[str, Any]:
    """The recommended blade's lab-unit geometry: the study's fixed geometry with the geometry
    factors at ``x``, and every other key at its :class:`demcal.tools.BladeGeometry` default."""
    from demcal.tools import blade_geometry_mm, geometry_to_mm

    g = dict(cfg.design.geometry)
    g.update({k: float(v) for k, v in x.items() if k in GEOMETRY_FACTORS})
    return geometry_to_mm(blade_geometry_mm(**g))


def run_study(
    cfg: DesignConfig,
    out_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Any = None,
    report: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the study into ``out_dir``; returns the summary (also written)."""
    from demcal.doe.optimize import Goal, optimize
    from demcal.tools import blade, blade_geometry_mm, export_stl

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    folder = RunFolder(out)
    factors = {n: (f.low, f.high) for n, f in cfg.factors.items()}
    names = list(factors)
    design, dspecs = design_specs(cfg)
    rspecs = reference_specs(cfg)
    design.to_csv(out / "design.csv")
    records, n_now = execute(cfg, dspecs + rspecs, folder, workers, scheduler, progress)
    drec = [r for r in records if r["spec"]["role"] == "design"]
    rrec = [r for r in records if r["spec"]["role"] == "reference"]
    data = _frame(drec, names)
    data.to_csv(out / "design_runs.csv", index=False)

    model = cfg.design.model or analysis.default_model(cfg.design.kind, len(data), len(names))
    fits = analysis.fit_responses(
        data, factors, RESPONSES, model, cfg.design.reduce, cfg.design.alpha_out
    )
    skipped = fits.pop("_skipped")

    goals_cfg = cfg.goals or [GoalSpec(response="max_force_N"), GoalSpec(response="damage_bonds")]
    goals = [
        Goal(g.response, g.kind, g.target, g.low, g.high, g.weight, None, g.importance)
        for g in goals_cfg
        if g.response in fits
    ]
    if not goals:
        wanted = ", ".join(g.response for g in goals_cfg)
        raise DemcalError(f"none of the goals' responses ({wanted}) could be fitted: {skipped}")
    opt = optimize([fits[g.response] for g in goals], goals, seed=cfg.design.seed)
    best = opt.best
    x_opt = {n: float(best[n]) for n in names}
    n_conf = cfg.confirmation.packings
    predicted = {r: analysis.mean_interval(fits[r], x_opt, n_conf) for r in RESPONSES if r in fits}

    cspecs = [
        RunSpec(
            "confirmation",
            cfg.design.blade,
            x_opt,
            cfg.confirmation.first_seed + i,
            label="recommended",
        )
        for i in range(n_conf)
    ]
    crec, n_conf_now = execute(cfg, cspecs, folder, workers, scheduler, progress)
    confirmation: dict[str, Any] = {}
    for r in RESPONSES:
        st = _stats([c["indices"].get(r) for c in crec])
        p = predicted.get(r)
        lo, hi = (p["pi_n"] if p else [None, None]) or [None, None]
        st["interval"] = [lo, hi]
        st["inside_interval"] = (
            None if st["mean"] is None or lo is None else bool(lo <= st["mean"] <= hi)
        )
        confirmation[r] = st
    inside = [confirmation[r]["inside_interval"] for r in CONFIRMED if r in predicted]
    confirmation["inside_interval"] = bool(inside) and all(v is True for v in inside)
    confirmation["seeds"] = [c["spec"]["seed"] for c in crec]

    geometry = recommended_geometry(cfg, x_opt)
    stl = export_stl(
        blade(cfg.design.blade, blade_geometry_mm(**geometry)), out / "recommended_blade.stl"
    )

    refs: dict[str, Any] = {}
    for b in cfg.reference_blades:
        rows = [r for r in rrec if r["spec"]["blade"] == b]
        refs[b] = {k: _stats([r["indices"].get(k) for r in rows]) for k in RESPONSES}
        refs[b]["stroke_fraction_run"] = _stats(
            [r["indices"].get("stroke_fraction_run") for r in rows]
        )

    means = analysis.point_means(data, names, RESPONSES)
    pareto: dict[str, Any] = {"first": "max_force_N", "second": "damage_bonds"}
    if {"max_force_N", "damage_bonds"} <= set(means.columns):
        m = means.dropna(subset=["max_force_N", "damage_bonds"])
        mask = analysis.pareto_mask(m["max_force_N"], m["damage_bonds"])
        pareto["observed"] = m[mask].sort_values("max_force_N").to_dict(orient="records")
        pareto["observed_all"] = m.to_dict(orient="records")
    if {"max_force_N", "damage_bonds"} <= set(fits):
        front = analysis.predicted_pareto(fits, factors, "max_force_N", "damage_bonds")
        pareto["predicted"] = front.to_dict(orient="records")

    effects = analysis.main_effects(fits, factors)
    surfaces = analysis.surfaces(fits, factors, x_opt, ("max_force_N", "damage_bonds"))
    summary = {
        "name": cfg.design.name,
        "demcal_version": __version__,
        "blade_family": cfg.design.blade,
        "bulb_parameters": cfg.bulb_parameters(),
        "bulb_model": cfg.bulb_model(),  # the campaign's [test.overrides] the runs carried
        "factors": {n: {"low": lo, "high": hi} for n, (lo, hi) in factors.items()},
        "design": {
            "kind": cfg.design.kind,
            "n_points": int(design.n_runs),
            "n_center": int(cfg.design.n_center),
            "replicates": int(cfg.design.replicates),
            "model": model,
            "reduce": cfg.design.reduce,
            "alpha_out": cfg.design.alpha_out,
            "stop_after_break": cfg.design.stop_after_break,
        },
        "runs_total": len(drec) + len(rrec) + len(crec),
        "runs_done_now": int(n_now + n_conf_now),
        "simulated_run_time_s": float(sum(r.get("wall_time_s") or 0.0 for r in drec + rrec + crec)),
        "fits": {
            r: {
                "model": f.model,
                "terms": f.term_names,
                "r2": f.fit_statistics.get("r2"),
                "adj_r2": f.fit_statistics.get("adj_r2"),
                "pred_r2": f.fit_statistics.get("pred_r2"),
                "std_dev": f.fit_statistics.get("std_dev"),
                "equation_actual": f.equation(False),
                "p_values": f.p_values(),
            }
            for r, f in fits.items()
        },
        "not_fitted": skipped,
        "main_effects": effects,
        "surfaces": surfaces,
        "references": refs,
        "reference_geometry": reference_geometry(cfg),
        "recommended": {
            "blade": cfg.design.blade,
            "factors": x_opt,
            "geometry": geometry,
            "slice_push_ratio": x_opt.get("slice_push_ratio", 0.0),
            "desirability": float(best.get("desirability", float("nan"))),
            "goals": [g.__dict__ for g in goals],
            "optimum_message": opt.message,
            "predicted": predicted,
            "confirmation": confirmation,
            "stl": stl.name,
        },
        "pareto": pareto,
        "wall_time_s": None,
    }
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / SUMMARY).write_text(json.dumps(_jsonable(summary), indent=1))
    if report:
        from demcal.design.report import write_report

        write_report(out)
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / SUMMARY).write_text(json.dumps(_jsonable(summary), indent=1))
    return summary
