"""The campaign store: an SQLite database in the output folder, curves as NPZ files beside it.

Layout of ``DIR``::

    DIR/campaign.sqlite        the database (WAL journal)
    DIR/curves/<hash16>.npz    one force-time curve per finished run (``np.savez``)
    DIR/campaign.toml          the campaign file as given (copy, for the record)

Tables
------
``runs``  — one row per distinct simulation, keyed by its input hash:
    ``id, stage, point, test, params (JSON), inputs (JSON), input_hash (unique), seed,
    status (pending|running|done|failed), indices (JSON), error (of the last failed attempt;
    kept when a retry succeeds), attempts, created_at,
    started_at, finished_at, wall_time_s, version, curve_path``.
    ``stage`` and ``point`` say where the run was first asked for; later requests of identical
    inputs (another stage, a changed config) reuse the row.
``slots`` — the campaign's view: ``(stage, label, test, replicate) -> run_id``. A stage writes
    its slots when it plans; they are what status and the report read.
``stages`` — ``name, status, decision (JSON), updated_at``: what each stage decided and why.
``meta``  — key/value: config JSON and hash, demcal version, created_at, wall time.

Input hash
----------
``sha256`` of the canonical JSON (sorted keys, no whitespace) of ``{"inputs": <fully resolved
run inputs>, "demcal": "<major>.<minor>"}``. The resolved inputs are the complete experiment
config after the parameters were applied (``cfg.with_parameters(...).model_dump(mode="json")``)
or, for a Python callable, the callable's name with the parameters, test and seed. Version
policy: a patch release of demcal (0.1.0 → 0.1.1) promises the same numbers, so runs are reused
across it; a minor or major release changes the hash and runs are done again.

Durability
----------
Only the coordinating process writes, and only one per folder: :meth:`Campaign.run` opens the
store with ``runner=True``, which holds ``DIR/campaign.lock`` (:mod:`demcal.calibrate.lock`).
Each state change is its own transaction (``with self._db:``), and the NPZ is written to a
temporary name and renamed before the row that points to it is committed, so a ``kill -9`` loses
at most the runs that were in flight; they are found as ``running`` on the next open and set
back to ``pending``.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from demcal import __version__
from demcal.calibrate.lock import FolderLock, check_free
from demcal.errors import InputFileError
from demcal.results.campaign import (  # the read side
    DB_NAME,
    RunRecord,
    Slot,
    load_curve,
    run_from_row,
)

STATUSES = ("pending", "running", "done", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    stage TEXT NOT NULL,
    point TEXT NOT NULL,
    test TEXT NOT NULL,
    params TEXT NOT NULL,
    inputs TEXT NOT NULL,
    input_hash TEXT NOT NULL UNIQUE,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('pending','running','done','failed')),
    indices TEXT,
    error TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    wall_time_s REAL,
    version TEXT NOT NULL,
    curve_path TEXT
);
CREATE TABLE IF NOT EXISTS slots (
    stage TEXT NOT NULL,
    label TEXT NOT NULL,
    test TEXT NOT NULL,
    replicate INTEGER NOT NULL,
    run_id INTEGER NOT NULL REFERENCES runs(id),
    ord INTEGER NOT NULL,
    PRIMARY KEY (stage, label, test, replicate)
);
CREATE TABLE IF NOT EXISTS stages (
    name TEXT PRIMARY KEY,
    status TEXT NOT NULL,
    decision TEXT,
    updated_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
"""


def version_policy(version: str = __version__) -> str:
    """The part of demcal's version that enters the input hash: ``major.minor``."""
    parts = version.split(".")
    return ".".join(parts[:2])


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace; floats in Python's shortest round-trip form."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def input_hash(inputs: dict[str, Any], version: str = __version__) -> str:
    """sha256 hex digest of the canonical JSON of ``inputs`` plus the version policy."""
    doc = {"inputs": inputs, "demcal": version_policy(version)}
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


