"""Issue 27's statistics of the Bayesian route, each against a closed form or a known rate:
split-R̂ across independent ensembles (BDA3 §11.4), the confirmation band (Student t with the
Welch–Satterthwaite df) and its independence of the leave-one-out widening, a ridge reported as
a direction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from demcal.doe.bayes import (
    BayesianCalibration,
    BayesSettings,
    MCMCSettings,
    Observation,
    Parameter,
    Space,
    sample_posterior,
    summarize,
)
from demcal.doe.bayes.sampler import box_reference_sd, identifiability, split_rhat
from demcal.doe.bayes.surrogate import pure_error
from demcal.errors import ParameterError


def test_split_rhat_is_the_gelman_rubin_formula():
    """Four halves of n draws with sample variance n/(n−1) each (alternating ±1) and means
    (0, 0, δ, δ): W = n/(n−1), B/n = δ²/3, so R̂ = √((1 + δ²/3)(n−1)/n) (BDA3 Eq. 11.3-11.4)."""
    n, delta = 200, 0.5
    pm = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    c1 = np.concatenate([pm, pm])[:, None]
    c2 = np.concatenate([pm + delta, pm + delta])[:, None]
    r = split_rhat([c1, c2])
    assert r[0] == pytest.approx(np.sqrt((1.0 + delta**2 / 3.0) * (n - 1) / n), rel=1e-12)


def test_split_rhat_of_independent_chains_is_near_one_and_flags_a_shift():
    """Independent N(0, 1) chains of 2000 draws: R̂ − 1 = O(1/n) (< 0.01 here). The second
    chain's second half shifted by one sd (not stationary): the halves' means are (0, 0, 0, 1),
    B/n = var(0, 0, 0, 1) = 1/4, W ≈ 1, so R̂ ≈ √(1 + 1/4) = 1.118 (±0.03: MC error)."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((2, 2000, 3))
    assert np.all(np.abs(split_rhat([a, b]) - 1.0) < 0.01)
    b2 = b.copy()
    b2[1000:] += 1.0
    np.testing.assert_allclose(split_rhat([a, b2]), np.sqrt(1.25), atol=0.03)


def _linear(se: float = 0.05):
    A = np.array([1.0, 2.0])
    B = np.array([[3.0, 1.0], [-1.0, 2.0]])
    truth = np.array([0.4, 0.6])
    y = A + B @ truth

    def predict(U):
        return A + U @ B.T, np.zeros((U.shape[0], 2))

    return predict, [Observation("y1", y[0], se), Observation("y2", y[1], se)], B


def test_two_ensembles_report_rhat_and_ess_on_a_gaussian_posterior():
    """Linear model, exact Gaussian posterior: the two independent ensembles agree (R̂ < 1.05
    on both factors, 'converged'), each effective sample count counted."""
    predict, obs, _ = _linear()
    space = Space([Parameter("a", 0.0, 1.0), Parameter("b", 0.0, 1.0)])
    post = sample_posterior(predict, obs, space, seed=3, settings=MCMCSettings())
    info = post.info
    assert info["ensembles"] == 2 and info["converged"] is True
    assert max(info["rhat"]) < 1.05 and info["rhat_max"] == max(info["rhat"])
    assert info["effective_samples"] > 1000


def test_rhat_fails_ensembles_stuck_in_different_modes():
    """A bimodal likelihood (y = (u − 0.5)², two modes at u = 0.2 and 0.8) sampled too briefly
    for the walkers to cross: with the ensembles started apart the potential scale reduction
    exceeds 1.05 unless both found both modes in equal share — checked on the draws: R̂ > 1.05
    exactly when the ensembles' shares of the u > 0.5 mode differ by more than 0.1."""

    def predict(U):
        return (U[:, :1] - 0.5) ** 2, np.zeros((U.shape[0], 1))

    space = Space([Parameter("u", 0.0, 1.0)])
    post = sample_posterior(
        predict,
        [Observation("y", 0.09, 0.002)],
        space,
        seed=1,
        settings=MCMCSettings(n_walkers=16, n_steps=60, burn=20, thin=1),
    )
    half = post.unit.shape[0] // 2
    share = [np.mean(post.unit[:half, 0] > 0.5), np.mean(post.unit[half:, 0] > 0.5)]
    if abs(share[0] - share[1]) > 0.1:
        assert post.info["converged"] is False and post.info["rhat_max"] > 1.05
    else:
        assert post.info["rhat_max"] < 1.05


