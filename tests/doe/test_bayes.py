"""demcal.doe.bayes against closed forms: GP predictions against the textbook equations,
the noise learned from replicates, the MCMC posterior of a linear model with Gaussian noise
(posterior mean and covariance exact), flat marginals, the acquisition identities, designs,
determinism. Tolerances are stated with each check (Monte Carlo ones from the effective
sample size)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from demcal.doe.bayes import (
    BayesianCalibration,
    BayesSettings,
    GPSurrogate,
    MCMCSettings,
    Observation,
    Parameter,
    Space,
    log_likelihood,
    log_likelihood_variance,
    pure_error,
    sample_posterior,
    space_filling,
    summarize,
)
from demcal.doe.bayes.acquisition import variance_reduction
from demcal.errors import ParameterError


def _data(n=25, k=2, noise=0.05, seed=0):
    rng = np.random.default_rng(seed)
    U = rng.random((n, k))
    y = np.sin(3 * U[:, 0]) + U[:, 1] ** 2 + noise * rng.standard_normal(n)
    return U, y


# ---------------------------------------------------------------------------- surrogate
@pytest.mark.parametrize(("nu", "trend"), [(1.5, "none"), (2.5, "none"), (1.5, "linear")])
def test_gp_prediction_is_the_textbook_posterior(nu, trend):
    """μ = ȳ + s k*ᵀ(K + σ_n²I)⁻¹z and σ² = s²(k** − k*ᵀ(K + σ_n²I)⁻¹k*) with the fitted
    hyperparameters, computed here from scikit-learn's kernel object (with the linear trend:
    C·Matérn + C_lin·DotProduct): agree to 1e-9."""
    U, y = _data()
    g = GPSurrogate(seed=3, nu=nu, loo_calibration=False, trend=trend).fit(U, y)
    if trend == "linear":
        assert g.hyperparameters()[0]["trend_slope_sd"] > 0.0
        assert g.shift == 0.5  # the kernels see u − 0.5
        U = U - g.shift
    one = g._gps[0]
    K = one.kernel(U) + (one.noise + 1e-10) * np.eye(len(y))
    z = (y - y.mean()) / y.std()
    Xs = np.random.default_rng(9).random((7, 2))
    Ks = one.kernel(Xs - g.shift, U)
    mu = y.mean() + y.std() * Ks @ np.linalg.solve(K, z)
    var = y.std() ** 2 * (
        one.kernel.diag(Xs - g.shift) - np.einsum("ij,ji->i", Ks, np.linalg.solve(K, Ks.T))
    )
    m, v = g.predict(Xs)
    np.testing.assert_allclose(m[:, 0], mu, rtol=1e-9)
    np.testing.assert_allclose(v[:, 0], var, rtol=1e-7)
    m2, v2 = g.predict(Xs, noisy=True)
    np.testing.assert_allclose(v2[:, 0] - v[:, 0], g.noise_variance[0], rtol=1e-9)
    # covariance(A, A) has the variances on its diagonal
    np.testing.assert_allclose(np.diag(g.covariance(Xs, Xs)[0]), v[:, 0], rtol=1e-7)


def test_loo_scale_is_the_closed_form_leave_one_out():
    """c = mean z_i², z_i from refitting without point i (hyperparameters fixed): 1e-8."""
    U, y = _data(n=15)
    g = GPSurrogate(seed=1, loo_calibration=False).fit(U, y)
    one = g._gps[0]
    zs = []
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        K = one.kernel(U[keep]) + (one.noise + 1e-10) * np.eye(len(y) - 1)
        ks = one.kernel(U[i : i + 1], U[keep])[0]
        mu = ks @ np.linalg.solve(K, one.z[keep])
        var = one.kernel.diag(U[i : i + 1])[0] - ks @ np.linalg.solve(K, ks) + one.noise + 1e-10
        zs.append((one.z[i] - mu) ** 2 / var)
    from demcal.doe.bayes.surrogate import loo_scale

    assert loo_scale(one) == pytest.approx(max(1.0, float(np.mean(zs))), rel=1e-8)
    gc = GPSurrogate(seed=1).fit(U, y)
    _, v = g.predict(U[:3])
    _, vc = gc.predict(U[:3])
    np.testing.assert_allclose(vc, v * gc._gps[0].scale, rtol=1e-9)


def test_noise_learned_from_replicates():
    """30 points × 3 replicates, noise sd 0.2: the learned noise sd within 25 % (the pure
    error has 60 df, its sd's relative standard error is ≈ 9 %), and the pure error exact."""
    rng = np.random.default_rng(4)
    P = rng.random((30, 2))
    U = np.repeat(P, 3, axis=0)
    f = np.cos(2 * U[:, 0]) + 0.5 * U[:, 1]
    y = f + 0.2 * rng.standard_normal(len(f))
    pe, df = pure_error(U, y)
    groups = y.reshape(30, 3)
    assert df == 60
    assert pe == pytest.approx(np.sum((groups - groups.mean(1, keepdims=True)) ** 2) / 60)
    g = GPSurrogate(seed=0, loo_calibration=False).fit(U, y)
    assert np.sqrt(g.noise_variance[0]) == pytest.approx(0.2, rel=0.25)
    lo = pe * df / stats.chi2.ppf(0.995, df)
    hi = pe * df / stats.chi2.ppf(0.005, df)
    assert lo * (1 - 1e-6) <= g.noise_variance[0] <= hi * (1 + 1e-6)


def test_condition_equals_refit_with_fixed_hyperparameters():
    U, y = _data(n=12)
    g = GPSurrogate(seed=2).fit(U, y)
    Un = np.array([[0.3, 0.4], [0.8, 0.1]])
    yn = np.array([0.5, 1.1])
    h = g.condition(Un, yn)
    one = g._gps[0]
    X = np.vstack([U, Un])
    z = np.concatenate([one.z, (yn - one.y_mean) / one.y_std])
    K = one.kernel(X) + (one.noise + 1e-10) * np.eye(len(z))
    Xs = np.array([[0.5, 0.5]])
    ks = one.kernel(Xs, X)[0]
    mu = one.y_mean + one.y_std * ks @ np.linalg.solve(K, z)
    m, v = h.predict(Xs)
    assert m[0, 0] == pytest.approx(mu, rel=1e-9)
    var = one.scale * one.y_std**2 * (one.kernel.diag(Xs)[0] - ks @ np.linalg.solve(K, ks))
    assert v[0, 0] == pytest.approx(var, rel=1e-7)


def test_variance_reduction_is_the_conditioned_variance_drop():
    """R(x) = Σ_j mean_u (σ_j²(u) − σ_j²(u | run at x)) / se_j² exactly (GP algebra)."""
    U, y = _data(n=10)
    Y = np.c_[y, 2 * y + U[:, 0]]
    g = GPSurrogate(seed=0).fit(U, Y)
    S = np.random.default_rng(1).random((50, 2))
    x = np.array([[0.42, 0.77]])
    se = np.array([0.3, 0.5])
    R = variance_reduction(g, x, S, se)[0]
    _, v0 = g.predict(S)
    _, v1 = g.condition(x, g.predict(x)[0]).predict(S)
    assert R == pytest.approx(float(np.sum(np.mean(v0 - v1, axis=0) / se**2)), rel=1e-6)


def test_likelihood_variance_matches_monte_carlo():
    """Var L of the acquisition module's closed form against 2e5 draws of f: 2 %."""
    mu = np.array([[1.0, 2.2]])
    var = np.array([[0.09, 0.04]])
    y, se = np.array([1.2, 2.0]), np.array([0.3, 0.2])
    rng = np.random.default_rng(0)
    f = mu + np.sqrt(var) * rng.standard_normal((200_000, 2))
    L = np.exp(log_likelihood(f, np.zeros_like(f), y, se))
    assert np.exp(log_likelihood_variance(mu, var, y, se)[0]) == pytest.approx(L.var(), rel=0.02)
    # E[L] (variance integrated out) is the likelihood with v = se² + σ²
    assert np.exp(log_likelihood(mu, var, y, se)[0]) == pytest.approx(L.mean(), rel=0.01)


# ---------------------------------------------------------------------------- sampler
LIN_A = np.array([10.0, 5.0])
LIN_B = np.array([[20.0, 5.0], [-4.0, 12.0]])
LIN_U = np.array([0.45, 0.55])  # the truth, well inside the cube


def _linear_case(sigma2: float):
    """μ(u) = a + B u with a constant surrogate variance σ²: the posterior under a flat prior
    is N(m, S), S = (Bᵀ V⁻¹ B)⁻¹, m = S Bᵀ V⁻¹ (y − a), V = diag(se² + σ²)."""
    se = np.array([0.4, 0.3])
    y = LIN_A + LIN_B @ LIN_U + np.array([0.3, -0.2])
    obs = [Observation("y1", y[0], se[0]), Observation("y2", y[1], se[1])]
    Vi = np.diag(1.0 / (se**2 + sigma2))
    S = np.linalg.inv(LIN_B.T @ Vi @ LIN_B)
    m = S @ LIN_B.T @ Vi @ (y - LIN_A)

    def predict(U):
        return LIN_A + U @ LIN_B.T, np.full((U.shape[0], 2), sigma2)

    return predict, obs, m, S


@pytest.mark.parametrize("sigma2", [0.0, 0.05])
def test_mcmc_posterior_of_a_linear_gaussian_model(sigma2):
    """Posterior mean within 0.15 sd, sd within 10 %, correlation within 0.06 of the exact
    Gaussian (≈ 1000+ effective samples: the mean's Monte Carlo error ≈ 0.03 sd); the 95 %
    interval ends within 0.2 sd of m ± 1.96 sd; truncation by the cube is < 1e-9 here."""
    predict, obs, m, S = _linear_case(sigma2)
    sd = np.sqrt(np.diag(S))
    assert np.all((m - 6 * sd > 0) & (m + 6 * sd < 1))
    space = Space([Parameter("a", 0.0, 1.0), Parameter("b", 0.0, 1.0)])
    post = sample_posterior(
        predict, obs, space, seed=5, settings=MCMCSettings(n_steps=1500, burn=300, thin=2)
    )
    assert post.info["effective_samples"] > 1000
    X = post.unit
    assert np.all(np.abs(X.mean(0) - m) < 0.15 * sd)
    np.testing.assert_allclose(X.std(0), sd, rtol=0.10)
    r_exact = S[0, 1] / (sd[0] * sd[1])
    assert abs(np.corrcoef(X.T)[0, 1] - r_exact) < 0.06
    summ = summarize(space, X)
    for i, name in enumerate(("a", "b")):
        assert summ[name]["q025"] == pytest.approx(m[i] - 1.96 * sd[i], abs=0.2 * sd[i])
        assert summ[name]["q975"] == pytest.approx(m[i] + 1.96 * sd[i], abs=0.2 * sd[i])
        assert summ[name]["constrained"]


def test_flat_marginal_is_named_and_uniform():
    """A factor that no response depends on: its marginal is the prior, U(low, high) on a log
    scale here (log-uniform over 1e7…9e8): median √(low·high) within 5 % of the range in log
    units, 'not constrained'."""
    se = 0.2

    def predict(U):
        return (3.0 + 4.0 * U[:, :1]), np.zeros((U.shape[0], 1))

    space = Space([Parameter("x", 1.0, 2.0), Parameter("k", 1e7, 9e8, log=True)])
    post = sample_posterior(
        predict, [Observation("y", 5.0, se)], space, seed=1, settings=MCMCSettings()
    )
    s = post.summary()
    assert s["x"]["constrained"] and not s["k"]["constrained"]
    assert s["x"]["mean"] == pytest.approx(1.5, abs=0.01)
    assert np.log(s["k"]["median"]) == pytest.approx(0.5 * np.log(1e7 * 9e8), abs=0.05 * np.log(90))
    assert s["k"]["prior_sd_ratio"] == pytest.approx(1.0, abs=0.1)


# ---------------------------------------------------------------------------- space, loop
def test_space_maps_and_designs():
    sp = Space([Parameter("r", 1.2, 2.0), Parameter("s", 1e7, 9e8, log=True)])
    x = np.array([[1.6, 1e8], [2.0, 9e8]])
    np.testing.assert_allclose(sp.from_unit(sp.to_unit(x)), x, rtol=1e-12)
    assert sp.from_unit([0.5, 0.5])[1] == pytest.approx(np.sqrt(1e7 * 9e8))
    lhs = space_filling(3, 16, seed=2, method="lhs")
    for j in range(3):  # one point in each of the 16 strata of every factor
        assert sorted(np.floor(lhs[:, j] * 16).astype(int)) == list(range(16))
    np.testing.assert_array_equal(space_filling(3, 8, seed=4), space_filling(3, 8, seed=4))
    assert not np.array_equal(space_filling(3, 8, seed=4), space_filling(3, 8, seed=5))
    with pytest.raises(ParameterError):
        space_filling(2, 4, seed=0, method="halton")
    with pytest.raises(ParameterError):
        Parameter("bad", 2.0, 1.0)


def _loop(seed: int, n_tells: int):
    """A 1-factor, 1-response calibration y = 10 + 8u (+ noise), for determinism checks."""
    space = Space([Parameter("u", 0.0, 1.0)])
    cal = BayesianCalibration(
        space,
        [Observation("y", 14.0, 0.2)],
        BayesSettings(seed=seed, n_initial=6, replicates=2, max_runs=20),
    )
    rng = np.random.default_rng(0)
    asked = []
    for _ in range(n_tells):
        req = cal.ask()
        if req.kind == "done":
            break
        asked.append(req.unit.copy())
        cal.tell(req, 10 + 8 * req.unit + 0.1 * rng.standard_normal(req.unit.shape))
    return cal, asked


def test_loop_is_deterministic_and_refuses_a_foreign_request():
    a, pa = _loop(3, 3)
    b, pb = _loop(3, 3)
    assert len(pa) == len(pb) >= 2  # the initial design, then a batch or a confirmation
    for x, y in zip(pa, pb):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ParameterError):
        b.tell(a.ask(), np.zeros((len(a.ask()), 1)))
    res = a.result()
    # the answer u = 0.5: inside the 95 % interval
    assert res.summary["u"]["q025"] < 0.5 < res.summary["u"]["q975"]


