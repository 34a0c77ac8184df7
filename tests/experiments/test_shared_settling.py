"""Shared settling (``test.settling_bonds = "shared"``): one settled state per packing, each
parameter set's own bonds formed on it, unloaded at the settled distances."""

from __future__ import annotations

import numpy as np

from demcal.experiments import load_experiment_config, run_experiment


def _cfg(small_config_path, tmp_path, **over):
    cfg = load_experiment_config(small_config_path)
    return cfg.with_parameters(
        {"simulation.cache_dir": str(tmp_path / "cache"), "test.travel_mm": 2.0, **over}
    )


def test_parameter_sets_share_one_settled_state_and_keep_their_own_bonds(
    small_config_path, tmp_path
):
    file_bonds = load_experiment_config(small_config_path).bonds
    a = run_experiment(
        _cfg(
            small_config_path,
            tmp_path,
            **{"test.settling_bonds": "shared", "bonds.contact_radius_mm": 1.8},
        )
    )
    b = run_experiment(
        _cfg(
            small_config_path,
            tmp_path,
            **{"test.settling_bonds": "shared", "bonds.normal_stiffness_N_per_m3": 5.0e8},
        )
    )
    settled = sorted((tmp_path / "cache" / "settled").glob("*.npz"))
    assert len(settled) == 1  # one settling for both parameter sets
    for r in (a, b):
        assert r.parameters["settling_bonds"] == "shared"
        assert r.parameters["settling_reference_bonds"] == file_bonds.model_dump()
    # each run loads its own bond network: the larger contact radius bonds more pairs
    own = run_experiment(_cfg(small_config_path, tmp_path, **{"bonds.contact_radius_mm": 1.8}))
    assert a.indices["n_bonds"] == own.indices["n_bonds"] > b.indices["n_bonds"]
    # the two settled states differ by the specimen's sag under its own weight only (µm)
    assert abs(a.parameters["top_m"] - own.parameters["top_m"]) < 5e-6


def test_shared_settling_with_the_files_own_bonds_is_the_own_settling(small_config_path, tmp_path):
    own = run_experiment(_cfg(small_config_path, tmp_path))
    shared = run_experiment(_cfg(small_config_path, tmp_path, **{"test.settling_bonds": "shared"}))
    assert shared.parameters["settling_reference_bonds"] is None  # nothing to re-form
    assert np.array_equal(own.curve["force_N"], shared.curve["force_N"])
