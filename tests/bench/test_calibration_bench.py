"""The calibration benchmark's problems and its common stopping rule (bench/calibration*.py,
issue 27), against closed forms and known rates."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"
sys.path.insert(0, str(BENCH))

from calibration import accepts, boot, named, principal_cos  # noqa: E402
from calibration_functions import PACKING_CORRELATION, PROBLEMS, Instance  # noqa: E402


def test_noise_model_cv_correlation_and_standard_error():
    """4000 runs at the truth: CV of each index within 5 % of cv0 (0.75 + 0.5 u1) (MC error
    ≈ 1.1 %), correlation across the indices of one packing within 0.05 of 0.6 (MC sd ≈ 0.01),
    se = cv0 f(θ*) / ratio exactly."""
    for name in ("smooth3", "ftb6"):
        inst = Instance(PROBLEMS[name], 3)
        p = inst.problem
        u = inst.truth
        Y = inst.run(np.tile(u, (4000, 1)), range(4000))
        f = p.simulate(u)[0]
        cv = np.asarray(p.cv0) * (0.75 + 0.5 * u[0])
        np.testing.assert_allclose(Y.std(axis=0, ddof=1) / f, cv, rtol=0.05)
        R = np.corrcoef(Y.T)
        off = R[~np.eye(R.shape[0], dtype=bool)]
        assert np.all(np.abs(off - PACKING_CORRELATION) < 0.05)
        np.testing.assert_allclose(inst.std_error, np.asarray(p.cv0) * f / p.ratio, rtol=1e-12)
        assert 5.0 <= p.ratio <= 30.0 and all(0.05 <= c <= 0.10 for c in p.cv0)


def test_undetermined_directions_of_the_problems():
    """one_of3 depends on u only through w·u, w = (0.5, 0.3, 0.2): its free plane is w⊥.
    ridge3: slope = 10 ln(kn rb²) + 30, peak = 8 ln(σc rb²) + 30 with ln kn = (2u1 − 1) ln 10,
    rb = 1.2 + 0.8 u2, ln σc = (2u3 − 1) ln 10: the Jacobian [[20 ln10, 16/rb, 0], [0, 12.8/rb,
    16 ln10]] has the null vector (−16/(20 rb ln10), 1, −12.8/(16 rb ln10))."""
    inst = Instance(PROBLEMS["one_of3"], 1)
    F = inst.problem.free_directions(inst.truth)
    w = np.array([0.5, 0.3, 0.2])
    assert F.shape == (3, 2) and np.allclose(w @ F, 0.0, atol=1e-6)
    inst = Instance(PROBLEMS["ridge3"], 2)
    rb = 1.2 + 0.8 * inst.truth[1]
    v = np.array([-16 / (20 * rb * np.log(10)), 1.0, -12.8 / (16 * rb * np.log(10))])
    F = inst.problem.free_directions(inst.truth)
    assert abs(F[:, 0] @ v) / np.linalg.norm(v) == pytest.approx(1.0, abs=1e-6)
    assert named(F, inst) is True and named(np.eye(3)[:, :1], inst) is False
    assert not any(PROBLEMS[n].identifiable for n in ("one_of3", "one_of6", "ridge3", "ftb6"))


def test_principal_angle():
    """Planes z = 0 and the plane spanned by x and (0, cos 60°, sin 60°): largest angle 60°."""
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, np.sqrt(3) / 2]])
    assert principal_cos(A, B) == pytest.approx(0.5, abs=1e-12)


def test_common_rule_accepts_the_truth_95_percent_per_index():
    """At the true mean, n = 4 runs of scatter τ = 10 se and a lab mean of error se: the rule
    |ȳ − y| <= t_{0.975, ν} √(se² + s²/n) holds in 95 % of repeats per index (0.93–0.97 over
    4000 repeats; Welch–Satterthwaite is an approximation)."""
    rng = np.random.default_rng(11)
    se = np.array([0.1])
    hits = [
        accepts(10.0 * 0.1 * rng.standard_normal((4, 1)), 0.1 * rng.standard_normal(1), se)
        for _ in range(4000)
    ]
    assert 0.93 <= np.mean(hits) <= 0.97


def test_bootstrap_median_counts_not_reached_as_infinite():
    """Seven seeds, four not reached: the median is ∞ (null), its interval's upper end too;
    the reached fraction 3/7 with a 95 % interval inside [0, 1] containing it."""
    b = boot([10, 12, 14, None, None, None, None], "median")
    assert b["value"] is None and b["ci95"][1] is None
    f = boot([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0], "mean")
    assert f["value"] == pytest.approx(3 / 7) and 0.0 <= f["ci95"][0] < 3 / 7 < f["ci95"][1] <= 1


def test_discrepancy_flag_refuses_a_negative_fraction(capsys):
    """--discrepancy is a fraction >= 0 of the measured value; -0.1 is refused, naming it."""
    from calibration import main

    with pytest.raises(SystemExit) as exc:
        main(["--discrepancy", "-0.1", "--seeds", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--discrepancy" in err and "-0.1" in err and ">= 0" in err
