"""The first crack and the structural rupture are one definition for lab and virtual curves:
the same samples give the same numbers through `demcal.lab.curve_indices` and through
`demcal.experiments.indices`; and where they land on the stored real-shaped curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demcal.experiments import indices as ix
from demcal.lab.curves import Curve, curve_format, curve_indices, read_curve

ROOT = Path(__file__).resolve().parents[2]
C01 = ROOT / "examples" / "lab" / "trials" / "compression" / "C01.csv"
SHEAR = ROOT / "examples" / "lab" / "curves" / "shear_flat_01.csv"
LAMMPS = ROOT / "tests" / "data" / "lammps" / "bulb_edem_force.csv"

NAMES = ("first_crack", "structural_rupture")


def _same(lab: dict, virtual: dict) -> None:
    for name in NAMES:
        for what in ("force_N", "drop_N", "drop_fraction", "reason"):
            assert lab[f"{name}_{what}"] == virtual[f"{name}_{what}"], (name, what)
        zm = virtual[f"{name}_displacement_m"]
        mm = lab[f"distance_at_{name}_mm"]
        assert (mm is None) == (zm is None)
        if zm is not None:
            assert mm == zm * 1e3


def test_a_lab_curve_and_a_virtual_curve_of_the_same_samples_give_the_same_numbers(tmp_path):
    # a two-drop curve written as a texture-analyzer export (repr: the file holds the exact
    # binary values) and read back, against the same arrays given to the virtual indices
    z = np.linspace(0.0, 10.0, 2001) * 1e-3
    f = np.interp(z, np.array([0, 1, 3, 3.1, 4, 4.2, 6, 10]) * 1e-3, [0, 0, 30, 27, 45, 15, 50, 70])
    t = z / (25e-3 / 60)
    p = tmp_path / "c.csv"
    p.write_text(
        "Time (s),Force (N),Displacement (mm)\n"
        + "".join(
            f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), f.tolist(), (z * 1e3).tolist())
        )
    )
    c = read_curve(p, curve_format("tms-pro"))
    lab = curve_indices(c, x="distance")
    virtual = ix.compression_indices(c.distance_m, c.force_N)
    _same(lab, virtual)
    assert lab["first_crack_force_N"] == 30.0 and lab["structural_rupture_force_N"] == 45.0
    assert virtual == ix.compression_indices(c.distance_m, c.force_N)  # deterministic
    # on the time axis the positions are times, the samples the same
    lab_t = curve_indices(c, x="time")
    i = int(np.flatnonzero(c.force_N == 45.0)[0])
    assert lab_t["time_at_structural_rupture_s"] == c.time_s[i]
    # the stored compression trial, read by the lab reader, against its arrays
    c01 = read_curve(C01, curve_format("tms-pro"))
    _same(curve_indices(c01, x="distance"), ix.compression_indices(c01.distance_m, c01.force_N))


def test_time_only_curve_needs_the_speed():
    z = np.linspace(0.0, 6.0, 601) * 1e-3
    f = np.interp(z, np.array([0, 3, 3.05, 6]) * 1e-3, [0, 30, 12, 35])
    speed = 25.0 / 60.0  # mm/s
    t = z * 1e3 / speed
    timed = curve_indices(Curve(t, f, None), x="time", speed_mm_per_s=speed)
    ref = curve_indices(Curve(t, f, z), x="time")
    for name in NAMES:
        assert timed[f"{name}_force_N"] == ref[f"{name}_force_N"] == 30.0
        assert timed[f"time_at_{name}_s"] == ref[f"time_at_{name}_s"]
    bare = curve_indices(Curve(t, f, None), x="time")
    assert bare["first_crack_force_N"] is None and bare["first_crack_reason"] == "no_travel"
    assert bare["structural_rupture_reason"] == "no_travel"
    custom = curve_indices(Curve(t, f, z), x="time", drop_thresholds={"crack_min_drop_N": 20.0})
    assert custom["first_crack_force_N"] is None and custom["structural_rupture_force_N"] == 30.0


def test_where_the_indices_land_on_the_stored_curves():
    # the synthetic whole-bulb compression C01: one sudden rupture, both indices at its peak
    c01 = read_curve(C01, curve_format("tms-pro"))
    ind = curve_indices(c01, x="distance")
    top = int(np.argmax(c01.force_N))
    assert ind["first_crack_force_N"] == ind["structural_rupture_force_N"] == 418.03
    assert ind["distance_at_first_crack_mm"] == pytest.approx(1.217, abs=1e-9)
    assert ind["distance_at_structural_rupture_mm"] == ind["distance_at_first_crack_mm"]
    assert ind["structural_rupture_drop_N"] == pytest.approx(418.03 - c01.force_N[top + 12 :].min())
    # the synthetic flat-blade shear: the crack is the maximum (37.51 N at 11.80 mm); after a
    # dip the force recovers to 37.45 N at 12.00 mm, never above the maximum, and then falls to
    # 0.21 N: the whole loss from the maximum, 37.3 N, is the structural rupture (a 1 mm window
    # would start it at the recovered 37.45 N instead)
    sh = curve_indices(read_curve(SHEAR, curve_format("tms-pro")), x="distance")
    assert sh["first_crack_force_N"] == 37.51
    assert sh["distance_at_first_crack_mm"] == pytest.approx(11.8, abs=1e-9)
    assert sh["structural_rupture_force_N"] == 37.51
    assert sh["distance_at_structural_rupture_mm"] == pytest.approx(11.8, abs=1e-9)
    assert sh["structural_rupture_drop_N"] == pytest.approx(37.3, abs=1e-9)
    assert sh["structural_rupture_drop_N"] > sh["first_crack_drop_N"] > 28.0
    windowed = curve_indices(
        read_curve(SHEAR, curve_format("tms-pro")),
        x="distance",
        drop_thresholds={"rupture_window_m": 1e-3},
    )
    assert windowed["structural_rupture_force_N"] == 37.45
    # the LAMMPS reference compression (unbreakable bonds, 2 mm): elastic to the end, no index
    a = np.loadtxt(LAMMPS, delimiter=",", skiprows=1)
    res = ix.compression_indices(a[:, 2], a[:, 3])
    for name in NAMES:
        assert res[f"{name}_force_N"] is None
        assert res[f"{name}_reason"] == "end_of_stroke_maximum"


SHARED = Path(__file__).resolve().parents[3] / "shared" / "lab-formats"


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/lab-formats is not here")
def test_real_exports_of_other_materials():
    from demcal.lab.curves import read_curves

    gf = 9.80665e-3
    # a cryogel compressed to 2.25 mm and released (90,001 rows): 0.18 N at most, and the
    # release is no drop: the loading branch ends at the largest travel
    (gel,) = read_curves(SHARED / "sms_exponent_sampleGel.tab")
    ind = curve_indices(gel, x="distance")
    assert ind["first_crack_reason"] == ind["structural_rupture_reason"] == "end_of_stroke_maximum"
    # three compression cycles to 53 N (Bluehill, recorded negative): elastic, no index
    (cyc,) = read_curves(SHARED / "instron_bh2_vero_clear_ccyclic_specimen6.csv")
    ind = curve_indices(cyc, x="time")
    assert ind["structural_rupture_force_N"] is None
    assert ind["structural_rupture_reason"] == "end_of_stroke_maximum"
    # a peel test that breaks at 12 gf: under the 1 N floor of a bulb, no index; without the
    # force floor its fall to nothing from the file's maximum is the structural rupture
    (peel,) = read_curves(SHARED / "mecmesin_peel_sample2.txt")
    ind = curve_indices(peel, x="distance")
    assert ind["first_crack_reason"] == "no_significant_drop"
    free = curve_indices(
        peel, x="distance", drop_thresholds={"crack_min_drop_N": 0.0, "rupture_min_drop_N": 0.0}
    )
    assert free["structural_rupture_force_N"] == pytest.approx(12 * gf)
    assert free["structural_rupture_drop_fraction"] == pytest.approx(1.0)
    assert free["first_crack_force_N"] < free["structural_rupture_force_N"]
