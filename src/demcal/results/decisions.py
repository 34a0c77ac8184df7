"""Stage decisions in words: pure functions of the decision dicts a campaign stores."""

from __future__ import annotations

from typing import Any


def _g(v: Any) -> str:
    return "—" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))


def decision_line(name: str, d: dict[str, Any] | None) -> str:
    """One line saying what stage ``name`` decided, from its stored decision ``d``."""
    if d is None:
        return ""
    if "significant" in d and name == "screening":
        return f"significant: {', '.join(d['significant']) or 'none'} ({d.get('why', '')})"
    if name == "single_factor" and "ranking" in d:
        return "largest effects: " + ", ".join(
            f"{f} ({_g(d['effects'][f])} N)" for f in d["ranking"][:3]
        )
    if name == "steepest_ascent" and "bracket" in d:
        br = ", ".join(f"{f} [{_g(a)}, {_g(b)}]" for f, (a, b) in d["bracket"].items())
        return f"{d.get('why', '')}; bracket {br}"
    if name == "box_behnken" and "fit" in d:
        fs = d["fit"].get("fit", {})
        s = f"{d['kind']}: R² = {_g(fs.get('r2'))}, std. dev. {_g(fs.get('std_dev'))} N"
        rep = d.get("replicate_scatter") or {}
        if rep.get("cv_percent") is not None:
            s += f"; centre replicates CV {rep['cv_percent']:.1f} % (n = {rep['n']})"
        return s
    if name == "optimization" and "calibrated" in d:
        s = f"predicted {_g(d.get('predicted_N'))} N"
        if d.get("simulated_N") is not None:
            s += f", confirmation {_g(d['simulated_N'])} N (E = {100 * d['relative_error']:.2f} %)"
            ci = (d.get("confirmation_scatter") or {}).get("ci95")
            if ci:
                n = d["confirmation_scatter"]["n"]
                s += f", 95 % interval of the mean of {n} packings {_g(ci[0])} to {_g(ci[1])} N"
        noise = d.get("noise") or {}
        if noise.get("target_band_N") is not None:
            s += (
                f"; replicate noise s = {_g(noise['std_N'])} N ({noise['source']}): differences "
                f"below {_g(noise['least_difference_N'])} N between two runs are noise, and the "
                f"mean of {noise['n_confirm']} packings resolves the target to "
                f"± {_g(noise['target_band_N'])} N"
            )
        return s
    if name == "validation" and "tests" in d:
        return "; ".join(
            f"{t}: {_g(r['simulated'])} N"
            + (f" vs {_g(r['measured'])} N" if r["measured"] is not None else "")
            for t, r in d["tests"].items()
        )
    return d.get("why", "")
