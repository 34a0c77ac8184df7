"""Blade families (single and double bevel, thickness, height, arc, oblique), STL export, the
slicing motion and the swept region, each checked against a number from geometry."""

import numpy as np
import pytest
import trimesh

from demcal.errors import ParameterError
from demcal.tools import (
    BladeGeometry,
    blade,
    blade_geometry_mm,
    blade_top,
    edge_height,
    export_stl,
    geometry_to_mm,
    load_tool,
)
from demcal.tools.kinematics import SlicingMotion, required_length, swept_mask
from demcal.units import DEG, MM


def face_angle(mesh, select):
    """Angle (rad) between the two distinct face normals among the side faces (not the end
    caps) that ``select`` picks by their centres."""
    n = np.asarray(mesh.face_normals)
    n = n[select(np.asarray(mesh.triangles_center)) & (np.abs(n[:, 1]) < 0.5)]  # no end caps
    a = n[0]
    b = n[int(np.argmin(n @ a))]
    assert np.all(np.minimum(np.abs(n @ a - 1), np.abs(n @ b - 1)) < 1e-12)  # two planes
    return float(np.arccos(np.clip(a @ b, -1.0, 1.0)))


@pytest.mark.parametrize("alpha", [15.0, 30.0, 45.0])
def test_double_bevel_included_angle_from_the_face_normals(alpha):
    g = BladeGeometry(bevel_angle=alpha * DEG, thickness=2 * MM)
    m = blade("flat", g)
    hb = g.bevel_height
    assert hb == pytest.approx(1 * MM / np.tan(alpha * DEG / 2))
    # the two bevel faces: below the shoulder; their normals make 180 deg - alpha
    ang = face_angle(m, lambda c: c[:, 2] < 0.5 * hb)
    assert np.degrees(np.pi - ang) == pytest.approx(alpha, abs=1e-9)


@pytest.mark.parametrize("alpha", [20.0, 30.0, 60.0])
def test_single_bevel_flat_face_in_the_cut_plane(alpha):
    g = BladeGeometry(bevel_angle=alpha * DEG, thickness=1 * MM, single_bevel=True)
    m = blade("flat", g)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    lo, hi = m.bounds
    np.testing.assert_allclose([lo[0], hi[0]], [0.0, 1 * MM], atol=1e-15)
    assert g.bevel_height == pytest.approx(1 * MM / np.tan(alpha * DEG))
    # the flat face x = 0 and the bevel meet at alpha
    n = np.asarray(m.face_normals)
    flat = n[np.argmin(n[:, 0])]  # the outward normal of the face in the cut plane: -x
    bevel = n[np.argmin(n[:, 2])]  # the only face looking down
    np.testing.assert_allclose(flat, [-1.0, 0.0, 0.0], atol=1e-12)
    ang = float(np.arccos(flat @ bevel))
    assert np.degrees(np.pi - ang) == pytest.approx(alpha, abs=1e-9)
    # section: rectangle t x height above the bevel + triangle t x h_b / 2
    top = blade_top("flat", g)
    area = g.thickness * (top - g.bevel_height) + 0.5 * g.thickness * g.bevel_height
    assert m.volume == pytest.approx(area * g.length, rel=1e-12)


@pytest.mark.parametrize("theta", [0.0, 10.0, 30.0, 45.0])
def test_oblique_edge_angle_from_the_mesh_vertices(theta):
    g = BladeGeometry(edge_angle=theta * DEG)
    v = np.asarray(blade("oblique", g).vertices)
    edge = v[np.abs(v[:, 0]) < 1e-15]
    edge = edge[np.argsort(edge[:, 2])][:2]  # the two edge-line ends are the lowest x=0 points
    slope = (edge[1, 2] - edge[0, 2]) / abs(edge[1, 1] - edge[0, 1]) if theta else 0.0
    assert np.degrees(np.arctan(slope)) == pytest.approx(theta, abs=1e-9)
    assert blade_top("oblique", g) == pytest.approx(
        g.length * np.tan(theta * DEG) + g.bevel_height + g.height
    )


def test_thickness_and_height_set_the_bounds_and_the_volume():
    g = blade_geometry_mm(thickness_mm=3.0, height_mm=12.0, bevel_angle_deg=40.0, length_mm=50)
    m = blade("flat", g)
    lo, hi = m.bounds
    assert hi[0] - lo[0] == pytest.approx(3 * MM)
    assert hi[2] - lo[2] == pytest.approx(12 * MM + 1.5 * MM / np.tan(20 * DEG))
    area = 3 * MM * 12 * MM + 0.5 * 3 * MM * g.bevel_height
    assert m.volume == pytest.approx(area * 50 * MM, rel=1e-12)


def test_concave_arc_edge_sagitta():
    g = blade_geometry_mm(arc_radius_mm=40.0, arc_convex=False, length_mm=60)
    z = edge_height("arc", np.array([-30 * MM, 0.0, 30 * MM]), g)
    sag = 40 * MM - np.sqrt((40 * MM) ** 2 - (30 * MM) ** 2)  # 13.54 mm
    np.testing.assert_allclose(z, [0.0, sag, 0.0], atol=1e-15)
    assert blade("arc", g).is_watertight


