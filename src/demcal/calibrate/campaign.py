"""A calibration campaign: the paper's stages run from one config, every run stored.

Order of work in :meth:`Campaign.run`::

    open the store (recover runs left 'running' by a killed process)
    check the config and every experiment file (nothing simulated yet)
    for stage in single_factor, screening, steepest_ascent, box_behnken, optimization,
                 validation (skipped ones take their result from the config):
        plan the stage's points                      -> slots in the store
        runs whose input hash is already 'done'      -> reused, not run
        the others                                   -> executor (window = workers);
                                                        each result committed as it arrives;
                                                        a failure is tried again `retries` times
        decide (stages.py rules, doe fits)           -> stage decision JSON in the store
    write DIR/summary.json

Every stage is a deterministic function of the responses it gets, so a rerun on the same folder
replays the stages from the stored runs and only simulates what is missing: an interrupted
campaign continues where it stopped, and a changed config reuses every run whose resolved
inputs are unchanged.

Seeds: every run uses the campaign seed (common random numbers: all design points see the same
packing, so differences between them are the factors' effects), except replicates, which use
seed, seed + 1, ... (their scatter is the simulation's own noise).
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from demcal import __version__
from demcal.calibrate import diagnostics
from demcal.calibrate import stages as rules
from demcal.calibrate.config import CampaignConfig, validation_tests
from demcal.calibrate.evaluate import execute
from demcal.calibrate.executors import Executor, WorkerLost, make_executor
from demcal.calibrate.ranges import strength_range_warnings
from demcal.calibrate.resolve import Resolver
from demcal.calibrate.store import Store
from demcal.errors import DemcalError
from demcal.results.decisions import _g, decision_line  # noqa: F401  (re-exported)
from demcal.results.factors import factor_order

log = logging.getLogger(__name__)

SUMMARY = "summary.json"


#: validation.fresh_packings: the validation's seeds start this far above the campaign seed, away
#: from every replicate seed a campaign uses (seed ... seed + replicates - 1)
VALIDATION_SEED_OFFSET = 1000


class CampaignError(DemcalError, RuntimeError):
    """A stage cannot go on (e.g. too many of its runs failed to fit its model)."""


def _fit_or_explain(stage: str, rows: pd.DataFrame, names: list[str], **kw: Any) -> Any:
    """``demcal.doe.models.fit`` of the response ``F``; when it cannot be fitted because runs
    failed, say so in terms of the campaign."""
    from demcal.doe.models import fit as doe_fit

    n_ok = int(rows["F"].notna().sum())
    try:
        return doe_fit(rows, names, "F", **kw)
    except DemcalError as exc:
        raise CampaignError(
            f"{stage}: {n_ok} of {len(rows)} runs succeeded, too few to fit the "
            f"{kw.get('model', '')} model ({exc}); the failed runs and their errors are in the "
            "store: see `demcal status DIR`"
        ) from None


@dataclass(frozen=True)
class Point:
    """A point a stage asks for: factor values (all campaign factors), test, replicate, seed."""

    label: str
    values: dict[str, float]
    test: str
    replicate: int = 0
    seed: int = 0


class Progress(Protocol):
    """What the campaign reports while it runs (the CLI draws it with rich)."""

    def stage_started(self, name: str, n_runs: int, n_todo: int) -> None: ...

    def run_finished(self, stage: str, label: str, ok: bool, wall_time_s: float) -> None: ...

    def stage_finished(self, name: str, decision: dict[str, Any]) -> None: ...

    def message(self, text: str) -> None: ...


class _NoProgress:
    def stage_started(self, name: str, n_runs: int, n_todo: int) -> None:
        log.info("stage %s: %d runs (%d to run)", name, n_runs, n_todo)

    def run_finished(self, stage: str, label: str, ok: bool, wall_time_s: float) -> None:
        log.debug("%s %s: %s in %.2f s", stage, label, "done" if ok else "failed", wall_time_s)

    def stage_finished(self, name: str, decision: dict[str, Any]) -> None:
        log.info("stage %s finished", name)

    def message(self, text: str) -> None:
        log.info("%s", text)


def _fmt(v: float) -> str:
    return f"{v:.4g}"


class Campaign:
    """Runs a :class:`~demcal.calibrate.config.CampaignConfig` into an output folder.

    Parameters
    ----------
    cfg:
        The validated campaign.
    out_dir:
        The campaign folder (store, curves, summary, report).
    executor:
        Where runs execute; default :func:`~demcal.calibrate.executors.make_executor` from
        ``workers``/``scheduler`` or the config's ``[execution]``.
    workers, scheduler:
        Override ``execution.workers`` / ``execution.scheduler``.
    progress:
        Receives progress events (see :class:`Progress`).
    retry_failed:
        Give runs that failed in an earlier session another try.
    source_text:
        The campaign file's text, kept in the folder for the record.
    """

    def __init__(
        self,
        cfg: CampaignConfig,
        out_dir: str | Path,
        *,
        executor: Executor | None = None,
        workers: int | None = None,
        scheduler: str | None = None,
        progress: Progress | None = None,
        retry_failed: bool = False,
        source_text: str | None = None,
    ):
        self.cfg = cfg
        self.dir = Path(out_dir)
        self._executor = executor
        self._own_executor = executor is None
        self.workers = cfg.execution.workers if workers is None else workers
        self.scheduler = scheduler if scheduler is not None else cfg.execution.scheduler
        self.progress: Progress = progress or _NoProgress()
        self.retry_failed = retry_failed
        self.source_text = source_text
        self.resolver = Resolver(cfg)
        self.target = float(cfg.test.target_N)
        #: the calibration test: the primary (first) response's with [[responses]]
        self.calib_test = cfg.responses[0].test_name if cfg.responses else f"shear_{cfg.test.blade}"
        self.store: Store | None = None
        self.decisions: dict[str, dict[str, Any]] = {}

    # ================================================================== planning
    def plan(self) -> dict[str, Any]:
        """Number of runs per stage before anything runs (steepest ascent: at most), and an
        estimated time from earlier runs of this folder when there are any."""
        c = self.cfg
        st = c.stages
        reps = c.campaign.replicates
        out: dict[str, int] = {}
        if st.single_factor.enabled:
            names = st.single_factor.factors or c.factor_names
            n = sum(len(c.factors[f].levels or []) for f in names) - (len(names) - 1)
            if "base" in c.campaign.replicate_at:
                n += reps - 1
            out["single_factor"] = n
        k_screen = len(c.factor_names)
        if st.screening.enabled:
            p = rules.default_fraction(k_screen) if st.screening.design == "fractional" else 0
            if st.screening.design == "plackett_burman":
                n = 4 * (k_screen // 4 + 1)
            else:
                n = 2 ** (k_screen - p)
            nc = st.screening.center_points
            if "center" in c.campaign.replicate_at:
                nc = max(nc, reps)
            out["screening"] = n + nc
        if st.steepest_ascent.enabled:
            out["steepest_ascent"] = st.steepest_ascent.max_steps + 1
        if st.box_behnken.enabled:
            if st.box_behnken.bracket is not None:
                k = len(st.box_behnken.bracket)
            elif st.steepest_ascent.factors is not None:
                k = len(st.steepest_ascent.factors)
            elif st.screening.significant is not None:
                k = len(st.screening.significant)
            else:
                k = min(st.screening.max_significant or 3, k_screen)
            edges = {1: 2, 2: 8}.get(k, 2 * k * (k - 1) if k != 3 else 12)
            nc = st.box_behnken.center_points
            if "center" in c.campaign.replicate_at:
                nc = max(nc, reps)
            out["box_behnken"] = edges + nc
            if c.responses:  # at most: the augmented designs (docs/campaign.md §2b)
                out["box_behnken"] += st.box_behnken.augment * (edges + 1)
        if st.optimization.enabled and st.optimization.confirm:
            out["optimization"] = reps if "optimum" in c.campaign.replicate_at else 1
        if c.responses:  # every point runs every test the responses need
            nt = len({r.test_name for r in c.responses})
            out = {k: v * nt for k, v in out.items()}
            if not st.single_factor.enabled:
                out["reach"] = max(4, len(c.factor_names) + 2) * nt
        if st.validation.enabled:
            out["validation"] = len(validation_tests(c)) * c.validation.replicates
        if c.strategy.method != "chain":
            from demcal.calibrate.bayes_route import plan as bayes_plan

            if c.strategy.method == "bayesian":
                out = {}
            out.update(bayes_plan(c))
        total = sum(out.values())
        est = None
        mean_t = None
        if (self.dir / "campaign.sqlite").is_file():
            with Store(self.dir) as s:
                times = [r.wall_time_s for r in s.runs("done") if r.wall_time_s]
            if times:
                mean_t = float(np.mean(times))
        if mean_t is not None:
            workers = self.workers or 1
            est = total * mean_t / max(1, workers)
        return {
            "runs": out,
            "total": total,
            "note": "steepest ascent counted at its maximum; runs with identical inputs are "
            "done once",
            "mean_run_s": mean_t,
            "estimated_s": est,
        }

    # ================================================================== running
    @property
    def executor(self) -> Executor:
        if self._executor is None:
            self._executor = make_executor(self.workers, self.scheduler or None)
        return self._executor

    def run(self) -> dict[str, Any]:
        """Run (or resume) the whole campaign; returns the summary (also in summary.json)."""
        t0 = time.perf_counter()
        self.resolver.check()  # every experiment file and override validated first
        for w in strength_range_warnings(self.cfg):  # factors no bond can reach: say so first
            self.progress.message(f"warning: {w['message']}")
        self.dir.mkdir(parents=True, exist_ok=True)
        self.store = Store(self.dir, runner=True)  # one runner per folder (calibrate/lock.py)
        store = self.store
        try:
            n = store.recover()
            if n:
                self.progress.message(f"{n} run(s) interrupted earlier are run again")
            old = store.get_meta("config_hash")
            new = self.cfg.config_hash()
            if old is not None and old != new:
                self.progress.message(
                    "the campaign config changed: runs with identical inputs are reused"
                )
            elif old is not None:
                self.progress.message("resuming the campaign in this folder")
            store.set_meta("config_hash", new)
            store.set_meta("config", json.loads(self.cfg.canonical_json()))
            store.set_meta("demcal_version", __version__)
            if store.get_meta("created_at") is None:
                store.set_meta("created_at", time.time())
            if self.source_text is not None:
                (self.dir / "campaign.toml").write_text(self.source_text)
            if self.retry_failed:
                k = store.reset_failed()
                if k:
                    self.progress.message(f"{k} failed run(s) will be tried again")
            store.clear_stages()
            self.progress.message(f"executor: {self.executor.describe()}")

            method = self.cfg.strategy.method
            if method != "bayesian" and self.cfg.responses:  # several responses: multi.py
                from demcal.calibrate.multi import run_multi_chain

                run_multi_chain(self)
            elif method != "bayesian":  # the paper's chain ("chain" or "both")
                self._single_factor()
                self._screening()
                self._steepest_ascent()
                self._box_behnken()
                self._optimization()
                self._validation()
            if method != "chain":  # the Bayesian route ("bayesian" or "both"), bayes_route.py
                from demcal.calibrate.bayes_route import run_bayesian

                run_bayesian(self)
            elapsed = time.perf_counter() - t0
            total_wall = float(store.get_meta("wall_time_s", 0.0)) + elapsed
            store.set_meta("wall_time_s", total_wall)
            summary = build_summary(store, self.cfg)
            summary["wall_time_s"] = total_wall
            summary["session_wall_time_s"] = elapsed
            (self.dir / SUMMARY).write_text(json.dumps(summary, indent=2, default=_json_default))
            return summary
        except BaseException:
            if self._own_executor and self._executor is not None:
                self._executor.close(wait=False)  # interrupted: do not wait for runs
                self._executor = None
            raise
        finally:
            if self._own_executor and self._executor is not None:
                self._executor.close()
                self._executor = None
            store.close()
            self.store = None

    # ------------------------------------------------------------------ evaluate points
    def evaluate(
        self,
        stage: str,
        points: Sequence[Point],
        ahead: Sequence[tuple[str, Sequence[Point]]] = (),
    ) -> list[dict[str, Any] | None]:
        """Indices of each point (None where the run failed), running what is not stored yet.

        ``ahead``: (stage, points) a later stage will ask for and that do not depend on these
        results; they are requested in the store and run in the same batch, first (so a long run
        of theirs does not end the batch alone on one worker), and the later stage finds them
        done."""
        store = self.store
        assert store is not None
        todo: dict[int, Any] = {}
        labels: dict[int, str] = {}
        reqs = []
        for group, (st_name, pts) in enumerate([*ahead, (stage, points)]):
            for i, p in enumerate(pts):
                task, params, inputs = self.resolver.task(p.test, p.values, p.seed)
                run, _ = store.request(
                    stage=st_name,
                    label=p.label,
                    test=p.test,
                    replicate=p.replicate,
                    params=params,
                    inputs=inputs,
                    seed=p.seed,
                    ord=i,
                )
                if group == len(ahead):
                    reqs.append((p, run, task))
                if run.status == "pending" and run.id not in todo:
                    todo[run.id] = task
                    labels[run.id] = p.label if st_name == stage else f"{st_name} {p.label}"
        self.progress.stage_started(stage, len({r.id for _, r, _ in reqs}), len(todo))
        if todo:
            self._execute(stage, todo, labels)
        out: list[dict[str, Any] | None] = []
        for _, run, _ in reqs:
            r = store.run(run.id)
            out.append(r.indices if r.status == "done" else None)
        return out

    def _execute(self, stage: str, todo: dict[int, Any], labels: dict[int, str]) -> None:
        store = self.store
        assert store is not None
        ex = self.executor
        retries = self.cfg.execution.retries
        queue = list(todo)
        inflight: dict[Any, int] = {}
        window = max(1, ex.workers)
        while queue or inflight:
            while queue and len(inflight) < window:
                rid = queue.pop(0)
                store.mark_running(rid)
                inflight[ex.submit(execute, todo[rid])] = rid
            fut = next(iter(ex.as_completed(list(inflight))))
            rid = inflight.pop(fut)
            try:
                res = ex.result_of(fut)
            except WorkerLost as exc:
                # every task in flight on a broken pool is lost with it
                lost = [rid, *inflight.values()]
                inflight.clear()
                ex.restart()
                for r in lost:
                    self._failed(stage, r, labels[r], str(exc), 0.0, retries, queue)
                continue
            except Exception as exc:  # noqa: BLE001 — e.g. a task that could not be sent
                res = {"ok": False, "error": f"{type(exc).__name__}: {exc}", "wall_time_s": 0.0}
            if res.get("ok"):
                store.mark_done(rid, res["indices"], res.get("curve"), res["wall_time_s"])
                self.progress.run_finished(stage, labels[rid], True, res["wall_time_s"])
            elif res.get("retry") is False:  # deterministic: its curve is kept, not run again
                store.mark_undefined(
                    rid, res["error"], res["indices"], res.get("curve"), res["wall_time_s"]
                )
                log.warning("%s %s failed: %s", stage, labels[rid], res["error"])
                self.progress.run_finished(stage, labels[rid], False, res["wall_time_s"])
            else:
                self._failed(
                    stage,
                    rid,
                    labels[rid],
                    res["error"],
                    res.get("wall_time_s", 0.0),
                    retries,
                    queue,
                )

    def _failed(
        self,
        stage: str,
        rid: int,
        label: str,
        error: str,
        wall: float,
        retries: int,
        queue: list[int],
    ) -> None:
        store = self.store
        assert store is not None
        attempts = store.run(rid).attempts
        final = attempts > retries
        store.mark_failed(rid, error, final=final)
        log.warning(
            "%s %s failed (attempt %d): %s%s",
            stage,
            label,
            attempts,
            error,
            "" if final else "; trying again",
        )
        if not final:
            queue.append(rid)
        else:
            self.progress.run_finished(stage, label, False, wall)

    def _response(self, indices: dict[str, Any] | None, test: str | None = None) -> float | None:
        if indices is None:
            return None
        key = self.resolver.index(test or self.calib_test)
        v = indices.get(key)
        return float(v) if v is not None and math.isfinite(float(v)) else None

    def _decide(self, stage: str, status: str, decision: dict[str, Any]) -> dict[str, Any]:
        assert self.store is not None
        self.decisions[stage] = decision
        self.store.set_stage(stage, status, decision)
        self.progress.stage_finished(stage, decision)
        return decision

    def _replicated(self, where: str) -> int:
        c = self.cfg.campaign
        return c.replicates if where in c.replicate_at else 1

    def _point(self, over: dict[str, float]) -> dict[str, float]:
        p = self.cfg.base_point()
        p.update({k: float(v) for k, v in over.items()})
        return p

    # ================================================================== stages
    def _single_factor(self) -> None:
        c = self.cfg
        st = c.stages.single_factor
        if not st.enabled:
            self._decide("single_factor", "skipped", {"why": "skipped in the config"})
            return
        names = st.factors or c.factor_names
        seed = c.campaign.seed
        pts: list[Point] = []
        where: list[tuple[str, int]] = []
        for f in names:
            for i, v in enumerate(c.factors[f].levels or []):
                pts.append(Point(f"{f}=L{i + 1}", self._point({f: v}), self.calib_test, 0, seed))
                where.append((f, i))
        base = self._point({})
        nb = self._replicated("base")
        for r in range(1, nb):
            pts.append(Point("base", base, self.calib_test, r, seed + r))
            where.append(("__base__", r))
        res = self.evaluate("single_factor", pts)
        ys: dict[str, list[float | None]] = {f: [None] * len(c.factors[f].levels) for f in names}
        base_reps = []
        for (f, i), ind in zip(where, res):
            y = self._response(ind)
            if f == "__base__":
                base_reps.append(y)
            else:
                ys[f][i] = y
        levels = {f: list(c.factors[f].levels) for f in names}
        d = rules.single_factor_decision(levels, ys, self.target, st.base_level)
        d["levels"] = levels
        d["responses"] = ys
        d["base_point"] = base
        b0 = ys[names[0]][st.base_level - 1]
        d["base_replicates"] = [b0, *base_reps] if nb > 1 else None
        if b0 is not None:  # the target's reach over the box, before the main runs
            from demcal.calibrate.multi import additive_reach

            lo, hi = additive_reach(b0, ys)
            obs = [v for f in names for v in ys[f] if v is not None]
            d["reach"] = {
                "estimate": [lo, hi],
                "observed": [min(obs), max(obs)],
                "n_runs": len(obs),
                "inside": lo <= self.target <= hi,
                "source": "single-factor tests (additive estimate over the levels)",
            }
            if not d["reach"]["inside"]:
                self.progress.message(
                    f"warning: the target {self.target:.4g} N lies outside the reach over the "
                    f"factor box, {lo:.4g} to {hi:.4g} N (additive estimate from the single-"
                    "factor tests): the chain goes on, but within these ranges the model is "
                    "unlikely to meet it"
                )
        self._decide("single_factor", "done", d)

    def _screening_levels(self) -> dict[str, list[float]]:
        c = self.cfg
        sc = c.stages.screening
        if isinstance(sc.levels, dict):
            lv = {f: list(v) for f, v in sc.levels.items()}
        elif sc.levels == "ranges":
            lv = {}
        else:
            lv = dict(self.decisions["single_factor"]["screening_levels"])
        out = {}
        for f in c.factor_names:
            if f in lv:
                out[f] = [float(lv[f][0]), float(lv[f][1])]
            else:
                out[f] = [float(c.factors[f].low), float(c.factors[f].high)]
        return out

    def _screening(self) -> None:
        c = self.cfg
        sc = c.stages.screening
        if not sc.enabled:
            sig = sc.significant or c.stages.steepest_ascent.factors
            self._decide(
                "screening",
                "skipped",
                {"significant": list(sig or []), "why": "skipped; significant factors by hand"},
            )
            return
        levels = self._screening_levels()
        names = c.factor_names
        fac = {f: (levels[f][0], levels[f][1]) for f in names}
        design = screening_design(c, fac)
        seed = c.campaign.seed
        act = design.actual
        pts = []
        for i in range(design.n_runs):
            vals = {f: float(act[f].iloc[i]) for f in names}
            pts.append(Point(f"run{i + 1}", self._point(vals), self.calib_test, 0, seed))
        nc = sc.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        centre = {f: 0.5 * (levels[f][0] + levels[f][1]) for f in names}
        for r in range(nc):
            pts.append(Point("centre", self._point(centre), self.calib_test, r, seed + r))
        res = self.evaluate("screening", pts)
        y = [self._response(r) for r in res]
        coded = np.vstack([design.coded, np.zeros((nc, len(names)))])
        rows = pd.DataFrame(
            {f: [p.values[f] for p in pts] for f in names}
            | {"F": [np.nan if v is None else v for v in y]}
        )
        fitres = _fit_or_explain("screening", rows, names, model="linear", coding=fac)
        ct = fitres.coefficients
        pv = {f: _num(ct.loc[f, "p"]) if f in ct.index else None for f in names}
        tv = {f: _num(ct.loc[f, "t"]) if f in ct.index else None for f in names}
        bv = {f: _num(ct.loc[f, "coded"]) if f in ct.index else None for f in names}
        if sc.significant is not None:
            sig, why = list(sc.significant), "significant factors given by hand"
        else:
            sig, why = rules.significant_factors(
                pv, tv, sc.alpha, sc.fallback_count, sc.max_significant
            )
        centre_y = [v for v in y[design.n_runs :] if v is not None]
        d = {
            "design": design.to_dict(),
            "levels": levels,
            "coded": coded.tolist(),
            "points": [p.values for p in pts],
            "labels": [p.label for p in pts],
            "seeds": [p.seed for p in pts],
            "responses": y,
            "fit": fitres.to_dict(),
            "p_values": pv,
            "t_values": tv,
            "coefficients_coded": bv,
            "alpha": sc.alpha,
            "df_residual": int(fitres.df_res),
            "significant": sig,
            "why": why,
            "centre": centre,
            "centre_responses": centre_y,
            "warnings": list(fitres.warnings),
        }
        self._decide("screening", "done", d)

    def _steepest_ascent(self) -> None:
        from demcal.doe.designs import Factor, steepest_path

        c = self.cfg
        sa = c.stages.steepest_ascent
        if not sa.enabled:
            self._decide("steepest_ascent", "skipped", {"why": "skipped; bracket by hand"})
            return
        scr = self.decisions.get("screening", {})
        names = sa.factors or scr.get("significant") or c.stages.screening.significant
        names = factor_order(names)
        lv = scr.get("levels") or {f: [c.factors[f].low, c.factors[f].high] for f in names}
        factors = [Factor(f, lv[f][0], lv[f][1]) for f in names]
        if sa.start is not None:
            start = {f: float(sa.start.get(f, 0.5 * (lv[f][0] + lv[f][1]))) for f in names}
        elif scr.get("centre"):
            start = {f: float(scr["centre"][f]) for f in names}
        else:
            start = {f: float(c.factors[f].base) for f in names}
        seed = c.campaign.seed
        ys: dict[int, float | None] = {}
        pts_at: dict[int, dict[str, float]] = {}

        def run_steps(ms: list[int]) -> None:
            for m in ms:
                pts_at[m] = at(m)[0]
            order = sorted(pts_at)
            pts = [
                Point(f"step{m}", self._point(pts_at[m]), self.calib_test, 0, seed) for m in order
            ]
            for m, r in zip(order, self.evaluate("steepest_ascent", pts)):
                ys[m] = self._response(r)

        step_vec: dict[str, float] = {}

        def at(m: int) -> tuple[dict[str, float], bool]:
            raw = {f: start[f] + m * step_vec.get(f, 0.0) for f in names}
            cl = {f: min(max(v, c.factors[f].low), c.factors[f].high) for f, v in raw.items()}
            return cl, any(cl[f] != raw[f] for f in names)

        # the start first: which side of the target it is on sets ascent or descent
        run_steps([0])
        y0 = ys[0]
        if sa.step is not None:
            path_kw: dict[str, Any] = {"steps": {f: sa.step.get(f, 0.0) for f in names}}
            rule = "the user's step (actual units)"
            descent = False
            why_dir = "the user's step"
        else:
            b = {f: scr["coefficients_coded"][f] or 0.0 for f in names}
            path_kw = {"coefficients": b, "key_step": sa.key_step_coded}
            rule = (
                f"dx_i = b_i/|b_j|*dx_j from the screening fit (coded units of the screening "
                f"design), key step {sa.key_step_coded:g} coded"
            )
            if y0 is None:
                y0p = float(scr["fit"]["coefficients"]["coded"]["Intercept"])
                descent = y0p > self.target
                why_dir = f"the start failed; the screening fit's mean {y0p:.4g} N decides"
            else:
                descent = y0 > self.target
                why_dir = f"the response at the start is {y0:.4g} N"
            why_dir += (
                f", {'above' if descent else 'below'} the target {self.target:g} N: "
                f"{'descent' if descent else 'ascent'}"
            )
        path = steepest_path(factors, start=start, n_steps=2, descent=descent, **path_kw)
        step_vec.update({f: float(path.info["step_actual"][f]) for f in names})
        batch = sa.batch or max(1, self.executor.workers)
        m_next, boundary = 1, None
        k, cidx, why = rules.find_bracket([ys[0]], self.target)
        while m_next <= sa.max_steps and boundary is None:
            ms = []
            while len(ms) < batch and m_next <= sa.max_steps:
                ms.append(m_next)
                clipped = at(m_next)[1]
                m_next += 1
                if clipped:
                    boundary = ms[-1]
                    break
            run_steps(ms)
            k, cidx, why = rules.find_bracket([ys[m] for m in range(m_next)], self.target)
            if k is not None and cidx + 1 < m_next:
                break
        # the steps either side of the centre step
        need = [m for m in (cidx - 1, cidx + 1) if m not in ys]
        if boundary is not None:
            need = [m for m in need if m <= boundary]
        if need:
            run_steps(need)
        lo_m = cidx - 1
        hi_m = cidx + 1 if (cidx + 1) in pts_at else cidx
        bracket = {}
        for f in names:
            a, b2 = pts_at[lo_m][f], pts_at[hi_m][f]
            lo, hi = min(a, b2), max(a, b2)
            if not lo < hi:
                lo, hi = float(lv[f][0]), float(lv[f][1])
            bracket[f] = [lo, hi]
        order = sorted(ys)
        d = {
            "factors": names,
            "start": start,
            "rule": rule,
            "direction": why_dir,
            "step_actual": step_vec,
            "step_coded": path.info.get("step_coded"),
            "step_numbers": order,
            "steps": [pts_at[m] for m in order],
            "responses": [ys[m] for m in order],
            "passed_at": k,
            "centre_step": cidx,
            "why": why,
            "boundary_at_step": boundary,
            "bracket": bracket,
            "centre": pts_at[cidx],
        }
        if boundary is not None and k is None:
            d["why"] += f"; the path reached the factor ranges' limit at step {boundary}"
        self._decide("steepest_ascent", "done", d)

    def _box_behnken(self) -> None:
        c = self.cfg
        bb = c.stages.box_behnken
        if not bb.enabled:
            self._decide("box_behnken", "skipped", {"why": "skipped; optimum by hand"})
            return
        if bb.bracket is not None:
            bracket = {f: [float(v[0]), float(v[1])] for f, v in bb.bracket.items()}
            src = "given by hand"
        else:
            bracket = self.decisions["steepest_ascent"]["bracket"]
            src = "from the steepest-ascent path"
        names = factor_order(bracket)
        fac = {f: (bracket[f][0], bracket[f][1]) for f in names}
        nc = bb.center_points
        if "center" in c.campaign.replicate_at:
            nc = max(nc, c.campaign.replicates)
        k = len(names)
        kind, coded = rsm_design(fac)
        edges = coded.shape[0]
        centre = {f: 0.5 * (bracket[f][0] + bracket[f][1]) for f in names}
        half = {f: 0.5 * (bracket[f][1] - bracket[f][0]) for f in names}
        seed = c.campaign.seed
        pts = []
        for i in range(edges):
            vals = {f: centre[f] + half[f] * float(coded[i, j]) for j, f in enumerate(names)}
            pts.append(Point(f"run{i + 1}", self._point(vals), self.calib_test, 0, seed))
        for r in range(nc):
            pts.append(Point("centre", self._point(centre), self.calib_test, r, seed + r))
        res = self.evaluate("box_behnken", pts)
        y = [self._response(r) for r in res]
        all_coded = np.vstack([coded, np.zeros((nc, k))])
        rows = pd.DataFrame(
            {f: [p.values[f] for p in pts] for f in names}
            | {"F": [np.nan if v is None else v for v in y]}
        )
        fitres = _fit_or_explain(
            "box_behnken", rows, names, model=bb.model, coding=fac, reduce=bb.reduce
        )
        e = [None if v is None else abs(self.target - v) / self.target for v in y]
        centre_y = [v for v in y[edges:] if v is not None]
        d = {
            "kind": kind,
            "bracket": bracket,
            "bracket_source": src,
            "factors": names,
            "coded": all_coded.tolist(),
            "points": [p.values for p in pts],
            "labels": [p.label for p in pts],
            "seeds": [p.seed for p in pts],
            "responses": y,
            "relative_error": e,
            "fit": fitres.to_dict(),
            "centre_responses": centre_y,
            "replicate_scatter": _scatter(centre_y),
            "warnings": list(fitres.warnings),
        }
        self._fit_bbd = fitres
        self._decide("box_behnken", "done", d)

    def _optimization(self) -> None:
        c = self.cfg
        op = c.stages.optimization
        if not op.enabled:
            self._decide("optimization", "skipped", {"why": "skipped; parameters by hand"})
            return
        d: dict[str, Any] = {"target_N": self.target}
        if op.optimum is not None:
            opt = {f: float(v) for f, v in op.optimum.items()}
            d.update(optimum=opt, why="optimum given by hand", predicted_N=None)
        else:
            fitres = self._fit_bbd
            sol = optimize_to_target(fitres, self.target, starts=op.starts, seed=c.campaign.seed)
            d.update(sol)
            opt = sol["optimum"]
        calibrated = self._point(opt)
        d["calibrated"] = calibrated
        if op.confirm:
            n = self._replicated("optimum")
            seed = c.campaign.seed
            pts = [Point("optimum", calibrated, self.calib_test, r, seed + r) for r in range(n)]
            ahead = []
            if c.stages.validation.enabled and c.stages.validation.parameters is None:
                # the validation runs need only the calibrated point: run them with these
                vp = sorted(
                    self._validation_points(calibrated), key=lambda p: p.test != "compression"
                )
                ahead.append(("validation", vp))  # the long whole-bulb compression first
            res = self.evaluate("optimization", pts, ahead=ahead)
            ys = [self._response(r) for r in res]
            ok = [v for v in ys if v is not None]
            d["confirmation"] = ys
            d["simulated_N"] = float(np.mean(ok)) if ok else None
            d["confirmation_scatter"] = _scatter(ok)
            d["relative_error"] = abs(self.target - d["simulated_N"]) / self.target if ok else None
        d["noise"] = self._noise_floor(max(1, len(d.get("confirmation") or [])))
        self._decide("optimization", "done", d)

    def _noise_floor(self, n_confirm: int) -> dict[str, Any]:
        """What the replicate packings say the optimisation can resolve: the model's scatter s
        (replicates at the Box–Behnken centre, else the screening centre), the least difference
        between two single runs that is not noise, 2 √2 s, and the target band the confirmation
        mean of ``n_confirm`` packings allows, 2 s / √n (diagnostics.COVERAGE = 2)."""
        from demcal.calibrate.diagnostics import COVERAGE

        for stage in ("box_behnken", "screening"):
            ys = [v for v in (self.decisions.get(stage) or {}).get("centre_responses") or []]
            sc = _scatter(ys)
            if sc["std"] is not None:
                s = float(sc["std"])
                return {
                    "source": f"{stage} centre replicates",
                    "n": sc["n"],
                    "std_N": s,
                    "cv_percent": sc["cv_percent"],
                    "least_difference_N": COVERAGE * math.sqrt(2.0) * s,
                    "target_band_N": COVERAGE * s / math.sqrt(n_confirm),
                    "n_confirm": n_confirm,
                }
        return {"source": None, "std_N": None, "least_difference_N": None, "target_band_N": None}

    def _validation(self) -> None:
        c = self.cfg
        va = c.stages.validation
        if not va.enabled:
            self._decide("validation", "skipped", {"why": "skipped in the config"})
            return
        if va.parameters is not None:
            calibrated = self._point(va.parameters)
            src = "given by hand"
        else:
            calibrated = self.decisions["optimization"]["calibrated"]
            src = "from the optimisation"
        tests = validation_tests(c)
        pts = self._validation_points(calibrated)
        res = self.evaluate("validation", pts)
        meas = c.validation.measured
        table = {}
        for t in tests:
            inds = [ind for p, ind in zip(pts, res) if p.test == t]
            sims = [self._response(ind, t) for ind in inds]
            sim = sims[0] if len(sims) == 1 else _mean_or_none(sims)
            key = "compression_rupture_N" if t == "compression" else f"{t}_N"
            m = getattr(meas, key, None)
            if m is None:  # [[responses]]: a response of this test gives its measured value
                m = next((r.measured for r in c.responses if r.test_name == t), None)
            table[t] = {
                "simulated": sim,
                "measured": m,
                "rel_error": (abs(sim - m) / m) if (sim is not None and m) else None,
                "index": self.resolver.index(t),
            }
            if len(sims) > 1:
                table[t].update(_intervals(sims))
                table[t]["seeds"] = [p.seed for p in pts if p.test == t]
        decision = {"parameters": calibrated, "source": src, "tests": table}
        if "compression" in tests:
            decision["compression_details"] = self._compression_details(
                next(ind for p, ind in zip(pts, res) if p.test == "compression"), calibrated
            )
        self._decide("validation", "done", decision)

    def _validation_points(self, calibrated: dict[str, float]) -> list[Point]:
        """``validation.replicates`` runs per validation test at the calibrated parameters:
        seeds from the campaign seed, or (``fresh_packings``) from campaign.seed +
        VALIDATION_SEED_OFFSET, packings no other stage uses."""
        va = self.cfg.validation
        seed0 = self.cfg.campaign.seed + (VALIDATION_SEED_OFFSET if va.fresh_packings else 0)
        return [
            Point(t, calibrated, t, k, seed0 + k)
            for t in validation_tests(self.cfg)
            for k in range(va.replicates)
        ]

    def _compression_details(
        self, ind: dict[str, Any] | None, calibrated: dict[str, float]
    ) -> dict[str, dict[str, Any]]:
        """The calibrated model's compression beyond its index: the elastic modulus by the lab's
        Eq. 2 reduction and the deformation at rupture, each beside its measured value (the
        modulus defaults to the specimen material's, the lab's measurement)."""
        meas = self.cfg.validation.measured
        e_meas = meas.elastic_modulus_MPa
        if e_meas is None:
            exp = self.resolver.task("compression", calibrated, self.cfg.campaign.seed)[2]
            cfg = exp.get("experiment") or {}
            mat = (cfg.get("materials") or {}).get((cfg.get("specimen") or {}).get("material"))
            e_meas = None if not mat else mat.get("elastic_modulus_MPa")
        ind = ind or {}
        d_rup = ind.get("deformation_at_rupture_m")
        rows = {
            "elastic_modulus": (ind.get("virtual_elastic_modulus_MPa"), e_meas, "MPa"),
            "elastic_modulus_slope": (ind.get("virtual_elastic_modulus_slope_MPa"), e_meas, "MPa"),
            "deformation_at_rupture": (
                None if d_rup is None else 1e3 * float(d_rup),
                meas.compression_deformation_mm,
                "mm",
            ),
        }
        out = {}
        for k, (sim, m, unit) in rows.items():
            out[k] = {
                "simulated": None if sim is None else float(sim),
                "measured": m,
                "unit": unit,
                "rel_error": (abs(sim - m) / m) if (sim is not None and m) else None,
            }
        return out


# ====================================================================== designs
def screening_design(cfg: CampaignConfig, fac: dict[str, tuple[float, float]]) -> Any:
    """The two-level screening design of ``[stages.screening]`` over ``fac`` (factor ->
    (low, high)): full, Plackett–Burman, or the fractional factorial (the user's generators or
    the minimum-aberration default)."""
    from demcal.doe.designs import fractional_factorial, full_factorial, plackett_burman

    sc = cfg.stages.screening
    k = len(fac)
    if sc.design == "full" or (
        sc.design == "fractional" and rules.default_fraction(k) == 0 and not sc.generators
    ):
        return full_factorial(fac)
    if sc.design == "plackett_burman":
        return plackett_burman(fac)
    if sc.generators:
        return fractional_factorial(fac, sc.generators)
    return fractional_factorial(fac, n_fraction=rules.default_fraction(k))


def rsm_design(fac: dict[str, tuple[float, float]]) -> tuple[str, np.ndarray]:
    """The response-surface design's kind and coded edge points (no centre points) over
    ``fac``: Box–Behnken for 3+ factors, face-centred central composite for 2, three levels
    (the ends here; the centre runs are added by the caller) for 1."""
    from demcal.doe.designs import box_behnken, central_composite

    k = len(fac)
    if k >= 3:
        return "Box–Behnken", np.asarray(box_behnken(fac, n_center=0).coded, float)
    if k == 2:
        return (
            "face-centred central composite (a Box–Behnken design needs 3 factors)",
            np.asarray(central_composite(fac, face="faced", n_center=0).coded, float),
        )
    return "three-level design (one factor)", np.array([[-1.0], [1.0]])


# ====================================================================== optimisation
def optimize_to_target(fitres: Any, target: float, *, starts: int = 20, seed: int = 0) -> dict:
    """Settings in the coded cube whose predicted response equals ``target`` (Derringer–Suich
    'target' goal through :func:`demcal.doe.optimize`), the one nearest the centre among ties,
    with the prediction's confidence and prediction intervals and one-factor calibration
    intervals (see :func:`demcal.calibrate.stages.calibration_interval`)."""
    from demcal.doe.optimize import Goal
    from demcal.doe.optimize import optimize as doe_optimize

    names = list(fitres.factors)
    ymin, ymax = float(np.min(fitres.y)), float(np.max(fitres.y))
    notes = []
    if ymin < target < ymax:
        goal = Goal(fitres.response, "target", target)
    else:
        lo, hi = min(ymin, target) - 0.25 * target, max(ymax, target) + 0.25 * target
        goal = Goal(fitres.response, "target", target, low=lo, high=hi)
        notes.append(
            f"the target {target:g} N lies outside the observed responses ({ymin:.4g} to "
            f"{ymax:.4g} N); the desirability limits were widened to {lo:.4g} to {hi:.4g} N"
        )
    res = doe_optimize(fitres, goal, n_starts=starts, seed=seed)
    sols = [
        {
            "coded": [float(row[f"coded_{f}"]) for f in names],
            "actual": [float(row[f]) for f in names],
            "desirability": float(row["desirability"]),
            "predicted_N": float(row[fitres.response]),
        }
        for _, row in res.solutions.iterrows()
    ]
    notes.append(res.message)
    i, why = rules.choose_optimum(sols)
    best = dict(sols[i])
    if best["desirability"] > 1.0 - 1e-6 and len(names) > 1:
        # the target is met on a surface: take its point nearest the design centre
        near = rules.nearest_on_target(
            lambda X: fitres.predict(X, coded=True), best["coded"], target
        )
        if near is not None:
            best["coded"] = list(near)
            why += "; then moved along the target surface to its point nearest the design centre"
    x = np.asarray(best["coded"], float)[None, :]
    iv = fitres.interval(x, coded=True).iloc[0]
    act = fitres.to_actual(x)[0]
    opt = {f: float(v) for f, v in zip(names, act)}

    def ci(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = fitres.interval(X, coded=True)
        return t["ci_low"].to_numpy(), t["ci_high"].to_numpy()

    intervals = {}
    for j, f in enumerate(names):
        lo, hi = rules.calibration_interval(ci, best["coded"], j, target)
        if lo is None:
            intervals[f] = None
        else:
            a = fitres.centre[j] + fitres.half[j] * lo
            b = fitres.centre[j] + fitres.half[j] * hi
            intervals[f] = [float(a), float(b)]
    return {
        "optimum": opt,
        "optimum_coded": [float(v) for v in best["coded"]],
        "predicted_N": float(iv["predicted"]),
        "ci_N": [_num(iv["ci_low"]), _num(iv["ci_high"])],
        "pi_N": [_num(iv["pi_low"]), _num(iv["pi_high"])],
        "desirability": float(best["desirability"]),
        "n_solutions": len(sols),
        "solutions": sols[:10],
        "why": why,
        "intervals": intervals,
        "surface": bool(res.surface),
        "optimizer_notes": notes,
    }


# ====================================================================== summary
def _mean_or_none(vals: Sequence[float | None]) -> float | None:
    v = [float(a) for a in vals if a is not None]
    return float(np.mean(v)) if v else None


def _intervals(vals: Sequence[float | None]) -> dict[str, Any]:
    """Mean of a validation test's replicate packings with the 95 % confidence interval of the
    model's mean (x̄ ± t s/√n) and the 95 % prediction interval of one more bulb
    (x̄ ± t s √(1 + 1/n)), Student t with n − 1 degrees of freedom."""
    from scipy import stats

    v = np.array([float(a) for a in vals if a is not None])
    out: dict[str, Any] = {"n": int(v.size), "values": v.tolist()}
    if v.size < 2:
        return out
    m, s = float(v.mean()), float(v.std(ddof=1))
    t = float(stats.t.ppf(0.975, v.size - 1))
    out.update(
        {
            "sd": s,
            "cv_percent": 100.0 * s / m if m else None,
            "ci95": [m - t * s / np.sqrt(v.size), m + t * s / np.sqrt(v.size)],
            "pi95": [m - t * s * np.sqrt(1 + 1 / v.size), m + t * s * np.sqrt(1 + 1 / v.size)],
        }
    )
    return out


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _scatter(ys: Sequence[float]) -> dict[str, float | int | None]:
    """Mean, sample standard deviation s, coefficient of variation and the 95 % confidence
    interval of the mean, mean ± t(0.975, n − 1) s/√n (Student), of replicate responses."""
    a = np.asarray([v for v in ys if v is not None], float)
    if a.size == 0:
        return {"n": 0, "mean": None, "std": None, "cv_percent": None, "ci95": None}
    sd = float(a.std(ddof=1)) if a.size > 1 else None
    m = float(a.mean())
    ci = None
    if sd is not None:
        from scipy import stats

        h = float(stats.t.ppf(0.975, a.size - 1)) * sd / math.sqrt(a.size)
        ci = [m - h, m + h]
    return {
        "n": int(a.size),
        "mean": m,
        "std": sd,
        "cv_percent": (100.0 * sd / m) if (sd is not None and m) else None,
        "ci95": ci,
        "min": float(a.min()),
        "max": float(a.max()),
    }


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def build_summary(store: Store, cfg: CampaignConfig) -> dict[str, Any]:
    """DIR/summary.json from the store: whether the target was reached (within which band) and
    the warnings (:mod:`demcal.calibrate.diagnostics`), calibrated parameters, target, predicted
    and simulated force, validation table, run counts, wall time."""
    stages = store.stages()
    opt = (stages.get("optimization") or (None, None))[1] or {}
    val = (stages.get("validation") or (None, None))[1] or {}
    bbd = (stages.get("box_behnken") or (None, None))[1] or {}
    runs = store.campaign_runs()
    counts = store.counts(runs)
    calibrated = opt.get("calibrated") or val.get("parameters")
    if calibrated:
        calibrated = {f: calibrated[f] for f in factor_order(calibrated)}
    outcome = diagnostics.target_outcome(cfg, stages)
    summary = {
        "campaign": cfg.campaign.name,
        "target_reached": outcome["target_reached"],
        "target_tolerance_N": outcome["target_tolerance_N"],
        "target_tolerance": outcome["target_tolerance"],
        "warnings": diagnostics.collect_warnings(cfg, stages, outcome),
        "calibrated": calibrated,
        "intervals": opt.get("intervals"),
        "target_N": float(cfg.test.target_N),
        "predicted_N": opt.get("predicted_N"),
        "prediction_interval_N": opt.get("pi_N"),
        "simulated_N": opt.get("simulated_N"),
        "relative_error": opt.get("relative_error"),
        "confirmation_scatter": opt.get("confirmation_scatter"),
        "replicate_scatter": bbd.get("replicate_scatter"),
        "fit_std_dev_N": ((bbd.get("fit") or {}).get("fit") or {}).get("std_dev"),
        "validation": {
            t: {
                k: row[k]
                for k in ("simulated", "measured", "rel_error", "n", "sd", "ci95", "pi95", "seeds")
                if k in row
            }
            for t, row in (val.get("tests") or {}).items()
        },
        "stages": {name: status for name, (status, _) in stages.items()},
        "runs_total": len(runs),
        "runs_failed": counts["failed"],
        "runs_by_status": counts,
        "simulated_run_time_s": float(sum(r.wall_time_s or 0.0 for r in runs)),
        "wall_time_s": float(store.get_meta("wall_time_s", 0.0)),
        "demcal_version": __version__,
    }
    if cfg.responses and cfg.strategy.method != "bayesian":
        from demcal.calibrate.multi import summary_keys

        multi = summary_keys(cfg, stages)
        summary.update(multi)
        for f in multi.get("undetermined") or []:  # not a confident value: its whole range
            if summary.get("intervals") is not None:
                summary["intervals"] = dict(summary["intervals"])
                summary["intervals"][f] = [float(cfg.factors[f].low), float(cfg.factors[f].high)]
    from demcal.calibrate.bayes_route import bayes_summary

    summary.update(bayes_summary(store, cfg, summary))  # method, posterior, predictive
    return summary


def remove_campaign(out_dir: str | Path) -> None:
    """Delete a campaign folder's store, curves and summary (the folder itself stays)."""
    d = Path(out_dir)
    for name in ("campaign.sqlite", "campaign.sqlite-wal", "campaign.sqlite-shm", SUMMARY):
        (d / name).unlink(missing_ok=True)
    shutil.rmtree(d / "curves", ignore_errors=True)
