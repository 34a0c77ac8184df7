"""Physical behaviour of the virtual shear test on a small bulb (paper materials and bonds).

Expected values come from geometry (first contact of the blade mesh with the settled spheres,
computed independently with trimesh), from the ordering the bond model implies (a stiffer or
thicker bond network resists more) and from where a blade can load bonds (its own plane).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from demcal.experiments import ShearTest
from demcal.tools import blade_geometry_mm

WEAK = {"critical_normal_stress_Pa": 5e4, "critical_shear_stress_Pa": 5e4}


def _first_contact_travel(positions, radius, blade_vertices, blade_faces):
    """Smallest downward travel d (m) at which the blade mesh touches a sphere, by scanning d
    in 5 um steps with trimesh's closest-point query (spheres near the top only)."""
    mesh = trimesh.Trimesh(blade_vertices, blade_faces, process=False)
    top = np.max(positions[:, 2] + radius)
    near = positions[:, 2] + radius > top - 3e-3
    p, r = positions[near], radius[near]
    for d in np.arange(0.0, 6e-3, 5e-6):
        _, dist, _ = trimesh.proximity.closest_point(mesh, p + [0.0, 0.0, d])
        if np.any(dist < r):
            return d
    raise AssertionError("no contact within 6 mm")


def test_no_force_before_contact_then_force_rises(runs):
    res = runs(snapshots=2)
    snap = res.snapshots[0]
    assert snap["time_s"] == 0.0
    faces = res.tool_meshes["blade"]
    d_c = _first_contact_travel(snap["positions"], snap["radius"], snap["tool_vertices"], faces)
    z, f = res.curve["displacement_m"], res.curve["force_N"]
    step = res.parameters["si"]["record_interval_distance"]
    before = z < d_c - 5e-6
    assert before.sum() > 10
    assert np.all(f[before] == 0.0)  # no contact, no force: exactly zero
    # force appears within two samples of the geometric contact and then grows
    after = np.flatnonzero(f > 0.0)[0]
    assert z[after] == pytest.approx(d_c, abs=2 * step + 5e-6)
    f_01 = np.interp(d_c + 0.1e-3, z, f)
    f_05 = np.interp(d_c + 0.5e-3, z, f)
    f_10 = np.interp(d_c + 1.0e-3, z, f)
    assert 0.0 < f_01 < f_05 < f_10
    # the indices' trigger point is that contact (first sample above 0.049 N)
    assert res.indices["trigger_displacement_m"] == pytest.approx(d_c, abs=0.3e-3)


