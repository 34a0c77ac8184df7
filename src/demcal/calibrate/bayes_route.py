"""The Bayesian calibration route of a campaign (``[strategy] method = "bayesian"`` or
``"both"``), on the campaign's own machinery: points go through :meth:`Campaign.evaluate`
(store, input hashes, executors, retries), decisions into the store's ``stages`` table.

Order of work (:func:`run_bayesian`)::

    space     the campaign's factors and ranges; log-uniform prior for strategy.log_factors
    measured  strategy.responses (test, index, measured ± std_error), or the calibration
              test's index with test.target_N ± test.target_std_error_N
    loop      demcal.doe.bayes.BayesianCalibration: ask -> points; each point runs every test
              the measured indices need (one run per test, same packing seed) -> tell
              (stage "bayesian"; labels init<i>, centre<r>, b<iteration>.<i>, confirm<it>.<r>)
    decide    posterior (MCMC on the final surrogate), per factor mean / q025 / q975,
              flat marginals named; the surrogate's predictive of each measured index
              -> stage decision "bayesian"
    predict   every validation test at `posterior_draws` posterior draws, each its own packing
              seed, and (validation.replicates >= 2) at the point estimate on that many
              packings, in parallel (stage "predictive"): the 95 % interval of the *lab's mean*
              (:func:`lab_mean_interval`: the posterior spread of the model's mean, the lab's
              standard error, the draws' own sampling error; the packing scatter taken out
              with the replicates) beside the measured value, and the prediction interval of
              one new bulb, mean ± t_{0.975, n−1} · sd · √(1 + 1/n)

Seeds: the i-th run of the route (counting from 0 over every point asked) has packing seed
``campaign.seed + i``, predictive draw d ``campaign.seed + 100000 + d``, the point estimate's
replicate q ``campaign.seed + 100500 + q``: every run its own packing,
so the GP's noise term is the packing scatter and the posterior is about the mean over packings
(common random numbers, as the chain uses, would tie the calibration to one packing). The loop
is a deterministic function of the stored responses, so a rerun on the same folder replays it and
simulates only what is missing.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import stats

from demcal.calibrate.config import CampaignConfig, validation_tests
from demcal.doe.bayes import (
    BayesianCalibration,
    BayesSettings,
    MCMCSettings,
    Observation,
    Parameter,
    Space,
)
from demcal.results.factors import factor_order

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.store import Store

STAGE = "bayesian"
PREDICTIVE = "predictive"
CHAIN_STAGES = (
    "reach",
    "single_factor",
    "screening",
    "steepest_ascent",
    "box_behnken",
    "optimization",
    "validation",
)
#: posterior samples kept in the stage decision (for the report's marginals and pair plots)
KEEP_SAMPLES = 2000


#: packing-seed offset of the j-th test of a point with ``[[responses]]`` (j = 0: none): each
#: test of a point gets its own packing, so the responses' run-to-run scatter is independent
#: and the independent surrogates and the diagonal likelihood are right (docs/bayes.md)
TEST_SEED_STRIDE = 1_000_000


def responses(cfg: CampaignConfig) -> list[dict[str, Any]]:
    """The measured indices of the likelihood: ``{test, index, measured, std_error}`` (and
    ``name`` with ``[[responses]]``)."""
    st = cfg.strategy
    if cfg.responses:
        return [
            {
                "name": r.name,
                "test": r.test_name,
                "index": r.index,
                "measured": float(r.measured),
                "std_error": r.standard_error,
                "discrepancy_scale": abs(float(r.measured)) * r.discrepancy_percent / 100.0,
            }
            for r in cfg.responses
        ]
    if st.responses:
        return [r.model_dump() for r in st.responses]
    return [
        {
            "test": f"shear_{cfg.test.blade}",
            "index": cfg.test.index,
            "measured": float(cfg.test.target_N),
            "std_error": float(cfg.test.target_std_error_N),  # type: ignore[arg-type]
        }
    ]


def space_of(cfg: CampaignConfig) -> Space:
    """The campaign's factors (paper order) as a :class:`~demcal.doe.bayes.Space`."""
    return Space(
        [
            Parameter(f, cfg.factors[f].low, cfg.factors[f].high, f in cfg.strategy.log_factors)
            for f in cfg.factor_names
        ]
    )


