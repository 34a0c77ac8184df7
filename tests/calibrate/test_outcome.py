"""Whether a campaign reached its target, the band it used, its warnings and `demcal run`'s exit
code, on the analytic response of :mod:`analytic` (whose values are known exactly)."""

from __future__ import annotations

import json
import math

import pytest

from demcal.calibrate import diagnostics
from demcal.calibrate.config import campaign_config_from_dict
from demcal.calibrate.store import Store
from demcal.cli import main
from demcal.cli.campaign import EXIT_TARGET_NOT_REACHED
from demcal.errors import ParameterError

from .conftest import analytic_config, write_toml

T = 37.6
INERT = {"contact_radius_mm", "critical_normal_stress_Pa", "critical_shear_stress_Pa"}


def test_band_is_coverage_times_combined_standard_error():
    cfg = campaign_config_from_dict(analytic_config(test={"target_std_error_N": 1.0}))
    stages = {"optimization": ("done", {"confirmation": [10.0, 12.0, 14.0], "simulated_N": 12.0})}
    out = diagnostics.target_outcome(cfg, stages)
    # s_model = 2 N over n = 3 runs, s_meas = 1 N: 2 sqrt(1 + 4/3) = 3.055 N > 5 % of 37.6 N
    assert out["target_tolerance_N"] == pytest.approx(2.0 * math.sqrt(1.0 + 4.0 / 3.0), rel=1e-12)
    assert out["target_tolerance"]["model_std_N"] == pytest.approx(2.0)
    assert out["target_reached"] is False and out["checked_by"] == "confirmation"
    # nothing known: the floor, 5 % of the target
    cfg0 = campaign_config_from_dict(analytic_config())
    one = {"optimization": ("done", {"confirmation": [36.0], "simulated_N": 36.0})}
    out0 = diagnostics.target_outcome(cfg0, one)
    assert out0["target_tolerance_N"] == pytest.approx(0.05 * T)
    assert out0["target_reached"] is True  # |36 - 37.6| = 1.6 <= 1.88
    # no run at the calibrated parameters: never "reached", and the warning says why
    pred = {"optimization": ("done", {"predicted_N": T, "calibrated": {}})}
    o = diagnostics.target_outcome(cfg0, pred)
    assert o["target_reached"] is False
    codes = [w["code"] for w in diagnostics.collect_warnings(cfg0, pred, o)]
    assert codes == ["target_unchecked"]


@pytest.mark.parametrize(
    ("key", "value"), [("target_std_error_N", -1.0), ("target_tolerance_percent", 0.0)]
)
def test_bad_band_settings_name_the_field(key, value):
    with pytest.raises(ParameterError, match=f"test.{key}"):
        campaign_config_from_dict(analytic_config(test={key: value}))


def _run_cli(tmp_path, *extra: str, **sections) -> tuple[int, dict]:
    cfg = write_toml(tmp_path / "c.toml", analytic_config(**sections))
    out = tmp_path / "out"
    rc = main(["run", str(cfg), "--out", str(out), "--workers", "2", *extra])
    return rc, json.loads((out / "summary.json").read_text())


def test_reachable_target_exits_0_with_the_band_it_used(tmp_path):
    rc, s = _run_cli(
        tmp_path,
        "--no-report",
        campaign={"name": "reachable", "seed": 1, "replicates": 3},
        test={"target_std_error_N": 2.0},
    )
    assert rc == 0
    assert s["target_reached"] is True
    with Store(tmp_path / "out") as st:
        conf = st.stages()["optimization"][1]["confirmation"]
    # three packings (analytic offsets 0.3 z(seed)); band = 2 sqrt(2^2 + s^2 / 3)
    m = sum(conf) / 3
    sd = math.sqrt(sum((v - m) ** 2 for v in conf) / 2)
    assert s["target_tolerance_N"] == pytest.approx(2 * math.sqrt(4.0 + sd**2 / 3), rel=1e-9)
    assert abs(s["simulated_N"] - T) <= s["target_tolerance_N"]
    # x1, x4, x5 move the analytic response by 0.2, 0.089 and 0.067 N over Table 3's levels:
    # less than 1 % of the ~30 N response; x2, x3, x6 by tens of N
    codes = {w["code"] for w in s["warnings"]}
    assert codes == {"factor_without_effect"}
    assert {w["factor"] for w in s["warnings"]} == INERT


