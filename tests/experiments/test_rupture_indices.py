"""The first crack and the structural rupture (demcal.rupture, docs/rupture.md) on synthetic
curves whose answers are known exactly: piecewise-linear curves with their knots on the
sampling grid (1 um of travel per sample), so every force and position is a sample's."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.errors import ParameterError
from demcal.experiments import indices as ix
from demcal.experiments.ratecheck import RATE_INDICES, rate_check
from demcal.experiments.result import ExperimentResult
from demcal.rupture import (
    DropThresholds,
    first_crack,
    no_drop_reason,
    rupture_indices,
    structural_rupture,
)

MM = 1e-3
Z = np.linspace(0.0, 10.0, 10001) * MM  # sample k at k um


def curve(knots_mm, forces):
    return np.interp(Z, np.asarray(knots_mm) * MM, forces)


def at(mm: float) -> int:
    return int(round(mm * 1000))


def test_two_drops_the_first_is_the_crack_the_largest_the_rupture():
    # 30 N crack at 3 mm (3 N, 10 %), 30 N fall from 45 N at 4 mm, maximum 70 N at the end
    f = curve([0, 1, 3, 3.1, 4, 4.2, 6, 10], [0, 0, 30, 27, 45, 15, 50, 70])
    crack = first_crack(Z, f, window=0.5 * MM)
    assert crack is not None
    assert crack.index == at(3.0) and crack.position == Z[at(3.0)]
    assert crack.force_N == 30.0 and crack.drop_N == pytest.approx(3.0, abs=1e-12)
    assert crack.drop_fraction == pytest.approx(0.1, abs=1e-12) and crack.low_index == at(3.1)
    rup = structural_rupture(Z, f, window=1.0 * MM)
    assert rup is not None
    assert rup.index == at(4.0) and rup.force_N == 45.0
    assert rup.drop_N == pytest.approx(30.0, abs=1e-12) and rup.low_index == at(4.2)
    assert rup.drop_fraction == pytest.approx(30.0 / 45.0, abs=1e-12)
    # the indices of both virtual tests carry them; rupture_force_N keeps its own criterion
    res = ix.compression_indices(Z, f)
    assert res["first_crack_force_N"] == 30.0
    assert res["first_crack_displacement_m"] == Z[at(3.0)]
    assert res["structural_rupture_force_N"] == 45.0
    assert res["structural_rupture_displacement_m"] == Z[at(4.0)]
    assert res["structural_rupture_drop_fraction"] == pytest.approx(2.0 / 3.0, abs=1e-12)
    assert res["first_crack_reason"] is None and res["structural_rupture_reason"] is None
    # rupture_force_N's prominence floor (5 % of max F = 3.5 N) skips the 3 N crack
    assert res["rupture_force_N"] == 45.0
    sh = ix.shear_indices(Z, f, end_displacement_m=10 * MM)
    for key in ix.DROP_KEYS:
        assert sh[key] == res[key]


def test_both_thresholds_must_hold():
    # 0.8 N at 30 N (2.7 %, < 1 N): no; 2 N at 60 N (3.3 %): no; 1.2 N at 10 N (12 %): yes
    f = curve([0, 1, 2, 2.1, 4, 4.1, 6, 6.1, 10], [0, 0, 10, 8.8, 30, 29.2, 60, 58, 65])
    crack = first_crack(Z, f, window=0.5 * MM)
    assert crack.index == at(2.0) and crack.drop_N == pytest.approx(1.2, abs=1e-12)
    assert first_crack(Z, f, window=0.5 * MM, min_drop_N=1.2000001) is None
    assert first_crack(Z, f, window=0.5 * MM, min_drop_N=1.25, min_drop_fraction=0.03).index == at(
        6.0
    )
    assert first_crack(Z, f, window=0.5 * MM, min_drop_N=0.5, min_drop_fraction=0.13) is None
    # without the 10 N crack: the force floor alone decides between the 0.8 N and the 2 N fall
    f2 = curve([0, 1, 4, 4.1, 6, 6.1, 10], [0, 0, 30, 29.2, 60, 58, 65])
    assert first_crack(Z, f2, window=0.5 * MM) is None
    assert first_crack(Z, f2, window=0.5 * MM, min_drop_N=0.9, min_drop_fraction=0.0).index == at(
        6.0
    )
    assert first_crack(Z, f2, window=0.5 * MM, min_drop_N=0.7, min_drop_fraction=0.0).index == at(
        4.0
    )
    # the largest counted fall is the 1.2 N one: nothing else counts at 1 N and 5 %
    assert structural_rupture(Z, f, window=MM).index == at(2.0)


def test_a_fall_longer_than_the_window():
    # peak 40 N at 3 mm; -8 N/mm to 36 N at 3.5 mm; -16 N/mm to 20 N at 4.5 mm; up to 60 N
    f = curve([0, 1, 3, 3.5, 4.5, 6, 10], [0, 0, 40, 36, 20, 60, 61])
    crack = first_crack(Z, f, window=0.5 * MM)
    assert crack.index == at(3.0) and crack.force_N == 40.0
    assert crack.drop_N == pytest.approx(4.0, abs=1e-9) and crack.low_index == at(3.5)
    # the steepest millimetre of the fall starts at 3.5 mm: 16 N from 36 N (8x - 12 N from 3 +x)
    rup = structural_rupture(Z, f, window=MM)
    assert rup.index == at(3.5) and rup.force_N == pytest.approx(36.0, abs=1e-12)
    assert rup.drop_N == pytest.approx(16.0, abs=1e-9) and rup.low_index == at(4.5)
    # a slow decline: 2 N over 2 mm after a 40 N peak is 0.5 N in 0.5 mm, no crack; then
    # 0.6 N/mm: under 1 N in 1 mm, no structural rupture either
    slow = curve([0, 1, 3, 5, 10], [0, 0, 40, 38, 35])
    assert structural_rupture(Z, slow, window=MM) is None
    assert first_crack(Z, slow, window=0.5 * MM) is None
    assert no_drop_reason(Z, slow, window=0.5 * MM) == "no_significant_drop"


def test_a_plateau_is_reported_at_its_first_sample_and_ties_go_to_the_earliest():
    f = curve([0, 1, 3, 3.2, 3.3, 5, 10], [0, 0, 40, 40, 20, 50, 55])
    crack = first_crack(Z, f, window=0.5 * MM)
    assert crack.index == at(3.0) and crack.drop_N == pytest.approx(20.0, abs=1e-9)
    # every plateau sample (exactly 40 N) falls to the same lowest sample within 1 mm: equal
    # drops to the last bit, and the earliest wins
    rup = structural_rupture(Z, f, window=MM)
    assert rup.index == at(3.0) and rup.low_index == at(3.3)
    assert np.all(f[at(3.0) : at(3.2) + 1] == 40.0)


def test_monotone_curve_and_end_of_stroke_maximum_are_no_rupture():
    mono = 6000.0 * Z  # 6 N/mm
    for fn, w in ((first_crack, 0.5 * MM), (structural_rupture, MM)):
        assert fn(Z, mono, window=w) is None
        assert no_drop_reason(Z, mono, window=w) == "end_of_stroke_maximum"
    # a small dip (0.5 N) and the maximum at the very end: still no rupture
    dip = curve([0, 2, 2.1, 10], [0, 12, 11.5, 60])
    assert structural_rupture(Z, dip, window=MM) is None
    res = ix.compression_indices(Z, dip)
    assert res["structural_rupture_force_N"] is None
    assert res["structural_rupture_displacement_m"] is None
    assert res["structural_rupture_reason"] == "end_of_stroke_maximum"
    assert res["first_crack_reason"] == "end_of_stroke_maximum"
    # below the trigger throughout
    low = np.full_like(Z, 0.01)
    assert no_drop_reason(Z, low, window=MM) == "below_trigger"
    assert ix.compression_indices(Z, low)["first_crack_reason"] == "below_trigger"


def test_noise_below_the_thresholds_is_no_crack_and_a_real_drop_is_found_on_it():
    rng = np.random.default_rng(11)
    noise = rng.uniform(-0.45, 0.45, Z.size)  # 0.9 N peak to peak, under the 1 N floor
    ramp = 6000.0 * Z  # 0.006 N per sample: the noise makes a fall at almost every sample
    f = ramp + noise
    assert first_crack(Z, f, window=0.5 * MM) is None
    assert structural_rupture(Z, f, window=MM) is None
    # a 15 N drop at 5 mm on the same noise
    g = np.where(Z <= 5 * MM, ramp, ramp - 15.0) + noise
    pre = slice(0, at(5.0) + 1)
    top = int(np.argmax(g[pre]))  # the highest sample before the drop: no later one exceeds it
    crack = first_crack(Z, g, window=0.5 * MM)
    rup = structural_rupture(Z, g, window=MM)
    assert crack.index == top and crack.force_N == g[top]
    assert rup.index == top
    assert abs(Z[top] - 5 * MM) < 0.2 * MM


def test_trigger_window_unit_and_retraction():
    f = curve([0, 1, 3, 3.1, 10], [0, 0, 30, 10, 40])
    # the same curve in mm with the window in mm gives the same sample
    a = first_crack(Z, f, window=0.5 * MM)
    b = first_crack(Z / MM, f, window=0.5)
    assert a.index == b.index and a.force_N == b.force_N and b.position == pytest.approx(3.0)
    ri = rupture_indices(Z / MM, f, travel_unit_m=MM)
    assert ri.first_crack.index == a.index and ri.structural_rupture.index == a.index
    # a fall that ends more than the window later is not seen from the top
    assert first_crack(Z, f, window=0.05 * MM).drop_N == pytest.approx(10.0, abs=1e-9)
    # a crack below the trigger force is ignored
    assert first_crack(Z, f, window=0.5 * MM, trigger_force_N=31.0) is None
    # the probe going back up after the stroke (force to 0) is no drop
    zr = np.concatenate([Z, Z[::-1][1:]])
    fr = np.concatenate([6000.0 * Z, np.linspace(60.0, 0.0, Z.size)[1:]])
    assert first_crack(zr, fr, window=0.5 * MM) is None
    assert no_drop_reason(zr, fr, window=0.5 * MM) == "end_of_stroke_maximum"
    with pytest.raises(ParameterError, match="window"):
        first_crack(Z, f, window=0.0)
    with pytest.raises(ParameterError, match="min_drop_fraction"):
        structural_rupture(Z, f, window=MM, min_drop_fraction=1.0)
    with pytest.raises(ParameterError):
        first_crack(Z[:5], f, window=MM)


def test_thresholds_pass_through_the_indices():
    f = curve([0, 1, 3, 3.1, 4, 4.2, 6, 10], [0, 0, 30, 27, 45, 15, 50, 70])
    strict = DropThresholds(crack_min_drop_fraction=0.2)
    res = ix.compression_indices(Z, f, thresholds=strict)
    assert res["first_crack_force_N"] == 45.0  # the 10 % drop at 30 N no longer counts
    assert DropThresholds() == DropThresholds(1.0, 0.05, 0.5e-3, 1.0, 0.05, None)


def test_structural_rupture_without_a_window_is_the_largest_loss_before_recovery():
    # the calibrated bulb's shape (docs/rupture.md, "Why no window"): a split at 2 mm whose
    # force falls from 47 N to 6 N over 3 mm, then a second, lower peak at 7.5 mm that falls
    # 22 N within 1 mm. The whole loss of the split is 41 N; its steepest 1 mm only 13.7 N.
    f = curve([0, 2, 5, 7.5, 8.5, 10], [0, 47, 6, 44, 22, 24])
    rup = structural_rupture(Z, f)
    assert rup.force_N == pytest.approx(47.0) and rup.position == pytest.approx(2e-3)
    assert rup.drop_N == pytest.approx(41.0) and rup.low_index == at(5.0)
    late = structural_rupture(Z, f, window=MM)  # the 1 mm window picks the later collapse
    assert late.force_N == pytest.approx(44.0) and late.drop_N == pytest.approx(22.0)
    ri = rupture_indices(Z, f)
    assert ri.structural_rupture.index == rup.index
    # a monotone curve and an end-of-stroke maximum still have none, with the reason
    mono = curve([0, 10], [0, 80])
    ri = rupture_indices(Z, mono)
    assert ri.structural_rupture is None
    assert ri.structural_rupture_reason == "end_of_stroke_maximum"
    # a fall below the floors (1 N and 5 %) is not one: 100 N -> 96 N
    assert structural_rupture(Z, curve([0, 5, 8, 10], [0, 100, 96, 99])) is None
    # the earliest of equal falls; the windowless index is the same in mm as in m
    twin = curve([0, 2, 3, 5, 6, 10], [0, 30, 10, 30, 10, 12])
    assert structural_rupture(Z, twin).index == at(2.0)
    assert structural_rupture(Z / MM, twin).index == at(2.0)


def _fake(indices):
    return ExperimentResult("compression", dict(indices), {})


def test_rate_check_compares_both_indices(monkeypatch, small_cfg):
    import demcal.experiments as ex

    for kind in ("shear", "compression"):
        assert "first_crack_force_N" in RATE_INDICES[kind]
        assert "structural_rupture_force_N" in RATE_INDICES[kind]
    runs = {
        50.0: {"first_crack_force_N": 10.0, "first_crack_displacement_m": 2e-3},
        25.0: {"first_crack_force_N": 10.2, "first_crack_displacement_m": 2.1e-3},
    }
    runs[50.0]["structural_rupture_force_N"] = 40.0
    runs[50.0]["structural_rupture_displacement_m"] = 5e-3
    runs[25.0]["structural_rupture_force_N"] = None
    runs[25.0]["structural_rupture_reason"] = "end_of_stroke_maximum"

    def fake_run(cfg, progress=None):
        return _fake(runs[cfg.simulation.speed_factor])

    monkeypatch.setattr(ex, "run_experiment", fake_run)
    rc = rate_check(small_cfg, 50.0, 0.05)
    crack = rc.changes["first_crack_force_N"]
    assert crack["fast"] == 10.0 and crack["slow"] == 10.2 and crack["passed"] is True
    assert crack["rel_change"] == pytest.approx(0.2 / 10.2)
    assert crack["fast_displacement_m"] == 2e-3 and crack["slow_displacement_m"] == 2.1e-3
    rup = rc.changes["structural_rupture_force_N"]
    # a rupture at one speed only: the speed decides whether it fails, which is no pass
    assert rup["passed"] is False and rup["rel_change"] is None
    assert rup["slow_reason"] == "end_of_stroke_maximum"
    assert rc.passed is False