def _calibration_with_replicates(tau: float, se: float, n_conf: int, seed: int = 0):
    space = Space([Parameter("u", 0.0, 1.0)])
    cal = BayesianCalibration(
        space,
        [Observation("y", 10.0, se)],
        BayesSettings(replicates=3, confirm_replicates=n_conf, max_runs=60, seed=seed),
    )
    rng = np.random.default_rng(seed)
    req = cal.ask()
    Y = 10.0 + 5.0 * (req.unit[:, :1] - 0.5) + tau * rng.standard_normal((len(req), 1))
    cal.tell(req, Y)
    return cal


def test_confirmation_band_uses_all_replicates_and_not_the_loo_widening():
    """The band is t_{0.975, ν} √(se² + s²/n) with s² the pooled pure error of every repeated
    point and ν = df (1 + n se²/s²)²; multiplying the surrogate's leave-one-out factor by 4
    leaves it unchanged (the old band, 2 √(se² + c τ²/n), grew with c)."""
    cal = _calibration_with_replicates(tau=0.8, se=0.1, n_conf=4)
    s2, df = pure_error(cal.U, cal.Y[:, 0])
    assert df == 2
    nu = df * (1.0 + 4 * 0.1**2 / s2) ** 2
    want = stats.t.ppf(0.975, nu) * np.sqrt(0.1**2 + s2 / 4)
    band = cal.confirmation_tolerance(4)
    assert band[0] == pytest.approx(want, rel=1e-12)
    for g in cal.surrogate._gps:
        g.scale *= 4.0
    assert cal.confirmation_tolerance(4)[0] == pytest.approx(want, rel=1e-12)
    # more replicates pool in: a second group of 3 raises df to 4
    cal.U = np.vstack([cal.U, np.full((3, 1), 0.9)])
    cal.Y = np.vstack([cal.Y, 12.0 + 0.8 * np.random.default_rng(5).standard_normal((3, 1))])
    assert cal.replicate_variance()[1][0] == 4


def test_confirmation_band_covers_the_truth_95_percent():
    """At the exact truth, with run scatter τ = 8 se, a confirmation of n = 4 runs and the
    pooled pure error of 3 + 4 replicates (df = 5): |ȳ − y| <= band in 95 % of repeats
    (Welch–Satterthwaite is approximate: 0.93–0.97 over 4000 repeats, MC sd 0.0035). The old
    band 2 √(se² + τ̂²/n) with τ̂ from df = 2 passed only ≈ 0.85 of them."""
    rng = np.random.default_rng(7)
    se, tau, n = 0.1, 0.8, 4
    hits = 0
    trials = 4000
    for _ in range(trials):
        centre = tau * rng.standard_normal(3)
        conf = tau * rng.standard_normal(n)
        y_lab = se * rng.standard_normal()
        s2 = (np.sum((centre - centre.mean()) ** 2) + np.sum((conf - conf.mean()) ** 2)) / 5
        nu = 5 * (1 + n * se**2 / s2) ** 2
        band = stats.t.ppf(0.975, nu) * np.sqrt(se**2 + s2 / n)
        hits += abs(conf.mean() - y_lab) <= band
    assert 0.93 <= hits / trials <= 0.97


def test_ridge_is_reported_as_a_direction_not_two_constrained_factors():
    """y = 20 (u1 + u2), measured 14 ± 0.1: the posterior is the segment u1 + u2 = 0.7 in the
    cube. Along (1, −1)/√2 it is uniform over a length 0.7√2 (sd 0.7√2/√12 = 0.286 > 0.8 ×
    1/√12): free; along (1, 1)/√2 its sd is 0.1/(20√2) = 0.0035: pinned. Each marginal is
    uniform on [0, 0.7] (sd ratio 0.7 < 0.8, which alone read 'constrained'), but both factors
    are 'determined only in combination' and not constrained."""

    def predict(U):
        return 20.0 * (U[:, :1] + U[:, 1:2]), np.zeros((U.shape[0], 1))

    space = Space([Parameter("kn", 0.0, 1.0), Parameter("rb", 0.0, 1.0)])
    post = sample_posterior(predict, [Observation("y", 14.0, 0.1)], space, seed=2)
    ident = identifiability(post.unit, space.names)
    assert ident["n_free"] == 1
    v = np.array(ident["free_directions"])[:, 0]
    assert abs(v @ np.array([1.0, -1.0]) / np.sqrt(2.0)) > 0.99
    free = [d for d in ident["directions"] if not d["pinned"]][0]
    assert free["sd_over_prior_sd"] == pytest.approx(0.7 * np.sqrt(2.0), rel=0.1)
    pinned = [d for d in ident["directions"] if d["pinned"]][0]
    assert pinned["sd_over_prior_sd"] * (1 / np.sqrt(12)) == pytest.approx(
        0.1 / (20 * np.sqrt(2.0)), rel=0.2
    )
    summ = summarize(space, post.unit)
    for f in ("kn", "rb"):
        assert summ[f]["prior_sd_ratio"] == pytest.approx(0.7, abs=0.07)
        assert summ[f]["status"] == "determined only in combination"
        assert summ[f]["constrained"] is False
        assert ident["factors"][f]["trades_off_with"] == [{"kn": "rb", "rb": "kn"}[f]]