def test_bonds_break_along_the_blade_path_first(runs, small_cfg):
    res = runs(**WEAK)
    assert res.indices["bonds_broken"] >= 20
    pos = res.broken_bonds["position_m"]  # in order of breaking
    t = res.broken_bonds["time_s"]
    assert np.all(np.diff(t) >= 0)
    spec, _ = ShearTest(small_cfg.with_parameters(WEAK)).specimen()
    r_c = float(np.mean(spec.contact_radius))
    r = float(np.mean(spec.radius))
    first = np.abs(pos[: max(5, len(pos) // 5), 0])  # |x| of the first fifth of the breaks
    # breaking starts among the spheres the blade touches: centres within half the blade's
    # thickness (1 mm flat blade) plus one radius of its plane x = 0 ...
    half_t = 0.5 * blade_geometry_mm(**small_cfg.test.tool_geometry).thickness
    assert np.median(first) < half_t + r
    assert np.all(first < 4.0 * r)  # ... and no farther than two sphere diameters from it
    # those first breaks lie below the blade edge at their time (the blade has reached them)
    k = first.size
    z_edge = res.parameters["tool_start_z_m"] - res.parameters["tool_speed_m_per_s"] * t[:k]
    assert np.all(pos[:k, 2] < z_edge + r_c)
    # selectivity: breaks concentrate near x = 0 far beyond the share of bonds found there
    mid = 0.5 * (spec.positions[spec.bonds[:, 0]] + spec.positions[spec.bonds[:, 1]])
    share_all = np.mean(np.abs(mid[:, 0]) < r_c)
    share_broken = np.mean(np.abs(pos[:, 0]) < r_c)
    assert share_broken > share_all + 0.05


@pytest.mark.parametrize(
    "name, levels",
    [
        ("normal_stiffness_N_per_m3", (0.5e8, 1.438e8, 4.0e8)),
        ("bond_radius_mm", (1.2, 1.362, 1.6)),
    ],
)
def test_max_shear_force_increases_with_bond_stiffness_and_radius(runs, name, levels):
    base = {"normal_stiffness_N_per_m3": 1.438e8, "bond_radius_mm": 1.362}
    forces = []
    for level in levels:
        over = {name: level} if level != base[name] else {}
        forces.append(runs(**over).indices["max_force_N"])
    assert forces[0] < forces[1] < forces[2], forces


def test_three_blades_give_different_curves(runs):
    """Same travel, different edges: at equal blade travel an edge that is partly higher (arc:
    ends higher by its sagitta; oblique: rising along its length) has cut less of the bulb, so
    its force is lower; curves differ by more than 5 % (relative L2 norm)."""
    res = {b: runs(**({"blade": b} if b != "flat" else {})) for b in ("flat", "arc", "oblique")}
    z_end = res["flat"].curve["displacement_m"][-1]
    grid = np.linspace(0.3 * z_end, z_end, 300)  # after first contact, up to the flat's end
    curves = {
        b: np.interp(grid, r.curve["displacement_m"], r.curve["force_N"]) for b, r in res.items()
    }
    for a, b in (("flat", "arc"), ("flat", "oblique"), ("arc", "oblique")):
        diff = np.linalg.norm(curves[a] - curves[b])
        scale = max(np.linalg.norm(curves[a]), np.linalg.norm(curves[b]))
        assert diff > 0.05 * scale, (a, b, diff / scale)
    assert np.mean(curves["arc"]) < 0.97 * np.mean(curves["flat"])
    assert np.mean(curves["oblique"]) < 0.8 * np.mean(curves["arc"])
    # the oblique edge meets the bulb progressively: it starts cutting later than the flat one
    assert (
        res["oblique"].indices["trigger_displacement_m"]
        > res["flat"].indices["trigger_displacement_m"]
    )
    # every blade stops when the lowest point of its edge over the footprint is at the end gap
    travel = {b: r.parameters["travel_m"] for b, r in res.items()}
    assert travel["flat"] == pytest.approx(travel["arc"]) == pytest.approx(travel["oblique"])
    # the edge spans over the footprint follow the blade geometry (demcal.tools.edge_height)
    assert res["flat"].parameters["edge_lag_m"] == 0.0
    assert 0.0 < res["arc"].parameters["edge_lag_m"] < res["oblique"].parameters["edge_lag_m"]


def test_paper_strengths_leave_every_bond_intact_in_shear(runs):
    """σ_c/S_n = 10e6/1.438e8 m = 70 mm of bond elongation (τ_c/S_t = 224 mm in shear) is far
    beyond the ~10 mm stroke, so the calibrated bonds cannot break: the blade's force is the
    elastic resistance of the network and grows to the end of the stroke."""
    res = runs()
    assert res.indices["bonds_broken"] == 0
    assert res.indices["peak_displacement_m"] > 0.9 * res.curve["displacement_m"][-1]


def test_shear_index_does_not_depend_on_the_time_step(runs):
    """With the EPSD rolling model the integrator's error is second order: the mean shear force
    at dt_fraction 0.1 and 0.5 agrees to 1 % (measured 0.15 %). The constant directional torque
    fails this (14.53 vs 12.73 N, 12 %): its sign chatter is a per-step artefact (docs/engine.md,
    "Rolling resistance")."""
    fine = runs(dt_fraction=0.1).indices["mean_force_N"]
    coarse = runs(dt_fraction=0.5).indices["mean_force_N"]
    assert coarse == pytest.approx(fine, rel=0.01)


def test_rolling_resistance_adds_to_the_shear_force(runs):
    """Rolling resistance can only resist: the blade needs more force with the pairs' μ_r than
    with μ_r = 0 (measured 14.0 vs 13.6 N at ×50). At the lab's speed the CDT model gave
    less (11.5 vs 13.8 N): its chatter lets the network creep."""
    base = runs().indices["mean_force_N"]
    free = runs(
        **{
            "interactions.FTB-FTB.rolling_friction": 0.0,
            "interactions.FTB-steel.rolling_friction": 0.0,
        }
    ).indices["mean_force_N"]
    assert base > free * 1.01
