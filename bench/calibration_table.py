"""The Markdown table of docs/bayes.md §4 from a merged benchmark JSON (``bench/calibration.py
--merge ... --json``), so that the published table is the measurement, not a transcription.

Usage::

    .venv/bin/python bench/calibration_table.py bench/results/calibration.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ORDER = (
    "bayesian",
    "bayesian_discrepancy",
    "bayesian_linear_trend",
    "chain",
    "least_squares",
    "sobol_best",
)


def _f(x: Any, nd: int = 2) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def _ci(v: list[Any] | None, nd: int = 2) -> str:
    if not v:
        return ""
    return f" [{_f(v[0], nd)}, {_f(v[1], nd)}]"


def _runs(m: dict[str, Any]) -> str:
    med = m.get("runs_median")
    lo, hi = (m.get("runs_ci95") or [None, None])[:2]

    def g(x: Any) -> str:
        return "—" if x is None else f"{x:g}"

    return f"{g(med)} [{g(lo)}, {g(hi)}]"


def table(d: dict[str, Any]) -> str:
    head = (
        "| problem | method | seeds | runs needed, median [95 % CI] | reached [CI] | coverage "
        "per factor [CI] | joint [CI] | width / exact, median | named undetermined [CI] | free "
        "dirs as exact | held-out coverage [CI] | R̂ max, median |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    lines = [head]
    for c in d["cases"]:
        name = c["name"]
        for m in ORDER:
            v = c["methods"].get(m)
            if v is None:
                continue
            named = (
                f"{_f(v.get('named_undetermined'))}{_ci(v.get('named_undetermined_ci95'))}"
                if not c["identifiable"]
                else ""
            )
            ho = (
                f"{_f(v.get('heldout_coverage'))}{_ci(v.get('heldout_coverage_ci95'))}"
                if c.get("heldout")
                else ""
            )
            rh = v.get("rhat_max_median")
            lines.append(
                f"| {name} | {m} | {v.get('seeds', d.get('seeds'))} | {_runs(v)} | "
                f"{_f(v.get('reached_fraction'))}{_ci(v.get('reached_ci95'))} | "
                f"{_f(v.get('coverage_per_factor'))}{_ci(v.get('coverage_per_factor_ci95'))} | "
                f"{_f(v.get('coverage_joint'))}{_ci(v.get('coverage_joint_ci95'))} | "
                f"{_f(v.get('width_ratio_median'))} | {named} | "
                f"{_f(v.get('free_directions_as_exact'))} | {ho} | "
                f"{'' if rh is None else f'{rh:.3f}'} |"
            )
        ex = d["exact_posterior"].get(name) or {}
        for label, e in (("**exact**", ex), ("**exact + term**", ex.get("with_discrepancy"))):
            if not e:
                continue
            named = _f(e.get("named_undetermined")) if not c["identifiable"] else ""
            ho = _f(e.get("heldout_coverage")) if c.get("heldout") else ""
            lines.append(
                f"| {name} | {label} | {e.get('seeds', '')} | — | — | "
                f"{_f(e.get('coverage_per_factor'))}{_ci(e.get('coverage_per_factor_ci95'))} | "
                f"{_f(e.get('coverage_joint'))}{_ci(e.get('coverage_joint_ci95'))} | "
                f"1 (width {e.get('width_mean', 0):.3f}) | {named} |  | {ho} | |"
            )
    return "\n".join(lines)


def check(d: dict[str, Any]) -> str:
    """The issue's acceptance on the route, case by case: on an identifiable case per-factor
    coverage in 0.85–0.99 and width <= 1.5 × the exact posterior's (the route with its
    discrepancy term against the exact posterior with the same term); on a non-identifiable
    case the fraction of seeds that name the undetermined directions, beside the exact
    posterior's."""
    out = []
    for c in d["cases"]:
        ex = d["exact_posterior"].get(c["name"]) or {}
        for m in ("bayesian", "bayesian_discrepancy", "bayesian_linear_trend"):
            v = c["methods"].get(m)
            if v is None:
                continue
            if c["identifiable"]:
                cov, w = v.get("coverage_per_factor"), v.get("width_ratio_median")
                ok = cov is not None and w is not None and 0.85 <= cov <= 0.99 and w <= 1.5
                extra = f", held-out {_f(v.get('heldout_coverage'))}" if c.get("heldout") else ""
                out.append(
                    f"- {c['name']} {m}: coverage {_f(cov)}, width {_f(w)} × exact{extra}: "
                    f"{'met' if ok else 'NOT met'}"
                )
            else:
                out.append(
                    f"- {c['name']} {m}: names the undetermined directions in "
                    f"{_f(v.get('named_undetermined'))} of seeds "
                    f"(exact posterior {_f(ex.get('named_undetermined'))})"
                )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    d = json.loads(Path(args[0]).read_text())
    print(table(d))
    print()
    print(check(d))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
