"""The campaign's Bayesian route ([strategy] method = "bayesian" / "both") on two analytic
responses of two factors whose answer is known (analytic_bayes.py): config errors, the
summary's keys, the posterior holding the truth, resume without new runs, the report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from demcal.calibrate import Campaign
from demcal.calibrate.config import campaign_config_from_dict
from demcal.errors import ParameterError

HERE = Path(__file__).parent
FUNC = f"{HERE / 'analytic_bayes.py'}:two_responses"
X2, X6 = "normal_stiffness_N_per_m3", "bond_radius_mm"


def bayes_config(method: str = "bayesian", **strategy) -> dict:
    from analytic_bayes import MEASURED

    return {
        "campaign": {"name": "bayes", "seed": 1, "replicates": 3, "replicate_at": ["center"]},
        "test": {"function": FUNC, "target_N": MEASURED[0]},
        "factors": {
            X2: {"low": 1e7, "high": 9e8, "levels": [1e7, 5e7, 1e8, 5e8, 9e8]},
            X6: {"low": 1.2, "high": 2.0, "levels": [1.2, 1.4, 1.6, 1.8, 2.0]},
        },
        "validation": {
            "blades": ["flat", "arc"],
            "measured": {"shear_arc_N": 0.8 * MEASURED[0], "compression_rupture_N": MEASURED[1]},
        },
        "stages": {"screening": {"center_points": 1}, "box_behnken": {"center_points": 1}},
        "strategy": {
            "method": method,
            "responses": [
                {
                    "test": "shear_flat",
                    "index": "max_force_N",
                    "measured": MEASURED[0],
                    "std_error": 0.3,
                },
                {
                    "test": "compression",
                    "index": "rupture_force_N",
                    "measured": MEASURED[1],
                    "std_error": 0.6,
                },
            ],
            "max_runs": 24,
            "steps": 400,
            "posterior_draws": 3,
        }
        | strategy,
        "execution": {"workers": 2},
    }


@pytest.fixture(autouse=True)
def _importable(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"method": "bayes"}, "strategy.method"),
        ({"design": "halton"}, "strategy.design"),
        ({"log_factors": ["contact_radius_mm"]}, "strategy.log_factors"),
        ({"max_runs": 5}, "strategy.max_runs"),
        ({"responses": []}, "test.target_std_error_N"),
    ],
)
def test_strategy_errors_name_the_field(change, field):
    with pytest.raises(ParameterError) as e:
        campaign_config_from_dict(bayes_config(**change), HERE)
    assert e.value.field == field


def test_bad_response_named():
    cfg = bayes_config()
    cfg["strategy"]["responses"][1]["std_error"] = 0.0
    with pytest.raises(ParameterError) as e:
        campaign_config_from_dict(cfg, HERE)
    assert e.value.field == "strategy.responses[1].std_error"


def test_chain_stays_default():
    cfg = bayes_config()
    del cfg["strategy"]
    assert campaign_config_from_dict(cfg, HERE).strategy.method == "chain"


def test_bayesian_route_campaign(tmp_path):
    from analytic_bayes import MEASURED, TRUTH

    cfg = campaign_config_from_dict(bayes_config(), HERE)
    out = tmp_path / "b"
    s = Campaign(cfg, out).run()
    assert s["method"] == "bayesian"
    assert set(s["posterior"]) == {X2, X6}
    # the truth lies inside the 95 % credible intervals (known answer, 2 identifiable factors)
    truth = {X2: 1e7 + TRUTH[0] * 8.9e8, X6: 1.2 + TRUTH[1] * 0.8}
    for f, v in s["posterior"].items():
        assert v["q025"] <= truth[f] <= v["q975"], (f, v, truth[f])
        assert v["constrained"]
        assert cfg.factors[f].low <= v["q025"] < v["mean"] < v["q975"] <= cfg.factors[f].high
    assert set(s["predictive"]) == {"shear_flat", "shear_arc", "compression"}
    for p in s["predictive"].values():
        assert p["n"] == 3 and p["q025"] < p["mean"] < p["q975"]
    assert abs(s["predictive"]["compression"]["mean"] - MEASURED[1]) < 3.0
    b = s["bayesian"]
    assert b["reason"] in ("confirmed", "budget")
    # runs: each point runs both tests; plus 3 draws x 3 validation tests
    assert s["runs_total"] == 2 * b["runs"] + 9 - _shared(out)
    assert s["runs_by_method"]["chain"] == 0
    # the posterior's convergence in the summary: split R-hat per factor (below RHAT_MAX when
    # converged) and the effective sample size
    from demcal.doe.bayes.sampler import RHAT_MAX

    mc = s["mcmc"]
    assert set(mc["rhat"]) == {X2, X6} and mc["rhat_max"] == max(mc["rhat"].values())
    assert mc["converged"] is (mc["rhat_max"] < RHAT_MAX)
    assert 0 < mc["effective_samples"] <= mc["samples"] * mc["ensembles"]
    assert json.loads((out / "summary.json").read_text())["posterior"] == s["posterior"]
    # resume: the loop replays from the store and simulates nothing new
    s2 = Campaign(cfg, out).run()
    assert s2["runs_total"] == s["runs_total"]
    assert s2["posterior"] == s["posterior"]
    from demcal.report.html import write_report

    paths = write_report(out)
    text = paths["markdown"].read_text()
    assert "## Bayesian calibration" in text and "Posterior of the factors" in text
    assert (out / "report" / "tables" / "bayes_posterior.csv").is_file()


def _shared(out: Path) -> int:
    """Runs requested twice with identical inputs (counted once in runs_total)."""
    from demcal.calibrate.store import Store

    with Store(out, create=False) as st:
        slots = st.slots()
    return len(slots) - len({s_.run.id for s_ in slots})


@pytest.mark.slow
def test_both_routes_side_by_side(tmp_path):
    cfg = campaign_config_from_dict(bayes_config("both"), HERE)
    out = tmp_path / "both"
    s = Campaign(cfg, out).run()
    assert s["method"] == "both"
    assert s["runs_by_method"]["chain"] > 0 and s["runs_by_method"]["bayesian"] > 0
    assert s["calibrated"] is not None  # the chain's
    from demcal.report.html import write_report

    text = write_report(out)["markdown"].read_text()
    assert "The paper's chain and the Bayesian route" in text
