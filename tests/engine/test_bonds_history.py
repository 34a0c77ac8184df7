"""Bond formation from the contact radius, no re-forming, history kept across list rebuilds."""

import numpy as np

from demcal.engine import ParticleState, Simulation, TriangleMesh
from demcal.materials import BondParameters, Interaction, Material, MaterialTable

FTB = Material("FTB", 7.93e6, 0.373, 1040.0)
STEEL = Material("steel", 2e11, 0.3, 7850.0)
TABLE = MaterialTable(
    [FTB, STEEL],
    {
        ("FTB", "FTB"): Interaction(0.366, 0.5, 0.05),
        ("FTB", "steel"): Interaction(0.606, 0.63, 0.14),
    },
)
WEAK = BondParameters(1.438e8, 0.447e8, 2e4, 2e4, 1.0e-3)


def test_bonds_form_at_formation_time_from_contact_radius():
    # 3 spheres on a line, spacing 2.5 mm; contact radius 1.3 mm bonds neighbours (2.5 < 2.6)
    # but not the outer pair (5.0 mm)
    x = np.array([[0, 0, 0], [2.5e-3, 0, 0], [5.0e-3, 0, 0]])
    st = ParticleState.create(x, 1e-3, contact_radius=1.3e-3, materials=TABLE)
    sim = Simulation(st, TABLE, bonds=WEAK, bond_formation_time=1e-4, gravity=(0, 0, 0))
    assert sim.n_bonds_total == 0
    sim.run(until=2e-4)
    assert sim.bonds.pairs.tolist() == [[0, 1], [1, 2]]
    assert np.allclose(sim.bonds.length0, 2.5e-3)


def test_broken_bond_never_reforms():
    st = ParticleState.create(
        [[0, 0, 0], [2.02e-3, 0, 0]],
        1e-3,
        contact_radius=1.2e-3,
        materials=TABLE,
        velocities=[[0, 0, 0], [0.02, 0, 0]],
        fixed=[True, True],
    )
    sim = Simulation(st, TABLE, bonds=WEAK, gravity=(0, 0, 0), dt=1e-6)
    assert sim.n_bonds_total == 1
    sim.run(steps=15000)  # 0.3 mm: past sigma_c / S_n = 0.14 mm
    assert not sim.bonds.intact[0]
    t_break = sim.bonds.break_time[0]
    assert 0 < t_break < sim.time
    st.velocities[1] = [-0.02, 0, 0]  # back to the start
    sim.run(steps=15000)
    assert sim.n_bonds_total == 1 and not sim.bonds.intact[0]
    assert sim.bonds.break_time[0] == t_break
    assert np.all(st.force[0] == 0.0)  # no bond, no overlap: no force


def test_rebuild_keeps_tangential_history():
    rng = np.random.default_rng(7)
    g = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(2), indexing="ij"), -1).reshape(
        -1, 3
    )
    x = g * 2.1e-3 + [0, 0, 1.2e-3] + rng.normal(0, 1e-5, g.shape)

    def make():
        st = ParticleState.create(
            x, 1e-3, materials=TABLE, velocities=rng.normal(0, 0, x.shape) + [0.05, 0, -0.2]
        )
        floor = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="floor")
        # a fixed skin: forced rebuilds close together would grow the automatic one
        return Simulation(st, TABLE, walls=[floor], skin=0.3e-3)

    a = make()
    a.run(steps=4000)
    b = make()
    for _ in range(8):
        b.run(steps=500)
        b._rebuild()  # forced rebuilds: history must be carried over
    assert np.array_equal(a.state.positions, b.state.positions)
    assert b.n_rebuilds > a.n_rebuilds


def test_reformed_bonds_start_unloaded_at_the_settled_distances():
    # a stretched 3-sphere chain: the old bonds carry force; reformed bonds start at the new
    # distances (zero force), the broken one lives again, and the step follows the new stiffness
    x = np.array([[0, 0, 0], [2.5e-3, 0, 0], [5.0e-3, 0, 0]])
    st = ParticleState.create(x, 1e-3, contact_radius=1.3e-3, materials=TABLE)
    sim = Simulation(st, TABLE, bonds=WEAK, gravity=(0, 0, 0))  # bonds formed at t = 0
    sim.state.positions[2, 0] += 0.4e-3  # stretch the second bond beyond sigma_c
    sim.state.velocities[2, 0] = 0.0
    sim.run(steps=20)
    assert sim.bonds.intact.tolist() == [True, False]
    dt_bond = sim.dt_bond
    stiff = BondParameters(4 * 1.438e8, 4 * 0.447e8, 2e4, 2e4, 1.0e-3)
    # contact radius 1.6 mm reaches the (now 2.9 mm apart) second pair again
    view = sim.reform_bonds(stiff, contact_radius=1.6e-3)
    assert view.pairs.tolist() == [[0, 1], [1, 2]] and view.intact.all()
    d = np.diff(sim.state.positions[:, 0])
    assert np.allclose(view.length0, d, rtol=0, atol=0)
    assert np.all(view.normal_force == 0.0)
    assert np.allclose(sim.state.contact_radius, 1.6e-3)
    # the same as bonds formed afresh on these positions: same step bound
    fresh = ParticleState.create(
        sim.state.positions.copy(), 1e-3, contact_radius=1.6e-3, materials=TABLE
    )
    ref = Simulation(fresh, TABLE, bonds=stiff, gravity=(0, 0, 0))
    assert ref.bonds.pairs.tolist() == view.pairs.tolist()
    assert sim.dt_bond == ref.dt_bond and sim.dt == ref.dt
    assert sim.dt_bond < dt_bond  # stiffer bonds, shorter step
    # at rest, unloaded and without gravity nothing moves
    sim.state.velocities[:] = 0.0
    sim.state.angular_velocities[:] = 0.0
    x0 = sim.state.positions.copy()
    sim.run(steps=50)
    assert np.array_equal(sim.state.positions, x0)


def test_history_ends_when_a_pair_parts_right_after_a_rebuild():
    """Coulomb/Mindlin history is a property of one contact: a pair that touched, then had its
    lists rebuilt, then parted must restart from zero when it meets again (the force pass
    clears only pairs that touched; the rebuild marks pairs carrying history as touching)."""
    st = ParticleState.create(
        [[0, 0, 0], [1.98e-3, 0, 0]],
        1e-3,
        materials=TABLE,
        velocities=[[0, 0, 0], [0, 0.01, 0]],  # sliding: tangential spring loads
        fixed=[True, True],
    )
    sim = Simulation(st, TABLE, gravity=(0, 0, 0), dt=1e-7, skin=1e-3)
    sim.run(steps=50)
    assert np.any(sim._c_hist != 0.0)
    sim._rebuild()  # history carried over to the new list
    assert np.any(sim._c_hist != 0.0)
    st.positions[1, 0] = 2.2e-3  # apart, still in the list (skin 1 mm)
    sim.run(steps=1)
    assert len(sim._c_j) == 1
    assert np.all(sim._c_hist == 0.0)
