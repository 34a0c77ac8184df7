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
    # the interval is for the lab's mean: the fitted tests carry their measured standard error,
    # a test outside the likelihood none (the interval of the model's mean)
    assert s["predictive"]["shear_flat"]["lab_std_error"] == 0.3
    assert s["predictive"]["shear_arc"]["lab_std_error"] is None
    assert s["predictive"]["shear_arc"]["n_point"] == 0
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


def test_lab_mean_interval_closed_form():
    """ȳ ± t(0.975, n−1) √(max(0, s² − τ̂²) + se² + s²/n) (bayes_route.lab_mean_interval)."""
    from scipy import stats

    from demcal.calibrate.bayes_route import lab_mean_interval

    ys, zs, se = [10.0, 12.0, 11.0, 15.0], [11.0, 12.0, 13.0], 0.5
    r = lab_mean_interval(ys, zs, se)
    s2, tau2 = 14.0 / 3.0, 1.0  # sample variances (ddof 1)
    half = stats.t.ppf(0.975, 3) * (s2 - tau2 + se**2 + s2 / 4) ** 0.5
    assert r["mean"] == pytest.approx(12.0, abs=1e-12)
    assert r["q975"] - r["mean"] == pytest.approx(half, rel=1e-12)
    assert r["packing_sd"] == pytest.approx(1.0, rel=1e-12)
    # scatter larger than the draws' spread: V_f floored at 0
    assert lab_mean_interval(ys, [0.0, 10.0], se)["model_mean_sd"] == 0.0


def test_lab_mean_interval_covers_the_lab_mean():
    """Coverage of the lab's mean, by simulation: the truth θ* drawn from the same posterior as
    the draws (so a calibrated interval covers 95 %), a linear model f, packing scatter τ five
    times the posterior sd of f and six times the lab's se (the FTB regime: packing CV 10-20 %
    against a lab se of 2 %). The one-bulb interval (a new run) over-covers there; the lab-mean
    interval is near nominal and narrower."""
    import numpy as np

    from demcal.calibrate.bayes_route import lab_mean_interval, predictive_interval

    rng = np.random.default_rng(27)
    reps, n, m, vf, tau, se = 3000, 8, 3, 1.0, 5.0, 0.8
    hit = hit1 = 0
    w = w1 = 0.0
    for _ in range(reps):
        lab = 40.0 + vf**0.5 * rng.standard_normal() + se * rng.standard_normal()
        ys = 40.0 + vf**0.5 * rng.standard_normal(n) + tau * rng.standard_normal(n)
        zs = 40.0 + tau * rng.standard_normal(m)
        r, o = lab_mean_interval(list(ys), list(zs), se), predictive_interval(list(ys))
        hit += r["q025"] <= lab <= r["q975"]
        hit1 += o["q025"] <= lab <= o["q975"]
        w += r["q975"] - r["q025"]
        w1 += o["q975"] - o["q025"]
    # nominal 0.95; Monte Carlo sd 0.004; measured 0.965 (docstring)
    assert 0.94 <= hit / reps <= 0.985
    assert hit1 / reps >= 0.99 and w < 0.8 * w1