class Store:
    """The SQLite store of one campaign folder. Open it with ``Store(out_dir)``.

    All methods commit before they return. Use from the coordinating process only.

    ``runner=True`` (what :meth:`Campaign.run` opens) first takes the folder's lock
    (:mod:`demcal.calibrate.lock`: one runner per folder, a second one is refused with
    :class:`~demcal.calibrate.lock.FolderLocked` naming the holder) and releases it in
    :meth:`close`. :meth:`recover` is refused while another, live runner holds the folder (it
    sets runs left ``running`` back to ``pending``: under a live runner that would run them
    twice, which is how two runners on one folder ran 73 of 80 runs twice). Readers
    (``demcal status``, ``demcal report``) open the store without the lock.
    """

    def __init__(self, out_dir: str | Path, *, create: bool = True, runner: bool = False):
        self.dir = Path(out_dir)
        path = self.dir / DB_NAME
        if not create and not path.is_file():
            raise InputFileError(str(self.dir), f"no campaign store here ({DB_NAME} missing)")
        self.dir.mkdir(parents=True, exist_ok=True)
        self.lock: FolderLock | None = FolderLock(self.dir).acquire() if runner else None
        try:
            self._open(path)
        except BaseException:
            if self.lock is not None:
                self.lock.release()
            raise

    def _open(self, path: Path) -> None:
        (self.dir / "curves").mkdir(exist_ok=True)
        self.path = path
        self._db = sqlite3.connect(str(path), timeout=30.0, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute("PRAGMA foreign_keys=ON")
        for stmt in _SCHEMA.strip().split(";"):
            if stmt.strip():
                self._db.execute(stmt)

    # ------------------------------------------------------------------ plumbing
    class _Tx:
        def __init__(self, db: sqlite3.Connection):
            self.db = db

        def __enter__(self) -> sqlite3.Connection:
            self.db.execute("BEGIN IMMEDIATE")
            return self.db

        def __exit__(self, et, ev, tb) -> None:
            self.db.execute("COMMIT" if et is None else "ROLLBACK")

    def _tx(self) -> Store._Tx:
        return Store._Tx(self._db)

    def close(self) -> None:
        try:
            self._db.close()
        finally:
            if self.lock is not None:
                self.lock.release()
                self.lock = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @staticmethod
    def _decode(row: sqlite3.Row) -> RunRecord:
        return run_from_row(row)

    # ------------------------------------------------------------------ meta
    def set_meta(self, key: str, value: Any) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO meta(key, value) VALUES (?, ?) "
                "ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                (key, json.dumps(value)),
            )

    def get_meta(self, key: str, default: Any = None) -> Any:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return json.loads(row["value"]) if row else default

    # ------------------------------------------------------------------ runs
    def recover(self) -> int:
        """Set runs left ``running`` by a killed process back to ``pending``; return how many.

        Refused (:class:`~demcal.calibrate.lock.FolderLocked`) on a store opened without the
        lock while a live runner holds the folder: its ``running`` runs are running."""
        if self.lock is None:
            check_free(self.dir)
        with self._tx() as db:
            cur = db.execute(
                "UPDATE runs SET status = 'pending', started_at = NULL WHERE status = 'running'"
            )
            return cur.rowcount

    def request(
        self,
        *,
        stage: str,
        label: str,
        test: str,
        replicate: int,
        params: dict[str, Any],
        inputs: dict[str, Any],
        seed: int,
        ord: int = 0,
    ) -> tuple[RunRecord, bool]:
        """Ask for a run: the row with the same input hash if there is one, else a new pending
        row. The slot ``(stage, label, test, replicate)`` is pointed at it. Returns the run and
        whether it was reused (existed before)."""
        h = input_hash(inputs)
        now = time.time()
        with self._tx() as db:
            row = db.execute("SELECT * FROM runs WHERE input_hash = ?", (h,)).fetchone()
            reused = row is not None
            if row is None:
                db.execute(
                    "INSERT INTO runs(stage, point, test, params, inputs, input_hash, seed, "
                    "status, attempts, created_at, version) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                    (
                        stage,
                        label,
                        test,
                        canonical_json(params),
                        canonical_json(inputs),
                        h,
                        int(seed),
                        "pending",
                        0,
                        now,
                        __version__,
                    ),
                )
                row = db.execute("SELECT * FROM runs WHERE input_hash = ?", (h,)).fetchone()
            db.execute(
                "INSERT INTO slots(stage, label, test, replicate, run_id, ord) "
                "VALUES (?,?,?,?,?,?) ON CONFLICT(stage, label, test, replicate) "
                "DO UPDATE SET run_id = excluded.run_id, ord = excluded.ord",
                (stage, label, test, int(replicate), row["id"], int(ord)),
            )
        return self._decode(row), reused

    def mark_running(self, run_id: int) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE runs SET status = 'running', started_at = ?, attempts = attempts + 1 "
                "WHERE id = ?",
                (time.time(), run_id),
            )

    def mark_done(
        self,
        run_id: int,
        indices: dict[str, Any],
        curve: dict[str, np.ndarray] | None,
        wall_time_s: float,
    ) -> None:
        """Record a finished run: curve NPZ first (atomic rename), then the row."""
        curve_rel = None
        if curve:
            row = self._db.execute("SELECT input_hash FROM runs WHERE id = ?", (run_id,)).fetchone()
            curve_rel = f"curves/{row['input_hash'][:16]}.npz"
            final = self.dir / curve_rel
            tmp = final.with_suffix(".tmp.npz")
            np.savez(tmp, **{k: np.asarray(v) for k, v in curve.items()})
            os.replace(tmp, final)
        with self._tx() as db:
            db.execute(
                "UPDATE runs SET status = 'done', indices = ?, finished_at = ?, "
                "wall_time_s = ?, curve_path = ?, version = ? WHERE id = ?",
                (
                    canonical_json(_jsonable(indices)),
                    time.time(),
                    float(wall_time_s),
                    curve_rel,
                    __version__,
                    run_id,
                ),
            )

    def mark_undefined(
        self,
        run_id: int,
        error: str,
        indices: dict[str, Any],
        curve: dict[str, np.ndarray] | None,
        wall_time_s: float,
    ) -> None:
        """Record a run that finished without the index it was run for (e.g. no rupture within
        the travel): ``failed`` at once, with its indices and curve kept (a retry would give the
        same curve)."""
        self.mark_done(run_id, indices, curve, wall_time_s)
        with self._tx() as db:
            db.execute("UPDATE runs SET status = 'failed', error = ? WHERE id = ?", (error, run_id))

    def mark_failed(self, run_id: int, error: str, *, final: bool) -> None:
        """Record a failed attempt: ``failed`` if no retry is left, else back to ``pending``."""
        with self._tx() as db:
            db.execute(
                "UPDATE runs SET status = ?, error = ?, finished_at = ? WHERE id = ?",
                ("failed" if final else "pending", error, time.time(), run_id),
            )

    def reset_failed(self) -> int:
        """Give failed runs another chance (``--retry-failed``): back to pending, attempts 0."""
        with self._tx() as db:
            return db.execute(
                "UPDATE runs SET status = 'pending', attempts = 0 WHERE status = 'failed'"
            ).rowcount

    def run(self, run_id: int) -> RunRecord:
        row = self._db.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        return self._decode(row)

    def runs(self, status: str | None = None) -> list[RunRecord]:
        if status is None:
            rows = self._db.execute("SELECT * FROM runs ORDER BY id").fetchall()
        else:
            rows = self._db.execute(
                "SELECT * FROM runs WHERE status = ? ORDER BY id", (status,)
            ).fetchall()
        return [self._decode(r) for r in rows]

    def load_curve(self, run: RunRecord) -> dict[str, np.ndarray] | None:
        return load_curve(self.dir, run)

    # ------------------------------------------------------------------ slots
    def clear_slots(self, stage: str) -> None:
        with self._tx() as db:
            db.execute("DELETE FROM slots WHERE stage = ?", (stage,))

    def slots(self, stage: str | None = None) -> list[Slot]:
        q = (
            "SELECT s.stage AS s_stage, s.label, s.test AS s_test, s.replicate, r.* "
            "FROM slots s JOIN runs r ON r.id = s.run_id "
        )
        if stage is None:
            rows = self._db.execute(q + "ORDER BY s.rowid").fetchall()
        else:
            rows = self._db.execute(q + "WHERE s.stage = ? ORDER BY s.ord, s.rowid", (stage,))
        return [
            Slot(r["s_stage"], r["label"], r["s_test"], r["replicate"], self._decode(r))
            for r in rows
        ]

    def campaign_runs(self) -> list[RunRecord]:
        """The distinct runs the current campaign's slots point at."""
        rows = self._db.execute(
            "SELECT DISTINCT r.* FROM runs r JOIN slots s ON r.id = s.run_id ORDER BY r.id"
        ).fetchall()
        return [self._decode(r) for r in rows]

    # ------------------------------------------------------------------ stages
    def set_stage(self, name: str, status: str, decision: dict[str, Any] | None = None) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO stages(name, status, decision, updated_at) VALUES (?,?,?,?) "
                "ON CONFLICT(name) DO UPDATE SET status = excluded.status, "
                "decision = excluded.decision, updated_at = excluded.updated_at",
                (
                    name,
                    status,
                    canonical_json(_jsonable(decision)) if decision is not None else None,
                    time.time(),
                ),
            )

    def stage(self, name: str) -> tuple[str, dict[str, Any] | None] | None:
        row = self._db.execute("SELECT * FROM stages WHERE name = ?", (name,)).fetchone()
        if row is None:
            return None
        return row["status"], json.loads(row["decision"]) if row["decision"] else None

    def stages(self) -> dict[str, tuple[str, dict[str, Any] | None]]:
        rows = self._db.execute("SELECT * FROM stages ORDER BY rowid").fetchall()
        return {
            r["name"]: (r["status"], json.loads(r["decision"]) if r["decision"] else None)
            for r in rows
        }

    def clear_stages(self) -> None:
        with self._tx() as db:
            db.execute("DELETE FROM stages")
            db.execute("DELETE FROM slots")

    def counts(self, runs: Iterable[RunRecord] | None = None) -> dict[str, int]:
        """Number of runs per status (of the campaign's slots by default)."""
        out = {s: 0 for s in STATUSES}
        for r in self.campaign_runs() if runs is None else runs:
            out[r.status] += 1
        return out


def _jsonable(obj: Any) -> Any:
    """NumPy scalars and arrays to plain Python for JSON; NaN/inf kept as floats."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
