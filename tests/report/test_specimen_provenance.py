"""Specimen provenance in the campaign report (issue 13, item 5): how the specimen was made
(scan file or parametric shape), its sphere and bond counts, and what was repaired in a scan.

The chain: the experiment records the built specimen's provenance
(``demcal.experiments._adapters.specimen_provenance``, in ``result.parameters["specimen"]``), a
campaign run stores it with its indices (``demcal.calibrate.evaluate``), the report reads it
through :meth:`demcal.results.CampaignResults.specimens`.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from demcal.report.html import write_report
from demcal.results import FACTORS, CampaignResults

from .conftest import SCAN_PROVENANCE, make_campaign


def _rows(paths) -> list[dict]:
    return json.loads((paths["tables"] / "specimen.json").read_text())["rows"]


def test_report_states_a_scanned_specimen_and_its_repairs(campaign_dir) -> None:
    paths = write_report(campaign_dir)
    rows = _rows(paths)
    assert [r["test"] for r in rows] == ["shear_flat", "shear_arc", "shear_oblique", "compression"]
    for r in rows:
        assert "scanned surface scan.stl" in r["made from"]
        assert "specimen config specimen_scan.toml" in r["made from"]
        assert r["shape"] == "mesh"
        assert (r["spheres (built)"], r["bonds (built)"]) == (2140, 9321)
        assert r["surface repairs"] == SCAN_PROVENANCE["surface_repairs_text"]
    assert rows[0]["spheres in the test"] == 1070  # the shear test's half
    assert rows[-1]["spheres in the test"] == 2140
    md = paths["markdown"].read_text()
    inputs = md[md.index("## 1. Inputs") : md.index("## 7.")]
    assert "### Specimen provenance" in inputs
    line = next(x for x in inputs.splitlines() if x.startswith("Specimen of "))
    assert "shear_flat, shear_arc, shear_oblique, compression" in line
    assert "2140 spheres, 9321 bonds as built (packing seed 1)" in line
    assert "surface repairs: 1 non-finite vertices (5 faces dropped); 1 holes filled" in line
    assert 'id="specimen"' in paths["html"].read_text()


def test_parametric_shape_clean_scan_and_unrecorded_provenance(tmp_path) -> None:
    parametric = dict(SCAN_PROVENANCE, shape="ftb", scan=None, surface_repairs=None)
    parametric["surface_repairs_text"] = "none (parametric shape)"
    rows = _rows(write_report(make_campaign(tmp_path / "p", provenance=parametric)))
    assert rows[0]["made from"].startswith("parametric shape 'ftb'")
    assert rows[0]["surface repairs"] == "none (parametric shape, closed by construction)"
    clean = dict(SCAN_PROVENANCE, surface_repairs_text="nothing")
    clean["surface_repairs"] = dict.fromkeys(SCAN_PROVENANCE["surface_repairs"], 0)
    rows = _rows(write_report(make_campaign(tmp_path / "c", provenance=clean)))
    assert rows[0]["surface repairs"] == "none (the scan was a clean closed surface)"
    old_file = dict(SCAN_PROVENANCE, source="file", file="bulb.npz", surface_repairs=None)
    old_file |= {"surface_repairs_recorded": False, "surface_repairs_text": "not recorded"}
    rows = _rows(write_report(make_campaign(tmp_path / "f", provenance=old_file)))
    assert rows[0]["made from"].startswith("prebuilt specimen file bulb.npz")
    assert rows[0]["surface repairs"] == "not recorded in the specimen file"
    # runs stored before the provenance was recorded: what the config says, counts in the test
    rows = _rows(write_report(make_campaign(tmp_path / "o", provenance=None)))
    assert rows[0]["surface repairs"] == "not recorded by these runs"
    assert "specimen config specimen_scan.toml" in rows[0]["made from"]
    assert rows[0]["spheres in the test"] == 1070 and rows[0]["spheres (built)"] is None


def test_function_runs_have_no_specimen(tmp_path) -> None:
    paths = write_report(make_campaign(tmp_path / "fn", dem=False))
    rows = _rows(paths)
    assert all(
        "Python function" in r["made from"] and "no DEM specimen" in r["made from"] for r in rows
    )
    assert "no DEM specimen" in paths["markdown"].read_text()


def _scan_experiment(tmp_path: Path):
    """examples/ftb_shear.toml with a small bulb read from an open scan with a NaN vertex."""
    import importlib.util

    import trimesh

    # the small bulb of the experiments' tests (tests/experiments/conftest.py), loaded by path
    spec = importlib.util.spec_from_file_location(
        "demcal_tests_experiments_conftest",
        Path(__file__).resolve().parents[1] / "experiments" / "conftest.py",
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    small_config_text = mod.small_config_text
    from demcal.experiments import load_experiment_config

    m = trimesh.creation.icosphere(subdivisions=3, radius=9.0)
    v = m.vertices.copy()
    v[0] = np.nan  # its five faces are dropped, one pentagonal hole filled
    trimesh.Trimesh(v, m.faces, process=False).export(tmp_path / "scan.ply")
    head, rest = small_config_text().split("[specimen.shape]", 1)
    text = (
        head
        + '[specimen.shape]\nmesh = "scan.ply"\nmesh_units = "mm"\n'
        + rest[rest.index("\n\n") :]
    )
    (tmp_path / "scan_shear.toml").write_text(text)
    cfg = load_experiment_config(tmp_path / "scan_shear.toml")
    return tmp_path / "scan_shear.toml", cfg.with_parameters(
        {"simulation.cache_dir": str(tmp_path / "cache")}
    )


def test_experiment_records_the_scan_repairs_and_the_run_stores_them(tmp_path, monkeypatch) -> None:
    import demcal.experiments as experiments
    from demcal.calibrate.evaluate import RunTask, execute
    from demcal.experiments import TESTS

    path, cfg = _scan_experiment(tmp_path)
    test = TESTS[cfg.test.kind](cfg)
    half, _ = test.specimen()
    prov = test.specimen_provenance
    assert prov["source"] == "inline" and prov["shape"] == "mesh" and prov["scan"] == "scan.ply"
    assert prov["n_particles"] > half.n_particles  # as built, before the shear test's cut
    rep = prov["surface_repairs"]
    assert rep["nonfinite_vertices"] == 1 and rep["holes_filled"] == 1
    assert prov["surface_repairs_recorded"] is True
    assert "1 holes filled" in prov["surface_repairs_text"]
    # the cached specimen (second build) carries the same record
    again = TESTS[cfg.test.kind](cfg)
    again.specimen()
    assert again.specimen_provenance == prov
    json.dumps(prov)  # plain JSON, as the store keeps it

    # a campaign run keeps result.parameters["specimen"] with its indices (no DEM run here)
    def fake_run(c, progress=None):
        return SimpleNamespace(
            indices={"max_force_N": 12.0, "n_particles": 10, "n_bonds": 20},
            curve={"force_N": np.zeros(3)},
            parameters={"specimen": prov},
        )

    monkeypatch.setattr(experiments, "run_experiment", fake_run)
    task = RunTask(
        kind="dem", test="shear_flat", params={}, seed=1, index="max_force_N", config_path=str(path)
    )
    out = execute(task)
    assert out["ok"], out
    assert out["indices"]["specimen"] == prov


def test_results_object_reads_what_the_store_reads(campaign_dir) -> None:
    """CampaignResults gives the report the store's reads with plain sqlite3/json."""
    from demcal.calibrate.store import Store

    res = CampaignResults(campaign_dir)
    with Store(campaign_dir, create=False) as st:
        assert res.stages() == st.stages()
        assert res.stage("validation") == st.stage("validation")
        assert res.stage("screening") is None
        assert res.slots() == st.slots()
        assert res.slots("validation") == st.slots("validation")
        assert res.campaign_runs() == st.campaign_runs()
        assert res.runs() == st.runs() and res.runs("failed") == st.runs("failed")
        assert res.get_meta("config") == st.get_meta("config")
        assert res.get_meta("nothing", 3) == 3
        for run in st.runs():
            a, b = res.load_curve(run), st.load_curve(run)
            assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert res.summary_source == "store" and res.summary["runs_total"] == 4
    assert res.factor_names == list(FACTORS)  # paper order (stored keys are sorted)
    summary = {"runs_total": 4, "runs_failed": 0, "wall_time_s": 1.0, "warnings": []}
    assert CampaignResults(campaign_dir, summary=summary).summary == summary
    with pytest.raises(Exception, match="no campaign store"):
        CampaignResults(campaign_dir / "missing")
