"""The runs of a blade-design study: what each one is, its resolved config, the folder that
keeps it, and running them (in this process, a local pool or on Dask).

Every run is a virtual shear test (:func:`demcal.experiments.run_experiment`) of the bulb with
one blade. Its identity is the input hash of its fully resolved experiment config
(:func:`demcal.calibrate.store.input_hash`, the campaign's own rule: the same inputs, the same
run); a finished run is ``DIR/runs/<hash16>.json`` (its spec and indices) and
``DIR/runs/<hash16>.npz`` (its curve), each written to a temporary name and renamed, so a
study killed at any point resumes with only the runs in flight lost.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demcal.design.config import GEOMETRY_FACTORS, TEST_FACTORS, DesignConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunSpec:
    """One run: its ``role`` (``design``, ``reference`` or ``confirmation``), the design row
    (``std``, -1 outside the design), the blade family, the factor values (actual units),
    the packing seed."""

    role: str
    blade: str
    point: dict[str, float]
    seed: int
    std: int = -1
    label: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def run_parameters(cfg: DesignConfig, spec: RunSpec) -> dict[str, Any]:
    """The dotted-key changes to the experiment config for ``spec``: the calibrated model
    (the campaign's ``[test.overrides]``), the study's overrides, the bulb's parameters, the
    blade, its geometry (the study's fixed geometry, then the
    geometry factors; a reference blade keeps the experiment file's), the test factors, the
    stop rule and the packing seed."""
    params: dict[str, Any] = cfg.bulb_model()
    params.update(cfg.design.overrides)
    params.update(cfg.bulb_parameters())
    params["test.blade"] = spec.blade
    if spec.role != "reference":  # the reference blades as the experiment file has them
        geometry: dict[str, float | bool] = dict(cfg.design.geometry)
        geometry.update({k: float(v) for k, v in spec.point.items() if k in GEOMETRY_FACTORS})
        params["test.tool_geometry"] = geometry
    for k, v in spec.point.items():
        if k in TEST_FACTORS:
            params[TEST_FACTORS[k]] = float(v)
    params["test.stop_after_break"] = bool(cfg.design.stop_after_break)
    params["simulation.seed"] = int(spec.seed)
    return params


def resolved_inputs(cfg: DesignConfig, spec: RunSpec) -> dict[str, Any]:
    """The run's fully resolved experiment config (JSON), without its file path: the input of
    the hash."""
    base = _base_config(str(cfg.path(cfg.design.experiment)), cfg.design.preset)
    dump = base.with_parameters(run_parameters(cfg, spec)).model_dump(mode="json")
    dump.pop("source", None)
    dump.pop("preset_name", None)
    return {"experiment": dump, "kind": "shear"}


@functools.lru_cache(maxsize=8)
def _base_config(path: str, preset: str | None) -> Any:
    from demcal.experiments import load_experiment_config

    return load_experiment_config(path, preset=preset)


def run_key(inputs: dict[str, Any]) -> str:
    """The first 16 hex digits of the input hash."""
    from demcal.calibrate.store import input_hash

    return input_hash(inputs)[:16]


def run_one(path: str, preset: str | None, params: dict[str, Any]) -> dict[str, Any]:
    """Run one shear test (in a worker); returns its indices, curve and wall time. Top-level,
    so a process pool or Dask can pickle it."""
    from demcal.experiments import load_experiment_config, run_experiment

    t0 = time.perf_counter()
    cfg = load_experiment_config(path, preset=preset).with_parameters(params)
    res = run_experiment(cfg)
    curve = {k: np.asarray(v) for k, v in res.curve.items()}
    return {
        "indices": _jsonable(res.indices),
        "curve": curve,
        "travel_m": float(res.parameters.get("travel_m", float("nan"))),
        "wall_time_s": time.perf_counter() - t0,
    }


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


class RunFolder:
    """``DIR/runs``: one JSON (spec, status, indices) and one NPZ (curve) per finished run."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir) / "runs"
        self.dir.mkdir(parents=True, exist_ok=True)

    def _json(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        """The record of a run (None if it was never finished or failed)."""
        p = self._json(key)
        if not p.is_file():
            return None
        rec = json.loads(p.read_text())
        return rec if rec.get("status") == "done" else None

    def curve(self, key: str) -> dict[str, np.ndarray]:
        p = self.dir / f"{key}.npz"
        if not p.is_file():
            return {}
        with np.load(p) as z:
            return {k: np.asarray(z[k]) for k in z.files}

    def put(self, key: str, spec: RunSpec, out: dict[str, Any] | None, error: str = "") -> None:
        """Record a run: its curve first (temporary name, renamed), then the JSON."""
        rec: dict[str, Any] = {"key": key, "spec": asdict(spec)}
        if out is None:
            rec.update({"status": "failed", "error": error})
        else:
            tmp = self.dir / f"{key}.{os.getpid()}.tmp.npz"
            np.savez(tmp, **out["curve"])
            os.replace(tmp, self.dir / f"{key}.npz")
            rec.update(
                {
                    "status": "done",
                    "indices": out["indices"],
                    "travel_m": out["travel_m"],
                    "wall_time_s": out["wall_time_s"],
                }
            )
        tmp_j = self.dir / f"{key}.{os.getpid()}.tmp"
        tmp_j.write_text(json.dumps(_jsonable(rec), indent=1))
        os.replace(tmp_j, self._json(key))


def execute(
    cfg: DesignConfig,
    specs: list[RunSpec],
    folder: RunFolder,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Any = None,
) -> tuple[list[dict[str, Any]], int]:
    """Run the specs not yet in ``folder`` (in parallel when ``workers`` > 1 or a scheduler is
    given) and return every spec's record in the order given, plus the number of runs done now.
    A failed run is recorded with its error and raised again after the others finished."""
    keys, todo = [], []
    path = str(cfg.path(cfg.design.experiment))
    for s in specs:
        k = run_key(resolved_inputs(cfg, s))
        keys.append(k)
        if folder.get(k) is None and k not in {t[0] for t in todo}:
            todo.append((k, s))
    log.info("%d runs, %d to do", len(specs), len(todo))
    failures: list[str] = []

    def record(k: str, s: RunSpec, out: dict[str, Any] | None, err: str = "") -> None:
        folder.put(k, s, out, err)
        if out is None:
            failures.append(f"{s.label or s.role} (seed {s.seed}): {err.splitlines()[-1]}")
        if progress is not None:
            progress(s, out)

    n_workers = workers if workers is not None else cfg.execution.workers
    sched = scheduler if scheduler is not None else cfg.execution.scheduler
    if todo and (sched or (n_workers or 0) != 1):
        from demcal.calibrate.executors import make_executor

        ex = make_executor(n_workers or None, sched)
        try:
            if ex.workers == 1 and not sched:
                raise _Inline
            futs = {
                ex.submit(run_one, path, cfg.design.preset, run_parameters(cfg, s)): (k, s)
                for k, s in todo
            }
            for f in ex.as_completed(list(futs)):
                k, s = futs[f]
                try:
                    record(k, s, ex.result_of(f))
                except Exception as exc:  # noqa: BLE001 - recorded, raised below
                    record(k, s, None, "".join(traceback.format_exception_only(exc)))
        except _Inline:
            _inline(cfg, path, todo, record)
        finally:
            ex.close()
    else:
        _inline(cfg, path, todo, record)
    if failures:
        from demcal.errors import DemcalError

        raise DemcalError(f"{len(failures)} run(s) failed: " + "; ".join(failures))
    recs = [folder.get(k) for k in keys]
    return [r for r in recs if r is not None], len(todo)


class _Inline(Exception):
    """A one-worker pool: run in this process instead."""


def _inline(cfg: DesignConfig, path: str, todo: list, record: Any) -> None:
    for k, s in todo:
        try:
            record(k, s, run_one(path, cfg.design.preset, run_parameters(cfg, s)))
        except Exception as exc:  # noqa: BLE001 - recorded, raised by execute
            record(k, s, None, "".join(traceback.format_exception_only(exc)))


def reference_geometry(cfg: DesignConfig) -> dict[str, Any]:
    """The lab-unit geometry the reference blades have (the experiment file's
    ``test.tool_geometry`` over the defaults, or the study's override of it)."""
    from demcal.tools import blade_geometry_mm, geometry_to_mm

    base = _base_config(str(cfg.path(cfg.design.experiment)), cfg.design.preset)
    over = dict(cfg.design.overrides).get("test.tool_geometry", base.test.tool_geometry)
    return geometry_to_mm(blade_geometry_mm(**dict(over)))