def settings_of(cfg: CampaignConfig, workers: int) -> BayesSettings:
    st = cfg.strategy
    return BayesSettings(
        n_initial=st.initial,
        design=st.design,
        replicates=cfg.campaign.replicates,
        batch=st.batch or max(1, workers),
        max_runs=st.max_runs,
        stop_ratio=st.stop_ratio,
        confirm_replicates=cfg.campaign.replicates if "optimum" in cfg.campaign.replicate_at else 1,
        seed=cfg.campaign.seed,
        mcmc=MCMCSettings(n_walkers=st.walkers, n_steps=st.steps, burn=st.steps // 3),
    )


#: packing-seed offset of the point estimate's replicates in the predictive stage (draws use
#: 100000 + d, d < posterior_draws <= 100)
POINT_SEED_OFFSET = 100_500


def point_replicates(cfg: CampaignConfig) -> int:
    """Runs of each validation test at the point estimate (validation.replicates when >= 2:
    they measure the packing scatter that :func:`lab_mean_interval` takes out; else none)."""
    n = cfg.validation.replicates
    return n if n >= 2 else 0


def plan(cfg: CampaignConfig) -> dict[str, int]:
    """Runs of the route at most: the budget times the tests per point; the predictive."""
    tests = {r["test"] for r in responses(cfg)}
    out = {STAGE: cfg.strategy.max_runs * len(tests)}
    if cfg.stages.validation.enabled:
        out[PREDICTIVE] = (cfg.strategy.posterior_draws + point_replicates(cfg)) * len(
            validation_tests(cfg)
        )
    return out


def run_bayesian(camp: Campaign) -> dict[str, Any]:
    """The route of the module doc; returns the ``bayesian`` stage decision."""
    from demcal.calibrate.campaign import CampaignError, Point

    cfg = camp.cfg
    resp = responses(cfg)
    tests = list(dict.fromkeys(r["test"] for r in resp))
    space = space_of(cfg)
    obs = [
        Observation(
            f"{r['test']}.{r['index']}",
            r["measured"],
            r["std_error"],
            float(r.get("discrepancy_scale") or 0.0),
        )
        for r in resp
    ]
    cal = BayesianCalibration(space, obs, settings_of(cfg, camp.executor.workers))
    seed0 = cfg.campaign.seed
    n = 0
    while True:
        req = cal.ask()
        if req.kind == "done":
            break
        pts: list[Point] = []
        # [[responses]]: every test of a point its own packing (independent scatter);
        # [[strategy.responses]] (the older form) keeps one packing per point, as stored
        stride = TEST_SEED_STRIDE if cfg.responses else 0
        for i, x in enumerate(req.actual):
            vals = camp._point(dict(zip(space.names, (float(v) for v in x))))
            pts += [
                Point(req.labels[i], vals, t, 0, seed0 + n + i + stride * k)
                for k, t in enumerate(tests)
            ]
        res = camp.evaluate(STAGE, pts)
        Y = np.full((len(req), len(resp)), np.nan)
        for i in range(len(req)):
            for j, r in enumerate(resp):
                ind = res[i * len(tests) + tests.index(r["test"])]
                v = (ind or {}).get(r["index"])
                if v is not None and math.isfinite(float(v)):
                    Y[i, j] = float(v)
        n += len(req)
        if req.kind == "initial" and np.sum(np.all(np.isfinite(Y), axis=1)) < 3:
            raise CampaignError(
                f"bayesian: {int(np.sum(np.all(np.isfinite(Y), axis=1)))} of {len(req)} runs of "
                "the initial design succeeded, too few to fit the surrogate; the failed runs "
                "and their errors are in the store: see `demcal status DIR`"
            )
        cal.tell(req, Y)
    result = cal.result()
    post = result.posterior
    keep = post.draws(KEEP_SAMPLES, seed=seed0 + 7)
    d: dict[str, Any] = {
        "method": "bayesian",
        "factors": space.names,
        "log_factors": [f for f in space.names if f in cfg.strategy.log_factors],
        "responses": resp,
        "runs": result.runs,
        "runs_simulated": result.runs * len(tests),
        "reason": result.reason,
        "why": result.why,
        "posterior": result.summary,
        "point_estimate": result.point_estimate,
        "calibrated": camp._point(result.point_estimate),
        "fitted_predictive": result.predictive,
        "confirmation": result.confirmation,
        "hyperparameters": result.hyperparameters,
        "mcmc": post.info,
        "history": result.history,
        "samples": space.from_unit(keep).tolist(),
        "seeds": f"run i of the route: {seed0} + i; predictive draw d: {seed0} + 100000 + d"
        + (
            f"; test k of a point (k = 0, 1, ...: {', '.join(tests)}) adds "
            f"{TEST_SEED_STRIDE} k: each test its own packing, independent scatter"
            if cfg.responses and len(tests) > 1
            else ""
        ),
        "packings": (
            "independent: each test of a point on its own packing"
            if cfg.responses and len(tests) > 1
            else "one packing per point (the tests' scatter may be correlated)"
            if len(tests) > 1
            else "one test per point"
        ),
        "identifiability": result.identifiability,
    }
    camp._decide(STAGE, "done", d)
    if cfg.stages.validation.enabled:
        _predictive(camp, result, space, d)
    else:
        camp._decide(PREDICTIVE, "skipped", {"why": "validation is disabled in the config"})
    return d


def _predictive(camp: Campaign, result: Any, space: Space, d: dict[str, Any]) -> None:
    from demcal.calibrate.campaign import Point

    cfg = camp.cfg
    st = cfg.strategy
    seed0 = cfg.campaign.seed
    draws = space.from_unit(result.posterior.draws(st.posterior_draws, seed=seed0 + 11))
    n_rep = point_replicates(cfg)
    point = camp._point(result.point_estimate)
    tests = validation_tests(cfg)
    pts = []
    for t in tests:
        for i, x in enumerate(draws):
            vals = camp._point(dict(zip(space.names, (float(v) for v in x))))
            pts.append(Point(f"draw{i + 1}", vals, t, 0, seed0 + 100000 + i))
        for q in range(n_rep):
            pts.append(Point(f"point{q + 1}", point, t, 0, seed0 + POINT_SEED_OFFSET + q))
    res = camp.evaluate(PREDICTIVE, pts)
    meas = cfg.validation.measured
    table: dict[str, Any] = {}
    nd = len(draws)
    per = nd + n_rep
    fitted = {r["test"] for r in d["responses"]}
    for k, t in enumerate(tests):
        block = res[k * per : (k + 1) * per]
        ys = [camp._response(r, t) for r in block[:nd]]
        zs = [camp._response(r, t) for r in block[nd:]]
        key = "compression_rupture_N" if t == "compression" else f"{t}_N"
        m = getattr(meas, key, None)
        index = camp.resolver.index(t)
        se_lab = next(
            (
                float(r["std_error"])
                for r in d["responses"]
                if r["test"] == t and r["index"] == index and r.get("std_error")
            ),
            None,
        )
        one = predictive_interval([v for v in ys if v is not None])
        lab = lab_mean_interval(
            [v for v in ys if v is not None], [v for v in zs if v is not None], se_lab
        )
        table[t] = {
            **lab,
            "values": ys,
            "point_values": zs,
            "one_bulb": {k2: one[k2] for k2 in ("mean", "sd", "q025", "q975")},
        }
        table[t]["measured"] = m
        table[t]["index"] = index
        table[t]["fitted"] = t in fitted
        mean = table[t]["mean"]
        table[t]["rel_error"] = abs(mean - m) / m if (m and mean is not None) else None
        table[t]["measured_inside"] = (
            bool(table[t]["q025"] <= m <= table[t]["q975"])
            if (m is not None and table[t]["q025"] is not None)
            else None
        )
    camp._decide(
        PREDICTIVE,
        "done",
        {
            "draws": space.as_dicts(draws),
            "point": result.point_estimate,
            "point_replicates": n_rep,
            "tests": table,
            "why": (
                f"{nd} simulations per test at posterior draws"
                + (f" and {n_rep} at the point estimate" if n_rep else "")
                + "; 95 % interval of the lab's mean: ȳ ± t(0.975, n−1)·√(V_f + se_lab² + s²/n), "
                "V_f = max(0, s² − τ²) the posterior spread of the model's mean (τ² the point "
                "estimate's packing scatter; without replicates V_f = s², which keeps the "
                "scatter in), se_lab the measured response's standard error where it is in "
                "the likelihood (else 0: the interval of the model's mean); one_bulb: "
                "ȳ ± t(0.975, n−1)·s·√(1 + 1/n), one new simulated bulb"
            ),
        },
    )


def lab_mean_interval(
    ys: list[float], zs: list[float], se_lab: float | None, level: float = 0.95
) -> dict[str, Any]:
    """Interval for the mean of the lab's trials of a validation test (force, N).

    ``ys``: one simulation at each of n posterior draws θ_d (each its own packing), so
    y_d = f(θ_d) + ε_d with Var y = V_f + τ², V_f the posterior variance of the model's mean
    f(θ) over packings and τ² the packing scatter; ``zs``: simulations at one point (the point
    estimate) on m packings, whose variance estimates τ² (m >= 2). The lab's mean is
    f(θ*) + e, Var e = se_lab², so with ȳ, s² the draws' mean and variance

        ȳ ± t_{1−α/2, ν} √(V̂_f + se_lab² + s²/n),   V̂_f = max(0, s² − τ̂²)

    (s²/n: ȳ's own error; t with the n − 1 degrees of freedom of s²). Its coverage of the lab's
    mean, measured by simulation (tests/calibrate/test_bayes_route.py, docs/bayes.md): 0.92–0.97
    for n = 4–20 draws, m = 3–5 replicates, τ²/V_f from 0.16 to 25 (Welch–Satterthwaite
    degrees of freedom for the τ̂² subtracted were tried: wider and no better, 0.92–0.96).
    Without ``zs`` τ̂² = 0 (V̂_f = s²: the packing scatter stays in, a wider interval); without
    ``se_lab`` (a test not in the likelihood, no lab scatter known) e = 0: the interval of
    the model's mean, named so in ``lab_std_error`` = None."""
    a = np.asarray(ys, float)
    z = np.asarray(zs, float)
    out: dict[str, Any] = {
        "n": int(a.size),
        "n_point": int(z.size),
        "mean": float(a.mean()) if a.size else None,
        "sd": None,
        "q025": None,
        "q975": None,
        "packing_sd": float(z.std(ddof=1)) if z.size >= 2 else None,
        "model_mean_sd": None,
        "lab_std_error": se_lab,
    }
    if a.size < 2:
        return out
    s2 = float(a.var(ddof=1))
    tau2 = float(z.var(ddof=1)) if z.size >= 2 else 0.0
    vf = max(0.0, s2 - tau2)
    v = vf + (se_lab or 0.0) ** 2 + s2 / a.size
    h = float(stats.t.ppf(0.5 + level / 2.0, a.size - 1)) * math.sqrt(v)
    out.update(sd=math.sqrt(v), model_mean_sd=math.sqrt(vf), q025=out["mean"] - h)
    out["q975"] = out["mean"] + h
    return out


def _cv(ys: list[Any]) -> float | None:
    """Coefficient of variation (%) of replicate responses (None for fewer than two)."""
    a = np.asarray([float(v) for v in ys if v is not None and math.isfinite(float(v))], float)
    if a.size < 2 or a.mean() == 0.0:
        return None
    return float(100.0 * a.std(ddof=1) / a.mean())


def predictive_interval(ys: list[float]) -> dict[str, Any]:
    """Mean and 95 % prediction interval of a new draw from n simulated values:
    ȳ ± t_{0.975, n−1} s √(1 + 1/n) (normal model; None for n < 2)."""
    a = np.asarray(ys, float)
    if a.size == 0:
        return {"n": 0, "mean": None, "sd": None, "q025": None, "q975": None}
    mean = float(a.mean())
    if a.size < 2:
        return {"n": 1, "mean": mean, "sd": None, "q025": None, "q975": None}
    sd = float(a.std(ddof=1))
    h = float(stats.t.ppf(0.975, a.size - 1)) * sd * math.sqrt(1.0 + 1.0 / a.size)
    return {"n": int(a.size), "mean": mean, "sd": sd, "q025": mean - h, "q975": mean + h}


def _distinct_runs(store: Store, names: tuple[str, ...]) -> int:
    return len({s.run.id for s in store.slots() if s.stage in names})


def bayes_summary(
    store: Store, cfg: CampaignConfig, summary: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The keys ``summary.json`` gains from the route: ``method``, ``posterior`` (factor ->
    mean, q025, q975, sd, constrained), ``predictive`` (validation test -> mean, q025, q975,
    measured), ``bayesian`` (runs, stop reason, point estimate, confirmation), ``mcmc`` (split
    R-hat per factor and its maximum, effective samples, converged, acceptance), ``runs_by_method``;
    for ``method = "bayesian"`` also ``calibrated``, ``intervals`` (the 95 % credible
    intervals), ``simulated_N``, ``relative_error``,
    ``validation``, ``target_reached`` from the route (its confirmation within the noise), and
    ``summary``'s ``warnings`` less "target_unchecked" when the route's confirmation ran."""
    method = cfg.strategy.method
    out: dict[str, Any] = {"method": method}
    if method == "chain":
        return out
    stg = store.stages()
    d = (stg.get(STAGE) or (None, None))[1] or {}
    p = (stg.get(PREDICTIVE) or (None, None))[1] or {}
    keys = ("mean", "q025", "q975", "sd", "constrained")
    out["posterior"] = {
        f: {k: v[k] for k in keys}
        for f, v in (
            (f, (d.get("posterior") or {})[f]) for f in factor_order(d.get("posterior") or {})
        )
    }
    out["predictive"] = {
        t: {
            k: row.get(k)
            for k in (
                "mean",
                "q025",
                "q975",
                "measured",
                "n",
                "n_point",
                "rel_error",
                "lab_std_error",
                "packing_sd",
                "model_mean_sd",
                "one_bulb",
            )
        }
        for t, row in (p.get("tests") or {}).items()
    }
    conf = d.get("confirmation") or {}
    out["bayesian"] = {
        "runs": d.get("runs"),
        "runs_simulated": d.get("runs_simulated"),
        "reason": d.get("reason"),
        "why": d.get("why"),
        "point_estimate": d.get("point_estimate"),
        "confirmation": conf or None,
        "fitted_predictive": d.get("fitted_predictive"),
        "unconstrained": [f for f, v in (d.get("posterior") or {}).items() if not v["constrained"]],
    }
    mc = d.get("mcmc") or {}
    if mc:  # the final posterior's convergence: split R-hat per factor over the ensembles, ESS
        rh = mc.get("rhat")
        out["mcmc"] = {
            "rhat": dict(zip(d.get("factors") or [], rh)) if rh is not None else None,
            "rhat_max": mc.get("rhat_max"),
            "effective_samples": mc.get("effective_samples"),
            "converged": mc.get("converged"),
            "acceptance": mc.get("acceptance"),
            "autocorr_time_max": mc.get("autocorr_time_max"),
            "walkers": mc.get("walkers"),
            "ensembles": mc.get("ensembles"),
            "samples": mc.get("samples"),
        }
    ident = d.get("identifiability")
    if ident:
        out["bayesian"]["identifiability"] = ident
        out["bayesian"]["undetermined"] = [
            f for f, v in ident["factors"].items() if v["status"] == "undetermined"
        ]
    if cfg.responses and d:
        means = (conf or {}).get("mean") or []
        tols = (conf or {}).get("tolerance") or []
        conf_rows = (conf or {}).get("responses") or []
        n_conf = len(conf_rows)
        centre_slots = [x for x in store.slots(STAGE) if x.label.startswith("centre")]
        rows = []
        for j, r in enumerate(d.get("responses") or []):
            m = means[j] if j < len(means) else None
            centre = [
                (x.run.indices or {}).get(r["index"])
                for x in centre_slots
                if x.test == r["test"] and x.run.status == "done"
            ]
            conf_j = [row[j] for row in conf_rows if j < len(row)]
            rows.append(
                {
                    "name": r.get("name"),
                    "unit": cfg.responses[j].unit if j < len(cfg.responses) else "",
                    "test": r["test"],
                    "index": r["index"],
                    "measured": r["measured"],
                    "std_error": r["std_error"],
                    "simulated": m,
                    "n": n_conf,
                    "relative_error": None if m is None else abs(m - r["measured"]) / r["measured"],
                    "band": tols[j] if j < len(tols) else None,
                    "within_band": None
                    if m is None or j >= len(tols)
                    else bool(abs(m - r["measured"]) <= tols[j]),
                    "cv_centre_percent": _cv(centre),
                    "cv_confirmation_percent": _cv(conf_j),
                }
            )
        out["bayesian"]["responses"] = rows
        if method == "bayesian":
            out["responses"] = rows
    out["runs_by_method"] = {
        "chain": _distinct_runs(store, CHAIN_STAGES),
        "bayesian": _distinct_runs(store, (STAGE, PREDICTIVE)),
    }
    if method == "bayesian":
        calib = f"shear_{cfg.test.blade}"
        j = next((i for i, r in enumerate(d.get("responses") or []) if r["test"] == calib), None)
        mean = (conf.get("mean") or [None] * (j + 1))[j] if (conf and j is not None) else None
        target = float(cfg.test.target_N)
        out["calibrated"] = d.get("calibrated")
        out["intervals"] = {f: [v["q025"], v["q975"]] for f, v in out["posterior"].items()}
        out["simulated_N"] = mean
        out["relative_error"] = abs(mean - target) / target if mean is not None else None
        out["target_reached"] = bool(conf.get("within_noise")) if conf else False
        if conf and summary is not None:
            out["warnings"] = [
                w for w in summary.get("warnings") or [] if w.get("code") != "target_unchecked"
            ]
        if conf and j is not None:
            out["target_tolerance_N"] = conf["tolerance"][j]
        out["validation"] = {
            t: {
                "simulated": r.get("mean"),
                "measured": r.get("measured"),
                "rel_error": r.get("rel_error"),
            }
            for t, r in (p.get("tests") or {}).items()
        }
    return out
