"""Campaign configs are refused before any simulation, with the field named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from demcal.calibrate.config import (
    PAPER_LEVELS,
    PAPER_RANGES,
    campaign_config_from_dict,
    load_campaign_config,
)
from demcal.errors import ParameterError

from .conftest import analytic_config, write_toml

ROOT = Path(__file__).resolve().parents[2]


def _err(data: dict) -> ParameterError:
    with pytest.raises(ParameterError) as exc:
        campaign_config_from_dict(data)
    return exc.value


def test_paper_defaults_are_tables_2_and_3():
    cfg = campaign_config_from_dict(analytic_config())
    # Table 2 ranges, Table 3 levels, base = level 3 (x1 1.6 mm, x2 1e8 N/m3, x4 10 MPa)
    assert cfg.factors["contact_radius_mm"].low == 1.2
    assert cfg.factors["normal_stiffness_N_per_m3"].high == 9.0e8
    assert cfg.factors["critical_shear_stress_Pa"].levels == [1e6, 5e6, 10e6, 50e6, 90e6]
    assert cfg.base_point() == {
        "contact_radius_mm": 1.6,
        "normal_stiffness_N_per_m3": 1.0e8,
        "shear_stiffness_N_per_m3": 1.0e8,
        "critical_normal_stress_Pa": 10.0e6,
        "critical_shear_stress_Pa": 10.0e6,
        "bond_radius_mm": 1.6,
    }
    assert set(PAPER_RANGES) == set(PAPER_LEVELS)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"bogus": 1}, "bogus"),
        ({"stages": {"screening": {"alfa": 0.1}}}, "stages.screening.alfa"),
        ({"test": {"function": "x:y", "target_N": 0.0}}, "test.target_N"),
        ({"test": {"function": "x:y", "target_N": -37.6}}, "test.target_N"),
        ({"factors": {"contact_radius_m": {"low": 1.2, "high": 2.0}}}, "factors"),
        ({"factors": {"bond_radius_mm": {"low": 2.0, "high": 1.2}}}, "factors.bond_radius_mm.low"),
        ({"factors": {"bond_radius_mm": {"low": 1.5, "high": 1.5}}}, "factors.bond_radius_mm.low"),
        # metres written into a _mm key: the wrong unit
        (
            {"factors": {"bond_radius_mm": {"low": 0.0012, "high": 0.002}}},
            "factors.bond_radius_mm.low",
        ),
        # MPa written into a _Pa key
        (
            {"factors": {"critical_normal_stress_Pa": {"low": 1.0, "high": 9.0, "levels": [1, 9]}}},
            "factors.critical_normal_stress_Pa.low",
        ),
        ({"stages": {"single_factor": {"enabled": False}}}, "stages.screening.levels"),
        ({"stages": {"steepest_ascent": {"enabled": False}}}, "stages.box_behnken.bracket"),
        (
            {
                "stages": {
                    "screening": {"enabled": False},
                    "steepest_ascent": {"factors": ["bond_radius_mm"]},
                }
            },
            "stages.steepest_ascent.step",
        ),
        ({"stages": {"box_behnken": {"enabled": False}}}, "stages.optimization.optimum"),
        ({"stages": {"optimization": {"enabled": False}}}, "stages.validation.parameters"),
        ({"validation": {"measured": {"shear_flat_N": -1.0}}}, "validation.measured.shear_flat_N"),
        ({"validation": {"measured": {"shear_flat_mm": 3.0}}}, "validation.measured.shear_flat_mm"),
    ],
)
def test_bad_config_names_the_field(change, field):
    data = analytic_config()
    for k, v in change.items():
        data[k] = v if not isinstance(v, dict) or k not in data else {**data[k], **v}
    err = _err(data)
    assert err.field == field, str(err)


def test_by_hand_results_allow_skipping_stages():
    data = analytic_config(
        stages={
            "single_factor": {"enabled": False},
            "screening": {"enabled": False},
            "steepest_ascent": {"enabled": False},
            "box_behnken": {
                "bracket": {
                    "normal_stiffness_N_per_m3": [0.3e8, 1.9e8],
                    "shear_stiffness_N_per_m3": [0.3e8, 1.9e8],
                    "bond_radius_mm": [1.3, 1.46],
                }
            },
        }
    )
    cfg = campaign_config_from_dict(data)
    assert not cfg.stages.screening.enabled
    # a bracket outside the factor range is refused
    data["stages"]["box_behnken"]["bracket"]["bond_radius_mm"] = [1.0, 1.46]
    assert _err(data).field == "stages.box_behnken.bracket.bond_radius_mm"


def test_cli_refuses_bad_config_without_traceback(tmp_path):
    data = analytic_config()
    data["factors"] = {"bond_radius_mm": {"low": 2.0, "high": 1.2}}
    cfg = write_toml(tmp_path / "bad.toml", data)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "demcal", "run", str(cfg), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "factors.bond_radius_mm.low" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (out / "campaign.sqlite").exists()  # nothing started


STRENGTHS = ("critical_normal_stress_Pa", "critical_shear_stress_Pa")


@pytest.mark.parametrize(
    "name",
    ["ftb_calibration.toml", "ftb_paper.toml", "ftb_quick.toml", "ftb_paper_replication.toml"],
)
def test_examples_parse(name):
    from demcal.calibrate.ranges import strength_range_warnings

    path = ROOT / "examples" / name
    assert path.is_file(), path
    cfg = load_campaign_config(path)
    assert cfg.test.target_N == 37.6
    # the main job calibrates x2, x4, x5 on two responses (x1, x3, x6 as its experiment files
    # give them: docs/mechanism.md); the others all six
    if name == "ftb_calibration.toml":
        x = list(PAPER_RANGES)
        assert cfg.factor_names == [x[1], x[3], x[4]]
        assert [r.measured for r in cfg.responses] == [37.6, 40.61]
    else:
        assert cfg.factor_names == list(PAPER_RANGES)
    replication = name == "ftb_paper_replication.toml"
    for f in cfg.factor_names:
        lo, hi = PAPER_RANGES[f]
        if f in STRENGTHS and not replication:
            continue  # set where bonds can break (checked below)
        if name == "ftb_calibration.toml":
            # the main job's S_n: inside Table 2's range, narrowed (stiffer bonds shorten the
            # step; docs/mechanism.md), its levels inside it, the base level Table 3's 1e8
            fc = cfg.factors[f]
            assert lo <= fc.low < fc.high <= hi and (fc.low, fc.high) != (lo, hi)
            assert all(fc.low <= v <= fc.high for v in fc.levels)
            assert fc.base == PAPER_LEVELS[f][2]
            continue
        assert (cfg.factors[f].low, cfg.factors[f].high) == (lo, hi)
        assert set(cfg.factors[f].levels) <= set(PAPER_LEVELS[f])
        assert cfg.factors[f].base == PAPER_LEVELS[f][2]  # Table 3 level 3
    if name not in ("ftb_quick.toml", "ftb_calibration.toml"):  # three levels each
        assert all(
            cfg.factors[f].levels == PAPER_LEVELS[f]
            for f in cfg.factor_names
            if replication or f not in STRENGTHS
        )
    # the paper's strengths cannot be reached by any bond (a warning names each); the examples'
    # own ranges can
    warned = [w["factor"] for w in strength_range_warnings(cfg)]
    assert warned == (list(STRENGTHS) if replication else [])
