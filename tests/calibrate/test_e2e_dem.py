"""End to end with the DEM: a tiny campaign (few spheres, fast blade) through every stage.

Fast (default): one campaign on the local pool; the store holds every run it used, each done
with its curve, and the summary agrees with the store. Slow: the same campaign through the CLI
with a real ``kill -9`` of a worker during a run and of the whole campaign, a resume, and the
same campaign on a local Dask cluster: the store lost nothing and every run gives the same
numbers on both executors (the engine is deterministic).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from demcal.calibrate.campaign import Campaign
from demcal.calibrate.config import campaign_config_from_dict
from demcal.calibrate.store import Store
from demcal.cli.campaign import EXIT_TARGET_NOT_REACHED

from .conftest import write_toml
from .test_cli import _count, _wait, _worker_pids

ROOT = Path(__file__).resolve().parents[2]
SHEAR = ROOT / "examples" / "ftb_shear.toml"
COMPRESSION = ROOT / "examples" / "ftb_compression.toml"

pytestmark = pytest.mark.skipif(
    not (SHEAR.is_file() and COMPRESSION.is_file()), reason="experiment examples missing"
)


def tiny(tmp_path: Path, replicates: int = 2, small: bool = False) -> dict:
    """A tiny DEM campaign: a 16 mm bulb of ~120 spheres (~60 in the half), blade x80;
    ``small``: a 14 mm bulb of ~80 spheres, two levels per factor, fewer validation runs."""
    over = {
        "specimen.target_count": 80 if small else 120,
        "specimen.radius_mm": 1.0,
        "specimen.contact_radius_mm": 1.45,
        "specimen.shape": {
            "kind": "ftb",
            "major_axis_mm": 14.0 if small else 16.0,
            "minor_axis_mm": 13.0 if small else 15.0,
            "height_mm": 9.0 if small else 10.5,
        },
        "simulation.speed_factor": 80.0,
        "simulation.cache_dir": str(tmp_path / "cache"),
    }
    data = {
        "campaign": {
            "name": "tiny DEM",
            "seed": 1,
            "replicates": replicates,
            "replicate_at": ["center"],
        },
        "test": {"config": str(SHEAR), "preset": "quick", "target_N": 30.0, "overrides": over},
        "validation": {
            "compression_config": str(COMPRESSION),
            "compression_preset": "quick",
            "blades": ["flat", "arc"],
            "compression_index": "max_force_N",
            "measured": {"shear_flat_N": 30.0},
        },
        "factors": {
            "normal_stiffness_N_per_m3": {"low": 1e7, "high": 9e8, "levels": [5e7, 1e8, 5e8]},
            "bond_radius_mm": {"low": 1.2, "high": 2.0, "levels": [1.4, 1.6, 1.8]},
        },
        "stages": {
            "screening": {"center_points": 1},
            "steepest_ascent": {"max_steps": 3},
            "box_behnken": {"center_points": 1},
        },
        "execution": {"workers": 2},
    }
    if small:
        data["factors"]["normal_stiffness_N_per_m3"]["levels"] = [5e7, 1e8]
        data["factors"]["bond_radius_mm"]["levels"] = [1.4, 1.6]
        data["stages"]["single_factor"] = {"base_level": 2}
        data["stages"]["steepest_ascent"]["max_steps"] = 2
        data["validation"]["blades"] = ["flat"]
    return data


def _check_store(out: Path, summary: dict) -> dict[str, dict]:
    with Store(out) as st:
        slots = st.slots()
        runs = st.campaign_runs()
        stages = st.stages()
        curves = {r.id: st.load_curve(r) for r in runs if r.status == "done"}
    assert {k: v for k, v in summary["stages"].items()} == {k: v[0] for k, v in stages.items()}
    assert set(summary["stages"].values()) == {"done"}
    # every slot points at a stored run; every run is done, with its indices and curve
    assert {s.run.id for s in slots} == {r.id for r in runs}
    assert all(r.status == "done" for r in runs), [(r.stage, r.point, r.error) for r in runs]
    assert summary["runs_total"] == len(runs) and summary["runs_failed"] == 0
    for r in runs:
        c = curves[r.id]
        assert c is not None and c["force_N"].size > 10
        assert r.indices["max_force_N"] == pytest.approx(float(c["force_N"].max()), rel=1e-9)
    # the physics of each run (timings and logged warnings differ between executions)
    return {
        r.input_hash: {
            k: v for k, v in r.indices.items() if "wall_time" not in k and k != "warnings"
        }
        for r in runs
    }


def test_tiny_dem_campaign_every_stage(tmp_path):
    cfg = campaign_config_from_dict(tiny(tmp_path, replicates=1, small=True))
    s = Campaign(cfg, tmp_path / "out").run()
    _check_store(tmp_path / "out", s)
    # the confirmation run is a real DEM run at the optimum; its error to the target is stated
    assert s["simulated_N"] > 0 and s["relative_error"] == pytest.approx(
        abs(30.0 - s["simulated_N"]) / 30.0
    )
    v = s["validation"]
    assert set(v) == {"shear_flat", "compression"}
    assert v["shear_flat"]["simulated"] == pytest.approx(s["simulated_N"])  # same run
    # the compression's modulus (lab Eq. 2) and deformation beside the measured values; the
    # modulus defaults to the specimen material's, the lab's 7.93 MPa (Table 1)
    from demcal.calibrate.store import Store

    det = Store(tmp_path / "out").stages()["validation"][1]["compression_details"]
    assert set(det) == {"elastic_modulus", "elastic_modulus_slope", "deformation_at_rupture"}
    assert det["elastic_modulus"]["measured"] == pytest.approx(7.93)
    assert det["elastic_modulus"]["unit"] == "MPa"


@pytest.mark.slow
def test_tiny_dem_kill_resume_and_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    data = tiny(tmp_path, replicates=2)
    cfg_path = write_toml(tmp_path / "tiny.toml", data)
    out = tmp_path / "out"
    db = out / "campaign.sqlite"
    cmd = [
        sys.executable,
        "-m",
        "demcal",
        "run",
        str(cfg_path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-report",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        _wait(lambda: _count(db, "done") >= 3, 300, "3 DEM runs")
        _wait(lambda: _count(db, "running") >= 1, 300, "a run in flight")
        os.kill(_worker_pids(proc.pid)[0], signal.SIGKILL)  # a worker, mid-run
        n = _count(db, "done")
        _wait(lambda: _count(db, "done") >= n + 3, 300, "progress after the lost worker")
        _wait(lambda: _count(db, "running") >= 1, 300, "a run in flight")
        os.killpg(proc.pid, signal.SIGKILL)  # the whole campaign
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
    with Store(out) as st:
        done = {r.id: (r.finished_at, r.indices) for r in st.runs("done")}
        died = [r for r in st.runs() if r.error and "died" in r.error]
    assert died
    t0 = time.monotonic()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    # finished: 0 with the target reached, 3 without (this ~60-sphere model scatters too much
    # to promise the target; the exit code must agree with the summary)
    assert res.returncode in (0, EXIT_TARGET_NOT_REACHED), res.stdout + res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert (res.returncode == 0) == s["target_reached"]
    local = _check_store(out, s)
    with Store(out) as st:
        for r in st.runs("done"):
            if r.id in done:
                assert (r.finished_at, r.indices) == done[r.id]  # kept, not rerun
    assert time.monotonic() - t0 < 900
    # the same campaign on a local Dask cluster: same runs, same numbers
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        cfg = campaign_config_from_dict(data)
        s2 = Campaign(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address).run()
    dask = _check_store(tmp_path / "dask", s2)
    assert dask == local
    assert s2["calibrated"] == s["calibrated"]
