"""docs/figures/rupture_indices.png: where the first crack and the structural rupture
(:mod:`demcal.rupture`) land on lab-like curves (the synthetic texture-analyzer exports of
examples/lab) and on simulated ones (result folders of ``demcal simulate`` or
bench/mechanism/run.py).

    python bench/rupture_figure.py SIM_RUN_DIR [SIM_RUN_DIR ...] [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from demcal.lab.curves import read_curve  # noqa: E402
from demcal.rupture import first_crack, structural_rupture  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAB = [
    ("lab-like: whole-bulb compression C01", ROOT / "examples/lab/trials/compression/C01.csv"),
    ("lab-like: flat-blade shear H01", ROOT / "examples/lab/curves/shear_flat_01.csv"),
]


def _sim(run: Path) -> tuple[np.ndarray, np.ndarray]:
    data = np.genfromtxt(run / "curve.csv", delimiter=",", names=True)
    return data["displacement_m"], data["force_N"]


def _panel(ax, title: str, x_m: np.ndarray, f: np.ndarray) -> None:
    ax.plot(x_m * 1e3, f, lw=0.8, color="0.3")
    fc = first_crack(x_m, f, window=0.5e-3)
    sr = structural_rupture(x_m, f)
    if fc:
        ax.plot(fc.position * 1e3, fc.force_N, "v", color="C0", ms=8,
                label=f"first crack {fc.force_N:.1f} N @ {fc.position * 1e3:.2f} mm")  # fmt: skip
    if sr:
        ax.plot(sr.position * 1e3, sr.force_N, "s", color="C3", ms=7, mfc="none", mew=1.5,
                label=f"structural rupture {sr.force_N:.1f} N @ {sr.position * 1e3:.2f} mm, "
                f"fall {100 * sr.drop_fraction:.0f} %")  # fmt: skip
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("travel (mm)")
    ax.set_ylabel("force (N)")
    ax.legend(fontsize=7)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", default=str(ROOT / "docs/figures/rupture_indices.png"))
    a = ap.parse_args(argv)
    panels = []
    for title, path in LAB:
        c = read_curve(path)
        panels.append((title, np.asarray(c.distance_m), np.asarray(c.force_N)))
    for run in a.runs:
        x, f = _sim(run)
        panels.append((f"simulated: {run.name}", x, f))
    n = len(panels)
    cols = 2
    fig, axs = plt.subplots((n + 1) // cols, cols, figsize=(12, 3.6 * ((n + 1) // cols)))
    for ax, (title, x, f) in zip(np.ravel(axs), panels):
        _panel(ax, title, x, f)
    for ax in np.ravel(axs)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(a.out, dpi=85)
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