def test_stop_at_point_uses_the_surrogate_variance_at_the_confirmation_point():
    """stop_at = "point": ρ_j = σ_j²(u*)/D_j, u* the steering posterior's highest-density
    sample and D_j = se_j² + s_j²/n_conf (s_j² the centre replicates' pooled variance);
    "posterior" keeps E_post[σ_j²]/D_j; both are in the history; any other value is refused."""
    space = Space([Parameter("u1", 0.0, 1.0), Parameter("u2", 0.0, 1.0)])
    rng = np.random.default_rng(1)
    for stop_at in ("point", "posterior"):
        cal = BayesianCalibration(
            space,
            [Observation("y", 14.0, 0.2)],
            BayesSettings(seed=2, replicates=3, max_runs=30, stop_at=stop_at),
        )
        req = cal.ask()
        U = req.unit
        cal.tell(req, 10 + 4 * (U[:, :1] + U[:, 1:]) + 0.3 * rng.standard_normal((len(U), 1)))
        h = cal.history[0]
        _, var = cal.surrogate.predict(cal.posterior.best()[None, :])
        s2, _ = cal.replicate_variance()
        D = 0.2**2 + s2[0] / cal.settings.confirm_replicates
        assert h["surrogate_variance_ratio_point"][0] == pytest.approx(var[0, 0] / D, rel=1e-9)
        key = f"surrogate_variance_ratio_{stop_at}"
        assert h["surrogate_variance_ratio"] == h[key]
    with pytest.raises(ParameterError, match="stop_at"):
        BayesSettings(stop_at="mean")
