"""The stop-after-break rule on the calibrated bulb (issue 26; docs/blades.md §4): each paper
blade cuts the same packing twice, the full stroke and with ``test.stop_after_break``; the
cutting indices (taken over the full stroke with the zero tail) must agree and the time saved
is the difference in loading wall time.

    .venv/bin/python bench/stop_rule.py runs/ftb_calibration [--seed 1] [--json OUT]

The bulb: the campaign folder's calibrated parameters and the model its runs carried (the
campaign's ``[test.overrides]``), on the slotted platform of the blade-design study
(``test.cut_through``), the paper-size half bulb of examples/ftb_shear.toml.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INDICES = ("max_force_N", "mean_force_N", "stroke_mean_force_N", "work_J", "damage_bonds")


def _bulb(folder: Path) -> dict:
    cal = json.loads((folder / "summary.json").read_text())["calibrated"]
    con = sqlite3.connect(f"file:{folder / 'campaign.sqlite'}?mode=ro", uri=True)
    row = con.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
    con.close()
    over = dict((json.loads(row[0]).get("test") or {}).get("overrides") or {})
    over.update(cal)
    return over


def one(args: tuple[str, bool, int, dict]) -> dict:
    from demcal.config import load_experiment_config
    from demcal.experiments import run_experiment

    blade, stop, seed, bulb = args
    cfg = load_experiment_config(str(ROOT / "examples/ftb_shear.toml"), preset="full")
    p = dict(bulb)
    p.update(
        {
            "test.blade": blade,
            "test.cut_through": True,
            "test.stop_after_break": stop,
            "simulation.seed": seed,
            "simulation.threads": 1,
        }
    )
    res = run_experiment(cfg.with_parameters(p))
    ind = res.indices
    return {
        "blade": blade,
        "stop_after_break": stop,
        **{k: ind.get(k) for k in INDICES},
        "stroke_stopped_at_m": ind.get("stroke_stopped_at_m"),
        "stroke_end_displacement_m": ind.get("stroke_end_displacement_m"),
        "loading_wall_time_s": ind.get("loading_wall_time_s"),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)
    bulb = _bulb(a.campaign)
    jobs = [(b, s, a.seed, bulb) for b in ("flat", "arc", "oblique") for s in (False, True)]
    with ProcessPoolExecutor(2) as ex:
        rows = list(ex.map(one, jobs))
    out = []
    for b in ("flat", "arc", "oblique"):
        full, stop = [r for r in rows if r["blade"] == b]
        same = {k: full[k] == stop[k] for k in INDICES}
        saved = 1.0 - stop["loading_wall_time_s"] / full["loading_wall_time_s"]
        differ = ", ".join(k for k, v in same.items() if not v)
        out.append({"blade": b, "full": full, "stop": stop, "identical": same, "time_saved": saved})
        print(
            f"{b:8s} identical: {all(same.values())} (differ: {differ or 'none'}); stopped at "
            f"{(stop['stroke_stopped_at_m'] or float('nan')) * 1e3:.2f} of "
            f"{(stop['stroke_end_displacement_m'] or float('nan')) * 1e3:.2f} mm; loading "
            f"{full['loading_wall_time_s']:.1f} s -> {stop['loading_wall_time_s']:.1f} s "
            f"({100 * saved:.0f} % saved)"
        )
        for k in INDICES:
            print(f"    {k:20s} full {full[k]!r:24s} stop {stop[k]!r}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