def test_box_reference_of_a_corner_segment():
    """Mean (0.1, 0.1), pinned along (1, 1)/√2 with sd 0.001: the slab the box leaves is the
    segment u1 + u2 = 0.2, of length 0.2√2 along (1, −1)/√2, so the uniform prior's sd there is
    0.2√2/√12 = 0.0816 (the whole cube's 1/√12 for the pinned direction itself)."""
    vecs = np.array([[1.0, 1.0], [1.0, -1.0]]).T / np.sqrt(2.0)
    ref = box_reference_sd(np.array([0.1, 0.1]), vecs, np.array([0.001, 0.05]))
    assert ref[0] == pytest.approx(1.0 / np.sqrt(12.0), rel=0.01)
    assert ref[1] == pytest.approx(0.2 * np.sqrt(2.0) / np.sqrt(12.0), rel=0.03)


def test_ridge_in_a_corner_of_the_box_is_free():
    """y = 20 (u1 + u2), measured 4 ± 0.05: the posterior is the segment u1 + u2 = 0.2, uniform
    over a length 0.2√2 along (1, −1)/√2 (sd 0.0816 = 0.28 × 1/√12: the former rule, sd > 0.8 ×
    1/√12, pinned it and read a determined point). The box bounds that direction, not the data:
    the posterior fills all of the segment the box leaves (sd / box sd ≈ 1), so it is free and
    both factors are determined only in combination; (1, 1)/√2 stays pinned."""

    def predict(U):
        return 20.0 * (U[:, :1] + U[:, 1:2]), np.zeros((U.shape[0], 1))

    space = Space([Parameter("kn", 0.0, 1.0), Parameter("rb", 0.0, 1.0)])
    post = sample_posterior(predict, [Observation("y", 4.0, 0.05)], space, seed=3)
    ident = identifiability(post.unit, space.names)
    assert ident["n_free"] == 1
    v = np.array(ident["free_directions"])[:, 0]
    assert abs(v @ np.array([1.0, -1.0]) / np.sqrt(2.0)) > 0.99
    free = [d for d in ident["directions"] if not d["pinned"]][0]
    assert free["sd_over_prior_sd"] == pytest.approx(0.2 * np.sqrt(2.0), rel=0.1)
    assert free["sd_over_box_sd"] == pytest.approx(1.0, abs=0.1)
    for f in ("kn", "rb"):
        assert ident["factors"][f]["status"] == "determined only in combination"


def test_blob_inside_the_box_is_pinned_everywhere():
    """A Gaussian posterior of sd 0.03 about (0.5, 0.4, 0.6): every direction pinned (the box
    allows ≈ 1/√12 along each, 0.03 < 0.8 × that), no free direction."""
    rng = np.random.default_rng(4)
    u = np.array([0.5, 0.4, 0.6]) + 0.03 * rng.standard_normal((4000, 3))
    ident = identifiability(u, ["a", "b", "c"])
    assert ident["n_free"] == 0
    assert all(d["box_sd_over_prior_sd"] > 0.8 for d in ident["directions"])


def test_discrepancy_term_integrates_the_half_normal_prior():
    """p(y | θ) = ∫ N(y; f, se² + σ² + d²) HN(d; λ) dd against scipy's quadrature (48-node
    mid-point rule: within 0.5 %), and exactly the Gaussian of the module doc for λ = 0."""
    from scipy import integrate

    from demcal.doe.bayes.likelihood import log_likelihood

    se, sig2, lam = 0.3, 0.05, 1.2
    for f in (10.0, 10.5, 12.0, 14.0):

        def g(d, f=f):
            v = se**2 + sig2 + d * d
            dens = np.exp(-0.5 * (10.0 - f) ** 2 / v) / np.sqrt(2 * np.pi * v)
            return dens * np.sqrt(2 / np.pi) / lam * np.exp(-0.5 * (d / lam) ** 2)

        ref, _ = integrate.quad(g, 0.0, np.inf)
        got = np.exp(
            log_likelihood(
                np.array([[f]]), np.array([[sig2]]), np.array([10.0]), np.array([se]), [lam]
            )[0]
        )
        assert got == pytest.approx(ref, rel=0.005)
    plain = log_likelihood(np.array([[11.0]]), np.array([[sig2]]), np.array([10.0]), [se])
    zero = log_likelihood(np.array([[11.0]]), np.array([[sig2]]), np.array([10.0]), [se], [0.0])
    v = se**2 + sig2
    assert plain[0] == zero[0] == pytest.approx(-0.5 * (1.0 / v + np.log(2 * np.pi * v)))


