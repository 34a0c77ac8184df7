"""Benchmark that can rank calibration methods (issue 27): analytic problems with a known
answer and realistic noise (bench/calibration_functions.py, ``PROBLEMS``), one stopping rule for
every method, the exact posterior as the reference. No DEM.

Per problem and seed (truth θ* ~ U[0, 1]^k, the lab's measurement and every run's packing noise
drawn from the seed; the same for every method):

* **Budget**: ``--budget`` runs at most (default 60, 100 for 6 factors); a run is one packing
  at one point and returns every index of the problem.
* **Stopping rule (the same for every method, no knowledge of the truth)**: a method proposes a
  point; the harness runs it on n = ``--confirm`` (4) fresh packings and accepts it when on every
  calibrated index j

      |ȳ_j − y_j| <= t_{0.975, ν_j} √(se_j² + s_j²/n),   ν_j = (n − 1)(1 + n se_j²/s_j²)²

  (s_j the confirmation's own sd; Welch–Satterthwaite with the lab's se known). A rejected
  confirmation's runs are the method's data; it goes on until accepted or the budget is spent.
  *Runs needed*: every run spent when accepted (confirmations included); not accepted = ∞.
* **Methods**

  - ``bayesian``: :class:`demcal.doe.bayes.BayesianCalibration` (the loop the campaign's
    ``method = "bayesian"`` drives), batches of ``--batch`` points, its confirmation of n
    runs tested by the common rule (``accept``).
  - ``chain``: the paper's chain as the demcal campaign ([[responses]], paper Tables 2–3
    ranges and levels, in-process); its calibrated point then gets the common confirmation (a
    chain cannot go on: rejected = not reached). A run of the chain's multi-test points counts
    once per point (every test of a point is one packing here).
  - ``least_squares``: a Sobol design of 2k + 6 points plus 3 centre replicates; a quadratic
    (linear while too few runs) least-squares fit per response; the box point minimising
    Σ (ŷ_j(u) − y_j)²/se_j² (multi-start L-BFGS-B) is confirmed; rejected → 4 more Sobol
    points, refit. Uncertainty: Gaussian, precision JᵀWJ + 12 I (W = 1/(se² + Var ŷ), 12 I
    the uniform prior's precision), J the fit's Jacobian at the solution.
  - ``sobol_best``: Sobol points in batches of 4 (and 3 centre replicates for the run
    scatter s²); the run of least Σ (y_run − y)²/(se² + s²) is confirmed; rejected → 4 more.
    Uncertainty: the runs with that misfit below χ²_{r, 0.95} (rejection ABC on the runs).
  - ``exact``: the posterior with the true model mean f (no surrogate) and the same likelihood
    N(y | f(θ), se²) (MCMC) — the reference for coverage and width; no runs.
  - ``bayesian_discrepancy`` (``--discrepancy η`` > 0): the route with its discrepancy term,
    half-normal prior scale λ_j = η |y_j| (demcal.doe.bayes.likelihood; a campaign's
    ``[[responses]] discrepancy_percent``); a user's judgement about the model class, so a
    separate row, not the default route. Its reference is the exact posterior with the same
    term (``exact_posterior.<case>.with_discrepancy``, rows ``exact_discrepancy``): the same
    likelihood, as for every other row.

* **Scores** per method: ``runs_median`` with a bootstrap 95 % interval (2000 resamples of
  the seeds), ``reached_fraction``; ``coverage_per_factor`` (the fraction of factor × seed
  whose 95 % marginal interval holds θ*_i) and ``coverage_joint`` (the fraction of seeds whose
  95 % joint region holds θ*: the samples' Mahalanobis ellipsoid at the 95 % quantile of their
  own distances; for the chain: all its one-factor intervals at once), each with its interval;
  ``width_ratio_median`` (mean 95 % interval width in the unit cube over the exact posterior's);
  ``named_undetermined`` on non-identifiable problems (the fraction of seeds whose free
  directions — eigen-directions of the posterior covariance with sd > 0.8 × what the box
  allows along them, at most r of them pinned (r responses: the Jacobian's rank),
  demcal.doe.bayes.sampler.identifiability, for every method with samples;
  the chain's own Jacobian directions — have the dimension of the problem's undetermined
  subspace at θ* and lie within 30° of it, largest principal angle); ``heldout_coverage`` on the
  discrepancy problem (the held-out lab means inside the 95 % predictive interval of the mean of
  the lab's trials: the model's mean f_v at 200 posterior draws plus N(0, se_v²); the model mean
  stands for many packings per draw).

Usage::

    .venv/bin/python bench/calibration.py [--seeds 50] [--problems ...] [--methods ...] [--json]

``--json`` prints one object ``{"seeds", "cases": [{"name", "factors", "identifiable",
"methods": {name: {...}}}], "exact_posterior": {name: {"coverage_per_factor", "coverage_joint",
"width_mean", "named_undetermined"}}, "settings", "wall_s"}``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize, stats

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from calibration_functions import PROBLEMS, Instance, Problem  # noqa: E402

from demcal.doe.bayes import (  # noqa: E402
    BayesianCalibration,
    BayesSettings,
    MCMCSettings,
    Observation,
    Parameter,
    Space,
    sample_posterior,
    space_filling,
)
from demcal.doe.bayes.sampler import identifiability  # noqa: E402

METHODS = ("bayesian", "chain", "least_squares", "sobol_best")


class BudgetSpent(Exception):
    """The method asked for more runs than the budget allows."""


class Accepted(Exception):
    """The common confirmation accepted the method's point."""