def test_geometry_errors_name_field_value_and_allowed():
    with pytest.raises(ParameterError, match=r"bevel_angle_deg.*95.*1.*89"):
        BladeGeometry(bevel_angle=95 * DEG, single_bevel=True)
    with pytest.raises(ParameterError, match="edge_angle_deg"):
        blade_geometry_mm(edge_angle_deg=85)
    with pytest.raises(ParameterError, match="height_mm"):
        blade_geometry_mm(height_mm=0)
    with pytest.raises(ParameterError, match="single_bevel"):
        BladeGeometry(single_bevel="yes")


def test_lab_unit_keys_round_trip():
    g = blade_geometry_mm(edge_angle_deg=22.5, bevel_angle_deg=25, single_bevel=True)
    assert blade_geometry_mm(**geometry_to_mm(g)) == g


@pytest.mark.parametrize("kind", ["flat", "arc", "oblique"])
def test_stl_export_is_watertight_in_mm(kind, tmp_path):
    g = blade_geometry_mm(single_bevel=(kind == "arc"), bevel_angle_deg=25)
    m = blade(kind, g)
    path = export_stl(m, tmp_path / f"{kind}.stl")
    raw = trimesh.load(path)
    assert raw.is_watertight
    assert raw.volume == pytest.approx(m.volume * 1e9, rel=1e-6)  # mm^3
    back = load_tool(path, units="mm", place="edge_down")
    assert back.volume == pytest.approx(m.volume, rel=1e-6)
    with pytest.raises(ParameterError, match="units"):
        export_stl(m, tmp_path / "x.stl", units="furlong")


def test_slicing_motion_velocity_and_obliquity():
    mo = SlicingMotion(speed=0.01, slice_push_ratio=1.0)
    assert mo.velocity == (0.0, 0.01, -0.01)
    assert mo.slice_angle == pytest.approx(np.pi / 4)
    assert mo.blade_speed == pytest.approx(0.01 * np.sqrt(2))
    assert mo.tangential_travel(0.02) == pytest.approx(0.02)
    with pytest.raises(ParameterError, match="slice_push_ratio"):
        SlicingMotion(speed=0.01, slice_push_ratio=-0.1)
    assert required_length(0.035, 0.02, 0.5) == pytest.approx(0.045)


@pytest.mark.parametrize("xi", [0.0, 0.5])
def test_swept_region_volume_of_a_flat_blade(xi):
    """Monte Carlo: the fraction of points (radius -> 0) inside the swept region of a flat
    blade t wide over a stroke D, sliding xi D along y, times the box volume, is the
    parallelogram prism ``t x (L - xi D) x D`` where the blade covers the columns throughout
    plus the two end wedges ``2 x t x (xi D) x D / 2``: ``t L D`` in all (Cavalieri)."""
    g = BladeGeometry(length=20 * MM, thickness=2 * MM)
    d_stroke = 10 * MM
    rng = np.random.default_rng(1)
    n = 400_000
    lo = np.array([-1.5 * MM, -20 * MM, -15 * MM])
    hi = np.array([1.5 * MM, 20 * MM, 5 * MM])
    pts = lo + (hi - lo) * rng.random((n, 3))
    mask = swept_mask(
        pts,
        np.full(n, 1e-12),
        lambda y: edge_height("flat", y, g),
        g.length / 2,
        g.x_range,
        (-0.5 * xi * d_stroke, 0.0),
        0.0,
        d_stroke,
        xi,
        samples=513,
    )
    vol = mask.mean() * np.prod(hi - lo)
    exact = g.thickness * g.length * d_stroke
    se = np.sqrt(mask.mean() * (1 - mask.mean()) / n) * np.prod(hi - lo)
    assert vol == pytest.approx(exact, abs=4 * se + 1e-3 * exact)


def test_swept_region_excludes_spheres_beside_and_below():
    g = BladeGeometry()
    prof = lambda y: edge_height("flat", y, g)  # noqa: E731
    centres = np.array(
        [
            [0.0, 0.0, -2 * MM],  # ahead of the edge
            [0.0, 0.0, -9 * MM],  # below the final edge (at -5 mm) by more than R
            [0.9 * MM, 0.0, 3 * MM],  # against the blade face (within R), above the edge
            [3.0 * MM, 0.0, -2 * MM],  # off to the side, clear of the thickness
        ]
    )
    mask = swept_mask(
        centres, np.full(4, 0.5 * MM), prof, g.length / 2, g.x_range, (0, 0), 0, 5 * MM
    )
    assert mask.tolist() == [True, False, False, False]
    # the whole blade's region (edge to top, 30 mm): the sphere against the face counts too
    body = swept_mask(
        centres,
        np.full(4, 0.5 * MM),
        prof,
        g.length / 2,
        g.x_range,
        (0, 0),
        0,
        5 * MM,
        body_height=30 * MM,
    )
    assert body.tolist() == [True, False, True, False]


def test_slotted_platform_leaves_the_blade_plane_open():
    from demcal.tools import PlatformGeometry, base_platform

    g = PlatformGeometry(slot_width=1.4 * MM, thickness=40 * MM)
    m = base_platform(g)
    assert m.is_watertight
    assert m.volume == pytest.approx((g.length - g.slot_width) * g.width * g.thickness, rel=1e-12)
    v = np.asarray(m.vertices)
    assert np.min(np.abs(v[:, 0])) == pytest.approx(0.7 * MM)  # nothing inside |x| < s/2
    assert m.bounds[1][2] == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(ParameterError, match="slot_width_mm"):
        PlatformGeometry(slot_width=0.2)
