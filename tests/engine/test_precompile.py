"""The parallel cold-start compilation (engine/precompile.py): the signature table is the one
the engine really compiles, the text form of the types round-trips, the call graph orders
callees before callers, and a pool fills a cache from which a run compiles nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from numba import types

from demcal.engine import precompile as P
from demcal.engine.kernels.signatures import SIGNATURES


def _env(**extra: str) -> dict[str, str]:
    return dict(os.environ, **{P.ENV_SWITCH: "0"}, **extra)


def test_type_text_round_trips():
    for t in (
        types.int64,
        types.float64,
        types.boolean,
        types.Array(types.float64, 2, "C"),
        types.Array(types.boolean, 1, "C"),
        types.Array(types.int64, 1, "A"),
    ):
        assert P.decode_type(P.encode_type(t)) == t
    with pytest.raises(ValueError, match="no text form"):
        P.encode_type(types.literal(0))  # a literal would compile a second, useless overload
    ro = types.Array(types.float64, 1, "C", readonly=True)
    with pytest.raises(ValueError, match="read-only"):
        P.encode_type(ro)


def _harvest(**env: str) -> dict[str, list[tuple[str, ...]]]:
    cmd = [sys.executable, "-m", "demcal.engine.precompile", "--harvest"]
    out = subprocess.run(cmd, env=_env(**env), capture_output=True, text=True, check=True).stdout
    return {k: [tuple(s) for s in v] for k, v in json.loads(out.splitlines()[-1]).items()}


def test_signature_table_is_current():
    """A fresh process running the representative scene calls the kernels with the argument
    types of the table (regenerate it with ``python -m demcal.engine.precompile --write`` when
    this fails). With a warm cache only the kernels called from Python show their types (the
    callees come compiled inside them); the slow case below checks all of them."""
    got = _harvest()
    assert "demcal.engine.kernels.step:advance" in got
    assert {k: SIGNATURES.get(k) for k in got} == got


@pytest.mark.slow
def test_signature_table_is_current_with_callees(tmp_path):
    """The same from an empty cache: every kernel compiles, callees included (≈ 1 min)."""
    assert _harvest(NUMBA_CACHE_DIR=str(tmp_path)) == SIGNATURES


def test_call_graph_puts_callees_first():
    keys = set(SIGNATURES)
    step = "demcal.engine.kernels.step:"
    assert P.callees(step + "advance", keys) == {
        "demcal.engine.kernels.bonds:_bonds_blocked",
        "demcal.engine.kernels.contacts:_pairs_blocked",
        "demcal.engine.kernels.integration:_gather_kick_range",
        "demcal.engine.kernels.integration:_kick_drift_range",
        "demcal.engine.kernels.walls:_walls_range",
        "demcal.engine.kernels.walls:mesh_kinematics",
        "demcal.engine.kernels.walls:sum_wall_rows",
    }
    assert P.callees("demcal.engine.kernels.bonds:_bonds_blocked", keys) == {
        "demcal.engine.kernels.bonds:_bond_block_math",
        "demcal.engine.kernels.bonds:_bonds_range",
    }


@pytest.mark.slow
def test_pool_fills_the_cache_and_the_run_compiles_nothing(tmp_path):
    """From an empty cache: the pool (2 processes) compiles every kernel of the table; a second
    process then runs the representative scene without a single Numba compilation of an
    engine kernel, and finds the stamp (no second pool)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env.pop(P.ENV_SWITCH, None)
    first = (
        "from demcal.engine import precompile as P; import sys; sys.exit(0 if "
        "P.ensure_compiled(workers=2) else 1)"
    )
    subprocess.run([sys.executable, "-c", first], env=env, check=True)
    assert list(tmp_path.rglob("demcal-precompiled-*.stamp"))
    probe = """
import json
from numba.core import event
from demcal.engine import precompile as P
names = []
class L(event.Listener):
    def on_start(self, ev):
        names.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
ran = P.ensure_compiled(workers=2)
P.representative_run()
print(json.dumps([ran, names]))
"""
    out = subprocess.run(
        [sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True
    ).stdout
    ran, names = json.loads(out.splitlines()[-1])
    assert ran is False  # stamp found
    kernels = {k.split(":")[1] for k in SIGNATURES}
    assert not kernels & set(names), f"compiled again: {sorted(kernels & set(names))}"


def test_one_core_still_compiles_in_a_child_process(tmp_path, monkeypatch):
    """With one core the kernels are still compiled by a worker process, not in the run's own:
    kernels compiled in the running process gave other bits than the same kernels loaded from
    the cache (the contact records of the first step of the paper-size half bulb), so a first
    run on a one-core machine disagreed with every later run."""
    calls = []

    def fake_pool(table, workers):
        calls.append(workers)
        return {}

    monkeypatch.setenv(P.ENV_SWITCH, "1")
    monkeypatch.setattr(P, "_done_in_process", False)
    monkeypatch.setattr(P, "_cache_dir", lambda: tmp_path)
    monkeypatch.setattr(P, "compile_parallel", fake_pool)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert P.ensure_compiled() is True
    assert calls == [1]
    assert list(tmp_path.glob("demcal-precompiled-*.stamp"))  # later runs skip the pool


_FIRST_STEP = """
import hashlib, os, sys
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core, before the engine
from pathlib import Path
from demcal.experiments import TESTS, load_experiment_config
from demcal.experiments import _adapters as ad
cfg = load_experiment_config(Path(sys.argv[1]), preset="quick")
test = TESTS[cfg.test.kind](cfg)
spec, scale = test.specimen()
table = ad.material_table(cfg)
base = ad.base_mesh(cfg, spec)
sim = ad.new_simulation(
    cfg, spec, table, [base], ad.bond_parameters(cfg, scale), (0.0, 0.0, -cfg.si.gravity)
)
sim.run(steps=1)
st = sim.state
print("HASH", hashlib.sha1(st.velocities.tobytes() + sim._c_out.tobytes()).hexdigest())
"""


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity (Linux)")
def test_a_first_run_on_one_core_gives_the_bits_of_every_later_run(tmp_path):
    """On one core, a first run from an empty cache and a second run that loads the cache give
    the same contact records and velocities after one step of the quick half bulb (the bug: the
    first run compiled its kernels in its own process, and those gave other bits, from the first
    step's contacts on; docs/engine.md, "Cold start and the same numbers")."""
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[2] / "examples" / "ftb_shear.toml"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env["DEMCAL_CACHE_DIR"] = str(tmp_path / "demcal")
    env.pop(P.ENV_SWITCH, None)
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", _FIRST_STEP, str(cfg)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        runs.append([ln for ln in out.splitlines() if ln.startswith("HASH")][-1])
    assert runs[0] == runs[1]
