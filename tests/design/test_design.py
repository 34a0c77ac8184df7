"""The blade-design study: the study file, the statistics (Pareto front, intervals) against
hand-computed numbers, and a whole study on the small bulb (about 20 runs of a second)."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from scipy import stats

from demcal.design import analysis, load_design_config, run_study
from demcal.design.runs import RunSpec, run_parameters
from demcal.doe import fit
from demcal.errors import InputFileError, ParameterError

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from conftest import small_config_text  # noqa: E402

STUDY = """
[design]
name = "tiny study"
experiment = "small_shear.toml"
blade = "oblique"
kind = "factorial"
n_center = 3
seed = 1

[design.overrides]
"simulation.cache_dir" = "{cache}"

[factors.edge_angle_deg]
low = 0.0
high = 30.0

[factors.slice_push_ratio]
low = 0.0
high = 1.0

[confirmation]
packings = 3

[execution]
workers = 1
"""


def write_study(tmp: Path, text: str = STUDY) -> Path:
    shear = small_config_text()
    shear = re.sub(r"critical_normal_stress_Pa = \S+", "critical_normal_stress_Pa = 30e3", shear)
    shear = re.sub(r"critical_shear_stress_Pa = \S+", "critical_shear_stress_Pa = 30e3", shear)
    (tmp / "small_shear.toml").write_text(shear)
    p = tmp / "study.toml"
    p.write_text(text.format(cache=tmp / "cache"))
    return p


def test_study_file_errors_name_the_field(tmp_path):
    p = write_study(tmp_path)
    base = p.read_text()
    p.write_text(base.replace("[factors.slice_push_ratio]", "[factors.serration_mm]"))
    with pytest.raises(ParameterError, match="serration_mm.*allowed: one of edge_angle_deg"):
        load_design_config(p)
    p.write_text(base.replace('kind = "factorial"', 'kind = "bbd"'))
    with pytest.raises(ParameterError, match="bbd.*at least 3 factors"):
        load_design_config(p)
    p.write_text(base + '\n[[goals]]\nresponse = "beauty"\n')
    with pytest.raises(ParameterError, match="beauty.*max_force_N"):
        load_design_config(p)
    p.write_text(base + '\n[bulb]\ncampaign = "nowhere"\n')
    with pytest.raises(InputFileError, match="summary.json"):
        load_design_config(p).bulb_parameters()


def test_bulb_from_a_campaign_summary_and_explicit_parameters_win(tmp_path):
    camp = tmp_path / "camp"
    camp.mkdir()
    (camp / "summary.json").write_text(
        json.dumps({"calibrated": {"normal_stiffness_N_per_m3": 2e8, "bond_radius_mm": 1.5}})
    )
    (camp / "campaign.toml").write_text("[campaign]\nname = 'c'\n")  # no model overrides
    p = write_study(
        tmp_path, STUDY + '\n[bulb]\ncampaign = "camp"\n[bulb.parameters]\nbond_radius_mm = 1.7\n'
    )
    cfg = load_design_config(p)
    assert cfg.bulb_parameters() == {"normal_stiffness_N_per_m3": 2e8, "bond_radius_mm": 1.7}
    spec = RunSpec("design", "oblique", {"edge_angle_deg": 20.0, "slice_push_ratio": 0.4}, 2)
    params = run_parameters(cfg, spec)
    assert params["test.tool_geometry"] == {"edge_angle_deg": 20.0}
    assert params["test.slice_push_ratio"] == 0.4 and params["simulation.seed"] == 2
    assert params["bond_radius_mm"] == 1.7 and params["test.stop_after_break"] is True
    ref = run_parameters(cfg, RunSpec("reference", "arc", {}, 1))
    assert "test.tool_geometry" not in ref and ref["test.blade"] == "arc"


def test_bulb_carries_the_campaign_model_and_the_study_overrides_win(tmp_path):
    camp = tmp_path / "camp"
    camp.mkdir()
    (camp / "summary.json").write_text(json.dumps({"calibrated": {"bond_radius_mm": 1.5}}))
    p = write_study(tmp_path, STUDY + '\n[bulb]\ncampaign = "camp"\n')
    with pytest.raises(InputFileError, match="campaign.toml"):
        run_parameters(load_design_config(p), RunSpec("design", "oblique", {}, 1))
    (camp / "campaign.toml").write_text(
        "[test.overrides]\n"
        '"bonds.heterogeneity" = { distribution = "weibull", weibull_modulus = 2.0 }\n'
        '"interactions.FTB-FTB.static_friction" = 0.1\n'
        '"simulation.speed_factor" = 40.0\n'
    )
    cfg = load_design_config(p)
    cfg.design.overrides["simulation.speed_factor"] = 20.0  # the study's own wins
    params = run_parameters(cfg, RunSpec("design", "oblique", {}, 1))
    assert params["bonds.heterogeneity"] == {"distribution": "weibull", "weibull_modulus": 2.0}
    assert params["interactions.FTB-FTB.static_friction"] == 0.1
    assert params["simulation.speed_factor"] == 20.0 and params["bond_radius_mm"] == 1.5
    # the resolved experiment (the run's hash input) holds the model
    from demcal.design.runs import resolved_inputs

    exp = resolved_inputs(cfg, RunSpec("design", "oblique", {}, 1))["experiment"]
    assert exp["bonds"]["heterogeneity"]["weibull_modulus"] == 2.0


def test_pareto_front_of_a_hand_made_set():
    a = [1.0, 2.0, 3.0, 2.5, 1.0, 4.0]
    b = [5.0, 3.0, 1.0, 3.5, 6.0, 1.0]
    # (2.5, 3.5) is beaten by (2, 3); (1, 6) by (1, 5); (4, 1) by (3, 1)
    assert analysis.pareto_mask(a, b).tolist() == [True, True, True, False, False, False]


def test_interval_of_a_mean_of_n_runs():
    rng = np.random.default_rng(4)
    x = np.repeat([-1.0, 0.0, 1.0], 4)
    y = 3.0 + 2.0 * x + rng.normal(0, 0.5, x.size)
    f = fit(pd.DataFrame({"a": x, "y": y}), ["a"], "y", "linear", coding={"a": (-1.0, 1.0)})
    iv = analysis.mean_interval(f, {"a": 0.5}, n=3)
    # by hand: s^2 = SSE/(n-2); var of the fitted mean at a0 = s^2 (1/N + (a0 - abar)^2/Sxx)
    X = np.column_stack([np.ones_like(x), x])
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    s2 = np.sum((y - X @ beta) ** 2) / (x.size - 2)
    var_fit = s2 * (1 / x.size + 0.5**2 / np.sum((x - x.mean()) ** 2))
    t = stats.t.ppf(0.975, x.size - 2)
    yhat = beta[0] + 0.5 * beta[1]
    assert iv["predicted"] == pytest.approx(yhat)
    np.testing.assert_allclose(
        iv["pi_n"], [yhat - t * np.sqrt(s2 / 3 + var_fit), yhat + t * np.sqrt(s2 / 3 + var_fit)]
    )
    np.testing.assert_allclose(
        iv["pi_1"], [yhat - t * np.sqrt(s2 + var_fit), yhat + t * np.sqrt(s2 + var_fit)]
    )


def test_a_latin_hypercube_fills_each_stratum_once():
    d = analysis.make_design("lhs", {"a": (0.0, 1.0), "b": (10.0, 20.0)}, 2, seed=3, lhs_points=8)
    coded = d.coded[:8]
    for j in range(2):  # one point in each of the 8 equal strata of every factor
        strata = np.floor((coded[:, j] + 1.0) / 2.0 * 8).astype(int)
        assert sorted(strata.tolist()) == list(range(8))
    assert np.all(d.coded[8:] == 0.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    cfg = load_design_config(write_study(tmp))
    summary = run_study(cfg, tmp / "out")
    return cfg, tmp / "out", summary


def test_a_whole_study_on_the_small_bulb(study):
    cfg, out, s = study
    # 2^2 factorial + 3 centre packings, the paper's 3 blades on the 3 centre packings, and
    # the recommended blade on 3 fresh packings
    assert s["runs_total"] == 4 + 3 + 9 + 3
    assert set(s["references"]) == {"flat", "arc", "oblique"}
    assert s["references"]["flat"]["max_force_N"]["n"] == 3
    rec = s["recommended"]
    for k in ("max_force_N", "mean_force_N", "work_J", "damage_bonds"):
        p = rec["predicted"][k]
        assert p["pi_n"][0] <= p["predicted"] <= p["pi_n"][1]
        assert rec["confirmation"][k]["n"] == 3
    assert rec["confirmation"]["seeds"] == [101, 102, 103]
    assert 0.0 <= rec["factors"]["edge_angle_deg"] <= 30.0
    assert set(s["factors"]) == {"edge_angle_deg", "slice_push_ratio"} and s["wall_time_s"] > 0
    # the STL is the recommended blade: watertight, its edge at the recommended angle (mm)
    m = trimesh.load(out / "recommended_blade.stl")
    assert m.is_watertight
    v = np.asarray(m.vertices)
    edge = v[np.abs(v[:, 0]) < 1e-9]  # a double bevel: only the edge line lies in x = 0
    assert len(edge) == 2
    lo, hi = edge[np.argsort(edge[:, 1])]
    angle = np.degrees(np.arctan2(hi[2] - lo[2], hi[1] - lo[1]))
    # STL stores float32: 1e-5 deg over a 60 mm edge
    assert angle == pytest.approx(rec["factors"]["edge_angle_deg"], abs=1e-5)
    html = (out / "report" / "index.html").read_text()
    for fig in ("blades.png", "curves.png", "effects.png", "surfaces.png", "pareto.png"):
        assert fig in html and (out / "report" / fig).stat().st_size > 1000


def test_a_study_resumes_without_running_again(study):
    cfg, out, s = study
    again = run_study(cfg, out, report=False)
    assert again["runs_done_now"] == 0
    assert again["recommended"]["factors"] == s["recommended"]["factors"]


def test_the_cli_rewrites_the_report_and_refuses_a_bad_file(study, tmp_path, capsys):
    from demcal.cli import main

    cfg, out, s = study
    (out / "report" / "index.html").unlink()
    assert main(["design", str(cfg.source), "--out", str(out), "--report-only"]) == 0
    assert (out / "report" / "index.html").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text('[design]\nexperiment = "x.toml"\n[factors.edge_angle_deg]\nlow = 5\nhigh = 1\n')
    assert main(["design", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "must be > low" in capsys.readouterr().err


def test_the_report_opens_in_headless_chromium(study):
    from demcal.report.browser import check_page, find_chromium

    if find_chromium() is None:
        pytest.skip("no chromium on this machine")
    cfg, out, s = study
    page = check_page(out / "report" / "index.html")
    assert page.ok, (page.console_errors, page.images)
    assert len(page.images) == 5


def test_runs_go_to_a_process_pool_and_match_the_inline_ones(study, tmp_path):
    """The same two runs in two spawned workers and in this process: the same numbers (each
    run is deterministic given its inputs), stored under the same input hashes."""
    from demcal.design.runs import RunFolder, execute

    cfg, out, s = study
    specs = [RunSpec("reference", "flat", {}, 1), RunSpec("reference", "arc", {}, 2)]
    pooled, n = execute(cfg, specs, RunFolder(tmp_path / "pool"), workers=2)
    assert n == 2
    inline, n_again = execute(cfg, specs, RunFolder(out))  # done by the study already
    assert n_again == 0
    for a, b in zip(pooled, inline):
        assert a["key"] == b["key"]
        assert a["indices"]["max_force_N"] == b["indices"]["max_force_N"]
        assert a["indices"]["damage_bonds"] == b["indices"]["damage_bonds"]
