"""A calibration campaign: the paper's stages run from one config, every run stored.

Order of work in :meth:`Campaign.run`::

    open the store (recover runs left 'running' by a killed process)
    check the config and every experiment file (nothing simulated yet)
    for stage in the chain the config asks for (stage/chain.py; one module per stage in
                 calibrate/stage/): single_factor, screening, steepest_ascent, box_behnken,
                 optimization, validation, each a Stage object (skipped ones take their result
                 from the config); with [[responses]] their multi-response classes:
        plan the stage's points                      -> slots in the store
        runs whose input hash is already 'done'      -> reused, not run
        the others                                   -> executor (window = workers);
                                                        each result committed as it arrives;
                                                        a failure is tried again `retries` times
        Stage.decide (stages.py rules, doe fits)     -> stage decision JSON in the store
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
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from demcal import __version__
from demcal.calibrate import diagnostics
from demcal.calibrate.config import CampaignConfig
from demcal.calibrate.evaluate import execute
from demcal.calibrate.executors import Executor, WorkerLost, make_executor
from demcal.calibrate.ranges import strength_range_warnings
from demcal.calibrate.resolve import Resolver
from demcal.calibrate.stage.base import (  # noqa: F401  (re-exported)
    CampaignError,
    Point,
    _fit_or_explain,
    _intervals,
    _mean_or_none,
    _num,
    _scatter,
)
from demcal.calibrate.stage.box_behnken import rsm_design  # noqa: F401  (re-exported)
from demcal.calibrate.stage.chain import chain_for, run_chain
from demcal.calibrate.stage.optimization import optimize_to_target  # noqa: F401  (re-exported)
from demcal.calibrate.stage.screening import screening_design  # noqa: F401  (re-exported)
from demcal.calibrate.stage.validation import VALIDATION_SEED_OFFSET  # noqa: F401  (re-exported)
from demcal.calibrate.store import Store
from demcal.results.decisions import _g, decision_line  # noqa: F401  (re-exported)
from demcal.results.factors import factor_order

log = logging.getLogger(__name__)

SUMMARY = "summary.json"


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
        out: dict[str, int] = {}
        for stage in chain_for(self):  # each stage says what it will ask for
            n = stage.plan(self)
            if n is not None:
                out[stage.name] = n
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
            if method != "bayesian":  # the paper's chain ("chain" or "both"), stage/chain.py:
                run_chain(self, chain_for(self))  # one response, or several (multi.py)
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
