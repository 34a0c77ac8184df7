"""The mechanism study's table (docs/mechanism.md): per candidate, the compression structural
rupture, first crack and maximum, the flat-blade maximum, and the ratio of the means.

    python bench/mechanism/analyze.py [RUNS_DIR] [--markdown] [--json OUT]

RUNS_DIR holds the folders ``<candidate>_<test>_s<seed>`` written by ``bench/mechanism/run.py``
(each a ``demcal`` result folder: curve.csv, summary.json). The indices are recomputed from
curve.csv with :mod:`demcal.rupture`, so the table does not depend on the version that ran.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
from collections import defaultdict

import numpy as np

from demcal.rupture import first_crack, structural_rupture

LAB_SHEAR_N, LAB_COMPRESSION_N = 37.6, 40.61


def read_curve(run: str) -> tuple[np.ndarray, np.ndarray]:
    with open(f"{run}/curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    x = np.array([float(r["displacement_m"]) for r in rows])
    f = np.array([float(r["force_N"]) for r in rows])
    return x, f


def indices(run: str) -> dict:
    """Max, first crack and structural rupture (N, mm) of one run's curve."""
    x, f = read_curve(run)
    fc = first_crack(x, f, window=0.5e-3)
    sr = structural_rupture(x, f)
    s = json.load(open(f"{run}/summary.json"))
    i = s["indices"]
    k = int(np.argmax(f))
    return {
        "max_N": float(f[k]),
        "max_mm": float(x[k] * 1e3),
        "end_mm": float(x[-1] * 1e3),
        "first_crack_N": fc.force_N if fc else None,
        "first_crack_mm": fc.position * 1e3 if fc else None,
        "structural_N": sr.force_N if sr else None,
        "structural_mm": sr.position * 1e3 if sr else None,
        "structural_drop": sr.drop_fraction if sr else None,
        "E_MPa": i.get("virtual_elastic_modulus_MPa"),
        "bonds_broken": i.get("bonds_broken"),
        "wall_s": s.get("wall_time_s"),
    }


def collect(root: str) -> dict:
    out: dict = defaultdict(lambda: defaultdict(dict))
    for run in sorted(glob.glob(f"{root}/*_s*")):
        if not os.path.exists(f"{run}/summary.json"):
            continue
        stem, seed = os.path.basename(run).rsplit("_s", 1)
        name, test = stem.rsplit("_", 1)
        out[name][test][int(seed)] = indices(run)
    return out


def _mean(vals: list[float]) -> float | None:
    v = [a for a in vals if a is not None]
    return float(np.mean(v)) if v else None


def summarise(data: dict) -> list[dict]:
    rows = []
    for name, d in data.items():
        c, s = d.get("compression", {}), d.get("shear", {})
        cs = _mean([v["structural_N"] for v in c.values()])
        cf = _mean([v["first_crack_N"] for v in c.values()])
        sm = _mean([v["max_N"] for v in s.values()])
        rows.append(
            {
                "candidate": name,
                "n_compression": len(c),
                "n_shear": len(s),
                "compression_structural_N": [
                    round(v["structural_N"], 1) if v["structural_N"] else None
                    for _, v in sorted(c.items())
                ],
                "compression_structural_mm": [
                    round(v["structural_mm"], 2) if v["structural_mm"] else None
                    for _, v in sorted(c.items())
                ],
                "compression_first_crack_N": [
                    round(v["first_crack_N"], 1) if v["first_crack_N"] else None
                    for _, v in sorted(c.items())
                ],
                "compression_first_crack_mm": [
                    round(v["first_crack_mm"], 2) if v["first_crack_mm"] else None
                    for _, v in sorted(c.items())
                ],
                "shear_max_N": [round(v["max_N"], 1) for _, v in sorted(s.items())],
                "shear_max_mm": [round(v["max_mm"], 2) for _, v in sorted(s.items())],
                "ratio_structural": cs / sm if cs and sm else None,
                "ratio_first_crack": cf / sm if cf and sm else None,
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    h = (
        "| candidate | compression structural rupture (N @ mm) | first crack (N @ mm) | "
        "flat max (N @ mm) | structural / flat | first crack / flat |"
    )
    lines = [h, "|" + "---|" * 6]
    for r in rows:

        def pair(a, b):
            return ", ".join(f"{x} @ {y}" for x, y in zip(a, b)) or "—"

        rs = f"{r['ratio_structural']:.2f}" if r["ratio_structural"] else "—"
        rf = f"{r['ratio_first_crack']:.2f}" if r["ratio_first_crack"] else "—"
        cs = pair(r["compression_structural_N"], r["compression_structural_mm"])
        cf = pair(r["compression_first_crack_N"], r["compression_first_crack_mm"])
        sm = pair(r["shear_max_N"], r["shear_max_mm"])
        lines.append(f"| {r['candidate']} | {cs} | {cf} | {sm} | {rs} | {rf} |")
    lines.append(
        f"| lab | {LAB_COMPRESSION_N} | | {LAB_SHEAR_N} | {LAB_COMPRESSION_N / LAB_SHEAR_N:.2f} | |"
    )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="?", default="runs/mechanism")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    data = collect(a.runs)
    rows = summarise(data)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"rows": rows, "runs": data}, fh, indent=1)
    print(markdown(rows) if a.markdown else json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