# ---------------------------------------------------------------------- the common rule
def confirmation_band(Y: np.ndarray, se: np.ndarray) -> np.ndarray:
    """Band of the common stopping rule (module doc) from n confirmation runs Y (n, r)."""
    n = Y.shape[0]
    s2 = np.var(Y, axis=0, ddof=1)
    nu = (n - 1) * (1.0 + n * se**2 / np.maximum(s2, 1e-300)) ** 2
    return stats.t.ppf(0.975, nu) * np.sqrt(se**2 + s2 / n)


def accepts(Y: np.ndarray, measured: np.ndarray, se: np.ndarray) -> bool:
    return bool(np.all(np.abs(Y.mean(axis=0) - measured) <= confirmation_band(Y, se)))


class Harness:
    """Runs for one method on one instance: a packing counter (the i-th run of every method is
    packing i), the budget, the common confirmation."""

    def __init__(self, inst: Instance, budget: int, n_confirm: int):
        self.inst = inst
        self.p = inst.problem
        self.budget = budget
        self.n_confirm = n_confirm
        self.runs = 0
        self.y = inst.measured[: self.p.r]
        self.se = inst.std_error[: self.p.r]
        self.accepted_at: np.ndarray | None = None
        self.confirmations = 0
        self.last_Y = np.empty((0, self.p.r))

    def run(self, U: np.ndarray) -> np.ndarray:
        U = np.atleast_2d(U)
        if self.runs + U.shape[0] > self.budget:
            raise BudgetSpent
        Y = self.inst.run(U, range(self.runs, self.runs + U.shape[0]))
        self.runs += U.shape[0]
        return Y[:, : self.p.r]

    def confirm(self, u: np.ndarray) -> np.ndarray:
        """n runs at u; raises :class:`Accepted` when the common rule accepts them."""
        Y = self.run(np.repeat(np.atleast_2d(u), self.n_confirm, axis=0))
        self.last_Y = Y
        self.confirmations += 1
        if accepts(Y, self.y, self.se):
            self.accepted_at = np.asarray(u, float)
            raise Accepted
        return Y


# ---------------------------------------------------------------------- methods
def method_bayesian(
    h: Harness,
    batch: int,
    seed: int,
    stop_ratio: float = 0.25,
    discrepancy: float = 0.0,
    stop_at: str = "posterior",
    restarts: int = 0,
    trend: str = "none",
) -> dict[str, Any]:
    """The route; ``discrepancy`` > 0 turns on its discrepancy term with the half-normal prior
    scale λ_j = discrepancy × |y_j| (demcal.doe.bayes.likelihood)."""
    k, r = h.p.k, h.p.r
    space = Space([Parameter(f"u{i + 1}", 0.0, 1.0) for i in range(k)])
    obs = [
        Observation(f"y{j + 1}", float(h.y[j]), float(h.se[j]), discrepancy * abs(float(h.y[j])))
        for j in range(r)
    ]
    st = BayesSettings(
        seed=seed,
        batch=batch,
        max_runs=h.budget,
        confirm_replicates=h.n_confirm,
        stop_ratio=stop_ratio,
        stop_at=stop_at,
        n_restarts=restarts,
        trend=trend,
        steering=MCMCSettings(n_walkers=32, n_steps=100, burn=40, thin=2, ensembles=1),
        mcmc=MCMCSettings(n_walkers=64, n_steps=400, burn=150, thin=2),
    )
    cal = BayesianCalibration(space, obs, st, accept=lambda Y: accepts(Y, h.y, h.se))
    try:
        while True:
            req = cal.ask()
            if req.kind == "done":
                break
            if req.kind == "confirm":
                try:
                    Y = h.confirm(req.unit[0])
                except Accepted:
                    cal.tell(req, h.last_Y)  # the route's posterior includes them
                    raise
            else:
                Y = h.run(req.unit)
            cal.tell(req, Y)
    except (Accepted, BudgetSpent):
        pass
    if cal.surrogate is None:
        return {"samples": None}
    res = cal.result()
    info = res.posterior.info
    return {
        "samples": res.posterior.unit,
        # the route's own naming (its identifiability: at most r directions pinned)
        "free": np.asarray(res.identifiability["free_directions"], float).reshape(k, -1),
        "rhat_max": info.get("rhat_max"),
        "ess": info.get("effective_samples"),
        "reason": res.reason,
    }


def _poly(U: np.ndarray, quadratic: bool) -> np.ndarray:
    cols = [np.ones(U.shape[0])] + [U[:, i] for i in range(U.shape[1])]
    if quadratic:
        k = U.shape[1]
        cols += [U[:, i] * U[:, j] for i in range(k) for j in range(i, k)]
    return np.stack(cols, axis=1)


