"""The report's section on a multi-response calibration (``[[responses]]``), read from the
results: the summary's ``responses`` and ``identifiability``, the stage decisions and the stored
runs; nothing is run here.

* one table row per response: test, index, measured ± standard error, the confirmation mean
  (simulated) of n packings, relative error, band, within it or not, replicate CV at the centre
  and at the confirmation, the response's reach over the factor box;
* per response, the screening and response-surface ANOVA, refitted from the stored runs of that
  response's test (the chain's route);
* what the responses determine: each factor's status and the pinned and free combinations;
* per response, the force curves of the confirmation runs with the measured value as a line (and
  the measured curve when ``[validation.curves]`` names one for that test).
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from demcal.report import figures as figs
from demcal.report.tables import ReportTable, _anova_frame, _response, ordered, symbol


def _pct(v: Any) -> float | None:
    return None if v is None else 100.0 * float(v)


def responses_table(rows: list[dict[str, Any]]) -> ReportTable:
    out = []
    for r in rows:
        reach = r.get("reach") or {}
        est = reach.get("estimate") or [None, None]
        out.append(
            {
                "response": r.get("name"),
                "test": r.get("test"),
                "index": r.get("index"),
                "measured": r.get("measured"),
                "std_error": r.get("std_error"),
                "simulated": r.get("simulated"),
                "n": r.get("n"),
                "relative_error_percent": _pct(r.get("relative_error")),
                "band ±": r.get("band"),
                "within band": None
                if r.get("within_band") is None
                else ("yes" if r["within_band"] else "no"),
                "CV centre %": r.get("cv_centre_percent"),
                "CV confirmation %": r.get("cv_confirmation_percent"),
                "reach low": est[0],
                "reach high": est[1],
            }
        )
    return ReportTable(
        "responses",
        "Calibrated responses: measured, confirmation mean of n packings (simulated), relative "
        "error, band, replicate CV, reach over the factor box",
        pd.DataFrame(out),
        note="band = max(2·√(se² + s²/n), tolerance % · measured); reach: the response's range "
        "over the factor box estimated before the main runs (single-factor tests or a "
        "space-filling pre-design).",
    )


def identifiability_tables(ident: dict[str, Any]) -> list[ReportTable]:
    fac = ident.get("factors") or {}
    t1 = ReportTable(
        "identifiability_factors",
        "What the responses determine: each factor",
        pd.DataFrame(
            [
                {
                    "factor": symbol(f),
                    "name": f,
                    "status": v.get("status"),
                    "free share": v.get("free_share"),
                    "trades off with": ", ".join(v.get("trades_off_with") or []),
                }
                for f, v in ordered(fac).items()
            ]
        ),
        note=ident.get("why", ""),
    )
    rows = []
    for d in ident.get("directions") or []:
        comb = d.get("combination") or {}
        r = {
            "pinned": "yes" if d.get("pinned") else "no (free)",
            "singular value": d.get("singular_value", d.get("sd_over_prior_sd")),
        }
        r.update({symbol(f): v for f, v in ordered(comb).items()})
        rows.append(r)
    t2 = ReportTable(
        "identifiability_directions",
        "Factor combinations (range units) the responses pin down or leave free",
        pd.DataFrame(rows),
        note="singular values of the band-scaled Jacobian (chain: ≥ 1 = pinned) or, for the "
        "Bayesian route, posterior sd over the prior's along each direction (≤ 0.8 = pinned)",
    )
    return [t1, t2]


def _refit(data: Any, stage: str, test: str, index: str) -> Any | None:
    """The stage's first-order (screening) or response-surface fit of ``index`` from the stored
    runs of ``test``; None when it cannot be fitted."""
    from demcal.doe.models import fit as doe_fit
    from demcal.errors import DemcalError

    d = data.decision(stage)
    if data.status(stage) != "done":
        return None
    if stage == "screening":
        names = list(ordered(d["levels"]))
        coding = {f: tuple(d["levels"][f]) for f in names}
        kw: dict[str, Any] = {"model": "linear"}
    else:
        names = d["factors"]
        coding = {f: tuple(d["bracket"][f]) for f in names}
        bb = data.config["stages"]["box_behnken"]
        kw = {"model": bb["model"], "reduce": bool(bb["reduce"])}
    sl = [s for s in data.all_slots.get(stage, []) if s.test == test]
    rows = pd.DataFrame(
        {f: [s.run.params.get(f) for s in sl] for f in names}
        | {"F": [_response(s.run, index) for s in sl]}
    )
    try:
        return doe_fit(rows, names, "F", coding=coding, **kw)
    except DemcalError:
        return None


def _show(doc: Any, t: ReportTable) -> None:
    """The table in the report and as ``report/tables/<name>.csv`` and ``.json``."""
    from demcal.report.bayes import _write_tables

    doc.table(t)
    _write_tables(doc, [t])


def write_section(doc: Any, data: Any) -> None:
    """Append the section to the report being built (``doc``: html._Doc) when the campaign
    names ``[[responses]]``."""
    rs = data.config.get("responses") or []
    if not rs:
        return
    s = data.summary or {}
    rows = s.get("responses") or (s.get("bayesian") or {}).get("responses") or []
    doc.heading("Responses: a multi-response calibration")
    doc.para(
        f"{len(rs)} measured responses calibrated together; the single-response tables above "
        f"show the first ({rs[0].get('name')}). Every design point ran every test the responses "
        "need. Chain: a first-order fit and ANOVA per response in screening, steepest descent of "
        "S = Σ ((F_j − y_j)/y_j)², a response surface and ANOVA per response, Derringer–Suich "
        "desirability with a target per response; Bayesian route: one surrogate per response "
        "and one likelihood, each test of a point on its own packing."
    )
    if rows:
        _show(doc, responses_table(rows))
    chain = data.config.get("strategy", {}).get("method") != "bayesian"
    for r in rows:
        if not chain:
            break
        for stage, cap in (
            ("screening", "Screening ANOVA, first-order model"),
            ("box_behnken", "Response-surface ANOVA"),
        ):
            fr = _refit(data, stage, r["test"], r["index"])
            if fr is None:
                continue
            _show(
                doc,
                ReportTable(
                    f"anova_{stage}_{r['name']}",
                    f"{cap} of {r['name']} ({r['test']} {r['index']})",
                    _anova_frame(fr),
                ),
            )
    ident = s.get("identifiability") or (s.get("bayesian") or {}).get("identifiability")
    if ident:
        doc.heading("What the responses determine", 3)
        for t in identifiability_tables(ident):
            _show(doc, t)
    res = data.results
    if res is None:
        return
    stage, labels = ("optimization", ("optimum",)) if chain else ("bayesian", None)
    measured_curves = {}
    try:
        from demcal.report.html import _measured_curves

        measured_curves = _measured_curves(res)
    except Exception:  # noqa: BLE001 — a measured curve that cannot be read is left out
        measured_curves = {}
    for i, r in enumerate(rows):
        sl = [
            x
            for x in data.all_slots.get(stage, [])
            if x.test == r["test"]
            and (labels is None and x.label.startswith("confirm") or labels and x.label in labels)
        ]
        cs, marks = [], []
        for x in sl:
            cv = res.load_curve(x.run)
            if cv and "force_N" in cv:
                cs.append((f"{r['test']} seed {x.run.seed}", cv))
                marks.append(_index_mark(x.run.indices or {}, r["index"]))
        if not cs:
            continue
        mc = [(r["test"], measured_curves[r["test"]])] if r["test"] in measured_curves else []
        mv = {r["name"]: r["measured"]} if r.get("unit", "N") == "N" else {}
        cap = (
            f"{r['name']}: force against tool travel of the confirmation runs "
            f"({r['test']}, {r['index']} measured {r['measured']:g})"
        )
        cap += "; ■ where the index lands on each curve"
        fig = figs.curves_figure(cs, mc, mv, cap.split(";")[0], marks, r["index"])
        doc.figure(f"fig_response_{i + 1}", fig, cap)


#: where an index lies on its curve: the key of its displacement (m) among the run's indices
INDEX_POSITION = {
    "structural_rupture_force_N": "structural_rupture_displacement_m",
    "first_crack_force_N": "first_crack_displacement_m",
    "rupture_force_N": "rupture_displacement_m",
    "max_force_N": "peak_displacement_m",
}


def _index_mark(indices: dict, index: str) -> tuple[float, float] | None:
    """(displacement m, force N) of ``index`` on its run's curve, None when unknown."""
    key = INDEX_POSITION.get(index)
    v, d = indices.get(index), indices.get(key) if key else None
    if v is None or d is None:
        return None
    try:
        return float(d), float(v)
    except (TypeError, ValueError):
        return None
