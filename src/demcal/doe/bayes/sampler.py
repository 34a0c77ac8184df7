"""MCMC posterior of the parameters on a surrogate, and its summaries.

The posterior in the unit cube (see :mod:`.space`; uniform prior there) is

    log p(u | y) = log p(y | u) + const   for u ∈ [0, 1]^k,   −∞ outside,

with log p(y | u) the multi-response likelihood of :mod:`.likelihood` on the surrogate's μ(u),
σ²(u). It is sampled with emcee's affine-invariant ensemble sampler (Goodman & Weare 2010;
stretch move), vectorised: one surrogate call per step for all walkers. Walkers start at the
``n_walkers`` most likely points of a seeded Sobol set of 4096 (so burn-in is short even for a
narrow posterior); the first ``burn`` steps are dropped and the chain is thinned by ``thin``.
The same seed gives the same samples.

Convergence: the walkers are split into ``ensembles`` (default 2) independent ensembles, each
started from its own Sobol set and run with its own random stream. Their kept draws, each
ensemble's split in its first and second half, are m = 2·ensembles chains of the
Gelman–Rubin potential scale reduction (Gelman et al. 2013, BDA3 §11.4, split-R̂):

    W = mean_c s_c²,  B/n = var_c(mean_c),  V = (n−1)/n W + B/n,  R̂ = √(V / W)

per factor (unit cube). Walkers of one affine-invariant ensemble are not independent chains,
which is why the chains of R̂ are whole ensembles. The effective sample size is Σ over the
ensembles of walkers·(steps − burn)/τ (τ emcee's integrated autocorrelation time, its
largest over the factors). ``info["converged"]``: R̂ < :data:`RHAT_MAX` on every factor.

Summaries (:func:`summarize`) are per factor in actual units: mean, standard deviation, median,
2.5 % and 97.5 % quantiles (the equal-tailed 95 % credible interval), and whether the data
constrain the factor: a marginal whose standard deviation (unit-cube units) is more than 80 % of
the prior's 1/√12 is reported as *not constrained* — flat, a finding, not a failure.

Directions (:func:`identifiability`): the eigen-directions of the samples' covariance (unit
cube); one whose sd exceeds 80 % of what the box alone allows there is *free*: the reference is
the sd along that direction of the uniform prior restricted to the slab the pinned directions
leave (±2 posterior sd about the posterior mean on each pinned direction), not the whole
cube's 1/√12. Where a free plane cuts a corner of the box (one response of w·u with w·θ*
small), the posterior is spread over all of the small polygon the box leaves, yet its sd is
well below 0.8/√12; the box, not the data, bounds it, so it is free. A factor whose unit vector lies
mostly in the free directions (share φ >= 0.9) is *undetermined*, one with φ <= 0.1
*determined*, else *determined only in combination* (a ridge: on y = f(u1 + u2) the
direction (1, −1)/√2 is free and both factors are determined only in combination, although
each marginal can be narrower than 0.8 of the prior's). ``constrained`` in the summaries is
True only for a *determined* factor whose marginal is narrower than 0.8 of the prior's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from demcal.doe.bayes.likelihood import (
    Observation,
    discrepancy_scales,
    log_likelihood,
    observation_arrays,
)
from demcal.doe.bayes.space import Space, space_filling
from demcal.errors import ParameterError

#: ratio of posterior to prior standard deviation (unit cube) above which a factor is reported
#: as not constrained by the data (and a posterior direction as free)
UNCONSTRAINED_RATIO = 0.8
PRIOR_SD = 1.0 / np.sqrt(12.0)
#: free share of a factor at or above which it is undetermined, at or below which determined
#: (the thresholds of demcal.calibrate.multi.identifiability)
UNDETERMINED_SHARE = 0.9
DETERMINED_SHARE = 0.1
#: split-R̂ below which the ensembles count as converged
RHAT_MAX = 1.05

Predictor = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class MCMCSettings:
    """emcee settings: walkers (0 = max(64, 8k)), steps per walker, burn-in steps, thinning."""

    n_walkers: int = 0
    n_steps: int = 1000
    burn: int = 300
    thin: int = 5
    ensembles: int = 2

    def __post_init__(self) -> None:
        if self.ensembles < 1:
            raise ParameterError("ensembles", self.ensembles, "an integer >= 1")
        if self.n_steps <= self.burn:
            raise ParameterError("n_steps", self.n_steps, f"more steps than burn = {self.burn}")
        if self.thin < 1:
            raise ParameterError("thin", self.thin, "an integer >= 1")


@dataclass
class Posterior:
    """Samples of the posterior (unit cube and actual units) and what the sampler reports."""

    space: Space
    unit: np.ndarray  # (n, k)
    actual: np.ndarray  # (n, k)
    log_prob: np.ndarray  # (n,)
    acceptance: float
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, Any]]:
        return summarize(self.space, self.unit)

    def identifiability(self, max_pinned: int | None = None) -> dict[str, Any]:
        return identifiability(self.unit, self.space.names, max_pinned)

    def best(self) -> np.ndarray:
        """The sample of highest posterior density (unit cube): the point estimate."""
        return self.unit[int(np.argmax(self.log_prob))]

    def draws(self, n: int, seed: int) -> np.ndarray:
        """``n`` samples picked without replacement with a seeded generator (unit cube)."""
        rng = np.random.default_rng(seed)
        idx = rng.choice(self.unit.shape[0], size=min(n, self.unit.shape[0]), replace=False)
        return self.unit[np.sort(idx)]


def sample_posterior(
    predict: Predictor,
    observations: Sequence[Observation],
    space: Space,
    *,
    seed: int,
    settings: MCMCSettings | None = None,
) -> Posterior:
    """Sample the posterior of the module doc. ``predict(U) -> (mean, var)`` gives the
    surrogate's μ and σ² (m, r) at unit-cube points U (m, k); any such callable works (the
    tests give an exact linear model with σ² = 0)."""
    import emcee

    st = settings or MCMCSettings()
    k = space.dim
    values, se = observation_arrays(observations)
    lam = discrepancy_scales(observations)
    nw = st.n_walkers or max(64, 8 * k)
    nw += nw % 2

    def log_prob(U: np.ndarray) -> np.ndarray:
        U = np.atleast_2d(U)
        out = np.full(U.shape[0], -np.inf)
        inside = np.all((U >= 0.0) & (U <= 1.0), axis=1)
        if inside.any():
            mu, var = predict(U[inside])
            out[inside] = log_likelihood(mu, var, values, se, lam)
        return out

    n_ens = max(1, min(st.ensembles, nw // (2 * k + 2)))
    per = [nw // n_ens + (1 if e < nw % n_ens else 0) for e in range(n_ens)]
    per = [p + p % 2 for p in per]
    chains, lps, accs, taus = [], [], [], []
    for e, nwe in enumerate(per):
        s_e = seed if e == 0 else seed + 7_919 * e
        cand = space_filling(k, 4096, seed=s_e, method="sobol")
        lp = log_prob(cand)
        start = cand[np.argsort(-lp)[:nwe]]
        rng = np.random.RandomState(s_e)
        start = np.clip(start + 1e-4 * rng.standard_normal(start.shape), 0.0, 1.0)
        sampler = emcee.EnsembleSampler(nwe, k, log_prob, vectorize=True)
        sampler.random_state = rng.get_state()
        sampler.run_mcmc(start, st.n_steps, progress=False)
        chains.append(sampler.get_chain(discard=st.burn, thin=st.thin))  # (steps, walkers, k)
        lps.append(sampler.get_log_prob(discard=st.burn, thin=st.thin))
        accs.append(float(np.mean(sampler.acceptance_fraction)))
        try:
            taus.append(
                float(np.max(sampler.get_autocorr_time(discard=st.burn, quiet=True, tol=0)))
            )
        except Exception:  # noqa: BLE001 — emcee raises on too short chains; report none
            taus.append(float("nan"))
    chain = np.concatenate([c.reshape(-1, k) for c in chains])
    lpf = np.concatenate([lp.reshape(-1) for lp in lps])
    acc = float(np.average(accs, weights=per))
    rhat = split_rhat([c.reshape(-1, k) for c in chains]) if n_ens > 1 else None
    ess = [
        nwe * (st.n_steps - st.burn) / t for nwe, t in zip(per, taus) if np.isfinite(t) and t > 0
    ]
    tau_max = float(np.nanmax(taus)) if np.any(np.isfinite(taus)) else float("nan")
    return Posterior(
        space=space,
        unit=chain,
        actual=space.from_unit(chain),
        log_prob=lpf,
        acceptance=acc,
        info={
            "walkers": nw,
            "ensembles": n_ens,
            "steps": st.n_steps,
            "burn": st.burn,
            "thin": st.thin,
            "samples": int(chain.shape[0]),
            "acceptance": acc,
            "autocorr_time_max": tau_max,
            "effective_samples": float(sum(ess)) if len(ess) == n_ens else None,
            "rhat": None if rhat is None else [float(v) for v in rhat],
            "rhat_max": None if rhat is None else float(np.max(rhat)),
            "converged": None if rhat is None else bool(np.all(rhat < RHAT_MAX)),
        },
    )


def split_rhat(chains: Sequence[np.ndarray]) -> np.ndarray:
    """Split-R̂ (module doc) of chains, each (n_c, k) in draw order: every chain cut into its
    two halves, R̂ = √(((n−1)/n W + B/n) / W) per column over the 2·len(chains) halves of
    equal length n."""
    halves = []
    n = min(c.shape[0] for c in chains) // 2
    for c in chains:
        c = np.asarray(c, float)[: 2 * n]
        halves += [c[:n], c[n:]]
    X = np.stack(halves)  # (m, n, k)
    W = np.mean(np.var(X, axis=1, ddof=1), axis=0)
    B_n = np.var(np.mean(X, axis=1), axis=0, ddof=1)
    V = (n - 1) / n * W + B_n
    return np.sqrt(V / np.maximum(W, 1e-300))


def summarize(
    space: Space, unit: np.ndarray, factors: dict[str, dict[str, Any]] | None = None
) -> dict[str, dict[str, Any]]:
    """Per factor (actual units): ``mean, sd, median, q025, q975`` of the samples, the ratio
    of the marginal's sd to the prior's (unit cube) and ``constrained`` (ratio < 0.8 and
    determined); the statuses from ``factors`` (an identifiability's ``factors``; default
    :func:`identifiability` of the samples)."""
    unit = np.atleast_2d(unit)
    act = space.from_unit(unit)
    if factors is not None:
        ident = factors
    else:
        ident = (
            identifiability(unit, space.names)["factors"] if unit.shape[0] > unit.shape[1] else {}
        )
    out: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(space.names):
        a = act[:, i]
        ratio = float(np.std(unit[:, i]) / PRIOR_SD)
        status = (ident.get(name) or {}).get("status", "determined")
        out[name] = {
            "mean": float(np.mean(a)),
            "sd": float(np.std(a, ddof=1)) if a.size > 1 else 0.0,
            "median": float(np.quantile(a, 0.5)),
            "q025": float(np.quantile(a, 0.025)),
            "q975": float(np.quantile(a, 0.975)),
            "prior_sd_ratio": ratio,
            "constrained": bool(ratio < UNCONSTRAINED_RATIO and status == "determined"),
            "status": status,
            "low": float(space.low[i]),
            "high": float(space.high[i]),
            "log_scale": bool(space.log[i]),
        }
    return out


def identifiability(
    u: np.ndarray, names: Sequence[str], max_pinned: int | None = None
) -> dict[str, Any]:
    """What the data pin down, from posterior samples ``u`` (n, k) in the unit cube (module
    doc): the eigen-directions of their covariance, *pinned* or *free* (sd > 0.8 × the box's
    reference sd, :func:`box_reference_sd`); factor i's free share φ_i = Σ_{free} v_ik² and its
    status (undetermined for φ_i >= 0.9, determined for φ_i <= 0.1, else determined only in
    combination, with the factors it trades off with); ``free_directions``: the free
    eigenvectors, (k, d) as lists.

    ``max_pinned`` = r, the number of measured responses: r responses pin at most r
    directions (at any point the Jacobian of r responses has rank <= r), so only the r
    narrowest directions can be pinned, however narrow a further one looks. With a surrogate
    learnt from noisy runs a free direction of the posterior can come out narrower than the
    box allows (the surrogate's uncertainty is uneven over the free plane); the bound keeps it
    free (bench/calibration.py, one_of6: 0.42 → see docs/bayes.md section 4)."""
    u = np.atleast_2d(np.asarray(u, float))
    k = u.shape[1]
    cov = np.atleast_2d(np.cov(u, rowvar=False))
    w, v = np.linalg.eigh(cov)
    sd = np.sqrt(np.maximum(w, 0.0))
    ref = box_reference_sd(u.mean(axis=0), v, sd)
    free = [j for j in range(k) if sd[j] > UNCONSTRAINED_RATIO * ref[j]]
    if max_pinned is not None and k - len(free) > max_pinned:
        # eigh's order is ascending sd: keep the max_pinned narrowest pinned, free the rest
        pinned = [j for j in range(k) if j not in free][: max(0, int(max_pinned))]
        free = [j for j in range(k) if j not in pinned]
    corr = np.corrcoef(u, rowvar=False) if k > 1 else np.ones((1, 1))
    factors = {}
    for i, f in enumerate(names):
        share = float(sum(v[i, j] ** 2 for j in free))
        if share >= UNDETERMINED_SHARE:
            status, with_ = "undetermined", []
        elif share <= DETERMINED_SHARE:
            status, with_ = "determined", []
        else:
            status = "determined only in combination"
            with_ = sorted(
                {
                    g
                    for j in free
                    for m, g in enumerate(names)
                    if m != i and abs(v[m, j]) > 0.2 and abs(v[i, j]) > 0.2
                }
            )
        factors[f] = {"status": status, "free_share": share, "trades_off_with": with_}
    directions = []
    for j in np.argsort(sd):
        vec = v[:, j] * (1.0 if v[np.argmax(np.abs(v[:, j])), j] >= 0 else -1.0)
        directions.append(
            {
                "sd_over_prior_sd": float(sd[j] / PRIOR_SD),
                "sd_over_box_sd": float(sd[j] / ref[j]),
                "box_sd_over_prior_sd": float(ref[j] / PRIOR_SD),
                "pinned": j not in free,
                "combination": {f: float(vec[i]) for i, f in enumerate(names)},
            }
        )
    return {
        "factors": factors,
        "directions": directions,
        "free_directions": v[:, free].tolist(),
        "n_free": len(free),
        "correlation": np.asarray(corr).tolist(),
        "why": (
            f"{k - len(free)} of {k} posterior directions pinned (sd <= "
            f"{UNCONSTRAINED_RATIO:g} × what the box allows along it, unit cube"
            + (f"; at most {max_pinned}, the number of measured responses" if max_pinned else "")
            + f"), {len(free)} free"
        ),
    }


#: uniform prior points (per dimension, seeded) of :func:`box_reference_sd`
_PRIOR_POINTS: dict[int, np.ndarray] = {}
#: prior points a slab must keep for its sd to be used (else the slab is widened)
_MIN_IN_SLAB = 400


def box_reference_sd(mean: np.ndarray, vecs: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """sd along each eigen-direction (columns of ``vecs``, posterior sds ``sd``) that the box
    alone allows: the uniform prior (200 000 seeded points) restricted to the slab
    |v_p·(x − mean)| <= 2 sd_p on every direction p already pinned, taking the directions in
    order of increasing posterior sd; a direction is pinned when its sd is <= 0.8 × this
    reference. A slab that keeps fewer than 400 prior points is widened (×2, up to ×16);
    beyond that the whole cube's 1/√12 is the reference (the rule before issue 27)."""
    k = vecs.shape[0]
    X = _PRIOR_POINTS.get(k)
    if X is None:
        X = _PRIOR_POINTS[k] = np.random.default_rng(20261221).random((200_000, k))
    Z = (X - np.asarray(mean, float)) @ vecs
    ref = np.full(k, PRIOR_SD)
    pinned: list[int] = []
    for j in np.argsort(sd):
        if pinned:
            for c in (2.0, 4.0, 8.0, 16.0):
                keep = np.all(np.abs(Z[:, pinned]) <= c * sd[pinned], axis=1)
                if keep.sum() >= _MIN_IN_SLAB:
                    ref[j] = float(np.std(Z[keep, j]))
                    break
        else:
            ref[j] = float(np.std(Z[:, j]))
        if not sd[j] > UNCONSTRAINED_RATIO * ref[j]:
            pinned.append(int(j))
    return ref
