"""The report's Bayesian section, read from the results (the stage decisions ``bayesian`` and
``predictive`` written by :mod:`demcal.calibrate.bayes_route`); nothing is run or resampled here.

* the posterior per factor: mean, 95 % credible interval (q025–q975), sd, and whether the data
  constrain it (a flat marginal is named, not hidden);
* marginals and pair plots of the stored posterior samples with the 95 % intervals;
* the measured indices: measured ± se, the surrogate's predictive, the confirmation runs;
* the posterior predictive of every validation test (simulations at posterior draws);
* the iterations: runs, kind, the surrogate's share of the variance ρ;
* when the chain ran in the same folder (``method = "both"``): both routes side by side.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from demcal.report.figures import _png, plt
from demcal.report.tables import ReportTable, label, ordered, symbol


def pair_figure(samples: np.ndarray, names: list[str], summary: dict[str, Any]) -> bytes:
    """Corner plot: histograms of each factor's marginal on the diagonal (95 % interval as
    dashed lines), scatter of every pair below it; axes span the prior ranges."""
    X = np.asarray(samples, float)
    k = len(names)
    fig, axes = plt.subplots(k, k, figsize=(2.2 * k + 1, 2.2 * k + 1), squeeze=False)
    for i in range(k):
        si = summary[names[i]]
        for j in range(k):
            ax = axes[i, j]
            if j > i:
                ax.axis("off")
                continue
            sj = summary[names[j]]
            if i == j:
                ax.hist(X[:, i], bins=30, range=(si["low"], si["high"]), color="#2e86c1")
                for q in (si["q025"], si["q975"]):
                    ax.axvline(q, color="k", ls="--", lw=0.8)
                ax.set_yticks([])
                title = symbol(names[i]) + ("" if si["constrained"] else " (not constrained)")
                ax.set_title(title, fontsize=8)
            else:
                ax.scatter(X[:, j], X[:, i], s=1, alpha=0.25, color="#2e86c1")
                ax.set_ylim(si["low"], si["high"])
            ax.set_xlim(sj["low"], sj["high"])
            if sj.get("log_scale"):
                ax.set_xscale("log")
            if i != j and si.get("log_scale"):
                ax.set_yscale("log")
            ax.tick_params(labelsize=6)
            if i == k - 1:
                ax.set_xlabel(symbol(names[j]), fontsize=8)
            if j == 0 and i > 0:
                ax.set_ylabel(symbol(names[i]), fontsize=8)
    fig.suptitle("Posterior: marginals (95 % intervals dashed) and pairs", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def tables(data: Any) -> list[ReportTable]:
    """The Bayesian tables of a campaign folder (empty when the route did not run)."""
    d = data.decision("bayesian")
    if not d:
        return []
    out = []
    post = ordered(d["posterior"])
    out.append(
        ReportTable(
            "bayes_posterior",
            "Posterior of the factors (95 % credible intervals)",
            pd.DataFrame(
                [
                    {
                        "factor": label(f),
                        "mean": v["mean"],
                        "q025": v["q025"],
                        "q975": v["q975"],
                        "sd": v["sd"],
                        "prior range": f"{v['low']:.4g} – {v['high']:.4g}"
                        + (" (log-uniform)" if v.get("log_scale") else ""),
                        "constrained": "yes" if v["constrained"] else "no: flat marginal",
                    }
                    for f, v in post.items()
                ]
            ),
            note="a factor is 'not constrained' when its marginal's sd exceeds 80 % of the "
            "prior's: the measured indices do not determine it",
        )
    )
    conf = d.get("confirmation") or {}
    rows = []
    for j, r in enumerate(d["responses"]):
        fp = (d.get("fitted_predictive") or {}).get(f"{r['test']}.{r['index']}", {})
        rows.append(
            {
                "test": r["test"],
                "index": r["index"],
                "measured": r["measured"],
                "std_error": r["std_error"],
                "predictive mean": fp.get("mean"),
                "predictive q025": fp.get("q025"),
                "predictive q975": fp.get("q975"),
                "confirmation mean": (conf.get("mean") or [None] * len(d["responses"]))[j],
                "noise sd (one run)": (d.get("hyperparameters") or [{}] * (j + 1))[j].get(
                    "noise_sd"
                ),
            }
        )
    out.append(
        ReportTable(
            "bayes_measured",
            "Measured indices in the likelihood: surrogate predictive of one run and the "
            "confirmation",
            pd.DataFrame(rows),
        )
    )
    hist = [
        {
            "iteration": h["iteration"],
            "kind": h["kind"],
            "runs so far": h["runs"],
            "max ρ = E_post[σ²]/se²": max(h["surrogate_variance_ratio"]),
            "next": h.get("next", ""),
        }
        for h in d.get("history") or []
    ]
    out.append(
        ReportTable("bayes_iterations", "Iterations of the Bayesian route", pd.DataFrame(hist))
    )
    p = data.decision("predictive")
    if p.get("tests"):
        out.append(
            ReportTable(
                "bayes_predictive",
                "Posterior predictive of the validation tests (simulations at posterior draws): "
                "95 % interval of the lab's mean, and of one new bulb",
                pd.DataFrame(
                    [
                        {
                            "test": t,
                            "index": r["index"],
                            "measured": r["measured"],
                            "mean": r["mean"],
                            "q025": r["q025"],
                            "q975": r["q975"],
                            "draws": r["n"],
                            "at the point": r.get("n_point"),
                            "lab se": r.get("lab_std_error"),
                            "one bulb q025": (r.get("one_bulb") or {}).get("q025"),
                            "one bulb q975": (r.get("one_bulb") or {}).get("q975"),
                            "measured inside": r["measured_inside"],
                            "in the likelihood": r["fitted"],
                        }
                        for t, r in p["tests"].items()
                    ]
                ),
                note=p.get("why", ""),
            )
        )
    if data.status("optimization") == "done":
        out.append(side_by_side(data))
    return out


def side_by_side(data: Any) -> ReportTable:
    """Both routes: runs, calibrated values with intervals, confirmation error, validation."""
    s = data.summary
    d = data.decision("bayesian")
    opt = data.decision("optimization")
    val = data.decision("validation").get("tests") or {}
    pred = data.decision("predictive").get("tests") or {}
    rb = s.get("runs_by_method") or {}
    rows = [{"quantity": "runs", "chain": rb.get("chain"), "bayesian": rb.get("bayesian")}]
    iv = opt.get("intervals") or {}
    for f, v in ordered(d["posterior"]).items():
        c = (opt.get("calibrated") or {}).get(f)
        ci = iv.get(f)
        rows.append(
            {
                "quantity": label(f),
                "chain": f"{c:.4g}" + (f" [{ci[0]:.4g}, {ci[1]:.4g}]" if ci else " (no interval)")
                if c is not None
                else None,
                "bayesian": f"{v['mean']:.4g} [{v['q025']:.4g}, {v['q975']:.4g}]",
            }
        )
    conf = d.get("confirmation") or {}
    target = data.target
    j = next(
        (
            i
            for i, r in enumerate(d["responses"])
            if r["test"] == f"shear_{data.config['test']['blade']}"
        ),
        None,
    )
    bm = (conf.get("mean") or [None] * (len(d["responses"])))[j] if j is not None else None
    rows.append(
        {
            "quantity": "confirmation E = |F1 − F2|/F1 (%)",
            "chain": None
            if opt.get("relative_error") is None
            else f"{100 * opt['relative_error']:.2f}",
            "bayesian": None if bm is None else f"{100 * abs(bm - target) / target:.2f}",
        }
    )
    for t in dict.fromkeys(list(val) + list(pred)):
        a, b = val.get(t, {}), pred.get(t, {})
        rows.append(
            {
                "quantity": f"{t} (measured {b.get('measured', a.get('measured'))})",
                "chain": a.get("simulated"),
                "bayesian": None
                if b.get("mean") is None
                else f"{b['mean']:.4g}"
                + (f" [{b['q025']:.4g}, {b['q975']:.4g}]" if b.get("q025") is not None else ""),
            }
        )
    return ReportTable(
        "routes_side_by_side", "The paper's chain and the Bayesian route", pd.DataFrame(rows)
    )


def _write_tables(doc: Any, tabs: list[ReportTable]) -> None:
    """Each table also as ``report/tables/<name>.csv`` and ``.json``, as the others are."""
    import json

    from demcal.report.html import _json_value

    tab_dir = doc.fig_dir.parent / "tables"
    tab_dir.mkdir(parents=True, exist_ok=True)
    for t in tabs:
        t.frame.to_csv(tab_dir / f"{t.name}.csv", index=False)
        recs = [{k: _json_value(v) for k, v in r.items()} for r in t.frame.to_dict("records")]
        (tab_dir / f"{t.name}.json").write_text(
            json.dumps({"caption": t.caption, "note": t.note, "rows": recs}, indent=1)
        )


def write_section(doc: Any, data: Any) -> None:
    """Append the Bayesian section to the report (nothing when the route did not run)."""
    d = data.decision("bayesian")
    if not d:
        return
    doc.heading("Bayesian calibration")
    free = [symbol(f) for f, v in ordered(d["posterior"]).items() if not v["constrained"]]
    doc.para(
        f"{d['runs']} calibration points ({d['runs_simulated']} simulations); stopped: "
        f"{d['why']}. "
        + (
            "Not constrained by the measured indices (flat marginals): " + ", ".join(free) + "."
            if free
            else "Every factor is constrained by the measured indices."
        )
    )
    tabs = {t.name: t for t in tables(data)}
    _write_tables(doc, list(tabs.values()))
    if "routes_side_by_side" in tabs:
        doc.table(tabs["routes_side_by_side"])
    doc.table(tabs.get("bayes_posterior"))
    if d.get("samples"):
        doc.figure(
            "fig_bayes_posterior",
            pair_figure(np.asarray(d["samples"]), d["factors"], d["posterior"]),
            "Posterior marginals and pair plots (stored MCMC samples)",
        )
    doc.table(tabs.get("bayes_measured"))
    doc.table(tabs.get("bayes_predictive"))
    doc.table(tabs.get("bayes_iterations"))
