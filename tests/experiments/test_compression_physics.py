"""Virtual compression of the small whole bulb under the flat probe."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.experiments import run_experiment

WEAK = {"critical_normal_stress_Pa": 5e4, "critical_shear_stress_Pa": 5e4}


@pytest.fixture(scope="module")
def weak(small_compression_cfg):
    return run_experiment(small_compression_cfg.with_parameters(WEAK))


def test_flat_probe_touches_the_top_after_the_start_gap(weak, small_compression_cfg):
    """The probe face starts start_gap above the highest sphere: the first contact is at a
    travel of exactly start_gap (plus what the settled bulb still moves, < 1 um)."""
    z, f = weak.curve["displacement_m"], weak.curve["force_N"]
    gap = small_compression_cfg.si.start_gap
    step = small_compression_cfg.si.record_interval_distance
    assert np.all(f[z < gap - 1e-6] == 0.0)
    first = z[np.flatnonzero(f > 0.0)[0]]
    assert first == pytest.approx(gap, abs=step + 1e-6)


def test_rupture_is_the_first_peak_where_bonds_break(weak):
    ix = weak.indices
    assert ix["rupture_force_N"] is not None
    assert 0.0 < ix["rupture_force_N"] <= ix["max_force_N"]
    assert ix["deformation_at_rupture_m"] > 0.0
    assert ix["apparent_stiffness_N_per_m"] > 0.0
    # the force falls by at least 10 % within 1 mm after the rupture point (the criterion)
    z, f = weak.curve["displacement_m"], weak.curve["force_N"]
    zr = ix["rupture_displacement_m"]
    window = (z > zr) & (z <= zr + 1e-3)
    assert f[window].min() <= 0.9 * ix["rupture_force_N"]
    # bonds break across the rupture: more in the millimetre after it than in all before it
    broken = weak.curve["bonds_broken"]
    before = np.interp(zr - 1e-3, z, broken)
    after = np.interp(zr + 1e-3, z, broken)
    assert after - before > 0.2 * weak.indices["bonds_broken"]


def test_paper_strengths_cannot_break_bonds(small_compression_cfg):
    """With σ_c = τ_c = 10 MPa and S_n = 1.438e8, S_t = 0.447e8 N/m³ a bond breaks in tension
    only at an elongation σ_c/S_n = 70 mm and in shear at τ_c/S_t = 224 mm (bending: a relative
    rotation σ_c/(S_n R_B) = 51 rad): far beyond any travel here, so none may break and the
    curve has no rupture point."""
    cfg = small_compression_cfg
    assert cfg.si.critical_normal_stress / cfg.si.normal_stiffness > 0.05
    res = run_experiment(cfg)
    assert res.indices["bonds_broken"] == 0
    assert res.indices["rupture_force_N"] is None
    assert res.indices["max_force_N"] > 10.0


def test_stop_rule_on_synthetic_curves():
    """rupture_stop_reached: the force must stay below the fraction of its maximum over the whole
    last stretch of travel, and the fall must count (>= 1 N)."""
    from demcal.experiments.compression import rupture_stop_reached

    x = np.linspace(0.0, 10e-3, 1001)  # 0.01 mm samples
    f = np.where(x < 5e-3, 10.0 * x / 1e-3, 5.0)  # rises to 50 N at 5 mm, then 5 N (0.1 x max)
    k6 = int(np.searchsorted(x, 6.0e-3))  # 1 mm after the split: not yet (the 5 mm sample)
    assert not rupture_stop_reached(x[:k6], f[:k6], 0.5, 1e-3)
    assert rupture_stop_reached(x[: k6 + 2], f[: k6 + 2], 0.5, 1e-3)
    g = f.copy()
    g[k6 - 20] = 30.0  # a reload above half the maximum inside the last millimetre
    assert not rupture_stop_reached(x[: k6 + 2], g[: k6 + 2], 0.5, 1e-3)
    assert not rupture_stop_reached(x, f * 0.01, 0.5, 1e-3)  # a 0.5 N "fall" is no rupture


def test_stopped_compression_is_the_full_strokes_prefix(weak, small_compression_cfg):
    """With test.stop_after_rupture the loading is the same steps until the stop: its curve is
    the full stroke's first samples, bit for bit, and its rupture indices are the full
    stroke's (the rule's premise, measured on 96 paper-size strokes by
    bench/compression_stop_rule.py)."""
    stop = run_experiment(
        small_compression_cfg.with_parameters({**WEAK, "test.stop_after_rupture": True})
    )
    n = stop.curve["force_N"].size
    assert stop.parameters["stopped_at_s"] is not None
    assert n < weak.curve["force_N"].size
    for k in ("displacement_m", "force_N"):
        np.testing.assert_array_equal(stop.curve[k], weak.curve[k][:n])
    for k in ("structural_rupture_force_N", "structural_rupture_displacement_m",
              "first_crack_force_N", "rupture_force_N"):  # fmt: skip
        assert stop.indices[k] == weak.indices[k], k


def test_stop_rule_is_refused_for_shear(small_cfg):
    from demcal.errors import ParameterError

    with pytest.raises(ParameterError) as e:
        small_cfg.with_parameters({"test.stop_after_rupture": True})
    assert "test.stop_after_rupture" in str(e.value)
