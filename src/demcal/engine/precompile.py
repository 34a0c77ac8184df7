"""Cold start: compile the engine's kernels in parallel processes into Numba's on-disk cache.

A first run compiles every kernel it calls, one after another in one process (≈ 55 s on the
2-core dev machine, docs/engine.md "Cold start"). The kernels form a call graph (``advance``
calls ``_bonds_blocked``, which calls ``_bond_block_math``, ...) and each caller needs its callees
compiled first, but kernels on different branches are independent. :func:`ensure_compiled`
(called by the first :class:`~demcal.engine.Simulation` of a process) compiles them in a pool
of worker processes, each kernel as soon as its callees are in the cache, for the argument
types in :data:`demcal.engine.kernels.signatures.SIGNATURES` (the types the engine passes; a
test keeps that table current). The run itself then loads everything from the cache.

It is an optimisation only: a kernel compiled for other types, a pool that cannot start or a
cache that cannot be written leaves the run to compile what it needs itself, as before. A stamp
file next to the cache (keyed by the Numba version, the CPU and the stamp the kernels' cache
entries carry: the contents of every kernel module, this table included)
makes later processes skip it; a lock file makes concurrent first runs (campaign workers) wait
for one pool instead of starting one each. ``DEMCAL_PRECOMPILE=0`` switches it off.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: environment switch: "0" disables the parallel precompilation
ENV_SWITCH = "DEMCAL_PRECOMPILE"

_done_in_process = False


# ---------------------------------------------------------------- signature (de)serialisation
def encode_type(t: Any) -> str:
    """A Numba argument type as text: ``float64``, ``bool``, ``array(float64, 2, C)``.
    Raises ValueError for types the table does not describe (literals, tuples, ...)."""
    from numba import types

    if isinstance(t, types.Array) and not isinstance(t, types.Literal):
        if not t.mutable or not t.aligned:
            raise ValueError(f"array type {t} (read-only or unaligned)")
        return f"array({t.dtype}, {t.ndim}, {t.layout})"
    if isinstance(t, types.Boolean | types.Integer | types.Float) and not isinstance(
        t, types.Literal
    ):
        return str(t)
    raise ValueError(f"argument type {t!r} has no text form here")


def decode_type(text: str) -> Any:
    """Inverse of :func:`encode_type`."""
    import numpy as np
    from numba import from_dtype, types

    text = text.strip()
    if text.startswith("array(") and text.endswith(")"):
        dt, nd, layout = (p.strip() for p in text[6:-1].split(","))
        return types.Array(from_dtype(np.dtype(dt)), int(nd), layout)
    return from_dtype(np.dtype(text))


def encode_signature(sig: Iterable[Any]) -> tuple[str, ...]:
    return tuple(encode_type(t) for t in sig)


# ---------------------------------------------------------------- the kernels and their graph
def _dispatcher(key: str) -> Any:
    mod, name = key.split(":")
    return getattr(importlib.import_module(mod), name)


def callees(key: str, keys: Iterable[str]) -> set[str]:
    """The kernels among ``keys`` that kernel ``key`` calls (the Numba dispatchers its code
    names as globals)."""
    from numba.core.registry import CPUDispatcher

    fn = _dispatcher(key).py_func
    found = set()
    for name in fn.__code__.co_names:
        obj = fn.__globals__.get(name)
        if isinstance(obj, CPUDispatcher):
            k = f"{obj.py_func.__module__}:{obj.py_func.__name__}"
            if k in keys and k != key:
                found.add(k)
    return found


def _serve() -> None:
    """Worker loop (a ``python -c`` process of :func:`compile_parallel`): each stdin line is a JSON
    [key, signatures]; compile it (its callees come from the cache), answer one JSON line
    [key, seconds] or [key, null, error]."""
    import sys

    for line in sys.stdin:
        key, sigs = json.loads(line)
        t0 = time.perf_counter()
        try:
            disp = _dispatcher(key)
            for sig in sigs:
                disp.compile(tuple(decode_type(t) for t in sig))
            reply = [key, time.perf_counter() - t0]
        except Exception as exc:  # reported to the parent, which goes on without it
            reply = [key, None, f"{type(exc).__name__}: {exc}"]
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


def compile_parallel(table: dict[str, list[tuple[str, ...]]], workers: int) -> dict[str, float]:
    """Compile every kernel of ``table`` (key "module:function" → signatures) in ``workers``
    worker processes (fresh interpreters: nothing of the caller's ``__main__`` runs there),
    each kernel as soon as its callees are done. Returns seconds per kernel compiled."""
    import selectors
    import subprocess
    import sys

    keys = set(table)
    deps = {k: callees(k, keys) for k in keys}
    # critical-path order. A kernel's cost: its bytecode plus that of everything it calls
    # (Numba links the callees in and optimises them again with the caller); its rank: its
    # cost plus the largest rank among its callers. The highest ranks go first, so the chain
    # that ends at the step kernel starts early.
    cost: dict[str, int] = {}
    rank: dict[str, int] = {}

    def _cost(k: str) -> int:
        if k not in cost:
            own = len(_dispatcher(k).py_func.__code__.co_code)
            cost[k] = own + sum(_cost(c) for c in deps[k])
        return cost[k]

    def _rank(k: str) -> int:
        if k not in rank:
            rank[k] = _cost(k) + max((_rank(c) for c in keys if k in deps[c]), default=0)
        return rank[k]

    env = dict(os.environ, **{ENV_SWITCH: "0"})
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", "from demcal.engine.precompile import _serve; _serve()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(workers)
    ]
    sel = selectors.DefaultSelector()
    for p in procs:
        sel.register(p.stdout, selectors.EVENT_READ, p)
    idle = list(procs)
    busy: dict[Any, str] = {}
    done: set[str] = set()
    times: dict[str, float] = {}
    todo = set(keys)
    t_pool = time.perf_counter()
    try:
        while todo or busy:
            ready = sorted((k for k in todo if deps[k] <= done), key=lambda k: (-_rank(k), k))
            while ready and idle:
                k = ready.pop(0)
                p = idle.pop()
                p.stdin.write(json.dumps([k, table[k]]) + "\n")
                p.stdin.flush()
                busy[p] = k
                todo.discard(k)
            if not busy:
                raise RuntimeError(f"kernel call graph has a cycle among {sorted(todo)}")
            for sk, _ in sel.select():
                p = sk.data
                line = p.stdout.readline()
                if not line:
                    raise RuntimeError(f"compile worker exited (code {p.wait()})")
                reply = json.loads(line)
                if reply[1] is None:
                    log.warning("precompiling %s failed: %s", reply[0], reply[2])
                else:
                    times[reply[0]] = reply[1]
                    log.debug(
                        "compiled %s: %.2f s, done at %.2f s",
                        reply[0],
                        reply[1],
                        time.perf_counter() - t_pool,
                    )
                done.add(busy.pop(p))
                idle.append(p)
    finally:
        for p in procs:
            p.stdin.close()
        for p in procs:
            p.wait()
    return times


# ---------------------------------------------------------------- once per cache
def _stamp_key(table: dict[str, list[tuple[str, ...]]]) -> str:
    import llvmlite.binding as llvm
    import numba

    h = hashlib.sha256()
    h.update(numba.__version__.encode())
    h.update(llvm.get_host_cpu_name().encode())
    h.update(llvm.get_host_cpu_features().flatten().encode())
    h.update(repr(sorted(table.items())).encode())
    # the stamp the kernels' cache entries carry (contents of every kernel module, this table
    # included: kernels/__init__.py); a kernel outside that package: its file's size and time
    from demcal.engine import kernels

    h.update(str(kernels._STAMP or kernels._package_stamp()).encode())
    for mod in sorted({k.split(":")[0] for k in table}):
        if not mod.startswith("demcal.engine.kernels"):
            st = os.stat(importlib.import_module(mod).__file__ or "")
            h.update(f"{mod}:{st.st_mtime_ns}:{st.st_size}".encode())
    return h.hexdigest()[:16]


def _cache_dir() -> Path | None:
    """The folder where Numba caches the engine's step kernel (None if it is not cached)."""
    from demcal.engine.kernels.step import advance

    cache = getattr(advance, "_cache", None)
    path = getattr(cache, "_cache_path", None)
    return Path(path) if path else None


def ensure_compiled(workers: int | None = None) -> bool:
    """Compile the engine's kernels in parallel into the cache unless that was done for this
    Numba, CPU and source already. Returns True when this call ran the pool. Never raises: on
    any failure the run compiles in-process as without it.

    With one core the pool has one worker: nothing is gained in time, but the run then executes
    the kernels as loaded from the cache, like every later run. Kernels compiled in the running
    process do not always give the same bits: measured on the paper-size half bulb, the contact
    records of the first step differed (docs/engine.md, "Cold start and the same numbers")."""
    global _done_in_process
    if _done_in_process or os.environ.get(ENV_SWITCH, "1") == "0":
        return False
    _done_in_process = True
    if workers is None:
        cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        workers = min(len(cores) if cores else (os.cpu_count() or 1), 8)
    n = workers
    if n < 1:
        return False
    try:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock, concurrent first runs may compile twice
            fcntl = None

        from demcal.engine.kernels.signatures import SIGNATURES

        folder = _cache_dir()
        if folder is None:
            return False
        folder.mkdir(parents=True, exist_ok=True)
        stamp = folder / f"demcal-precompiled-{_stamp_key(SIGNATURES)}.stamp"
        if stamp.exists():
            return False
        with open(folder / "demcal-precompile.lock", "w") as lock:
            if fcntl is not None:
                fcntl.flock(lock, fcntl.LOCK_EX)  # a concurrent first run compiles; wait for it
            if stamp.exists():
                return False
            t0 = time.perf_counter()
            times = compile_parallel(SIGNATURES, n)
            stamp.write_text(
                "".join(f"{k} {s:.2f}\n" for k, s in sorted(times.items(), key=lambda x: -x[1]))
            )
        log.info(
            "compiled %d kernels in %d processes in %.1f s (cache %s)",
            len(times),
            n,
            time.perf_counter() - t0,
            folder,
        )
        return True
    except Exception as exc:  # an optimisation only: the run compiles what it needs itself
        log.warning("parallel kernel compilation skipped: %s: %s", type(exc).__name__, exc)
        return False


# ---------------------------------------------------------------- the table
def representative_run() -> None:
    """A small bonded specimen compressed between a floor and a moving plate (meshes, bonds
    that break, contacts, list rebuilds): it calls every kernel a DEM test calls."""
    import numpy as np

    from demcal.engine.simulation import Simulation
    from demcal.engine.state import ParticleState
    from demcal.engine.walls import LinearMotion, TriangleMesh
    from demcal.materials import BondParameters, Interaction, Material, MaterialTable

    mat = Material("m", youngs_modulus=1e7, poisson_ratio=0.3, density=1000.0)
    table = MaterialTable(
        [mat],
        {("m", "m"): Interaction(restitution=0.4, static_friction=0.5, rolling_friction=0.05)},
    )
    g = np.arange(3) * 2.0e-3
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) + 1.0e-3
    state = ParticleState.create(
        pos, np.full(len(pos), 1.0e-3), contact_radius=np.full(len(pos), 1.2e-3), material="m",
        materials=table,
    )  # fmt: skip
    sq = np.array([[-0.02, -0.02, 0.0], [0.02, -0.02, 0.0], [0.02, 0.02, 0.0], [-0.02, 0.02, 0.0]])
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    top = sq + (0.0, 0.0, 6.0e-3)
    walls = [
        TriangleMesh(sq, tri, material="m", name="floor"),
        TriangleMesh(top, tri, material="m", name="plate", motion=LinearMotion((0.0, 0.0, -1.0))),
    ]
    bonds = BondParameters(
        normal_stiffness=1e9, shear_stiffness=5e8, critical_normal_stress=2e5,
        critical_shear_stress=2e5, radius=0.8e-3,
    )  # fmt: skip
    sim = Simulation(state, table, walls=walls, bonds=bonds, bond_formation_time=0.0)
    sim.run(steps=400)