def test_discrepancy_widens_the_linear_gaussian_posterior_by_its_prior():
    """y = 10 u, measured 5 ± 0.1 with a discrepancy prior λ = 0.5: the likelihood in u is a
    scale mixture of normals, so the posterior variance is E[se² + d²]/100 = (0.01 + λ²)/100
    (sd 0.0510; E[d²] = λ² for the half-normal), against 0.01 without the term."""

    def predict(U):
        return 10.0 * U[:, :1], np.zeros((U.shape[0], 1))

    space = Space([Parameter("u", 0.0, 1.0)])
    plain = sample_posterior(predict, [Observation("y", 5.0, 0.1)], space, seed=5)
    wide = sample_posterior(predict, [Observation("y", 5.0, 0.1, 0.5)], space, seed=5)
    assert plain.unit.std() == pytest.approx(0.01, rel=0.1)
    assert wide.unit.std() == pytest.approx(np.sqrt(0.01 + 0.25) / 10.0, rel=0.1)
    assert wide.unit.mean() == pytest.approx(0.5, abs=0.01)
    with pytest.raises(ParameterError, match="y.discrepancy_scale"):
        Observation("y", 5.0, 0.1, -1.0)


def test_r_responses_pin_at_most_r_directions():
    """Gaussian samples with sds 0.02, 0.06, 0.25 along the axes (unit cube, centred): by the
    0.8 × box rule two directions are pinned (0.06 < 0.8 × 0.29); one response can pin only
    one (the Jacobian of one response has rank 1), the narrowest: e1."""
    rng = np.random.default_rng(3)
    u = 0.5 + rng.standard_normal((20000, 3)) * np.array([0.02, 0.06, 0.25]) @ np.eye(3)
    u = np.clip(u, 0.0, 1.0)
    names = ["a", "b", "c"]
    assert identifiability(u, names)["n_free"] == 1
    one = identifiability(u, names, max_pinned=1)
    assert one["n_free"] == 2
    free = np.asarray(one["free_directions"])
    # the free plane is the (e2, e3) plane: e1 is orthogonal to it to 1e-2
    assert np.linalg.norm(free.T @ np.array([1.0, 0.0, 0.0])) < 1e-2
    assert one["factors"]["a"]["status"] == "determined"
    assert one["factors"]["b"]["status"] == "undetermined"


def test_a_surrogate_that_learns_nothing_is_not_confirmed():
    """Responses that do not depend on the factors (pure scatter, τ = 1 on a lab se of 0.2),
    and a stop ratio so large that the surrogate-variance test always passes: without issue
    27's guard the loop would confirm after its initial design — a "calibration" of factors
    nothing determines. With it the posterior (the prior: no direction narrower than half the
    box) keeps the loop running to its budget, each batch saying why."""
    rng = np.random.default_rng(11)
    space = Space([Parameter("a", 0.0, 1.0), Parameter("b", 0.0, 1.0)])
    obs = [Observation("y", 10.0, 0.2)]
    st = BayesSettings(
        seed=2,
        batch=2,
        max_runs=24,
        confirm_replicates=3,
        stop_ratio=1e9,
        steering=MCMCSettings(n_walkers=32, n_steps=120, burn=40, thin=2, ensembles=1),
        mcmc=MCMCSettings(n_walkers=32, n_steps=200, burn=60, thin=2),
    )
    cal = BayesianCalibration(space, obs, st)
    while True:
        req = cal.ask()
        if req.kind == "done":
            break
        cal.tell(req, 10.0 + rng.standard_normal((len(req), 1)))
    res = cal.result()
    assert res.reason == "budget"
    assert not any(h["kind"] == "confirm" for h in res.history)
    assert any("pins no direction" in h.get("next", "") for h in res.history)
    assert res.identifiability["n_free"] == 2
