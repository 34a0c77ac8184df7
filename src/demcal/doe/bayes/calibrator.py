"""Sequential Bayesian calibration as an ask/tell loop (pure statistics: the caller runs the
model, whatever it is).

Order of work::

    ask()  -> "initial": a seeded space-filling design of n_initial points, plus
              `replicates` runs at the centre of the cube (replicates >= 2: their pure error,
              df = replicates − 1, confines the run-to-run scatter; see surrogate.py)
    tell() -> fit the GP surrogate (noise learned from the replicates), sample the posterior
              (MCMC on the surrogate), compute the stop criterion, per measured index j:
                  ρ_j = E_posterior[σ_j²(u)] / D_j,
              the surrogate's variance in the region the data allow against what a
              confirmation can resolve (``stop_at = "point"``: σ_j²(u*)/D_j at the point a
              confirmation would run, the posterior's highest-density sample u*; on an
              undetermined plane the posterior mean of σ² stays large however many runs
              lie near u*): D_j = se_j² + s_j²/n_conf (``stop_reference =
              "confirmation"``, the default; s_j² the replicates' pooled variance, the
              surrogate's noise where there are none) or D_j = se_j² ("measurement": the
              surrogate as sure as the lab, which takes of the order of (τ/se)² runs near the
              posterior when the run scatter τ dwarfs the lab's standard error)
    ask()  -> if the budget is spent:        "done" (reason "budget")
              if max_j ρ_j <= stop_ratio, the posterior pins at least one direction to
              WELL_PINNED (half) of what the box allows (a surrogate that found no dependence
              is a constant) and its pinned directions turned by <= STABLE_ANGLE_DEG since
              the last batch (sampler.identifiability, at most r pinned):
                                              "confirm": runs at the posterior's highest-density
                                              sample (confirm_replicates of them)
              else:                           "batch": `batch` points of largest Var L
                                              (acquisition.py), one per worker
    tell() after "confirm": the confirmation is *within the noise* when for every index
              |ȳ_conf,j − y_j| <= t_{0.975, ν_j} √(se_j² + s_j²/n_conf)
              with s_j² the pooled variance of *all* runs at repeated points (the centre, every
              confirmation: pure error, df_j = Σ(n_g − 1)) and ν_j = df_j (1 + n se_j²/s_j²)²
              (Welch–Satterthwaite with the lab's se known): the t quantile carries the noise
              estimate's uncertainty. It is not the surrogate's noise term, so the
              leave-one-out widening of a poor fit (surrogate.py) does not widen it. Without
              replicates: 2 √(se_j² + τ_j²/n) with the fit's own τ_j² (not widened either).
              A caller's ``accept`` (the benchmark's common rule) replaces this test.
              Then "done" (reason "confirmed"); otherwise its runs join the data, at least one
              batch follows before the next confirmation.
    result() -> the final posterior (longer MCMC), summaries, the surrogate's posterior
              predictive of each measured index, the history of every iteration.

Every step is a deterministic function of the told responses and the seed, so a caller that
replays stored responses (the campaign's resume) retraces the same points.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats
from threadpoolctl import threadpool_limits

from demcal.doe.bayes.acquisition import acquire_batch
from demcal.doe.bayes.likelihood import Observation, observation_arrays
from demcal.doe.bayes.sampler import (
    MCMCSettings,
    Posterior,
    identifiability,
    sample_posterior,
    summarize,
)
from demcal.doe.bayes.space import DESIGNS, Space, space_filling
from demcal.doe.bayes.surrogate import GPSurrogate, pure_error
from demcal.errors import ParameterError

#: the largest turn (degrees, largest principal angle) of the pinned directions between two
#: successive posteriors for them to count as stable (a confirmation waits for it)
STABLE_ANGLE_DEG = 15.0

#: a confirmation also waits until some direction's posterior sd is at most this fraction of
#: what the box allows along it
WELL_PINNED = 0.5

#: cheaper MCMC for the intermediate posteriors that steer the acquisition (one ensemble:
#: R̂ is checked on the final posterior)
STEERING_MCMC = MCMCSettings(n_steps=300, burn=100, thin=2, ensembles=1)


@dataclass(frozen=True)
class BayesSettings:
    """Settings of :class:`BayesianCalibration` (``n_initial`` 0 = max(6, 2k))."""

    n_initial: int = 0
    design: str = "sobol"
    replicates: int = 3
    batch: int = 1
    max_runs: int = 40
    stop_ratio: float = 0.25
    confirm_replicates: int = 1
    seed: int = 0
    n_restarts: int = 1
    nu: float = 1.5
    max_length_scale: float = 100.0
    mcmc: MCMCSettings = field(default_factory=MCMCSettings)
    steering: MCMCSettings = STEERING_MCMC
    stop_reference: str = "confirmation"
    stop_at: str = "posterior"
    trend: str = "none"

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise ParameterError("design", self.design, "one of " + ", ".join(DESIGNS))
        for name, lo in (("replicates", 1), ("batch", 1), ("confirm_replicates", 1)):
            if getattr(self, name) < lo:
                raise ParameterError(name, getattr(self, name), f"an integer >= {lo}")
        if self.n_initial < 0:
            raise ParameterError("n_initial", self.n_initial, "0 (automatic) or more points")
        if not 0.0 < self.stop_ratio:
            raise ParameterError("stop_ratio", self.stop_ratio, "a ratio > 0")
        if self.stop_reference not in ("confirmation", "measurement"):
            raise ParameterError(
                "stop_reference", self.stop_reference, '"confirmation" or "measurement"'
            )
        if self.stop_at not in ("posterior", "point"):
            raise ParameterError("stop_at", self.stop_at, '"posterior" or "point"')

    def initial_size(self, k: int) -> int:
        return self.n_initial or max(6, 2 * k)


@dataclass
class Request:
    """Runs the calibration asks for: points (unit cube and actual), one label each."""

    kind: str  # "initial", "batch", "confirm" or "done"
    iteration: int
    unit: np.ndarray
    actual: np.ndarray
    labels: list[str]

    def __len__(self) -> int:
        return int(self.unit.shape[0])


@dataclass
class CalibrationResult:
    """The outcome: posterior, point estimate, stop reason, history (JSON-ready parts)."""

    posterior: Posterior
    summary: dict[str, dict[str, Any]]
    point_estimate: dict[str, float]
    predictive: dict[str, dict[str, float]]
    runs: int
    reason: str
    why: str
    history: list[dict[str, Any]]
    hyperparameters: list[dict[str, Any]]
    confirmation: dict[str, Any] | None
    identifiability: dict[str, Any] = field(default_factory=dict)


class BayesianCalibration:
    """The loop of the module doc over ``space`` against ``observations``."""

    def __init__(
        self,
        space: Space,
        observations: Sequence[Observation],
        settings: BayesSettings | None = None,
        accept: Callable[[np.ndarray], bool] | None = None,
    ):
        """``accept(Y)``, Y the confirmation's responses (n_conf, r): the caller's test of a
        confirmation instead of the module doc's (True: within the noise)."""
        self.accept = accept
        self.space = space
        self.observations = list(observations)
        self.values, self.se = observation_arrays(self.observations)
        self.settings = settings or BayesSettings()
        #: runs at the centre of the cube: `replicates` of them (none for replicates = 1)
        self._n_centre = self.settings.replicates if self.settings.replicates > 1 else 0
        n0 = self.settings.initial_size(space.dim) + self._n_centre
        if n0 > self.settings.max_runs:
            raise ParameterError(
                "max_runs",
                self.settings.max_runs,
                f"at least the initial design's {n0} runs",
            )
        self.U = np.empty((0, space.dim))
        self.Y = np.empty((0, len(self.observations)))
        self.kinds: list[str] = []
        self.history: list[dict[str, Any]] = []
        self.iteration = 0
        self.surrogate: GPSurrogate | None = None
        self.posterior: Posterior | None = None
        self._next: Request | None = None
        self._done: tuple[str, str] | None = None
        self._batches_since_confirm = 0
        self._confirmation: dict[str, Any] | None = None
        self._pinned_basis: np.ndarray | None = None

    # ------------------------------------------------------------------ ask / tell
    @property
    def n_runs(self) -> int:
        return int(self.U.shape[0])

    @property
    def done(self) -> bool:
        return self._done is not None

    def ask(self) -> Request:
        """The next runs (the same request until :meth:`tell` is called)."""
        if self._done is not None:
            return self._request("done", np.empty((0, self.space.dim)), [])
        if self._next is not None:
            return self._next
        if self.n_runs == 0:
            s = self.settings
            k = self.space.dim
            U = space_filling(k, s.initial_size(k), seed=s.seed, method=s.design)
            labels = [f"init{i + 1}" for i in range(U.shape[0])]
            if s.replicates > 1:
                U = np.vstack([U, np.full((self._n_centre, k), 0.5)])
                labels += [f"centre{r + 1}" for r in range(self._n_centre)]
            self._next = self._request("initial", U, labels)
        return self._next

    def _request(self, kind: str, U: np.ndarray, labels: list[str]) -> Request:
        return Request(kind, self.iteration, U, self.space.from_unit(U), labels)

    def tell(self, request: Request, Y: np.ndarray) -> None:
        """Responses (n, r) of the requested runs, NaN where a run failed."""
        if request is not self._next:
            raise ParameterError("request", request.kind, "the request the last ask() returned")
        Y = np.asarray(Y, float).reshape(len(request), len(self.observations))
        self.U = np.vstack([self.U, request.unit])
        self.Y = np.vstack([self.Y, Y])
        self.kinds += [request.kind] * len(request)
        self._next = None
        with threadpool_limits(limits=1, user_api="blas"):
            self._update(request, Y)
        self.iteration += 1

    # ------------------------------------------------------------------ the step
    def _fit(self) -> GPSurrogate:
        ok = np.all(np.isfinite(self.Y), axis=1)
        if ok.sum() < 3:
            raise ParameterError("runs", int(ok.sum()), "at least 3 successful runs to fit")
        s = self.settings
        return GPSurrogate(
            n_restarts=s.n_restarts,
            seed=s.seed + 1000 * self.iteration,
            nu=s.nu,
            max_length_scale=s.max_length_scale,
            trend=s.trend,
        ).fit(self.U[ok], self.Y[ok])

    def _update(self, request: Request, Y: np.ndarray) -> None:
        s = self.settings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # sklearn's length scale at its bound: flat factors
            self.surrogate = self._fit()
        sur = self.surrogate
        self.posterior = sample_posterior(
            sur.predict,
            self.observations,
            self.space,
            seed=s.seed + self.iteration,
            settings=s.steering,
        )
        P = self.posterior.draws(500, seed=s.seed + self.iteration)
        _, var = sur.predict(P)
        s2, df = self.replicate_variance()
        n_conf = s.confirm_replicates
        ref = self.se**2 + (s2 / n_conf if s.stop_reference == "confirmation" else 0.0)
        ratio_post = np.mean(var, axis=0) / ref
        _, var_best = sur.predict(self.posterior.best()[None, :])
        ratio_point = var_best[0] / ref
        ratio = (ratio_point if s.stop_at == "point" else ratio_post).tolist()
        tau2 = sur.noise_variance
        entry: dict[str, Any] = {
            "iteration": self.iteration,
            "kind": request.kind,
            "runs": self.n_runs,
            "labels": request.labels,
            "points": self.space.as_dicts(request.actual),
            "responses": [[_num(v) for v in row] for row in Y],
            "surrogate_variance_ratio": ratio,
            "surrogate_variance_ratio_posterior": ratio_post.tolist(),
            "surrogate_variance_ratio_point": ratio_point.tolist(),
            "noise_sd": np.sqrt(tau2).tolist(),
            "posterior_mean": {
                n: float(v) for n, v in zip(self.space.names, self.posterior.actual.mean(axis=0))
            },
        }
        if request.kind == "confirm":
            ok = np.all(np.isfinite(Y), axis=1)
            ybar = np.mean(Y[ok], axis=0) if ok.any() else np.full(len(self.se), np.nan)
            tol = self.confirmation_tolerance(max(1, int(ok.sum())))
            if self.accept is not None:
                within = bool(ok.any() and self.accept(Y[ok]))
            else:
                within = bool(ok.any() and np.all(np.abs(ybar - self.values) <= tol))
            self._confirmation = {
                "point": self.space.as_dicts(request.actual[:1])[0],
                "responses": [[_num(v) for v in row] for row in Y],
                "mean": [_num(v) for v in ybar],
                "tolerance": tol.tolist(),
                "within_noise": within,
                "runs_at": self.n_runs,
            }
            entry["confirmation"] = self._confirmation
            self._batches_since_confirm = 0
            if within:
                self._finish(
                    "confirmed",
                    f"confirmation at the posterior's highest-density point is within the "
                    f"noise on every index (|ȳ − y| <= 2√(se² + τ²/n)) after {self.n_runs} runs",
                )
        elif request.kind == "batch":
            self._batches_since_confirm += 1
        self.history.append(entry)
        if self._done is not None:
            return
        left = s.max_runs - self.n_runs
        if left <= 0:
            self._finish("budget", f"the run budget ({s.max_runs}) is spent")
            return
        # a surrogate that has found no dependence on any factor (its posterior pins no
        # direction: the prior) has a small variance only because it is a constant; its
        # confirmation would test a guess, so the loop runs on (docs/bayes.md, section 2)
        # and, with fewer responses than factors, one whose pinned directions still turn from
        # one batch to the next is still learning what the responses determine: confirm only
        # once they are stable (the same number, within STABLE_ANGLE_DEG of the last ones)
        idn = identifiability(self.posterior.unit, self.space.names, len(self.observations))
        free = np.asarray(idn["free_directions"], float).reshape(self.space.dim, -1)
        basis = _complement(free)
        pinned = basis.shape[1]
        turn = _subspace_angle(basis, self._pinned_basis)
        self._pinned_basis = basis
        stable = pinned == self.space.dim or (turn is not None and turn <= STABLE_ANGLE_DEG)
        # "pins": at least one direction whose sd the data have brought to half what the box
        # allows (a direction just under the 0.8 line can be the surrogate's noise)
        narrowest = min(d["sd_over_box_sd"] for d in idn["directions"])
        entry["pinned_directions"] = pinned
        entry["pinned_turn_deg"] = turn
        entry["narrowest_sd_over_box_sd"] = narrowest
        pinned = pinned if narrowest <= WELL_PINNED else 0
        converged = max(ratio) <= s.stop_ratio and pinned > 0 and stable
        if converged and (self._confirmation is None or self._batches_since_confirm > 0):
            if left < s.confirm_replicates:
                self._finish("budget", f"no budget left for a confirmation ({s.max_runs} runs)")
                return
            u = self.posterior.best()
            U = np.repeat(u[None, :], s.confirm_replicates, axis=0)
            labels = [f"confirm{self.iteration}.{r + 1}" for r in range(s.confirm_replicates)]
            self._next = self._request("confirm", U, labels)
            self._next.iteration = self.iteration + 1
            entry["next"] = (
                f"surrogate share of the variance max ρ = {max(ratio):.3g} <= {s.stop_ratio:g}: "
                "confirm"
            )
            return
        n = min(s.batch, left)
        U, scores = acquire_batch(
            sur,
            self.values,
            self.se,
            n,
            seed=s.seed + 31 * (self.iteration + 1),
            posterior_unit=self.posterior.unit,
        )
        entry["next"] = (
            f"max ρ = {max(ratio):.3g} > {s.stop_ratio:g}: a batch of {n}"
            if max(ratio) > s.stop_ratio
            else f"the posterior pins no direction to half the box yet (max ρ = {max(ratio):.3g}): "
            f"a batch of {n}"
            if pinned == 0
            else f"the pinned directions still turn ({_fmt_deg(turn)} since the last batch, "
            f"> {STABLE_ANGLE_DEG:g}°; max ρ = {max(ratio):.3g}): a batch of {n}"
        )
        entry["acquisition"] = scores.tolist()
        labels = [f"b{self.iteration + 1}.{i + 1}" for i in range(n)]
        self._next = self._request("batch", U, labels)
        self._next.iteration = self.iteration + 1

    def _finish(self, reason: str, why: str) -> None:
        self._done = (reason, why)

    def replicate_variance(self) -> tuple[np.ndarray, np.ndarray]:
        """Pooled variance of every run at a repeated point (pure error) per measured index,
        and its degrees of freedom; where there are none, the surrogate's own noise term
        without its leave-one-out widening (df 0)."""
        s2 = np.empty(len(self.se))
        df = np.zeros(len(self.se), int)
        for j in range(len(self.se)):
            ok = np.isfinite(self.Y[:, j])
            v, d = pure_error(self.U[ok], self.Y[ok, j])
            if d > 0:
                s2[j], df[j] = v, d
            elif self.surrogate is not None:
                s2[j] = self.surrogate.noise_variance[j] / self.surrogate.variance_scale[j]
            else:
                s2[j] = 0.0
        return s2, df

    def confirmation_tolerance(self, n: int) -> np.ndarray:
        """|ȳ − y| band of a confirmation of n runs (module doc): t_{0.975, ν} √(se² + s²/n),
        ν = df (1 + n se²/s²)² (Welch–Satterthwaite, se known); 2 √(se² + s²/n) for df 0."""
        s2, df = self.replicate_variance()
        v = self.se**2 + s2 / n
        q = np.full(len(self.se), 2.0)
        for j in range(len(self.se)):
            if df[j] > 0 and s2[j] > 0:
                nu = df[j] * (1.0 + n * self.se[j] ** 2 / s2[j]) ** 2
                q[j] = float(stats.t.ppf(0.975, nu))
        return q * np.sqrt(v)

    # ------------------------------------------------------------------ the outcome
    def stop(self, why: str = "stopped by the caller") -> None:
        """End the loop now (e.g. the caller's runs failed); :meth:`result` still works."""
        if self._done is None:
            self._done = ("stopped", why)

    def result(self, predictive_samples: int = 2000) -> CalibrationResult:
        """Final posterior (``settings.mcmc``), its summaries and the predictive of each
        measured index: f ~ N(μ(u), σ²(u) + τ²) at posterior samples u (one new run)."""
        if self.surrogate is None:
            raise ParameterError("calibration", "no runs told", "tell() the initial design first")
        s = self.settings
        with threadpool_limits(limits=1, user_api="blas"):
            post = sample_posterior(
                self.surrogate.predict,
                self.observations,
                self.space,
                seed=s.seed + 100_000,
                settings=s.mcmc,
            )
            if post.info.get("converged") is False:
                # R̂ >= 1.05 across the independent ensembles: once more, twice as long
                longer = MCMCSettings(
                    n_walkers=s.mcmc.n_walkers,
                    n_steps=2 * s.mcmc.n_steps,
                    burn=2 * s.mcmc.burn,
                    thin=s.mcmc.thin,
                    ensembles=s.mcmc.ensembles,
                )
                first = post.info
                post = sample_posterior(
                    self.surrogate.predict,
                    self.observations,
                    self.space,
                    seed=s.seed + 100_003,
                    settings=longer,
                )
                post.info["first_attempt"] = first
            P = post.draws(predictive_samples, seed=s.seed + 100_001)
            mu, var = self.surrogate.predict(P, noisy=True)
        rng = np.random.default_rng(s.seed + 100_002)
        F = mu + np.sqrt(var) * rng.standard_normal(mu.shape)
        predictive = {}
        for j, o in enumerate(self.observations):
            predictive[o.name] = {
                "mean": float(np.mean(F[:, j])),
                "q025": float(np.quantile(F[:, j], 0.025)),
                "q975": float(np.quantile(F[:, j], 0.975)),
                "measured": o.value,
                "std_error": o.std_error,
            }
            # what the responses determine: the posterior's directions, at most r pinned
            ident = post.identifiability(max_pinned=len(self.observations))
        reason, why = self._done or ("running", "the loop has not stopped")
        best = post.best()
        return CalibrationResult(
            posterior=post,
            summary=summarize(self.space, post.unit, ident["factors"]),
            point_estimate=self.space.as_dicts(self.space.from_unit(best))[0],
            predictive=predictive,
            runs=self.n_runs,
            reason=reason,
            why=why,
            history=self.history,
            hyperparameters=self.surrogate.hyperparameters(),
            confirmation=self._confirmation,
            identifiability=ident,
        )


def _complement(free: np.ndarray) -> np.ndarray:
    """Orthonormal basis (k, k − d) of the complement of the free directions (k, d)."""
    k = free.shape[0]
    if free.shape[1] == 0:
        return np.eye(k)
    q, _ = np.linalg.qr(np.hstack([free, np.eye(k)]))
    return q[:, free.shape[1] : k]


def _subspace_angle(a: np.ndarray, b: np.ndarray | None) -> float | None:
    """Largest principal angle (degrees) between the column spaces of a and b; None when b is
    missing or the dimensions differ (not comparable: not stable)."""
    if b is None or a.shape[1] != b.shape[1]:
        return None
    if a.shape[1] == 0:
        return 0.0
    s = np.linalg.svd(np.linalg.qr(a)[0].T @ np.linalg.qr(b)[0], compute_uv=False)
    return float(np.degrees(np.arccos(np.clip(np.min(s), -1.0, 1.0))))


def _fmt_deg(x: float | None) -> str:
    return "a change of dimension" if x is None else f"{x:.0f}°"


def _num(v: Any) -> float | None:
    f = float(v)
    return f if np.isfinite(f) else None