def harvest() -> dict[str, list[tuple[str, ...]]]:
    """Run :func:`representative_run` and return the signature of every engine kernel it
    compiled or loaded (in a fresh process: nothing else compiled; with an empty cache: a
    kernel loaded from the cache brings its callees compiled inside it, so they do not show)."""
    import sys

    from numba.core.registry import CPUDispatcher

    representative_run()
    table: dict[str, list[tuple[str, ...]]] = {}
    for name, mod in sorted(sys.modules.items()):
        if not name.startswith("demcal.engine.kernels") or mod is None:
            continue
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.signatures:
                key = f"{obj.py_func.__module__}:{obj.py_func.__name__}"
                table[key] = sorted({encode_signature(s) for s in obj.signatures})
    return dict(sorted(table.items()))


def table_source(table: dict[str, list[tuple[str, ...]]]) -> str:
    """``kernels/signatures.py`` for ``table``."""
    lines = [
        '"""The argument types the engine compiles its kernels for (generated by',
        "``python -m demcal.engine.precompile --write``; ``tests/engine/test_precompile.py``",
        'fails when it is out of date). Read by :mod:`demcal.engine.precompile`."""',
        "",
        "SIGNATURES: dict[str, list[tuple[str, ...]]] = {",
    ]
    for key, sigs in table.items():
        lines.append(f"    {json.dumps(key)}: [")
        for sig in sigs:
            lines.append("        (")
            lines += [f"            {json.dumps(t)}," for t in sig]
            lines.append("        ),")
        lines.append("    ],")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _main(argv: list[str] | None = None) -> int:
    import argparse
    import subprocess
    import sys

    ap = argparse.ArgumentParser(prog="python -m demcal.engine.precompile")
    ap.add_argument("--harvest", action="store_true", help="print the table as JSON")
    ap.add_argument("--write", action="store_true", help="regenerate kernels/signatures.py")
    args = ap.parse_args(argv)
    if args.harvest:
        print(json.dumps(harvest()))
    elif args.write:
        import tempfile

        # an empty cache: kernels loaded from a cache bring their callees inside them, and
        # only a compilation shows the callees' own signatures
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, **{ENV_SWITCH: "0", "NUMBA_CACHE_DIR": cache})
            cmd = [sys.executable, "-m", "demcal.engine.precompile", "--harvest"]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        table = {k: [tuple(s) for s in v] for k, v in json.loads(out.splitlines()[-1]).items()}
        path = Path(__file__).parent / "kernels" / "signatures.py"
        path.write_text(table_source(table))
        print(f"wrote {path}: {len(table)} kernels")
    else:
        print("compiled" if ensure_compiled() else "nothing to do (cached or disabled)")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
