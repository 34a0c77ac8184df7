"""The hashed cell list finds exactly the pairs a brute-force search finds, however far the
spheres spread (fragments flown off a broken specimen)."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.engine.kernels.neighbours import find_pairs


def _brute(x: np.ndarray, reach: np.ndarray, extra: float) -> tuple[np.ndarray, np.ndarray]:
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    rr = reach[:, None] + reach[None, :] + extra
    n = len(x)
    upper = np.arange(n)[None, :] > np.arange(n)[:, None]
    return np.nonzero((d2 < rr * rr) & upper)


@pytest.mark.parametrize("spread_m", [0.0, 0.05, 3.0, -40.0, 1.0e5])
def test_find_pairs_matches_brute_force_for_any_spread(spread_m: float) -> None:
    rng = np.random.default_rng(7)
    g = np.arange(0.0, 12e-3, 1.6e-3)
    x = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    x = x + rng.normal(0.0, 2e-4, x.shape)
    reach = rng.uniform(0.7e-3, 0.9e-3, len(x))
    # a few spheres far away, some of them close to each other (a flying fragment)
    x[0] += spread_m
    x[1] = x[0] + [1.5e-3, 0.0, 0.0]
    x[2, 2] -= spread_m
    ptr, cj = find_pairs(x, reach, 0.24e-3)
    i_ref, j_ref = _brute(x, reach, 0.24e-3)
    rows = np.repeat(np.arange(len(x)), np.diff(ptr))
    assert np.array_equal(rows, i_ref)
    assert np.array_equal(cj, j_ref)  # rows sorted by j, as the history hand-over needs


def test_find_pairs_matches_brute_force_in_a_dense_random_packing() -> None:
    # many spheres per cell, every cell occupied: each cell pair of the half stencil counts
    rng = np.random.default_rng(11)
    x = rng.uniform(0.0, 6e-3, (900, 3))
    reach = rng.uniform(0.1e-3, 0.6e-3, len(x))
    ptr, cj = find_pairs(x, reach, 0.1e-3)
    i_ref, j_ref = _brute(x, reach, 0.1e-3)
    assert np.array_equal(np.repeat(np.arange(len(x)), np.diff(ptr)), i_ref)
    assert np.array_equal(cj, j_ref)


def test_find_pairs_of_one_or_no_sphere() -> None:
    ptr, cj = find_pairs(np.zeros((1, 3)), np.ones(1), 0.0)
    assert ptr.tolist() == [0, 0] and cj.size == 0
    ptr, cj = find_pairs(np.zeros((0, 3)), np.zeros(0), 0.0)
    assert ptr.tolist() == [0] and cj.size == 0


def test_the_automatic_skin_grows_under_fast_spheres_and_changes_no_number():
    from demcal.engine import ParticleState, Simulation
    from demcal.engine.simulation import SKIN_MAX_FRACTION
    from demcal.materials import Interaction, Material, MaterialTable

    table = MaterialTable(
        [Material("FTB", 7.93e6, 0.373, 1040.0)], {("FTB", "FTB"): Interaction(0.366, 0.5, 0.05)}
    )

    def run(skin):
        # a resting row of touching spheres and one sphere shot along it at 3 m/s, 0.5 mm off
        # the row's axis, so it grazes every sphere it passes (contacts found on the fly)
        g = np.arange(12) * 2.0e-3
        x = np.c_[g, np.zeros(12), np.zeros(12)]
        x = np.vstack([x, [-6e-3, 1.9e-3, 0.0]])
        v = np.zeros_like(x)
        v[-1, 0] = 3.0
        st = ParticleState.create(x, 1e-3, materials=table, velocities=v)
        sim = Simulation(st, table, gravity=(0, 0, 0), skin=skin)
        sim.run(steps=3000)
        return sim

    auto = run(None)
    fixed = run(0.3e-3)
    assert auto.skin > 0.3e-3 and auto.skin <= SKIN_MAX_FRACTION * 1e-3
    assert auto.n_rebuilds < fixed.n_rebuilds
    for a in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(getattr(auto.state, a), getattr(fixed.state, a))
    assert np.any(auto.state.velocities[:12] != 0.0)  # it did hit the row


def test_wall_candidates_match_brute_force_with_a_turned_and_moved_mesh() -> None:
    """Every sphere's candidate triangles are exactly those nearer than R + extra (closest
    point on the triangle placed by its mesh's pose), in ascending triangle order."""
    from demcal.engine.kernels.neighbours import wall_candidates
    from demcal.engine.kernels.walls import closest_point_triangle
    from demcal.engine.walls import TriangleMesh, triangle_tables

    g = np.linspace(-5e-3, 5e-3, 6)
    vx, vy = np.meshgrid(g, g)
    verts = np.c_[vx.ravel(), vy.ravel(), 1e-3 * np.sin(300 * vx.ravel())]  # a wavy sheet
    tris = [(a, a + 1, a + 7) for a in range(30) if a % 6 < 5] + [
        (a, a + 7, a + 6) for a in range(30) if a % 6 < 5
    ]
    tab = triangle_tables([TriangleMesh(verts, np.array(tris), material="steel", name="s")])
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.array([[c, -s, 0.0], [s * 0.8, c * 0.8, 0.6], [-s * 0.6, -c * 0.6, 0.8]])
    pose = np.r_[rot.ravel(), [1e-3, -2e-3, 0.5e-3]][None, :]
    rng = np.random.default_rng(5)
    x = rng.uniform(-7e-3, 7e-3, (400, 3))
    r = rng.uniform(0.3e-3, 1.0e-3, 400)
    extra = 0.2e-3
    count, ptr, tri = wall_candidates(
        x, r, extra, tab["tri_v"], tab["tri_mesh"], pose, tab["tri_lo"], tab["tri_hi"]
    )
    world = tab["tri_v"] @ rot.T + pose[0, 9:]
    expect = []
    for p in range(len(x)):
        for t in range(len(world)):
            a, b, cc = world[t]
            q = np.array(closest_point_triangle(*x[p], *a, *b, *cc)[:3])
            if np.sum((q - x[p]) ** 2) < (r[p] + extra) ** 2:
                expect.append((p, t))
    got = [(p, int(t)) for p in range(len(x)) for t in tri[ptr[p] : ptr[p + 1]]]
    assert got == expect and len(expect) > 50
    assert np.array_equal(count, np.diff(ptr))
