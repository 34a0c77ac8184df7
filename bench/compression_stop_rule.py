"""Would a stop rule for the compression test change its indices? Measured on full strokes.

    .venv/bin/python bench/compression_stop_rule.py FOLDER [FOLDER ...] [--fraction 0.25]
        [--travel-mm 1.0] [--json OUT]

A stopped stroke's curve is, sample for sample, the prefix of the full stroke's curve (the
dynamics before the stop are the same steps), so the rule can be measured exactly on curves
already run: for every full compression curve under FOLDER (campaign folders: every
``compression`` run of ``campaign.sqlite`` with its ``curves/*.npz``; mechanism-study folders:
every ``*_compression_s*/curve.csv``), find where the rule would stop — the first check (every
10 samples, 0.1 mm of travel) at which the force has stayed below ``fraction`` × the largest
force so far for the last ``travel_mm`` of travel — and compare the indices (``demcal.rupture``:
structural rupture and first crack, force and travel; the maximum) of the prefix with those of
the full curve. Prints
one line per curve, the number of curves whose indices change, and the share of the stroke
the rule would save.

The rule is not exact by construction: after a split the crushed halves can load the probe
again and fall further, which the prefix does not see. This script is how to know how often.
"""

from __future__ import annotations

import argparse
import csv
import json
import sqlite3
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from demcal.experiments.compression import CompressionTest, rupture_stop_reached  # noqa: E402
from demcal.rupture import first_crack, structural_rupture  # noqa: E402


def campaign_curves(folder: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, displacement m, force N) of every finished compression run of a campaign."""
    con = sqlite3.connect(f"file:{folder / 'campaign.sqlite'}?mode=ro", uri=True)
    rows = con.execute(
        "SELECT id, stage, curve_path FROM runs WHERE test = 'compression' "
        "AND curve_path IS NOT NULL ORDER BY id"
    ).fetchall()
    con.close()
    out = []
    for rid, stage, path in rows:
        p = folder / path if not Path(path).is_absolute() else Path(path)
        if not p.exists():
            continue
        z = np.load(p)
        out.append((f"{folder.name}#{rid} {stage}", z["displacement_m"], z["force_N"]))
    return out


def study_curves(folder: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    out = []
    for d in sorted(folder.glob("*_compression_s*")):
        f = d / "curve.csv"
        if not f.exists():
            continue
        with open(f) as fh:
            rows = list(csv.DictReader(fh))
        x = np.array([float(r["displacement_m"]) for r in rows])
        y = np.array([float(r["force_N"]) for r in rows])
        out.append((d.name, x, y))
    return out


def stop_index(x: np.ndarray, f: np.ndarray, fraction: float, travel_m: float) -> int | None:
    """The length of the prefix at which the rule stops (None: it never does): the test's own
    :func:`demcal.experiments.compression.rupture_stop_reached`, checked every
    ``CompressionTest.STOP_CHECK_SAMPLES`` samples as the loading loop checks it."""
    every = CompressionTest.STOP_CHECK_SAMPLES
    for k in range(every, f.size + 1, every):
        if rupture_stop_reached(x[:k], f[:k], fraction, travel_m):
            return k
    return None


def _idx(x: np.ndarray, f: np.ndarray) -> dict:
    sr = structural_rupture(x, f)
    fc = first_crack(x, f, window=0.5e-3)
    return {
        "structural_N": None if sr is None else round(float(sr.force_N), 9),
        "structural_mm": None if sr is None else round(float(sr.position * 1e3), 6),
        "first_crack_N": None if fc is None else round(float(fc.force_N), 9),
        "max_N": round(float(np.max(f)), 9),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--fraction", type=float, default=0.5)
    ap.add_argument("--travel-mm", type=float, default=1.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    curves = []
    for folder in a.folders:
        curves += (
            campaign_curves(folder)
            if (folder / "campaign.sqlite").exists()
            else study_curves(folder)
        )
    rows, changed, saved = [], 0, []
    for name, x, f in curves:
        full = _idx(x, f)
        k = stop_index(x, f, a.fraction, a.travel_mm * 1e-3)
        pre = full if k is None else _idx(x[:k], f[:k])
        same = pre == full
        changed += not same
        share = 0.0 if k is None else 1.0 - (x[k - 1] - x[0]) / (x[-1] - x[0])
        saved.append(share)
        rows.append({"curve": name, "stop_mm": None if k is None else float(x[k - 1] * 1e3),
                     "saved_share": share, "same": same, "full": full, "prefix": pre})  # fmt: skip
        print(
            f"{name:48s} stop {'—' if k is None else f'{x[k - 1] * 1e3:6.2f} mm'}  "
            f"saved {share * 100:5.1f} %  {'same' if same else 'CHANGED'}  "
            f"full {full['structural_N']} N @ {full['structural_mm']} mm"
            + ("" if same else f"  prefix {pre['structural_N']} N @ {pre['structural_mm']} mm")
        )
    print(
        f"\n{len(curves)} curves, fraction {a.fraction}, travel {a.travel_mm} mm: "
        f"{changed} with changed indices; stroke saved: median {np.median(saved) * 100:.1f} %, "
        f"mean {np.mean(saved) * 100:.1f} %"
    )
    if a.json:
        a.json.write_text(json.dumps({"fraction": a.fraction, "travel_mm": a.travel_mm,
                                      "curves": rows}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
