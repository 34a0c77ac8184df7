"""What one run is, and how a worker carries it out.

A :class:`RunTask` is a small picklable description (paths, preset, parameter values, seed), so
it travels to a process-pool worker or a Dask worker unchanged; :func:`execute` runs it there and
returns plain data (indices, curve arrays, wall time) or the error as text. The worker never
touches the store: the coordinating process records what comes back.

Two kinds of run:

``dem``
    A virtual texture-analyzer test of :mod:`demcal.experiments`:
    ``load_experiment_config(config, preset).with_parameters(params)`` then
    ``run_experiment``. ``params`` holds the six factor keys, ``seed`` and, for shear, ``blade``.
``function``
    A Python callable named ``"pkg.module:func"`` or ``"path/to/file.py:func"``, called as
    ``func(params, test, seed)`` and returning a dict of indices, optionally with a ``"curve"``
    entry (dict of arrays). For calibrating a model that is not demcal's DEM, and for testing the
    campaign logic against functions whose answer is known.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import logging
import math
import sys
import time
import traceback
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from demcal.errors import ParameterError


@dataclass(frozen=True)
class RunTask:
    """One run, as sent to a worker."""

    kind: str  # "dem" or "function"
    test: str  # "shear_flat", "shear_arc", "shear_oblique", "compression"
    params: dict[str, Any]
    seed: int
    index: str
    config_path: str | None = None
    preset: str | None = None
    function: str | None = None
    run_id: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def load_function(spec: str) -> Any:
    """Import ``"pkg.module:func"`` or ``"path/file.py:func"`` and return the callable."""
    return _load_function(spec)


@lru_cache(maxsize=32)
def _load_function(spec: str) -> Any:
    if ":" not in spec:
        raise ParameterError("test.function", spec, "'pkg.module:func' or 'path/file.py:func'")
    mod_name, _, attr = spec.rpartition(":")
    if mod_name.endswith(".py"):
        path = Path(mod_name)
        if not path.is_file():
            raise ParameterError("test.function", spec, "an existing Python file", None)
        name = "demcal_user_" + hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]
        if name in sys.modules:
            module = sys.modules[name]
        else:
            sp = importlib.util.spec_from_file_location(name, path)
            if sp is None or sp.loader is None:
                raise ParameterError("test.function", spec, "an importable Python file")
            module = importlib.util.module_from_spec(sp)
            sys.modules[name] = module
            sp.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(mod_name)
        except ImportError as exc:
            raise ParameterError("test.function", spec, "an importable module", str(exc)) from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ParameterError("test.function", spec, f"a callable named {attr!r} in {mod_name}")
    return fn


class _Capture(logging.Handler):
    """Collects the warnings a run logs, so they are stored with it instead of being printed
    by the worker (where they would interleave with the progress display)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = f"{record.name}: {record.getMessage()}"
        if msg not in self.messages and len(self.messages) < 50:
            self.messages.append(msg)


def execute(task: RunTask) -> dict[str, Any]:
    """Run ``task`` (in a worker) and return ``{"ok", "indices", "curve", "wall_time_s",
    "error"}``. Exceptions are caught and returned as text so that every failure reaches the
    store, whatever its type; a response index that is not finite is a failure (divergence).
    Warnings the run logs are returned in ``indices["warnings"]`` (and not printed)."""
    root = logging.getLogger()
    cap = _Capture()
    root.addHandler(cap)
    old_level = root.level
    if root.level > logging.WARNING or root.level == logging.NOTSET:
        root.setLevel(logging.WARNING)
    try:
        out = _execute(task)
    finally:
        root.removeHandler(cap)
        root.setLevel(old_level)
    if out["ok"] and cap.messages:
        out["indices"]["warnings"] = cap.messages
    elif cap.messages:
        out["warnings"] = cap.messages
    return out


def _execute(task: RunTask) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        if task.kind == "dem":
            indices, curve = _run_dem(task)
        elif task.kind == "function":
            indices, curve = _run_function(task)
        else:
            raise ParameterError("task.kind", task.kind, "'dem' or 'function'")
        # the run's index, and every index a multi-response campaign reads from this test
        for name in dict.fromkeys([task.index, *task.extra.get("require", ())]):
            if name not in indices:
                raise KeyError(
                    f"the run returned no index {name!r} (it has: {', '.join(sorted(indices))})"
                )
            value = indices[name]
            if value is None:  # a result, not an accident: the same inputs give it again
                return {
                    "ok": False,
                    "retry": False,
                    "indices": _plain(indices),
                    "curve": curve,
                    "wall_time_s": time.perf_counter() - t0,
                    "error": (
                        f"ValueError: index {name} is undefined for this run (None): the test "
                        "did not produce it (e.g. no rupture within the travel); not retried "
                        "(the same inputs and seed give the same curve, kept in the store)"
                    ),
                }
            if not math.isfinite(float(value)):
                raise FloatingPointError(f"index {name} = {value} (the run diverged)")
        return {
            "ok": True,
            "indices": _plain(indices),
            "curve": curve,
            "wall_time_s": time.perf_counter() - t0,
            "error": None,
        }
    except Exception as exc:  # noqa: BLE001 — every failure is recorded, not raised
        tb = traceback.format_exc(limit=4)
        return {
            "ok": False,
            "indices": None,
            "curve": None,
            "wall_time_s": time.perf_counter() - t0,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": tb,
        }


def _run_dem(task: RunTask) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    from demcal.experiments import load_experiment_config, run_experiment

    cfg = load_experiment_config(task.config_path, preset=task.preset)
    cfg = cfg.with_parameters(dict(task.params))
    res = run_experiment(cfg, progress=None)
    curve = {k: np.asarray(v, dtype=float) for k, v in (res.curve or {}).items()}
    indices = dict(res.indices)
    if (res.parameters or {}).get("specimen") is not None:
        # the specimen's provenance (scan or shape, counts, surface repairs), stored with the
        # run's indices so the campaign report can state it
        indices["specimen"] = res.parameters["specimen"]
    return indices, curve


def _run_function(task: RunTask) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    fn = load_function(task.function)
    out = fn(dict(task.params), task.test, int(task.seed))
    if not isinstance(out, dict):
        raise TypeError(f"{task.function} returned {type(out).__name__}, expected a dict")
    out = dict(out)
    curve = out.pop("curve", None)
    if curve is not None:
        curve = {k: np.asarray(v, dtype=float) for k, v in curve.items()}
    return out, curve


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        out[str(k)] = v
    return out
