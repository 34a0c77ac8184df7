"""Several measured responses in one calibration (``[[responses]]``), both routes, on the
analytic model of :mod:`analytic_multi` (two responses of three factors; the solution is known
and the bond radius moves neither)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from demcal.calibrate import Campaign
from demcal.calibrate.config import campaign_config_from_dict
from demcal.calibrate.multi import additive_reach, combined_error, identifiability
from demcal.calibrate.store import Store
from demcal.errors import ParameterError

from .analytic_multi import MEASURED, TRUTH, means

HERE = Path(__file__).parent
X2, X5, X6 = "normal_stiffness_N_per_m3", "critical_shear_stress_Pa", "bond_radius_mm"
FN = f"{HERE / 'analytic_multi.py'}:two_targets"


def multi_config(comp_measured: float = MEASURED[1], **over) -> dict:
    cfg = {
        "campaign": {"name": "multi", "seed": 1, "replicates": 3},
        "test": {"function": FN},
        "responses": [
            {
                "name": "flat",
                "test": "shear",
                "blade": "flat",
                "index": "max_force_N",
                "measured_N": MEASURED[0],
                "sd_N": 0.9,
                "n": 9,
            },
            {
                "name": "comp",
                "test": "compression",
                "index": "rupture_force_N",
                "measured_N": comp_measured,
                "std_error_N": 0.3,
            },
        ],
        "factors": {
            X2: {"low": 1e7, "high": 9e8, "levels": [1e7, 5e7, 1e8, 5e8, 9e8]},
            X5: {"low": 1e6, "high": 9e7, "levels": [1e6, 5e6, 1e7, 5e7, 9e7]},
            X6: {"low": 1.2, "high": 2.0, "levels": [1.2, 1.4, 1.6, 1.8, 2.0]},
        },
        "validation": {"blades": ["flat"], "measured": {"shear_flat_N": MEASURED[0]}},
        "execution": {"workers": 2},
    }
    cfg.update(over)
    return cfg


# ------------------------------------------------------------------ config
def test_config_fills_the_primary_response_and_the_standard_errors():
    cfg = campaign_config_from_dict(multi_config(), HERE)
    assert [r.test_name for r in cfg.responses] == ["shear_flat", "compression"]
    assert cfg.responses[0].standard_error == pytest.approx(0.3)  # 0.9 / sqrt(9)
    assert cfg.test.target_N == MEASURED[0] and cfg.test.index == "max_force_N"
    assert cfg.test.target_std_error_N == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("change", "field", "allowed"),
    [
        (lambda r: r[0].update(measured_mm=3.0), "responses[0].measured_mm", "measured_N"),
        (lambda r: r[0].pop("n"), "responses[0].n", "trials"),
        (lambda r: r[1].pop("std_error_N"), "responses[1].std_error_N", "sd_N with n"),
        (lambda r: r[1].update(blade="arc"), "responses[1].blade", "no blade"),
        (lambda r: r[0].update(blade="round"), "responses[0].blade", "flat, arc, oblique"),
        (lambda r: r[1].update(test="tension"), "responses[1].test", "shear, compression"),
        (lambda r: r[1].update(measured_N=-1.0), "responses[1].measured_N", "> 0"),
        (lambda r: r[0].update(config="a.toml"), "responses[0].config", "test.config"),
        (lambda r: r[1].update(name="flat"), "responses[1].name", "not already used"),
        (lambda r: r[1].update(tolerance_percent=0), "responses[1].tolerance_percent", "0 <"),
    ],
)
def test_response_errors_name_the_field_the_value_and_what_is_allowed(change, field, allowed):
    cfg = multi_config()
    change(cfg["responses"])
    with pytest.raises(ParameterError, match=field.replace("[", r"\[").replace("]", r"\]")) as e:
        campaign_config_from_dict(cfg, HERE)
    assert allowed in str(e.value)


def test_single_response_keys_are_refused_beside_responses():
    cfg = multi_config()
    cfg["test"]["target_N"] = 37.6
    with pytest.raises(ParameterError, match="test.target_N"):
        campaign_config_from_dict(cfg, HERE)
    cfg = multi_config()
    del cfg["responses"]
    with pytest.raises(ParameterError, match="test.target_N"):
        campaign_config_from_dict(cfg, HERE)


def test_dem_compression_response_needs_its_experiment_file():
    cfg = multi_config(test={"config": "ftb_shear.toml"})
    with pytest.raises(ParameterError, match=r"responses\[1\].config"):
        campaign_config_from_dict(cfg, HERE)
    cfg["responses"][1]["config"] = "ftb_compression.toml"
    cfg["responses"][1]["preset"] = "quick"
    c = campaign_config_from_dict(cfg, HERE)
    assert (c.validation.compression_config, c.validation.compression_preset) == (
        "ftb_compression.toml",
        "quick",
    )
    cfg["validation"]["compression_config"] = "other.toml"
    with pytest.raises(ParameterError, match="validation.compression_config"):
        campaign_config_from_dict(cfg, HERE)


# ------------------------------------------------------------------ pure rules
def test_combined_error_and_additive_reach():
    y = np.array([10.0, 20.0])
    assert combined_error(np.array([[11.0, 18.0]]), y)[0] == pytest.approx(0.01 + 0.01)
    # base 10; factor a spans 8..15, factor b 9..10: additive reach 10 - 2 - 1 .. 10 + 5 + 0
    assert additive_reach(10.0, {"a": [8.0, 10.0, 15.0], "b": [9.0, 10.0, None]}) == [7.0, 15.0]


def test_identifiability_names_pinned_free_and_undetermined():
    # one response sees only x1 + x2 (2 band units per range unit each); x3 nothing
    ident = identifiability(np.array([[2.0, 2.0, 0.0]]), ["a", "b", "c"], [1.0])
    f = ident["factors"]
    assert f["c"]["status"] == "undetermined" and f["c"]["free_share"] == pytest.approx(1.0)
    assert f["a"]["status"] == "determined only in combination"
    assert f["a"]["free_share"] == pytest.approx(0.5)
    assert f["a"]["trades_off_with"] == ["b"]
    pinned = [d for d in ident["directions"] if d["pinned"]]
    assert len(pinned) == 1 and pinned[0]["singular_value"] == pytest.approx(2 * math.sqrt(2))
    assert pinned[0]["combination"]["a"] == pytest.approx(pinned[0]["combination"]["b"])
    # a tiny effect (below the band across the whole range) is no determination either
    weak = identifiability(np.array([[0.5, 0.0], [0.0, 3.0]]), ["a", "b"], [1.0, 1.0])
    assert weak["factors"]["a"]["status"] == "undetermined"
    assert weak["factors"]["b"]["status"] == "determined"


# ------------------------------------------------------------------ the chain
class _Log:
    def __init__(self):
        self.lines: list[str] = []

    def stage_started(self, name, n_runs, n_todo):
        pass

    def run_finished(self, stage, label, ok, wall_time_s):
        pass

    def stage_finished(self, name, decision):
        pass

    def message(self, text):
        self.lines.append(text)


def test_chain_meets_both_responses_and_reports_the_undetermined_factor(tmp_path):
    cfg = campaign_config_from_dict(multi_config(), HERE)
    out = tmp_path / "m"
    s = Campaign(cfg, out).run()
    # the solution is unique in (x2, x5): within 1 % of the truth, both responses in their band
    for f, v in TRUTH.items():
        assert s["calibrated"][f] == pytest.approx(v, rel=0.01), f
    assert s["target_reached"] is True
    rs = {r["name"]: r for r in s["responses"]}
    assert set(rs) == {"flat", "comp"}
    for r, (test, index, meas) in zip(
        s["responses"],
        [
            ("shear_flat", "max_force_N", MEASURED[0]),
            ("compression", "rupture_force_N", MEASURED[1]),
        ],
    ):
        assert (r["test"], r["index"], r["measured"]) == (test, index, meas)
        assert r["n"] == 3 and r["within_band"] is True
        assert r["relative_error"] == pytest.approx(abs(r["simulated"] - meas) / meas)
        assert r["relative_error"] < 0.01
        assert r["cv_centre_percent"] > 0 and r["cv_confirmation_percent"] > 0
        assert r["reach"]["inside"] is True
    # the simulated value is the mean of the three confirmation packings, per response
    with Store(out, create=False) as st:
        conf = [sl.run for sl in st.slots("optimization") if sl.test == "compression"]
        opt = st.stages()["optimization"][1]
    assert len(conf) == 3
    assert rs["comp"]["simulated"] == pytest.approx(
        np.mean([r.indices["rupture_force_N"] for r in conf])
    )
    assert rs["comp"]["simulated"] == pytest.approx(means(conf[0].params)[1], abs=0.5)
    assert opt["met_exactly"] is True
    # the bond radius moves neither response: undetermined, not a confident value
    assert s["undetermined"] == [X6]
    assert s["identifiability"]["factors"][X2]["status"] == "determined"
    assert s["identifiability"]["factors"][X5]["status"] == "determined"
    assert s["intervals"][X6] == [1.2, 2.0]
    codes = [w["code"] for w in s["warnings"]]
    assert "factor_undetermined" in codes and "target_not_reached" not in codes
    assert "target_outside_reach" not in codes and "targets_jointly_outside_reach" not in codes
    assert json.loads((out / "summary.json").read_text())["responses"] == s["responses"]
    # every design point ran both tests: one run per (point, test)
    with Store(out, create=False) as st:
        scr = st.slots("screening")
    assert len(scr) == 2 * len({(sl.label, sl.replicate) for sl in scr})
    # resume: nothing is run again, the same answer
    n_done = len([r for r in Store(out, create=False).runs("done")])
    s2 = Campaign(cfg, out).run()
    with Store(out, create=False) as st:
        assert len(st.runs("done")) == n_done
        assert all(r.attempts == 1 for r in st.runs("done"))
    assert s2["calibrated"] == s["calibrated"] and s2["responses"] == s["responses"]
    # the report: a table and a force-curve figure per response, ANOVA per response
    from demcal.report.html import write_report

    paths = write_report(out)
    text = paths["markdown"].read_text()
    assert "## Responses: a multi-response calibration" in text
    assert (
        "Response-surface ANOVA of comp" in text
        and "Screening ANOVA, first-order model of flat" in text
    )
    assert (out / "report" / "figures" / "fig_response_1.png").is_file()
    assert (out / "report" / "figures" / "fig_response_2.png").is_file()
    rows = json.loads((out / "report" / "tables" / "responses.json").read_text())["rows"]
    assert [r["response"] for r in rows] == ["flat", "comp"]
    # the single-response tables show the primary response only (the flat-blade runs)
    t4 = json.loads((out / "report" / "tables" / "table4_screening_design.json").read_text())
    assert len(t4["rows"]) == len(scr) // 2


@pytest.mark.parametrize("augment", [0, 1])
def test_a_design_that_misses_the_solution_is_augmented_towards_it(tmp_path, augment):
    # a short key step: the bracket around the least S misses x5's solution (4e7 Pa)
    cfg = multi_config()
    cfg["stages"] = {
        "steepest_ascent": {"key_step_coded": 0.1},
        "box_behnken": {"augment": augment},
    }
    out = tmp_path / f"a{augment}"
    s = Campaign(campaign_config_from_dict(cfg, HERE), out).run()
    with Store(out, create=False) as st:
        bb = st.stages()["box_behnken"][1]
        opt = st.stages()["optimization"][1]
        n_bb = len(st.slots("box_behnken"))
    assert bb["first_bracket"][X5][0] > TRUTH[X5]  # the first design does not hold it
    codes = [w["code"] for w in s["warnings"]]
    if augment == 0:
        assert bb["augmented"] == [] and opt["met_exactly"] is False
        assert "optimum_at_design_edge" in codes
        assert n_bb == 2 * (8 + 5)  # face-centred design of 2 factors, 5 centre runs
    else:
        assert len(bb["augmented"]) == 1 and bb["augmented"][0]["edge"] == [X5]
        assert bb["bracket"][X5][0] < TRUTH[X5] < bb["bracket"][X5][1]
        assert n_bb == 2 * (8 + 5 + 8 + 1)  # one more face-centred design and its centre
        assert opt["met_exactly"] is True and "optimum_at_design_edge" not in codes
        for f, v in TRUTH.items():
            assert s["calibrated"][f] == pytest.approx(v, rel=0.01), f


def test_unreachable_target_is_warned_with_its_numbers_before_the_main_runs(tmp_path):
    cfg = campaign_config_from_dict(multi_config(comp_measured=150.0), HERE)
    log = _Log()
    s = Campaign(cfg, tmp_path / "u", progress=log).run()
    w = [w for w in s["warnings"] if w["code"] == "target_outside_reach"]
    assert len(w) == 1 and w[0]["response"] == "comp"
    # base point s2 = v5 = 1: 24.05 N; x2 adds 52.0 N at most (s2 = 9), x5 1.8 N (v5 = 0.1)
    assert w[0]["reach_high"] == pytest.approx(24.05 + 52.0 + 1.8)
    assert w[0]["measured"] == 150.0 and w[0]["observed_high"] == pytest.approx(76.05)
    assert "77.85" in w[0]["message"] and "150" in w[0]["message"]
    # logged as soon as the single-factor tests are in, before screening ran
    i = next(i for i, m in enumerate(log.lines) if "lies above the response's reach" in m)
    assert i >= 0
    with Store(tmp_path / "u", create=False) as st:
        assert st.stages()["single_factor"][1]["reach"]["comp"]["inside"] is False
    assert s["target_reached"] is False
    assert {r["name"]: r["within_band"] for r in s["responses"]} == {"flat": True, "comp": False}


def test_a_pair_no_setting_meets_is_warned_before_the_main_runs(tmp_path):
    # compression = 3 x flat everywhere; 35.2 N and 40 N each lie inside their own reach, but
    # together they need the ratio 1.14: the best worst error is (r - 1)/(r + 1), r = 3 * 35.2/40
    cfg = multi_config(comp_measured=40.0)
    cfg["test"] = {"function": f"{HERE / 'analytic_multi.py'}:proportional"}
    log = _Log()
    s = Campaign(campaign_config_from_dict(cfg, HERE), tmp_path / "j", progress=log).run()
    codes = [w["code"] for w in s["warnings"]]
    assert "target_outside_reach" not in codes
    w = next(w for w in s["warnings"] if w["code"] == "targets_jointly_outside_reach")
    r = 3 * MEASURED[0] / 40.0
    assert w["min_max_error"] == pytest.approx((r - 1) / (r + 1), rel=1e-3)
    assert w["errors"]["flat"] == pytest.approx(-w["errors"]["comp"], rel=1e-3)
    assert "ratio comp/flat 3 to 3" in w["message"] and "measured 1.14" in w["message"]
    assert any("no setting of the factor box meets every response" in m for m in log.lines)
    with Store(tmp_path / "j", create=False) as st:
        joint = st.stages()["single_factor"][1]["joint_reach"]
    assert joint["inside"] is False and joint["factors"] == [X2, X5, X6]
    assert s["target_reached"] is False


def test_reach_from_a_space_filling_pre_design_when_single_factor_is_skipped(tmp_path):
    cfg = multi_config(comp_measured=150.0)
    cfg["stages"] = {"single_factor": {"enabled": False}, "screening": {"levels": "ranges"}}
    c = campaign_config_from_dict(cfg, HERE)
    s = Campaign(c, tmp_path / "p").run()
    w = [w for w in s["warnings"] if w["code"] == "target_outside_reach"]
    assert len(w) == 1 and "Latin-hypercube pre-design" in w[0]["message"]
    # a linear fit of a nearly linear response over the box: its corners' range, ~[5, 78] N
    assert 70.0 < w[0]["reach_high"] < 90.0
    with Store(tmp_path / "p", create=False) as st:
        assert len(st.slots("reach")) == 2 * 5  # max(4, k + 2) points, two tests each


# ------------------------------------------------------------------ the Bayesian route
def test_bayesian_route_on_responses_uses_independent_packings(tmp_path):
    cfg = multi_config()
    cfg["campaign"]["replicates"] = 2
    cfg["strategy"] = {"method": "bayesian", "max_runs": 24, "steps": 300, "posterior_draws": 2}
    for f in cfg["factors"].values():
        del f["levels"]
    c = campaign_config_from_dict(cfg, HERE)
    out = tmp_path / "b"
    s = Campaign(c, out).run()
    for f, v in TRUTH.items():
        p = s["posterior"][f]
        assert p["q025"] <= v <= p["q975"] and p["constrained"], (f, p)
    assert s["posterior"][X6]["constrained"] is False
    assert s["bayesian"]["undetermined"] == [X6]
    assert [r["name"] for r in s["responses"]] == ["flat", "comp"]
    for r in s["responses"]:
        assert r["n"] >= 2 and r["simulated"] is not None
        assert r["cv_centre_percent"] > 0 and r["cv_confirmation_percent"] >= 0
    with Store(out, create=False) as st:
        sl = st.slots("bayesian")
    by_test = {}
    for x in sl:
        by_test.setdefault((x.label, x.replicate), {})[x.test] = x.run.seed
    for seeds in by_test.values():
        assert seeds["compression"] == seeds["shear_flat"] + 1_000_000


# ------------------------------------------------------------------ an extra factor
def test_an_extra_factor_given_as_a_dotted_experiment_key(tmp_path):
    from .analytic_multi import JOINT, JOINT_MEASURED, JOINT_TRUTH

    cfg = multi_config()
    cfg["test"] = {"function": f"{HERE / 'analytic_multi.py'}:joint_targets"}
    cfg["responses"][0]["measured_N"] = JOINT_MEASURED[0]
    cfg["responses"][1]["measured_N"] = JOINT_MEASURED[1]
    cfg["factors"] = {
        JOINT: {"low": 0.2, "high": 1.0, "levels": [0.2, 0.4, 0.6, 0.8, 1.0]},
        X2: {"low": 1e7, "high": 9e8, "levels": [1e7, 5e7, 1e8, 5e8, 9e8]},
    }
    c = campaign_config_from_dict(cfg, HERE)
    assert c.factor_names == [X2, JOINT]  # the paper's first, then the extra ones
    s = Campaign(c, tmp_path / "j").run()
    for f, v in JOINT_TRUTH.items():
        assert s["calibrated"][f] == pytest.approx(v, rel=0.01), f
    assert s["target_reached"] is True
    assert s["identifiability"]["factors"][JOINT]["status"] == "determined"
    from demcal.report.html import write_report

    text = write_report(tmp_path / "j")["markdown"].read_text()
    assert JOINT in text


@pytest.mark.parametrize("name", ["bonds.joint.strength", "joint_strength_factor", "bonds."])
def test_an_extra_factor_needs_a_dotted_key_with_a_unit_suffix(name):
    cfg = multi_config()
    cfg["factors"] = {name: {"low": 0.2, "high": 1.0, "levels": [0.2, 1.0]}}
    with pytest.raises(ParameterError, match="dotted experiment-config key"):
        campaign_config_from_dict(cfg, HERE)


def test_cli_run_prints_every_response_and_exits_3_when_one_is_missed(tmp_path, capsys):
    from demcal.cli import main
    from demcal.cli.campaign import EXIT_TARGET_NOT_REACHED

    from .conftest import write_toml

    toml = write_toml(tmp_path / "c.toml", multi_config(comp_measured=150.0))
    out = tmp_path / "out"
    rc = main(["run", str(toml), "--out", str(out), "--workers", "2"])
    assert rc == EXIT_TARGET_NOT_REACHED
    text = capsys.readouterr().out
    assert "responses (confirmation mean of n packings)" in text
    assert "every response within its band: NO" in text
    assert "comp" in text and "(OUT)" in text and "(in)" in text
    assert "not determined by the responses: bond_radius_mm" in text
    assert "lies above the response's reach" in text
    md = (out / "report" / "report.md").read_text()
    assert md.index("**Warning:** comp not reached") < md.index("## Responses")
    assert main(["status", str(out), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert "responses" in json.dumps(st)


def test_demcal_report_reads_a_multi_response_folder_again(tmp_path, capsys):
    # bug: `demcal report DIR` re-validated the store's recorded config as if it were a TOML
    # and refused its normalised keys (responses[0].measured, test.target_N filled from the
    # primary response): the README's `demcal report runs/ftb_calibration` failed
    from demcal.calibrate.config import campaign_config_from_stored
    from demcal.cli import main

    from .conftest import write_toml

    toml = write_toml(tmp_path / "c.toml", multi_config(comp_measured=150.0))
    out = tmp_path / "out"
    main(["run", str(toml), "--out", str(out), "--workers", "2", "--no-report"])
    with Store(out, create=False) as st:
        stored = st.get_meta("config")
    again = campaign_config_from_stored(stored)
    first = campaign_config_from_dict(multi_config(comp_measured=150.0), HERE)
    a, b = json.loads(again.canonical_json()), json.loads(first.canonical_json())
    a.pop("base_dir"), b.pop("base_dir")
    assert a == b  # the same config, key for key
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert "report:" in capsys.readouterr().out
    assert (out / "report" / "report.md").is_file()


def test_the_quick_multi_example_loads_and_resolves_every_test():
    from demcal.calibrate import load_campaign_config
    from demcal.calibrate.resolve import Resolver

    ex = HERE.parents[1] / "examples" / "ftb_multi_quick.toml"
    cfg = load_campaign_config(ex)
    assert [r.test_name for r in cfg.responses] == ["shear_flat", "compression"]
    assert cfg.responses[1].index == "structural_rupture_force_N"
    r = Resolver(cfg)
    r.check()  # both experiment files with the campaign's changes, nothing simulated
    task = r.task("compression", cfg.base_point(), cfg.campaign.seed)[0]
    assert task.index == "structural_rupture_force_N"
    assert task.extra["require"] == ["structural_rupture_force_N"]


def test_single_response_campaign_gets_the_reach_check_too(tmp_path):
    from .conftest import analytic_config

    cfg = campaign_config_from_dict(analytic_config(test={"target_N": 1000.0}))
    log = _Log()
    s = Campaign(cfg, tmp_path / "s", progress=log).run()
    w = next(w for w in s["warnings"] if w["code"] == "target_outside_reach")
    with Store(tmp_path / "s", create=False) as st:
        sf = st.stages()["single_factor"][1]
    b = cfg.stages.single_factor.base_level - 1
    ys = sf["responses"]
    base = ys[cfg.factor_names[0]][b]
    high = base + sum(max(v for v in y if v is not None) - base for y in ys.values())
    assert w["reach_high"] == pytest.approx(high) and high < 1000.0
    assert sf["reach"]["inside"] is False
    assert any("lies outside the reach over the factor box" in m for m in log.lines)


def test_discrepancy_percent_reaches_the_likelihood_and_is_refused_for_the_chain():
    from demcal.calibrate.bayes_route import responses

    cfg = multi_config()
    cfg["responses"][1]["discrepancy_percent"] = 5.0
    with pytest.raises(ParameterError) as e:
        campaign_config_from_dict(cfg, HERE)  # the chain has no discrepancy term
    assert e.value.field == "responses[1].discrepancy_percent"
    cfg["strategy"] = {"method": "bayesian"}
    r = responses(campaign_config_from_dict(cfg, HERE))
    # the half-normal prior scale in the value's unit: 5 % of the measured mean
    assert r[0]["discrepancy_scale"] == 0.0
    assert r[1]["discrepancy_scale"] == pytest.approx(0.05 * MEASURED[1], rel=1e-12)
    cfg["responses"][1]["discrepancy_percent"] = -1.0
    with pytest.raises(ParameterError) as e:
        campaign_config_from_dict(cfg, HERE)
    assert e.value.field.startswith("responses")


def test_the_bayes_example_is_the_main_jobs_model_on_the_bayesian_route():
    """examples/ftb_bayes.toml (issue 27 item 4): the main job's responses, factors, ranges and
    model overrides, its 12.7 mm probe, on the Bayesian route; it loads and resolves."""
    from demcal.calibrate import load_campaign_config
    from demcal.calibrate.bayes_route import plan
    from demcal.calibrate.resolve import Resolver

    ex = HERE.parents[1] / "examples"
    bayes = load_campaign_config(ex / "ftb_bayes.toml")
    main = load_campaign_config(ex / "ftb_calibration.toml")
    assert bayes.strategy.method == "bayesian"
    assert [(r.test_name, r.index, r.measured) for r in bayes.responses] == [
        (r.test_name, r.index, r.measured) for r in main.responses
    ]
    assert {f: (v.low, v.high) for f, v in bayes.factors.items()} == {
        f: (v.low, v.high) for f, v in main.factors.items()
    }
    for key in ("bonds.joint", "bonds.heterogeneity", "interactions.FTB-FTB.static_friction"):
        assert bayes.test.overrides[key] == main.test.overrides[key]
    assert bayes.test.preset == main.test.preset == "full"
    assert bayes.validation.compression_config == main.validation.compression_config
    # 30 points x 2 tests + (4 draws + 3 at the point estimate) x 4 validation tests
    assert plan(bayes) == {"bayesian": 60, "predictive": 28}
    r = Resolver(bayes)
    r.check()
    task = r.task("compression", bayes.base_point(), bayes.campaign.seed)[0]
    assert task.index == "structural_rupture_force_N"