def _poly_jacobian(u: np.ndarray, beta: np.ndarray, quadratic: bool, eps: float = 1e-6):
    k = u.size
    J = np.empty((beta.shape[1], k))
    for i in range(k):
        a, b = u.copy(), u.copy()
        a[i] -= eps
        b[i] += eps
        J[:, i] = (_poly(b[None], quadratic) @ beta - _poly(a[None], quadratic) @ beta)[0] / (
            2 * eps
        )
    return J


def method_least_squares(h: Harness, seed: int) -> dict[str, Any]:
    k = h.p.k
    pts = space_filling(k, 256, seed=seed, method="sobol")
    n0 = 2 * k + 6
    U = np.vstack([pts[:n0], np.full((3, k), 0.5)])
    Ys = [h.run(U)]
    Us = [U]
    used = n0
    sol = np.full(k, 0.5)
    fit: tuple[np.ndarray, np.ndarray, bool, np.ndarray] | None = None
    try:
        while True:
            X, Y = np.vstack(Us), np.vstack(Ys)
            quad = X.shape[0] >= 1.5 * (1 + k + k * (k + 1) // 2)
            A = _poly(X, quad)
            beta, *_ = np.linalg.lstsq(A, Y, rcond=None)
            dof = max(1, X.shape[0] - A.shape[1])
            s2 = np.sum((Y - A @ beta) ** 2, axis=0) / dof
            AtA_inv = np.linalg.pinv(A.T @ A)
            fit = (beta, s2, quad, AtA_inv)

            def obj(u, beta=beta, quad=quad):
                return float(np.sum(((_poly(u[None], quad) @ beta)[0] - h.y) ** 2 / h.se**2))

            starts = np.vstack([sol[None], pts[:8]])
            best = min(
                (
                    optimize.minimize(obj, x0, method="L-BFGS-B", bounds=[(0, 1)] * k)
                    for x0 in starts
                ),
                key=lambda o: o.fun,
            )
            sol = np.clip(best.x, 0, 1)
            Yc = h.confirm(sol)
            Us.append(np.repeat(sol[None], Yc.shape[0], axis=0))
            Ys.append(Yc)
            add = pts[used : used + 4]
            used += 4
            Yadd = h.run(add)
            Us.append(add)
            Ys.append(Yadd)
    except (Accepted, BudgetSpent):
        pass
    if fit is None:
        return {"samples": None}
    beta, s2, quad, AtA_inv = fit
    x = _poly(sol[None], quad)[0]
    var_fit = s2 * float(x @ AtA_inv @ x)
    W = np.diag(1.0 / (h.se**2 + var_fit))
    J = _poly_jacobian(sol, beta, quad)
    prec = J.T @ W @ J + 12.0 * np.eye(k)
    cov = np.linalg.inv(prec)
    rng = np.random.default_rng(seed + 5)
    samples = rng.multivariate_normal(sol, cov, size=2000)
    return {"samples": samples}


def method_sobol_best(h: Harness, seed: int) -> dict[str, Any]:
    k, r = h.p.k, h.p.r
    pts = space_filling(k, 512, seed=seed + 3, method="sobol")
    centre = h.run(np.full((3, k), 0.5))
    s2 = np.var(centre, axis=0, ddof=1)
    Us, Ys = [], []
    used = 0
    tried: set[int] = set()
    try:
        while True:
            add = pts[used : used + 4]
            used += 4
            Yadd = h.run(add)
            Us.append(add)
            Ys.append(Yadd)
            X, Y = np.vstack(Us), np.vstack(Ys)
            mis = np.sum((Y - h.y) ** 2 / (h.se**2 + s2), axis=1)
            order = [i for i in np.argsort(mis) if i not in tried]
            if used >= 2 * k + 4 and order:
                tried.add(int(order[0]))
                h.confirm(X[order[0]])
    except (Accepted, BudgetSpent):
        pass
    if not Us:
        return {"samples": None}
    X, Y = np.vstack(Us), np.vstack(Ys)
    mis = np.sum((Y - h.y) ** 2 / (h.se**2 + s2), axis=1)
    keep = X[mis <= stats.chi2.ppf(0.95, r)]
    return {"samples": keep if keep.shape[0] > k else None}


# ---------------------------------------------------------------------- chain
CHAIN_FACTORS = {
    2: ["normal_stiffness_N_per_m3", "bond_radius_mm"],
    3: ["normal_stiffness_N_per_m3", "shear_stiffness_N_per_m3", "bond_radius_mm"],
    6: [
        "contact_radius_mm",
        "normal_stiffness_N_per_m3",
        "shear_stiffness_N_per_m3",
        "critical_normal_stress_Pa",
        "critical_shear_stress_Pa",
        "bond_radius_mm",
    ],
}
#: the tests that carry the responses j = 0, 1, 2 of a problem: (test, blade, index)
CHAIN_TESTS = [
    ("shear", "flat", "max_force_N"),
    ("compression", None, "rupture_force_N"),
    ("shear", "arc", "max_force_N"),
]


def chain_names(p: Problem) -> list[str]:
    if p.name == "ridge3":
        return ["normal_stiffness_N_per_m3", "bond_radius_mm", "critical_normal_stress_Pa"]
    return CHAIN_FACTORS[p.k]


def chain_function(params: dict, test: str, seed: int) -> dict:
    """The campaign's ``test.function``: the instance named by ``DEMCAL_BENCH_INSTANCE``
    ("problem:seed"), one run at ``params`` on packing ``seed``."""
    from demcal.calibrate.config import PAPER_RANGES

    name, s = os.environ["DEMCAL_BENCH_INSTANCE"].split(":")
    inst = Instance(PROBLEMS[name], int(s))
    p = inst.problem
    u = np.array(
        [
            (float(params[f]) - PAPER_RANGES[f][0]) / (PAPER_RANGES[f][1] - PAPER_RANGES[f][0])
            for f in chain_names(p)
        ]
    )
    y = inst.run(u[None], [10_000_000 + int(seed)])[0]
    blade = params.get("blade", "flat")
    j = 1 if test == "compression" else (0 if blade == "flat" else 2)
    idx = "rupture_force_N" if test == "compression" else "max_force_N"
    return {idx: float(y[j])} if j < p.r else {idx: float("nan")}


def method_chain(h: Harness, workdir: Path) -> dict[str, Any]:
    from demcal.calibrate import Campaign
    from demcal.calibrate.config import PAPER_LEVELS, PAPER_RANGES, campaign_config_from_dict

    p, inst = h.p, h.inst
    names = chain_names(p)
    responses = []
    for j in range(p.r):
        test, blade, idx = CHAIN_TESTS[j]
        row = {
            "name": f"y{j + 1}",
            "test": test,
            "index": idx,
            "measured_N": float(h.y[j]),
            "std_error_N": float(h.se[j]),
        }
        if blade:
            row["blade"] = blade
        responses.append(row)
    cfg = {
        "campaign": {"name": f"chain {p.name} {inst.seed}", "seed": 1, "replicates": 3},
        "test": {"function": f"{Path(__file__).resolve()}:chain_function"},
        "responses": responses,
        "factors": {
            f: {"low": PAPER_RANGES[f][0], "high": PAPER_RANGES[f][1], "levels": PAPER_LEVELS[f]}
            for f in names
        },
        "stages": {"validation": {"enabled": False}},
        "execution": {"workers": 1, "retries": 0},
    }
    os.environ["DEMCAL_BENCH_INSTANCE"] = f"{p.name}:{inst.seed}"
    out = workdir / f"chain_{p.name}_{inst.seed}"
    try:
        summary = Campaign(
            campaign_config_from_dict(cfg, HERE), out, executor=InlineExecutor()
        ).run()  # type: ignore[arg-type]
    except Exception as exc:  # noqa: BLE001 — a chain that stops is a result
        return {"samples": None, "error": f"{type(exc).__name__}: {exc}"[:300]}
    n_tests = len({(t, b) for t, b, _ in CHAIN_TESTS[: p.r]})
    h.runs = int(np.ceil(int(summary["runs_total"]) / n_tests))
    cal = summary.get("calibrated") or {}
    lo_hi = [PAPER_RANGES[f] for f in names]
    u = np.array([(float(cal[f]) - lo) / (hi - lo) for f, (lo, hi) in zip(names, lo_hi)])
    iv = summary.get("intervals") or {}
    intervals = []
    for f, (lo, hi) in zip(names, lo_hi):
        a = iv.get(f)
        intervals.append([(a[0] - lo) / (hi - lo), (a[1] - lo) / (hi - lo)] if a else [None, None])
    ident = summary.get("identifiability") or {}
    free = [
        [d["combination"][f] for f in names]
        for d in ident.get("directions") or []
        if not d.get("pinned")
    ]
    if h.runs <= h.budget - h.n_confirm:
        try:
            h.confirm(u)
        except Accepted:
            pass
    else:
        h.runs = h.budget + 1  # over the cap: not reached
    return {
        "samples": None,
        "point": u,
        "intervals": intervals,
        "free": np.array(free, float).T if free else np.zeros((p.k, 0)),
    }


class _Done:
    def __init__(self, value: Any):
        self.value = value


class InlineExecutor:
    """The campaign's executor interface, running each task in this process at once."""

    workers = 1
    name = "inline"

    def submit(self, fn: Any, *args: Any) -> _Done:
        return _Done(fn(*args))

    def as_completed(self, futures: Any) -> Any:
        return iter(list(futures))

    def result_of(self, future: _Done) -> Any:
        return future.value

    def restart(self) -> None:
        return None

    def close(self, wait: bool = True) -> None:
        return None

    def describe(self) -> str:
        return "inline (1 worker)"


# ---------------------------------------------------------------------- exact posterior
def exact_posterior(inst: Instance, seed: int, discrepancy: float = 0.0) -> np.ndarray:
    """Posterior samples with the true model mean f (no surrogate) and the route's likelihood:
    with ``discrepancy`` > 0 the same discrepancy term as the route's (scale η |y_j|), the
    reference of ``bayesian_discrepancy`` (the same likelihood, issue 27)."""
    p = inst.problem
    r = p.r
    space = Space([Parameter(f"u{i + 1}", 0.0, 1.0) for i in range(p.k)])
    obs = [
        Observation(
            f"y{j + 1}",
            float(inst.measured[j]),
            float(inst.std_error[j]),
            discrepancy * abs(float(inst.measured[j])),
        )
        for j in range(r)
    ]

    def predict(U):
        return p.simulate(U)[:, :r], np.zeros((U.shape[0], r))

    return sample_posterior(
        predict, obs, space, seed=seed, settings=MCMCSettings(n_steps=800, burn=300, thin=2)
    ).unit


# ---------------------------------------------------------------------- scores
def principal_cos(A: np.ndarray, B: np.ndarray) -> float:
    """Cosine of the largest principal angle between the column spaces of A and B (k, d)."""
    qa, _ = np.linalg.qr(A)
    qb, _ = np.linalg.qr(B)
    s = np.linalg.svd(qa.T @ qb, compute_uv=False)
    return float(np.min(s)) if s.size else 1.0


def same_subspace(a: np.ndarray | None, b: np.ndarray | None) -> bool | None:
    """Free directions a and b (k, d): the same dimension and within 30° (largest angle)."""
    if b is None:
        return None
    if a is None:
        return False
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape[1] != b.shape[1]:
        return False
    return True if a.shape[1] == 0 else bool(principal_cos(a, b) >= np.cos(np.radians(30.0)))


def named(free: np.ndarray | None, inst: Instance) -> bool | None:
    p = inst.problem
    if p.identifiable:
        return None
    if free is None:
        return False
    free = np.asarray(free, float).reshape(p.k, -1)
    if free.shape[1] != p.null_dim:
        return False
    return bool(principal_cos(free, p.free_directions(inst.truth)) >= np.cos(np.radians(30.0)))


def score(
    inst: Instance,
    out: dict[str, Any],
    h: Harness | None,
    exact_w: float,
    exact_free: np.ndarray | None = None,
) -> dict:
    p, truth = inst.problem, inst.truth
    row: dict[str, Any] = {}
    if h is not None:
        ok = h.accepted_at is not None and h.runs <= h.budget
        row["runs_needed"] = h.runs if ok else None
        row["runs_spent"] = min(h.runs, h.budget)
    S = out.get("samples")
    if S is not None and len(S) > p.k:
        S = np.asarray(S, float)
        lo, hi = np.quantile(S, 0.025, axis=0), np.quantile(S, 0.975, axis=0)
        inside = (truth >= lo) & (truth <= hi)
        m = S.mean(axis=0)
        Ci = np.linalg.pinv(np.atleast_2d(np.cov(S, rowvar=False)))
        d_s = np.einsum("ij,jk,ik->i", S - m, Ci, S - m)
        d_t = float((truth - m) @ Ci @ (truth - m))
        row["covered_factors"] = inside.tolist()
        row["covered_joint"] = bool(d_t <= np.quantile(d_s, 0.95))
        row["width"] = float(np.mean(hi - lo))
        row["width_ratio"] = row["width"] / exact_w if exact_w > 0 else None
        if out.get("free") is not None:  # the method names its free directions itself
            free = np.asarray(out["free"], float).reshape(p.k, -1)
        else:
            names = [f"u{i}" for i in range(p.k)]
            free = np.array(identifiability(S, names, max_pinned=p.r)["free_directions"])
            free = free.reshape(p.k, -1)
        row["named_undetermined"] = named(free, inst)
        row["free"] = free.tolist()
        row["matches_exact_free"] = same_subspace(free, exact_free)
        if p.h:
            row["heldout_covered"] = heldout(inst, S)
    elif "intervals" in out:  # the chain: one-factor intervals, a point
        ins = []
        for i, (a, b) in enumerate(out["intervals"]):
            ins.append(bool(a is not None and a <= truth[i] <= b))
        row["covered_factors"] = ins
        row["covered_joint"] = bool(all(ins))
        ws = [b - a for a, b in out["intervals"] if a is not None]
        row["width"] = float(np.mean(ws)) if ws else None
        row["width_ratio"] = row["width"] / exact_w if (ws and exact_w > 0) else None
        row["named_undetermined"] = named(out.get("free"), inst)
        row["matches_exact_free"] = same_subspace(out.get("free"), exact_free)
        if p.h:
            row["heldout_covered"] = heldout(inst, np.asarray(out["point"])[None])
    else:
        row["covered_factors"] = None
        row["covered_joint"] = None
        row["named_undetermined"] = named(None, inst)
        if p.h:
            row["heldout_covered"] = None
    for key in ("rhat_max", "ess", "reason", "error"):
        if key in out:
            row[key] = out[key]
    return row


def heldout(inst: Instance, S: np.ndarray) -> bool:
    """Are all held-out lab means inside the 95 % predictive of the mean of the lab's trials
    (f_v at up to 200 posterior draws + N(0, se_v²))?"""
    p = inst.problem
    rng = np.random.default_rng(inst.seed + 17)
    D = S[rng.choice(S.shape[0], min(200, S.shape[0]), replace=False)]
    se_v = inst.std_error[p.r :]
    F = p.simulate(D)[:, p.r :]
    F = np.repeat(F, 10, axis=0) + se_v * rng.standard_normal((F.shape[0] * 10, p.h))
    lo, hi = np.quantile(F, 0.025, axis=0), np.quantile(F, 0.975, axis=0)
    y = inst.measured[p.r :]
    return bool(np.all((y >= lo) & (y <= hi)))


# ---------------------------------------------------------------------- bootstrap
def boot(values: list[Any], stat: str, n_boot: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Estimate and percentile bootstrap 95 % interval over seeds: ``median`` of runs (None =
    not reached counts as ∞; an infinite median or end is reported as null) or ``mean``."""
    rng = np.random.default_rng(seed)
    if stat == "median":
        a = np.array([np.inf if v is None else float(v) for v in values])
        f = np.median
    else:
        vals = [v for v in values if v is not None]
        if not vals:
            return {"value": None, "ci95": [None, None], "n": 0}
        a = np.array(vals, float)
        f = np.mean
    est = float(f(a))
    bs = np.array([f(a[rng.integers(0, a.size, a.size)]) for _ in range(n_boot)])
    lo, hi = np.quantile(bs, [0.025, 0.975], method="inverted_cdf")

    def fin(x):
        return float(x) if np.isfinite(x) else None

    return {"value": fin(est), "ci95": [fin(lo), fin(hi)], "n": int(a.size)}


def aggregate(rows: list[dict[str, Any]], p: Problem, with_runs: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if with_runs:
        r = boot([x["runs_needed"] for x in rows], "median")
        out["runs_median"], out["runs_ci95"] = r["value"], r["ci95"]
        rf = boot([float(x["runs_needed"] is not None) for x in rows], "mean")
        out["reached_fraction"], out["reached_ci95"] = rf["value"], rf["ci95"]
        out["runs_spent_median"] = float(np.median([x["runs_spent"] for x in rows]))
    per = [float(np.mean(x["covered_factors"])) for x in rows if x.get("covered_factors")]
    flat = [v for x in rows if x.get("covered_factors") for v in x["covered_factors"]]
    cf = boot(per, "mean")
    out["coverage_per_factor"] = float(np.mean(flat)) if flat else None
    out["coverage_per_factor_ci95"] = cf["ci95"]
    cj = boot([x.get("covered_joint") for x in rows], "mean")
    out["coverage_joint"], out["coverage_joint_ci95"] = cj["value"], cj["ci95"]
    if any(x.get("width_ratio") is not None for x in rows):
        vals = [x["width_ratio"] for x in rows if x.get("width_ratio") is not None]
        wr = boot(vals, "median")
        out["width_ratio_median"], out["width_ratio_ci95"] = wr["value"], wr["ci95"]
    else:
        out["width_ratio_median"], out["width_ratio_ci95"] = None, [None, None]
    out["posterior_available"] = float(
        np.mean([x.get("covered_factors") is not None for x in rows])
    )
    if not p.identifiable:
        nu = boot([float(bool(x.get("named_undetermined"))) for x in rows], "mean")
        out["named_undetermined"], out["named_undetermined_ci95"] = nu["value"], nu["ci95"]
    me = [x.get("matches_exact_free") for x in rows]
    if any(v is not None for v in me):
        mf = boot([float(bool(v)) for v in me], "mean")
        out["free_directions_as_exact"], out["free_directions_as_exact_ci95"] = (
            mf["value"],
            mf["ci95"],
        )
    if p.h:
        ho = boot([x.get("heldout_covered") for x in rows], "mean")
        out["heldout_coverage"], out["heldout_coverage_ci95"] = ho["value"], ho["ci95"]
    rh = [x["rhat_max"] for x in rows if x.get("rhat_max") is not None]
    if rh:
        out["rhat_max_median"] = float(np.median(rh))
        out["rhat_over_1.05_fraction"] = float(np.mean(np.array(rh) >= 1.05))
    errs = [x["error"] for x in rows if x.get("error")]
    if errs:
        out["errors"] = {"count": len(errs), "first": errs[0]}
    return out


# ---------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--problems", nargs="+", default=list(PROBLEMS))
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--batch", type=int, default=4, help="points per Bayesian batch")
    ap.add_argument("--budget", type=int, default=0, help="0: 60, or 100 for 6 factors")
    ap.add_argument("--stop-ratio", type=float, default=0.25, help="the route's stop_ratio")
    ap.add_argument("--confirm", type=int, default=4, help="packings of a confirmation (>= 3)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--rows", default="", help="write every seed's scores to this JSON file")
    ap.add_argument(
        "--merge",
        nargs="+",
        default=[],
        help="no runs: aggregate the --rows files of earlier invocations (seeds pooled)",
    )
    ap.add_argument("--exact-cache", default="", help="JSON file: exact posteriors' scores")
    ap.add_argument(
        "--discrepancy",
        type=float,
        default=0.0,
        help="the route's discrepancy term: prior scale as a fraction of |y_j| (0: off); its "
        "rows are named bayesian_discrepancy",
    )
    ap.add_argument(
        "--stop-at",
        default="posterior",
        choices=("posterior", "point"),
        help="the route's stop_at: rho from the posterior mean of the surrogate variance, or "
        "at the point a confirmation would run",
    )
    ap.add_argument(
        "--trend",
        default="none",
        choices=("none", "linear"),
        help="the route's GP mean trend (demcal.doe.bayes.surrogate)",
    )
    a = ap.parse_args(argv)
    if not (np.isfinite(a.discrepancy) and a.discrepancy >= 0.0):
        ap.error(f"--discrepancy: {a.discrepancy} is not a fraction >= 0 of the measured value")
    if a.merge:
        return merge(a.merge, a.json)
    if a.confirm < 3:
        ap.error("--confirm must be >= 3")
    logging.disable(logging.WARNING)
    warnings.simplefilter("ignore")
    work = Path(tempfile.mkdtemp(prefix="demcal-bench-"))
    t_all = time.perf_counter()
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    cache: dict[str, Any] = {}
    if a.exact_cache and Path(a.exact_cache).exists():
        cache = json.loads(Path(a.exact_cache).read_text())
    cases, exact_out, all_rows = [], {}, {}
    log = sys.stderr if a.json else sys.stdout
    for name in a.problems:
        p = PROBLEMS[name]
        budget = a.budget or (100 if p.k >= 6 else 60)
        t0 = time.perf_counter()
        ex_rows, widths, frees = exact_rows(p, seeds, cache, 0.0)
        # the reference of the route with its discrepancy term: the exact posterior with the
        # same term (the same likelihood), its widths and free directions
        ex_rows_d, widths_d, frees_d = [], dict(widths), dict(frees)
        if a.discrepancy > 0 and "bayesian" in a.methods:
            ex_rows_d, widths_d, frees_d = exact_rows(p, seeds, cache, a.discrepancy)
        if a.exact_cache:
            Path(a.exact_cache).write_text(json.dumps(cache, default=_jsonable))
        ex = aggregate(ex_rows, p, with_runs=False)
        exact_out[name] = {
            "coverage_per_factor": ex["coverage_per_factor"],
            "coverage_per_factor_ci95": ex["coverage_per_factor_ci95"],
            "coverage_joint": ex["coverage_joint"],
            "coverage_joint_ci95": ex["coverage_joint_ci95"],
            "width_mean": float(np.mean(list(widths.values()))),
            **({"named_undetermined": ex["named_undetermined"]} if not p.identifiable else {}),
            **({"heldout_coverage": ex["heldout_coverage"]} if p.h else {}),
        }
        if ex_rows_d:
            exact_out[name]["with_discrepancy"] = exact_entry(ex_rows_d, p)
        methods: dict[str, Any] = {}
        rows_p: dict[str, list] = {"exact": ex_rows}
        if ex_rows_d:
            rows_p["exact_discrepancy"] = ex_rows_d
        for m in a.methods:
            rows = []
            tm = time.perf_counter()
            for s in seeds:
                inst = Instance(p, s)
                h = Harness(inst, budget, a.confirm)
                if m == "bayesian":
                    out = method_bayesian(
                        h,
                        a.batch,
                        seed=s,
                        stop_ratio=a.stop_ratio,
                        discrepancy=a.discrepancy,
                        stop_at=a.stop_at,
                        trend=a.trend,
                    )
                elif m == "chain":
                    out = method_chain(h, work)
                elif m == "least_squares":
                    out = method_least_squares(h, seed=s)
                else:
                    out = method_sobol_best(h, seed=s)
                if m == "bayesian" and a.discrepancy > 0:  # against the same likelihood
                    rows.append({"seed": s, **score(inst, out, h, widths_d[s], frees_d[s])})
                else:
                    rows.append({"seed": s, **score(inst, out, h, widths[s], frees[s])})
            if m == "bayesian" and a.discrepancy > 0:
                m = "bayesian_discrepancy"
            elif m == "bayesian" and a.trend != "none":
                m = f"bayesian_{a.trend}_trend"  # an option's row, not the default route
            methods[m] = aggregate(rows, p, with_runs=True)
            methods[m]["wall_s"] = round(time.perf_counter() - tm, 1)
            rows_p[m] = rows
            print(
                f"{name} {m}: runs {methods[m]['runs_median']} {methods[m]['runs_ci95']}, "
                f"reached {methods[m]['reached_fraction']:.2f}, coverage per factor "
                f"{methods[m]['coverage_per_factor']}, joint {methods[m]['coverage_joint']}, "
                f"width ratio {methods[m]['width_ratio_median']}"
                + (f", named {methods[m]['named_undetermined']:.2f}" if not p.identifiable else "")
                + (f", held-out {methods[m]['heldout_coverage']}" if p.h else "")
                + f" ({methods[m]['wall_s']} s)",
                file=log,
                flush=True,
            )
        cases.append(
            {
                "name": name,
                "factors": p.k,
                "responses": p.r,
                "heldout": p.h,
                "identifiable": p.identifiable,
                "discrepancy": p.discrepancy,
                "undetermined_dim": p.null_dim,
                "run_scatter_over_se": p.ratio,
                "cv": list(p.cv0),
                "budget": budget,
                "doc": p.doc,
                "methods": methods,
                "wall_s": round(time.perf_counter() - t0, 1),
            }
        )
        all_rows[name] = rows_p
        print(f"{name}: exact posterior {exact_out[name]}", file=log, flush=True)
    out = {
        "seeds": len(seeds),
        "cases": cases,
        "exact_posterior": exact_out,
        "settings": {
            "confirm_packings": a.confirm,
            "bayes_batch": a.batch,
            "bayes_stop_ratio": a.stop_ratio,
            "bayes_stop_at": a.stop_at,
            "bayes_discrepancy": a.discrepancy,
            "bayes_trend": a.trend,
            "bootstrap_resamples": 2000,
            "packing_correlation": 0.6,
        },
        "wall_s": round(time.perf_counter() - t_all, 1),
    }
    if a.rows:
        all_rows["_meta"] = {
            "settings": out["settings"],
            "budgets": {c["name"]: c["budget"] for c in cases},
        }
        Path(a.rows).write_text(json.dumps(all_rows, default=_jsonable))
    if a.json:
        print(json.dumps(out, default=_jsonable))
    return 0


def exact_rows(
    p: Problem, seeds: list[int], cache: dict[str, Any], discrepancy: float
) -> tuple[list[dict[str, Any]], dict[int, float], dict[int, np.ndarray]]:
    """The exact posterior's scored rows per seed (from ``cache`` or sampled and cached; with
    ``discrepancy`` > 0 the likelihood with the route's discrepancy term), its widths and free
    directions by seed."""
    rows, widths, frees = [], {}, {}
    for s in seeds:
        inst = Instance(p, s)
        key = f"{p.name}:{s}" + (f":discrepancy{discrepancy:g}" if discrepancy > 0 else "")
        if key not in cache:
            S = exact_posterior(inst, seed=s, discrepancy=discrepancy)
            w = float(np.mean(np.quantile(S, 0.975, axis=0) - np.quantile(S, 0.025, axis=0)))
            cache[key] = {"seed": s, "width_exact": w, **score(inst, {"samples": S}, None, w)}
        row = cache[key]
        widths[s] = row["width_exact"]
        frees[s] = np.array(row["free"], float).reshape(p.k, -1)
        rows.append(row)
    return rows, widths, frees


def case_entry(p: Problem, budget: int) -> dict[str, Any]:
    return {
        "name": p.name,
        "factors": p.k,
        "responses": p.r,
        "heldout": p.h,
        "identifiable": p.identifiable,
        "discrepancy": p.discrepancy,
        "undetermined_dim": p.null_dim,
        "run_scatter_over_se": p.ratio,
        "cv": list(p.cv0),
        "budget": budget,
        "doc": p.doc,
    }


def exact_entry(rows: list[dict[str, Any]], p: Problem) -> dict[str, Any]:
    ex = aggregate(rows, p, with_runs=False)
    return {
        "seeds": len(rows),
        "coverage_per_factor": ex["coverage_per_factor"],
        "coverage_per_factor_ci95": ex["coverage_per_factor_ci95"],
        "coverage_joint": ex["coverage_joint"],
        "coverage_joint_ci95": ex["coverage_joint_ci95"],
        "width_mean": float(np.mean([x["width_exact"] for x in rows])),
        **({"named_undetermined": ex["named_undetermined"]} if not p.identifiable else {}),
        **({"heldout_coverage": ex["heldout_coverage"]} if p.h else {}),
    }


def merge(files: list[str], as_json: bool) -> int:
    """Pool the rows of several ``--rows`` files (a seed's row once per method) and print the
    aggregate as ``--json`` does, with the seeds of each method."""
    pooled: dict[str, dict[str, dict[int, dict]]] = {}
    meta: dict[str, Any] = {}
    settings_by_file: dict[str, Any] = {}
    for f in files:
        d = json.loads(Path(f).read_text())
        meta.update(d.get("_meta", {}))
        settings_by_file[Path(f).name] = d.get("_meta", {}).get("settings", {})
        for name, by_m in d.items():
            if name == "_meta":
                continue
            for m, rows in by_m.items():
                for x in rows:
                    pooled.setdefault(name, {}).setdefault(m, {})[int(x["seed"])] = x
    cases, exact = [], {}
    for name, by_m in pooled.items():
        p = PROBLEMS[name]
        entry = case_entry(p, meta.get("budgets", {}).get(name, 100 if p.k >= 6 else 60))
        entry["methods"] = {}
        for m, rows in by_m.items():
            rs = [rows[s] for s in sorted(rows)]
            if m == "exact":
                exact.setdefault(name, {}).update(exact_entry(rs, p))
            elif m == "exact_discrepancy":
                exact.setdefault(name, {})["with_discrepancy"] = exact_entry(rs, p)
            else:
                entry["methods"][m] = {"seeds": len(rs), **aggregate(rs, p, with_runs=True)}
        cases.append(entry)
    out = {
        "seeds": min((v["seeds"] for c in cases for v in c["methods"].values()), default=0),
        "seeds_per_method": {
            c["name"]: {m: v["seeds"] for m, v in c["methods"].items()} for c in cases
        },
        "cases": cases,
        "exact_posterior": exact,
        "settings": meta.get("settings", {}),
        "settings_by_file": settings_by_file,
    }
    print(
        json.dumps(out, default=_jsonable)
        if as_json
        else json.dumps(out, indent=1, default=_jsonable)
    )
    return 0


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return str(v)


if __name__ == "__main__":
    raise SystemExit(main())