def test_unreachable_target_warns_in_the_report_and_exits_3(tmp_path):
    # the analytic response never exceeds ~253 N inside Table 2's ranges
    rc, s = _run_cli(tmp_path, test={"target_N": 1000.0})
    assert EXIT_TARGET_NOT_REACHED == 3
    assert rc == EXIT_TARGET_NOT_REACHED
    assert s["target_reached"] is False
    codes = [w["code"] for w in s["warnings"]]
    assert codes[0] == "target_not_reached"
    assert {"target_outside_responses", "path_stopped_at_limits", "factor_at_limit"} <= set(codes)
    at_limit = {w["factor"] for w in s["warnings"] if w["code"] == "factor_at_limit"}
    assert {"normal_stiffness_N_per_m3", "shear_stiffness_N_per_m3"} <= at_limit
    # the reported range is that of the stored calibration-test runs
    with Store(tmp_path / "out") as st:
        ys = [r.indices["max_force_N"] for r in st.campaign_runs() if r.test == "shear_flat"]
    w = next(w for w in s["warnings"] if w["code"] == "target_outside_responses")
    assert w["high_N"] == pytest.approx(max(ys)) and max(ys) < 1000.0
    # the report's Result section opens with the warnings, before the result table
    md = (tmp_path / "out" / "report" / "report.md").read_text()
    result = md.split("## Result", 1)[1]
    assert result.index("**Warning:** target not reached") < result.index("| quantity")
    html = (tmp_path / "out" / "report" / "index.html").read_text()
    assert html.index('class="warn"') < html.index('id="result"')
    rows = json.loads((tmp_path / "out" / "report" / "tables" / "warnings.json").read_text())
    assert [r["code"] for r in rows["rows"]] == codes


def test_differences_below_the_replicate_noise_are_flagged():
    cfg = campaign_config_from_dict(analytic_config())
    # centre replicates 10, 11, 12 N: s = 1 N, least difference 2 sqrt(2) s = 2.83 N
    bbd = {
        "centre_responses": [10.0, 11.0, 12.0],
        "responses": [9.0, 12.5, 10.0, 11.5, 10.0, 11.0, 12.0],
        "factors": ["normal_stiffness_N_per_m3", "bond_radius_mm"],
        "fit": {
            "coefficients": {"coded": {"normal_stiffness_N_per_m3": 1.0, "bond_radius_mm": 2.0}}
        },
    }
    sa = {"responses": [20.0, 25.0, 26.0, 40.0], "step_numbers": [0, 1, 2, 3]}
    stages = {"steepest_ascent": ("done", sa), "box_behnken": ("done", bbd)}
    s, n, src = diagnostics.model_noise(stages)
    assert (s, n, src) == (pytest.approx(1.0), 3, "box_behnken replicates")
    out = diagnostics.check_below_noise(cfg, stages, diagnostics.target_outcome(cfg, stages))
    by = {w["code"]: w for w in out}
    lsd = 2.0 * math.sqrt(2.0)
    assert by["path_steps_below_noise"]["steps"] == [[1, 2]]  # 25 -> 26 N; 5 and 14 N resolve
    assert "design_below_noise" not in by  # the design spans 3.5 N > 2.83 N
    # 2 |b| = 2 N for x2 is below 2.83 N; 4 N for x6 is not
    assert by["effect_below_noise"]["factors"] == ["normal_stiffness_N_per_m3"]
    assert by["effect_below_noise"]["least_difference_N"] == pytest.approx(lsd)
    # a design spanning less than the least difference is fitted to noise
    bbd2 = dict(bbd, responses=[10.0, 11.0, 12.0, 11.5])
    out2 = diagnostics.check_below_noise(cfg, {"box_behnken": ("done", bbd2)}, {})
    assert [w["code"] for w in out2 if w["code"] == "design_below_noise"] == ["design_below_noise"]
    # without replicates nothing can be said
    assert diagnostics.check_below_noise(cfg, {"steepest_ascent": ("done", sa)}, {}) == []


def test_replicate_scatter_carries_the_students_t_interval_of_the_mean():
    from demcal.calibrate.campaign import _scatter

    sc = _scatter([36.0, 38.0, 40.0])
    # mean 38, s = 2, t(0.975, 2) = 4.302652729749464: half-width 4.3027 * 2 / sqrt(3)
    h = 4.302652729749464 * 2.0 / math.sqrt(3.0)
    assert sc["mean"] == pytest.approx(38.0) and sc["std"] == pytest.approx(2.0)
    assert sc["ci95"] == pytest.approx([38.0 - h, 38.0 + h], rel=1e-9)
    assert _scatter([5.0])["ci95"] is None
