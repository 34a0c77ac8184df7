"""Figures of the mechanism study (docs/mechanism.md): curves with their indices marked, and
the Pareto fronts of the two relative errors each model variant can reach.

    python bench/mechanism/figures.py RUNS_DIR OUT_DIR

Fronts: a variant measured at its strengths (σ_c, τ_c) gives mean flat maximum S0 and mean
compression rupture C0; scaling both strengths by k moves them along S = S0 k^a, C = C0 k^b,
with a, b the exponents measured between the strengths ×0.5 and ×1 of the same variant
(``<name>_half`` runs; the base model's where none was run). Its front is the set of
(|S/37.6 − 1|, |C/40.61 − 1|) between the k that hits the shear target and the k that hits the
compression target.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from analyze import LAB_COMPRESSION_N, LAB_SHEAR_N, collect, read_curve  # noqa: E402

SHOW = ["base", "joint001", "weib2", "mufb01", "coarse", "probe10", "stiff1e9_15", "m1", "m3"]
#: the second round (docs/mechanism.md, "Tensile against shear strength", "Stiff bonds")
SHOW2 = ["m1", "sr_m1", "sr_m1s270", "sr_m1sn5e7", "sr_m1stiff", "ms100", "hs100", "jr1"]
#: the third round (docs/mechanism.md, "Softening bonds", "The probe's diameter")
SHOW3 = ["m1", "m1probe10", "m1probe127", "m1probe15", "m1probe20", "soft4k26", "soft12k16"]
#: m1 under smaller probes: compression-only runs, whose half bulb is m1's
PROBES = ("m1probe10", "m1probe127", "m1probe15", "m1probe20")
#: candidates of the m1 model scale with m1's strength exponents (m1 vs m1_half)
EXPONENTS_FROM = {
    n: "m1"
    for n in ("sr_m1", "sr_m1s270", "sr_m1sn5e7", "sr_m1stiff", "ms100", "jr1", "m2", "m3") + PROBES
}


def curves(root: str, data: dict, out: str, show: list[str] = SHOW) -> None:
    fig, axs = plt.subplots(1, 2, figsize=(13, 5))
    for k, name in enumerate(n for n in show if n in data):
        col = f"C{k}"
        for test, ax in (("compression", axs[0]), ("shear", axs[1])):
            for seed, v in sorted(data[name].get(test, {}).items())[:1]:
                x, f = read_curve(f"{root}/{name}_{test}_s{seed}")
                ax.plot(x * 1e3, f, lw=0.8, color=col, label=f"{name} (seed {seed})")
                if test == "compression":
                    if v["structural_N"]:
                        ax.plot(v["structural_mm"], v["structural_N"], "s", color=col, ms=6)
                    if v["first_crack_N"]:
                        ax.plot(v["first_crack_mm"], v["first_crack_N"], "v", color=col, ms=6)
                else:
                    ax.plot(v["max_mm"], v["max_N"], "o", color=col, ms=5)
    axs[0].axhline(LAB_COMPRESSION_N, color="k", ls="--", lw=0.8)
    axs[1].axhline(LAB_SHEAR_N, color="k", ls="--", lw=0.8)
    axs[0].set_title("whole-bulb compression (■ structural rupture, ▼ first crack)")
    axs[1].set_title("half bulb, flat blade (● maximum)")
    for ax in axs:
        ax.set_xlabel("tool travel (mm)")
        ax.set_ylabel("force (N)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def _means(d: dict) -> tuple[float | None, float | None]:
    c = [v["structural_N"] for v in d.get("compression", {}).values() if v["structural_N"]]
    s = [v["max_N"] for v in d.get("shear", {}).values()]
    return (float(np.mean(s)) if s else None, float(np.mean(c)) if c else None)


def fronts(data: dict, out: str) -> dict:
    base_s, base_c = _means(data["base"])
    a0 = b0 = 1.0
    if "base_half" in data:
        sh, ch = _means(data["base_half"])
        a0, b0 = np.log(base_s / sh) / np.log(2.0), np.log(base_c / ch) / np.log(2.0)
    res = {}
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    for name, d in data.items():
        if name.endswith(("_half", "x20", "x80")) or name == "sr_m1t10":
            continue
        s0, c0 = _means(d)
        if c0 is None:
            continue
        if s0 is None:  # compression-only candidates: the half bulb is the base model's (m1's
            s0 = _means(data["m1"])[0] if name in PROBES else base_s  # for the m1 probes)
        a, b = a0, b0
        half = f"{EXPONENTS_FROM.get(name, name)}_half"
        if half in data:
            sh, ch = _means(data[half])
            s1, c1 = _means(data[EXPONENTS_FROM.get(name, name)])
            a, b = np.log(s1 / sh) / np.log(2.0), np.log(c1 / ch) / np.log(2.0)
        ks = (LAB_SHEAR_N / s0) ** (1 / a)
        kc = (LAB_COMPRESSION_N / c0) ** (1 / b)
        k = np.geomspace(min(ks, kc), max(ks, kc), 200)
        es = np.abs(s0 * k**a / LAB_SHEAR_N - 1)
        ec = np.abs(c0 * k**b / LAB_COMPRESSION_N - 1)
        best = float(np.min(np.maximum(es, ec)))
        res[name] = {"a": float(a), "b": float(b), "minimax_error": best, "ratio": c0 / s0}
        if name in SHOW or name in SHOW2 or name in SHOW3 or best < 1.0:
            ax.plot(es * 100, ec * 100, lw=1.2, label=f"{name}: min max error {best * 100:.0f} %")
    ax.add_patch(plt.Rectangle((0, 0), 5, 5, color="g", alpha=0.2, label="both within 5 %"))
    ax.set_xlabel("flat-blade maximum: relative error (%)")
    ax.set_ylabel("compression rupture: relative error (%)")
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 500)
    ax.legend(fontsize=7)
    ax.set_title("what each variant can reach by its strengths")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    return res


if __name__ == "__main__":
    root, outdir = sys.argv[1], sys.argv[2]
    data = collect(root)
    curves(root, data, f"{outdir}/mechanism_curves.png")
    curves(root, data, f"{outdir}/mechanism_curves_strength_ratio.png", SHOW2)
    curves(root, data, f"{outdir}/mechanism_curves_probe.png", SHOW3)
    for name, r in sorted(
        fronts(data, f"{outdir}/mechanism_fronts.png").items(), key=lambda t: t[1]["minimax_error"]
    ):
        print(
            f"{name:14s} ratio {r['ratio']:.2f}  a {r['a']:.2f} b {r['b']:.2f}  "
            f"min max error {r['minimax_error'] * 100:.0f} %"
        )
