"""Gaussian-process surrogate of several responses, with a noise term learned from replicates.

One independent GP per response ``j`` on unit-cube inputs ``u`` (see :mod:`.space`), fitted to
the standardised response z = (y − ȳ_j)/s_j with the kernel

    k(u, u') = σ_f² · Matérn_ν(|u − u'|_ℓ) + σ_n² δ(u, u'),      ν = 3/2 (default) or 5/2,

with ARD length scales ℓ (one per factor; a factor the response does not depend on gets a long
ℓ), signal variance σ_f² and a white-noise variance σ_n² — the scatter of one run about the
response's mean (the packing's scatter for DEM runs). ν = 3/2 by default: a once-differentiable
prior, whose intervals widen faster away from the runs than ν = 5/2's (on the benchmark's
functions, bench/calibration.py, the smoother kernel was overconfident where a short wiggle lay
between the runs). All hyperparameters maximise the log
marginal likelihood (scikit-learn's ``GaussianProcessRegressor``, L-BFGS-B with seeded
restarts).

Noise from replicates: where the data hold runs at identical inputs, their pooled variance
s²_pe (pure error, df = Σ(n_g − 1)) estimates σ_n² independently of the fit. With df ≥ 2 the
likelihood's σ_n² is confined to the 99 % interval of that estimate,
[s²_pe·df/χ²_{0.995,df}, s²_pe·df/χ²_{0.005,df}], so the surrogate cannot explain replicate
scatter as signal, nor signal as noise. Without replicates σ_n² is free in [1e-8, 1]·s_j².

Calibration of the variance: with few runs the marginal-likelihood hyperparameters are often
too confident (length scales too long, noise too small). After the fit, the closed-form
leave-one-out residuals z_i = (y_i − μ_−i)/√(σ²_−i + σ_n²) (Rasmussen & Williams 2006,
Eq. 5.12) are computed; if their mean square c exceeds 1, every variance of that response
(latent and noise) is multiplied by c, so the surrogate's intervals are as wide as its own
out-of-sample errors say (``variance_scale``). It never narrows them (c >= 1).

``predict`` returns the posterior of the *latent mean* f(u) (no run noise):

    μ(u*) = ȳ + s · k*ᵀ (K + σ_n² I)⁻¹ z,      σ²(u*) = s² · (k** − k*ᵀ (K + σ_n² I)⁻¹ k*),

with k the kernel without its white-noise term; ``predict(..., noisy=True)`` adds σ_n² s² (a
new single run). ``condition`` adds points with the hyperparameters held (used for batch
"kriging believer" acquisition).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import linalg
from scipy.stats import chi2

from demcal.errors import ParameterError


def matern(
    A: np.ndarray, B: np.ndarray, signal_var: float, ell: np.ndarray, nu: float = 2.5
) -> np.ndarray:
    """Matérn kernel with ARD length scales, r = |(a − b)/ℓ|: (len A, len B) array of
    ν = 5/2: σ_f² (1 + √5 r + 5r²/3) exp(−√5 r);  ν = 3/2: σ_f² (1 + √3 r) exp(−√3 r)."""
    a = A / ell
    b = B / ell
    d2 = np.maximum(np.sum(a * a, 1)[:, None] + np.sum(b * b, 1)[None, :] - 2.0 * (a @ b.T), 0.0)
    if nu == 1.5:
        r3 = np.sqrt(3.0 * d2)
        return signal_var * (1.0 + r3) * np.exp(-r3)
    r5 = np.sqrt(5.0 * d2)
    return signal_var * (1.0 + r5 + r5 * r5 / 3.0) * np.exp(-r5)


def kernel_parts(kernel: Any) -> tuple[float, np.ndarray, float, float]:
    """(σ_f², ℓ, c_lin, σ_0²) of a fitted latent kernel: ``C·Matérn`` or
    ``C·Matérn + C_lin·DotProduct(σ_0)`` (c_lin = 0 without the linear trend)."""
    if hasattr(kernel.k1, "k1") and hasattr(kernel.k2, "k2") and hasattr(kernel.k2.k2, "sigma_0"):
        mat, lin = kernel.k1, kernel.k2
        return (
            float(mat.k1.constant_value),
            np.atleast_1d(np.asarray(mat.k2.length_scale, float)),
            float(lin.k1.constant_value),
            float(lin.k2.sigma_0) ** 2,
        )
    return (
        float(kernel.k1.constant_value),
        np.atleast_1d(np.asarray(kernel.k2.length_scale, float)),
        0.0,
        0.0,
    )


def latent_kernel(kernel: Any, A: np.ndarray, B: np.ndarray, nu: float) -> np.ndarray:
    """k(A, B) of the latent mean (no white noise): σ_f² Matérn_ν + c_lin (σ_0² + a·b), a and b
    the inputs less :attr:`GPSurrogate.shift` (0.5 with the linear trend)."""
    sf2, ell, c, s0 = kernel_parts(kernel)
    K = matern(A, B, sf2, ell, nu)
    if c > 0.0:
        K = K + c * (s0 + A @ B.T)
    return K


def latent_diag(kernel: Any, A: np.ndarray) -> np.ndarray:
    """k(a, a) of the latent mean at the rows of A."""
    sf2, _, c, s0 = kernel_parts(kernel)
    d = np.full(A.shape[0], sf2)
    if c > 0.0:
        d = d + c * (s0 + np.einsum("ij,ij->i", A, A))
    return d


@dataclass
class _OneGP:
    kernel: Any  # the fitted kernel without the white-noise term (sklearn kernel object)
    noise: float  # white-noise variance, standardised units
    y_mean: float
    y_std: float
    X: np.ndarray
    z: np.ndarray  # standardised responses at X
    L: np.ndarray  # Cholesky factor of K + noise I (lower)
    alpha: np.ndarray  # (K + noise I)^-1 z
    log_marginal_likelihood: float
    scale: float = 1.0  # variance calibration factor c >= 1 from leave-one-out residuals


def _factor(
    kernel: Any, noise: float, m: float, s: float, X: np.ndarray, z: np.ndarray, lml: float
) -> _OneGP:
    """Cholesky factor of K + σ_n² I and (K + σ_n² I)⁻¹ z for fixed hyperparameters."""
    K = kernel(X) + (noise + 1e-10) * np.eye(X.shape[0])
    L = linalg.cholesky(K, lower=True)
    a = linalg.cho_solve((L, True), z)
    return _OneGP(kernel, noise, m, s, X, z, L, a, lml)


def loo_scale(g: _OneGP) -> float:
    """Leave-one-out variance calibration c = max(1, mean z_i²) with the closed-form LOO
    residuals of a GP (Rasmussen & Williams 2006, Eq. 5.12):
    z_i = [K⁻¹z]_i / √[K⁻¹]_ii  (= (y_i − μ_−i)/√(σ²_−i + σ_n²))."""
    Kinv = linalg.cho_solve((g.L, True), np.eye(g.X.shape[0]))
    d = np.diag(Kinv)
    zi2 = g.alpha**2 / d
    return float(max(1.0, np.mean(zi2)))


def pure_error(U: np.ndarray, y: np.ndarray, decimals: int = 12) -> tuple[float, int]:
    """Pooled variance of runs at identical inputs and its degrees of freedom
    (s²_pe = Σ_g Σ_i (y_gi − ȳ_g)² / Σ_g (n_g − 1)); ``(nan, 0)`` without replicates."""
    U = np.round(np.asarray(U, float), decimals)
    y = np.asarray(y, float)
    _, inv = np.unique(U, axis=0, return_inverse=True)
    inv = np.ravel(inv)
    ss, df = 0.0, 0
    for g in np.unique(inv):
        yg = y[inv == g]
        if yg.size > 1:
            ss += float(np.sum((yg - yg.mean()) ** 2))
            df += yg.size - 1
    return (ss / df if df else float("nan")), df


#: the GP's mean trend: none (zero mean, the Matérn term alone) or a linear trend with a
#: Gaussian prior on its coefficients (a DotProduct kernel term, integrated out)
TRENDS = ("none", "linear")


class GPSurrogate:
    """Independent Gaussian processes for the columns of ``Y`` (scikit-learn style: the
    parameters are set once, :meth:`fit` learns, :meth:`predict` answers).

    Parameters
    ----------
    n_restarts:
        Extra seeded starts of the hyperparameter optimiser (besides the default start).
    seed:
        Seed of those starts (same seed and data → same surrogate).
    noise_from_replicates:
        Confine σ_n² to the replicates' 99 % interval (module doc); False leaves it free.
    loo_calibration:
        Widen the variances by the leave-one-out factor c (module doc); False keeps the
        marginal-likelihood variances as they are.
    """

    def __init__(
        self,
        *,
        n_restarts: int = 1,
        seed: int = 0,
        noise_from_replicates: bool = True,
        loo_calibration: bool = True,
        nu: float = 1.5,
        max_length_scale: float = 100.0,
        trend: str = "none",
    ):
        if trend not in TRENDS:
            raise ParameterError("trend", trend, "one of " + ", ".join(TRENDS))
        self.trend = trend
        #: inputs are shifted by this before the kernels (the linear trend's prior is then
        #: symmetric about the centre of the cube; the Matérn term does not see a shift)
        self.shift = 0.5 if trend == "linear" else 0.0
        if nu not in (1.5, 2.5):
            raise ParameterError("nu", nu, "1.5 or 2.5 (Matérn smoothness)")
        if not max_length_scale > 0.01:
            raise ParameterError("max_length_scale", max_length_scale, "a length > 0.01")
        self.nu = float(nu)
        self.max_length_scale = float(max_length_scale)
        if n_restarts < 0:
            raise ParameterError("n_restarts", n_restarts, "an integer >= 0")
        self.n_restarts = int(n_restarts)
        self.seed = int(seed)
        self.noise_from_replicates = bool(noise_from_replicates)
        self.loo_calibration = bool(loo_calibration)
        self._gps: list[_OneGP] = []

    # ------------------------------------------------------------------ fit
    def fit(self, U: np.ndarray, Y: np.ndarray) -> GPSurrogate:
        """Fit to inputs ``U`` (n, k) in the unit cube and responses ``Y`` (n, r) or (n,).
        Rows with a non-finite response are left out of that response's GP."""
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import (
            ConstantKernel,
            DotProduct,
            Matern,
            WhiteKernel,
        )

        U = np.atleast_2d(np.asarray(U, float))
        Y = np.asarray(Y, float)
        Y = Y[:, None] if Y.ndim == 1 else Y
        if Y.shape[0] != U.shape[0]:
            raise ParameterError("Y", Y.shape, f"{U.shape[0]} rows, as U")
        k = U.shape[1]
        self._gps = []
        self.replicate_variance_: list[float] = []
        self.replicate_df_: list[int] = []
        for j in range(Y.shape[1]):
            ok = np.isfinite(Y[:, j])
            X, y = U[ok] - self.shift, Y[ok, j]
            if X.shape[0] < 2:
                raise ParameterError(f"Y[:, {j}]", int(X.shape[0]), "at least 2 finite responses")
            m = float(y.mean())
            s = float(y.std())
            s = s if s > 0.0 else 1.0
            z = (y - m) / s
            pe, df = pure_error(X, y)
            self.replicate_variance_.append(pe)
            self.replicate_df_.append(df)
            if self.noise_from_replicates and df >= 2:
                lo = max(pe * df / chi2.ppf(0.995, df) / s**2, 1e-10)
                hi = max(pe * df / chi2.ppf(0.005, df) / s**2, 1e-8)
                init = min(max(pe / s**2, lo), hi)
            else:
                lo, hi, init = 1e-8, 1.0, 1e-2
            latent = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
                length_scale=np.full(k, 0.5),
                length_scale_bounds=(1e-2, self.max_length_scale),
                nu=self.nu,
            )
            if self.trend == "linear":
                latent = latent + ConstantKernel(1.0, (1e-4, 1e3)) * DotProduct(
                    1.0, sigma_0_bounds=(1e-2, 1e2)
                )
            kernel = latent + WhiteKernel(init, (lo, hi))
            gpr = GaussianProcessRegressor(
                kernel=kernel,
                alpha=1e-10,
                normalize_y=False,
                n_restarts_optimizer=self.n_restarts,
                random_state=np.random.RandomState(self.seed + j),
            )
            gpr.fit(X, z)
            kern = gpr.kernel_
            lml = float(gpr.log_marginal_likelihood_value_)
            g = _factor(kern.k1, float(kern.k2.noise_level), m, s, X, z, lml)
            if self.loo_calibration:
                g.scale = loo_scale(g)
            self._gps.append(g)
        return self

    def _check(self) -> None:
        if not self._gps:
            raise ParameterError("surrogate", "not fitted", "call fit(U, Y) first")

    @property
    def input_dim(self) -> int:
        """Number of factors k of the inputs it was fitted on."""
        self._check()
        return int(self._gps[0].X.shape[1])

    @property
    def n_responses(self) -> int:
        self._check()
        return len(self._gps)

    # ------------------------------------------------------------------ predict
    def predict(self, U: np.ndarray, *, noisy: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of each response at ``U`` (m, k): two (m, r) arrays in
        the responses' units; the latent mean's variance, plus one run's noise if ``noisy``."""
        self._check()
        U = np.atleast_2d(np.asarray(U, float)) - self.shift
        mu = np.empty((U.shape[0], len(self._gps)))
        var = np.empty_like(mu)
        for j, g in enumerate(self._gps):
            Ks = latent_kernel(g.kernel, U, g.X, self.nu)  # (m, n), = g.kernel(U, g.X)
            mu[:, j] = g.y_mean + g.y_std * (Ks @ g.alpha)
            v = linalg.solve_triangular(g.L, Ks.T, lower=True, check_finite=False)
            var_z = latent_diag(g.kernel, U) - np.einsum("ij,ij->j", v, v)
            var_z = np.maximum(var_z, 1e-12)
            if noisy:
                var_z = var_z + g.noise
            var[:, j] = g.scale * g.y_std**2 * var_z
        return mu, var

    def covariance(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Posterior covariance of the latent means between points A (a, k) and B (b, k):
        cov_j(a, b) = s_j² (k(a, b) − k(a, X)(K + σ_n² I)⁻¹k(X, b)); shape (r, a, b)."""
        self._check()
        A = np.atleast_2d(np.asarray(A, float)) - self.shift
        B = np.atleast_2d(np.asarray(B, float)) - self.shift
        out = np.empty((len(self._gps), A.shape[0], B.shape[0]))
        for j, g in enumerate(self._gps):
            kx = g.kernel
            va = linalg.solve_triangular(g.L, latent_kernel(kx, g.X, A, self.nu), lower=True)
            vb = linalg.solve_triangular(g.L, latent_kernel(kx, g.X, B, self.nu), lower=True)
            out[j] = g.scale * g.y_std**2 * (latent_kernel(kx, A, B, self.nu) - va.T @ vb)
        return out

    def condition(self, U_new: np.ndarray, Y_new: np.ndarray) -> GPSurrogate:
        """A copy conditioned on further points with the hyperparameters held fixed."""
        self._check()
        U_new = np.atleast_2d(np.asarray(U_new, float))
        Y_new = np.asarray(Y_new, float).reshape(U_new.shape[0], -1)
        out = GPSurrogate(
            n_restarts=self.n_restarts,
            seed=self.seed,
            noise_from_replicates=self.noise_from_replicates,
            loo_calibration=self.loo_calibration,
            nu=self.nu,
            max_length_scale=self.max_length_scale,
            trend=self.trend,
        )
        out._gps = []
        for j, g in enumerate(self._gps):
            h = _factor(
                g.kernel,
                g.noise,
                g.y_mean,
                g.y_std,
                np.vstack([g.X, U_new - self.shift]),
                np.concatenate([g.z, (Y_new[:, j] - g.y_mean) / g.y_std]),
                float("nan"),
            )
            h.scale = g.scale
            out._gps.append(h)
        out.replicate_variance_ = list(self.replicate_variance_)
        out.replicate_df_ = list(self.replicate_df_)
        return out

    # ------------------------------------------------------------------ report
    @property
    def variance_scale(self) -> np.ndarray:
        """The leave-one-out widening c >= 1 of each response (module doc)."""
        self._check()
        return np.array([g.scale for g in self._gps])

    @property
    def noise_variance(self) -> np.ndarray:
        """σ_n² of each response in its units (the variance of one run about the mean)."""
        self._check()
        return np.array([g.scale * g.noise * g.y_std**2 for g in self._gps])

    def hyperparameters(self) -> list[dict[str, Any]]:
        """Per response: signal sd, length scales (unit-cube units), noise sd (response units),
        the replicates' pure-error sd and df, the log marginal likelihood."""
        self._check()
        out = []
        for j, g in enumerate(self._gps):
            pe = self.replicate_variance_[j] if j < len(self.replicate_variance_) else np.nan
            sf2, ell, c_lin, s0 = kernel_parts(g.kernel)
            out.append(
                {
                    "signal_sd": float(np.sqrt(sf2) * g.y_std),
                    "length_scales": [float(v) for v in ell],
                    # the linear trend's prior sd per unit-cube slope (0: no trend)
                    "trend_slope_sd": float(np.sqrt(c_lin) * g.y_std),
                    "noise_sd": float(np.sqrt(g.scale * g.noise) * g.y_std),
                    "variance_scale": float(g.scale),
                    "replicate_sd": float(np.sqrt(pe)) if np.isfinite(pe) else None,
                    "replicate_df": int(self.replicate_df_[j]) if self.replicate_df_ else 0,
                    "log_marginal_likelihood": g.log_marginal_likelihood,
                }
            )
        return out
