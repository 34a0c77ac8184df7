"""Joint reach (calibrate/reach.py) against cases whose answer is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from demcal.calibrate.reach import joint_reach, linear_predictor, log_additive_predictor

LEVELS = {"sigma": [1.0, 2.0, 4.0], "tau": [1.0, 2.0, 4.0]}


def _single_factor(fun):
    """Responses at the single-factor levels around the base point (2, 2), as the stage has."""
    base = fun(2.0, 2.0)
    resp = []
    for j in range(len(base)):
        resp.append(
            {
                "sigma": [fun(s, 2.0)[j] for s in LEVELS["sigma"]],
                "tau": [fun(2.0, t)[j] for t in LEVELS["tau"]],
            }
        )
    return resp, list(base)


def test_log_additive_is_exact_for_power_laws():
    # a bonded model's forces are products of powers of its factors: exact in logs
    def fun(s, t):
        return (10 * s**1.0 * t**0.5, 30 * s**1.4 * t**0.2)

    resp, base = _single_factor(fun)
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    assert names == ["sigma", "tau"]
    assert lo.tolist() == [1.0, 1.0] and hi.tolist() == [4.0, 4.0]
    for s, t in [(1.0, 4.0), (4.0, 1.0), (4.0, 4.0)]:  # level combinations never run
        np.testing.assert_allclose(pred(np.array([[s, t]]))[0], fun(s, t), rtol=1e-12)


def test_constant_ratio_gives_the_closed_form_compromise():
    # Y2 / Y1 = 3 whatever the factors: the best worst error is (r - 1)/(r + 1), with
    # r = 3 y1 / y2 (balance 1 - t = r t - 1)
    def fun(s, t):
        return (10 * s, 30 * s)

    resp, base = _single_factor(fun)
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    y = {"flat": 37.6, "comp": 40.61}
    obs = {"flat": [10.0, 20.0, 40.0], "comp": [30.0, 60.0, 120.0]}
    out = joint_reach(pred, lo, hi, names, y, {"flat": 5, "comp": 5}, obs, "test")
    r = 3 * 37.6 / 40.61
    assert out["min_max_error"] == pytest.approx((r - 1) / (r + 1), rel=1e-4)
    assert not out["inside"]
    w = out["warning"]
    assert w["code"] == "targets_jointly_outside_reach"
    assert "47.1 %" in w["message"] and "ratio comp/flat 3 to 3" in w["message"]
    assert out["ratios"]["comp/flat"]["measured"] == pytest.approx(40.61 / 37.6)
    # the two errors balance at the compromise
    assert out["errors"]["flat"] == pytest.approx(-out["errors"]["comp"], rel=1e-3)


def test_independent_responses_are_met_together():
    def fun(s, t):
        return (10 * s, 20 * t)

    resp, base = _single_factor(fun)
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    out = joint_reach(pred, lo, hi, names, {"a": 25.0, "b": 50.0}, {"a": 5, "b": 5}, {}, "test")
    assert out["inside"] and "warning" not in out
    assert out["min_max_error"] < 1e-6
    assert out["at"]["sigma"] == pytest.approx(2.5, rel=1e-4)
    assert out["at"]["tau"] == pytest.approx(2.5, rel=1e-4)


def test_no_extrapolation_beyond_the_levels():
    # the target needs sigma = 8, outside the measured levels 1..4: the box stops at 4
    def fun(s, t):
        return (10 * s, 10 * s)

    resp, base = _single_factor(fun)
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    out = joint_reach(pred, lo, hi, names, {"a": 80.0, "b": 80.0}, {"a": 5, "b": 5}, {}, "t")
    assert out["at"]["sigma"] == pytest.approx(4.0)
    assert out["min_max_error"] == pytest.approx(0.5, rel=1e-6)


def test_a_failed_level_drops_nothing_it_can_use():
    def fun(s, t):
        return (10 * s, 20 * t)

    resp, base = _single_factor(fun)
    resp[0]["sigma"][0] = None  # one failed run: sigma keeps two levels for response 0
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    assert names == ["sigma", "tau"] and lo[0] == 2.0
    resp[1]["tau"] = [None, None, 40.0]  # tau has one value left for response 1: not used
    pred, lo, hi, names = log_additive_predictor(LEVELS, resp, base)
    assert names == ["sigma"]


def test_linear_surrogate_over_the_coded_cube():
    # y1 = 10 + 5 x, y2 = 10 - 5 x over x in [-1, 1]: y1 = y2 = 10 is met at x = 0; the
    # targets 16 and 4 are not (below)
    coefs = [{"Intercept": 10.0, "x": 5.0}, {"Intercept": 10.0, "x": -5.0}]
    pred, lo, hi = linear_predictor(coefs, ["x"])
    ok = joint_reach(pred, lo, hi, ["x"], {"a": 10.0, "b": 10.0}, {"a": 5, "b": 5}, {}, "t")
    assert ok["inside"] and abs(ok["at"]["x"]) < 1e-4
    bad = joint_reach(
        pred,
        lo,
        hi,
        ["x"],
        {"a": 16.0, "b": 4.0},
        {"a": 5, "b": 5},
        {},
        "t",
        decode=lambda xc: 100 + 50 * (np.asarray(xc) + 1),
    )
    # at x = 1 (the cube's edge) y = (15, 5): errors -6.25 % and +25 %; inside the cube the
    # worst error only grows, so the edge is the answer
    assert bad["min_max_error"] == pytest.approx(0.25, rel=1e-6)
    assert bad["at"]["x"] == pytest.approx(200.0)
    assert not math.isnan(bad["errors"]["a"])
