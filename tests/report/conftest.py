"""A small synthetic campaign folder for the report tests: a store written with the campaign's
own :class:`~demcal.calibrate.store.Store` (the tests may import the campaign; the report may
not), holding only a validation stage and its runs, so each report test takes about a second."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demcal.calibrate.config import campaign_config_from_dict
from demcal.calibrate.store import Store

HERE = Path(__file__).parent
ANALYTIC = HERE.parent / "calibrate" / "analytic.py"

#: calibrated values of the synthetic campaign (paper factors, Table 3 level 3 style)
CALIBRATED = {
    "contact_radius_mm": 1.6,
    "normal_stiffness_N_per_m3": 1.0e8,
    "shear_stiffness_N_per_m3": 1.0e8,
    "critical_normal_stress_Pa": 1.0e7,
    "critical_shear_stress_Pa": 1.0e7,
    "bond_radius_mm": 1.6,
}

#: what a scanned specimen's runs record (demcal.experiments._adapters.specimen_provenance)
SCAN_PROVENANCE: dict[str, Any] = {
    "source": "config",
    "file": None,
    "config": "specimen_scan.toml",
    "shape": "mesh",
    "scan": "scan.stl",
    "seed": 1,
    "n_particles": 2140,
    "n_bonds": 9321,
    "packing_fraction": 0.52,
    "surface_repairs": {
        "nonfinite_vertices": 1,
        "faces_with_nonfinite_vertices_dropped": 5,
        "vertices_merged": 0,
        "degenerate_faces_dropped": 0,
        "duplicate_faces_dropped": 0,
        "holes_filled": 1,
        "open_edges_before": 5,
        "faces_added": 3,
        "winding_fixed": False,
        "normals_inverted": False,
    },
    "surface_repairs_recorded": True,
    "surface_repairs_text": "1 non-finite vertices (5 faces dropped); 1 holes filled "
    "(5 open edges, 3 faces added)",
}

#: validation tests of the synthetic campaign: simulated value, measured value (None: not given)
VALIDATION = {
    "shear_flat": (38.1, 37.6),
    "shear_arc": (30.2, None),
    "shear_oblique": (45.0, 44.0),
    "compression": (108.0, 110.0),
}


def _curve(peak: float) -> dict[str, np.ndarray]:
    z = np.linspace(0.0, 8e-3, 81)
    return {"time_s": z / 6.667e-3, "displacement_m": z, "force_N": peak * np.sin(z / 8e-3 * 3)}


def make_campaign(
    out: Path,
    *,
    provenance: dict[str, Any] | None = SCAN_PROVENANCE,
    dem: bool = True,
    summary: bool = False,
) -> Path:
    """Write a campaign folder ``out`` whose only stage is the validation of ``VALIDATION``.

    ``dem``: runs look like DEM runs (experiment inputs with a ``[specimen]`` section, indices
    with sphere/bond counts and, unless ``provenance`` is None, the specimen's provenance);
    otherwise Python-function runs. ``summary``: also write ``summary.json``."""
    raw = {
        "campaign": {"name": "synthetic", "seed": 1, "replicates": 1},
        "test": {"function": f"{ANALYTIC}:quadratic", "target_N": 37.6},
        "validation": {
            "measured": {
                "shear_flat_N": 37.6,
                "shear_oblique_N": 44.0,
                "compression_rupture_N": 110.0,
            }
        },
        "stages": {"validation": {"parameters": CALIBRATED}},
    }
    cfg = campaign_config_from_dict(raw, HERE)
    tests: dict[str, dict[str, Any]] = {}
    with Store(out) as st:
        st.set_meta("config", json.loads(cfg.canonical_json()))
        st.set_meta("wall_time_s", 12.5)
        for k, (test, (sim, meas)) in enumerate(VALIDATION.items()):
            index = "rupture_force_N" if test == "compression" else "max_force_N"
            params = dict(CALIBRATED) | {"seed": 1}
            if dem:
                section = {"material": "FTB", "file": None, "config": "specimen_scan.toml"}
                inputs = {"experiment": {"specimen": section}, "test": test, "index": index}
            else:
                inputs = {"function": raw["test"]["function"], "test": test, "params": params}
            run, _ = st.request(
                stage="validation",
                label=test,
                test=test,
                replicate=0,
                params=params,
                inputs=inputs,
                seed=1,
                ord=k,
            )
            st.mark_running(run.id)
            indices: dict[str, Any] = {index: sim}
            if dem:
                half = test != "compression"
                indices |= {
                    "n_particles": 1070 if half else 2140,
                    "n_bonds": 4500 if half else 9321,
                }
                if provenance is not None:
                    indices["specimen"] = provenance
            st.mark_done(run.id, indices, _curve(sim), 1.0)
            tests[test] = {
                "simulated": sim,
                "measured": meas,
                "rel_error": None if meas is None else abs(sim - meas) / meas,
                "index": index,
            }
        details = {
            "elastic_modulus": {
                "simulated": 8.1,
                "measured": 7.93,
                "unit": "MPa",
                "rel_error": abs(8.1 - 7.93) / 7.93,
            },
            "deformation_at_rupture": {
                "simulated": 3.2,
                "measured": None,
                "unit": "mm",
                "rel_error": None,
            },
        }
        decision = {
            "parameters": CALIBRATED,
            "source": "given by hand",
            "tests": tests,
            "compression_details": details,
        }
        st.set_stage("validation", "done", decision)
    if summary:
        s = {
            "campaign": "synthetic",
            "warnings": [],
            "calibrated": None,
            "runs_total": 4,
            "runs_failed": 0,
            "wall_time_s": 12.5,
        }
        (out / "summary.json").write_text(json.dumps(s))
    return out


@pytest.fixture
def campaign_dir(tmp_path: Path) -> Path:
    """A synthetic campaign folder with a scanned specimen (see :func:`make_campaign`)."""
    return make_campaign(tmp_path / "campaign")
