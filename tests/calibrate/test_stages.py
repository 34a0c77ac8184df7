"""Stage logic checked mathematically: decision rules on known numbers, and whole campaigns on a
response that is an exact quadratic of the factors (so the answer is known)."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.calibrate import stages as rules
from demcal.calibrate.campaign import Campaign
from demcal.calibrate.config import campaign_config_from_dict
from demcal.calibrate.store import Store

from . import analytic
from .conftest import analytic_config

T = 37.6


def test_single_factor_rule_crossing_and_no_crossing():
    levels = {"a": [1, 2, 3, 4, 5], "b": [1, 2, 3, 4, 5]}
    resp = {"a": [10, 20, 30, 40, 50], "b": [29.0, 29.1, 29.2, 29.3, 29.1]}
    d = rules.single_factor_decision(levels, resp, T, base_level=3)
    assert d["screening_levels"]["a"] == [3.0, 4.0]  # 30 -> 40 crosses 37.6
    assert d["crossings"]["a"] == [[3.0, 4.0]]
    # no crossing: the base level and the neighbour nearer the target (29.3 at level 4)
    assert d["screening_levels"]["b"] == [3.0, 4.0]
    assert d["effects"]["a"] == 40 and d["effects"]["b"] == pytest.approx(0.3)
    assert d["ranking"] == ["a", "b"]


def test_bracket_on_the_papers_table_6():
    # Table 6: 14.3, 37, 75, 106.8, ... N; the paper takes groups 1-3 around group 2 (37 N)
    k, c, why = rules.find_bracket([14.3, 37.0, 75.0, 106.8, 132.5, 141.2], T)
    assert (k, c) == (2, 1)
    assert "step 1 is nearer" in why
    # descending path, and a path that never passes the target
    assert rules.find_bracket([80.0, 50.0, 30.0], T)[:2] == (2, 2)
    k, c, _ = rules.find_bracket([10.0, 20.0, 30.0], T)
    assert (k, c) == (None, 2)


def test_significance_rule_and_fallback():
    p = {"a": 0.001, "b": 0.3, "c": 0.04}
    t = {"a": 9.0, "b": 1.0, "c": -2.5}
    assert rules.significant_factors(p, t, 0.05, 2)[0] == ["a", "c"]
    sig, why = rules.significant_factors({"a": 0.2, "b": 0.3, "c": 0.5}, t, 0.05, 2)
    assert sig == ["a", "c"] and "largest |t|" in why


def test_significant_factors_capped_at_the_largest_t():
    p = {"a": 0.001, "b": 0.01, "c": 0.02, "d": 0.04, "e": 0.5}
    t = {"a": 9.0, "b": -6.0, "c": 7.0, "d": 2.5, "e": 0.3}
    sig, why = rules.significant_factors(p, t, 0.05, 3, max_count=3)
    assert sig == ["a", "c", "b"]  # four reach p < 0.05; the three largest |t| go on
    assert "d also significant but held at the base level" in why
    assert rules.significant_factors(p, t, 0.05, 3)[0] == ["a", "c", "b", "d"]


def test_calibration_interval_of_a_linear_band():
    # F(u) = 30 + 10 u with a band of +-1 N: the target 37.6 lies inside for u in [0.66, 0.86]
    def ci(X):
        f = 30 + 10 * X[:, 0]
        return f - 1.0, f + 1.0

    lo, hi = rules.calibration_interval(ci, [0.76, 0.0], 0, T)
    assert lo == pytest.approx(0.66, abs=0.005) and hi == pytest.approx(0.86, abs=0.005)


def test_nearest_point_on_a_linear_target_surface():
    # F = 30 + 4 u + 3 v = 35: the nearest point to the origin is (4, 3)·5/25 = (0.8, 0.6)
    def pred(X):
        return 30 + 4 * X[:, 0] + 3 * X[:, 1]

    x = rules.nearest_on_target(pred, [0.5, 1.0], 35.0)
    np.testing.assert_allclose(x, [0.8, 0.6], atol=1e-6)


def test_default_screening_is_16_run_resolution_iv():
    from demcal.doe.designs import fractional_factorial

    p = rules.default_fraction(6)
    d = fractional_factorial({f"x{i}": (0, 1) for i in range(1, 7)}, n_fraction=p)
    assert (p, d.n_runs, d.info["resolution"]) == (2, 16, 4)
    # main effects are not aliased with each other (unlike the paper's Table 4)
    c = d.coded
    assert np.allclose(c.T @ c, 16 * np.eye(6))


def _run(tmp_path, **sections):
    cfg = campaign_config_from_dict(analytic_config(**sections))
    return Campaign(cfg, tmp_path).run(), cfg


def test_campaign_finds_the_exact_target_of_a_quadratic(tmp_path):
    s, cfg = _run(tmp_path)
    with Store(tmp_path) as st:
        stg = st.stages()
    sc = stg["screening"][1]
    # x2 and x3 drive the response (12 and 6 N per 1e8 N/m3); x1, x4, x5 barely (< 0.1 N)
    assert {"normal_stiffness_N_per_m3", "shear_stiffness_N_per_m3"} <= set(sc["significant"])
    assert not {"contact_radius_mm", "critical_normal_stress_Pa", "critical_shear_stress_Pa"} & set(
        sc["significant"]
    )
    assert sc["design"]["resolution"] == 4 and sc["design"]["n_runs"] == 16
    bb = stg["box_behnken"][1]
    # the response is a quadratic polynomial: the response surface reproduces it exactly
    assert bb["fit"]["fit"]["r2"] == pytest.approx(1.0, abs=1e-9)
    # the bracket from steepest ascent contains a point on the target
    assert s["predicted_N"] == pytest.approx(T, abs=1e-6)
    # ... so the confirmation run at the optimum hits the target
    assert s["simulated_N"] == pytest.approx(T, abs=1e-6)
    assert analytic.poly(s["calibrated"]) == pytest.approx(T, abs=1e-6)
    # non-significant factors stay at the base level (paper: level 3)
    assert s["calibrated"]["contact_radius_mm"] == 1.6
    # validation: arc 0.8 F, oblique 1.2 F, compression 3 F (analytic.quadratic)
    v = s["validation"]
    assert v["shear_arc"]["simulated"] == pytest.approx(0.8 * T, abs=1e-5)
    assert v["shear_oblique"]["simulated"] == pytest.approx(1.2 * T, abs=1e-5)
    assert v["compression"]["rel_error"] == pytest.approx(abs(3 * T - 110) / 110, abs=1e-6)
    assert s["runs_failed"] == 0


def test_validation_runs_go_with_the_confirmation_and_are_not_run_again(tmp_path):
    from demcal.calibrate.campaign import _NoProgress

    class Record(_NoProgress):
        def __init__(self):
            self.started = {}

        def stage_started(self, name, n_runs, n_todo):
            self.started[name] = (n_runs, n_todo)

    cfg = campaign_config_from_dict(analytic_config())
    rec = Record()
    s = Campaign(cfg, tmp_path, progress=rec).run()
    # the confirmation batch ran the three validation runs too (the flat blade's is the
    # confirmation's first packing): the validation stage found all four done
    assert rec.started["validation"] == (4, 0)
    with Store(tmp_path) as st:
        assert st.stages()["validation"][0] == "done"
        n_conf = len(st.stages()["optimization"][1]["confirmation"])
    assert rec.started["optimization"][1] == n_conf + 3
    assert set(s["validation"]) == {"shear_flat", "shear_arc", "shear_oblique", "compression"}


def test_resume_and_changed_config_reuse_runs(tmp_path):
    s1, cfg = _run(tmp_path)
    with Store(tmp_path) as st:
        before = {r.id: (r.finished_at, r.attempts) for r in st.runs()}
    # the same campaign again: nothing is run again
    s2, _ = _run(tmp_path)
    with Store(tmp_path) as st:
        after = {r.id: (r.finished_at, r.attempts) for r in st.runs()}
    assert after == before
    assert s2["calibrated"] == s1["calibrated"]
    # a changed measured value changes no run input: all reused
    _run(tmp_path, validation={"measured": {"shear_flat_N": 38.0, "compression_rupture_N": 1e2}})
    with Store(tmp_path) as st:
        assert {r.id: (r.finished_at, r.attempts) for r in st.runs()} == before
    # one changed level (x1 level 5: 2.0 -> 1.9 mm) needs exactly one new run
    from demcal.calibrate.config import PAPER_LEVELS, PAPER_RANGES

    factors = {
        f: {"low": PAPER_RANGES[f][0], "high": PAPER_RANGES[f][1], "levels": list(PAPER_LEVELS[f])}
        for f in PAPER_RANGES
    }
    factors["contact_radius_mm"]["levels"][4] = 1.9
    _run(tmp_path, factors=factors)
    with Store(tmp_path) as st:
        runs = st.runs()
        assert len(runs) == len(before) + 1
        new = [r for r in runs if r.id not in before]
        assert new[0].params["contact_radius_mm"] == 1.9


def test_failed_runs_are_retried_once_and_recorded(tmp_path, monkeypatch):
    mark = tmp_path / "marks"
    mark.mkdir()
    monkeypatch.setenv("DEMCAL_TEST_MARK_DIR", str(mark))
    s, _ = _run(
        tmp_path / "a", test={"function": f"{analytic.__file__}:failing_once", "target_N": T}
    )
    with Store(tmp_path / "a") as st:
        runs = st.runs()
    assert s["runs_failed"] == 0
    assert all(r.status == "done" and r.attempts == 2 for r in runs)
    # a run that always diverges fails after its retry; the campaign goes on
    s, _ = _run(
        tmp_path / "b", test={"function": f"{analytic.__file__}:nan_at_x1_max", "target_N": T}
    )
    with Store(tmp_path / "b") as st:
        failed = st.runs("failed")
    assert s["runs_failed"] == 1 and len(failed) == 1
    assert failed[0].attempts == 2 and "diverged" in failed[0].error
    assert failed[0].params["contact_radius_mm"] == 2.0
    assert s["simulated_N"] == pytest.approx(T, abs=1e-6)


def test_an_undefined_index_is_not_run_again_and_its_curve_is_kept(tmp_path):
    # the same inputs and seed give the same curve: a retry would only repeat it
    s, _ = _run(
        tmp_path, test={"function": f"{analytic.__file__}:undefined_at_x1_max", "target_N": T}
    )
    with Store(tmp_path) as st:
        failed = st.runs("failed")
        assert len(failed) == 1 and failed[0].attempts == 1
        assert "undefined for this run" in failed[0].error and "not retried" in failed[0].error
        assert failed[0].indices == {"max_force_N": None}
        curve = st.load_curve(failed[0])
    assert curve is not None and curve["force_N"][-1] == pytest.approx(5.0)
    assert s["runs_failed"] == 1
    assert s["simulated_N"] == pytest.approx(T, abs=1e-6)


def test_user_step_reproduces_the_papers_path(tmp_path):
    # screening skipped; the paper's Table 6 start and step by hand
    start = {
        "normal_stiffness_N_per_m3": 0.3e8,
        "shear_stiffness_N_per_m3": 0.3e8,
        "bond_radius_mm": 1.3,
    }
    step = {
        "normal_stiffness_N_per_m3": 0.8e8,
        "shear_stiffness_N_per_m3": 0.8e8,
        "bond_radius_mm": 0.08,
    }
    stages = {
        "single_factor": {"enabled": False},
        "screening": {"enabled": False},
        "steepest_ascent": {"factors": list(start), "start": start, "step": step, "max_steps": 5},
        "box_behnken": {"center_points": 1},
    }
    s, _ = _run(tmp_path, stages=stages)
    with Store(tmp_path) as st:
        sa = st.stages()["steepest_ascent"][1]
    table6 = [(0.3, 0.3, 1.3), (1.1, 1.1, 1.38), (1.9, 1.9, 1.46)]
    for m, (a, b, c) in enumerate(table6):
        p = sa["steps"][m]
        assert p["normal_stiffness_N_per_m3"] == pytest.approx(a * 1e8)
        assert p["shear_stiffness_N_per_m3"] == pytest.approx(b * 1e8)
        assert p["bond_radius_mm"] == pytest.approx(c)
    # analytic response at step m: passes 37.6 N between step 0 and 1
    ys = [analytic.poly({**s["calibrated"], **p}) for p in sa["steps"]]
    assert sa["responses"] == pytest.approx(ys)
    assert s["simulated_N"] == pytest.approx(T, abs=1e-6)


def test_validation_on_fresh_packings_reports_intervals(tmp_path):
    """validation.replicates = 3 with fresh_packings: each test runs on seeds 1001, 1002, 1003
    (no other stage's packings); the table gives their mean with the Student-t 95 % confidence
    interval x̄ ± t s/√n and prediction interval x̄ ± t s √(1 + 1/n), computed here from the
    analytic responses (F + 0.3 z(seed))."""
    from scipy import stats

    s, cfg = _run(tmp_path, validation={"replicates": 3, "fresh_packings": True})
    v = s["validation"]["shear_arc"]
    assert v["seeds"] == [1001, 1002, 1003]
    p = dict(s["calibrated"], blade="arc")
    vals = np.array([analytic.quadratic(p, "shear", k)["max_force_N"] for k in v["seeds"]])
    m, sd, t = vals.mean(), vals.std(ddof=1), stats.t.ppf(0.975, 2)
    assert v["n"] == 3 and v["simulated"] == pytest.approx(m, abs=1e-9)
    assert v["ci95"] == pytest.approx([m - t * sd / np.sqrt(3), m + t * sd / np.sqrt(3)])
    assert v["pi95"] == pytest.approx([m - t * sd * np.sqrt(4 / 3), m + t * sd * np.sqrt(4 / 3)])
    # the replicates differ (fresh packings), so the intervals have width
    assert sd > 0.0
