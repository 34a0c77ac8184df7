"""Checkpoints continue a run bit for bit; recorders save CSV and NPZ."""

import numpy as np

from demcal.engine import ParticleState, Recorder, Simulation, TriangleMesh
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
BONDS = BondParameters(1.438e8, 0.447e8, 2e3, 2e3, 1.0e-3)


def scene():
    rng = np.random.default_rng(5)
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(3), indexing="ij"), -1).reshape(
        -1, 3
    )
    x = g * 2.02e-3 + [0, 0, 1.5e-3] + rng.normal(0, 1e-6, g.shape)
    st = ParticleState.create(
        x,
        1e-3,
        contact_radius=1.2e-3,
        materials=TABLE,
        velocities=rng.normal(0, 0.02, x.shape) + [0, 0, -1.0],
    )
    floor = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="floor")
    return Simulation(st, TABLE, walls=[floor], bonds=BONDS)


def test_restore_continues_bit_for_bit(tmp_path):
    a = scene()
    a.run(steps=3000)
    a.checkpoint(tmp_path / "c.npz")
    a.run(steps=3000)
    floor = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="floor")
    b = Simulation.restore(tmp_path / "c.npz", TABLE, walls=[floor])
    assert b.step == 3000
    b.run(steps=3000)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert np.array_equal(a.state.angular_velocities, b.state.angular_velocities)
    assert np.array_equal(a.bonds.intact, b.bonds.intact)
    assert np.array_equal(a.walls[0].force, b.walls[0].force)
    assert a.n_bonds_intact < a.n_bonds_total  # the impact broke some bonds
    br = ~a.bonds.intact
    assert np.all(np.isfinite(a.bonds.break_time[br]))
    assert np.all(np.isnan(a.bonds.break_time[~br]))


def test_chunking_does_not_change_results():
    a = scene()
    a.run(steps=2000)
    b = scene()
    for _ in range(8):
        b.run(steps=250)
    assert np.array_equal(a.state.positions, b.state.positions)


def test_recorder_csv_npz(tmp_path):
    sim = scene()
    rec = Recorder(interval=1e-4)
    sim.recorders.append(rec)
    sim.run(until=2e-3)
    d = rec.data
    n = len(d["time_s"])
    # samples at step 0, every `every` steps, and at the last step of the run
    assert n == sim.step // rec.every + 1 + (sim.step % rec.every != 0)
    assert np.all(np.diff(d["time_s"]) > 0)
    for k in ("floor_fz_N", "floor_dz_m", "bonds_intact", "bonds_broken", "kinetic_energy_J"):
        assert len(d[k]) == n
    assert np.all(d["bonds_intact"] + d["bonds_broken"] == sim.n_bonds_total)
    rec.save_csv(tmp_path / "r.csv")
    rec.save_npz(tmp_path / "r.npz")
    back = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    assert np.array_equal(back["floor_fz_N"], d["floor_fz_N"])
    z = np.load(tmp_path / "r.npz")
    assert np.array_equal(z["kinetic_energy_J"], d["kinetic_energy_J"])


def test_softening_bonds_restore_bit_for_bit(tmp_path):
    """A softening network (λ = 3) keeps its damage history κ across a checkpoint: the
    continued run equals the uninterrupted one, and the restored bonds keep λ."""
    import dataclasses

    soft = dataclasses.replace(BONDS, softening_ratio=3.0)

    def soft_scene():
        s = scene()
        return Simulation(s.state, TABLE, walls=s.walls, bonds=soft)

    a = soft_scene()
    a.run(steps=3000)
    a.checkpoint(tmp_path / "s.npz")
    a.run(steps=3000)
    floor = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="floor")
    b = Simulation.restore(tmp_path / "s.npz", TABLE, walls=[floor])
    assert b.bond_params.softening_ratio == 3.0
    b.run(steps=3000)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert np.array_equal(a.bonds.intact, b.bonds.intact)
    # the impact damaged bonds short of breaking them (κ in (1, λ)): the history is exercised
    kap = a._b_state[16]
    assert np.any((kap > 1.0) & (kap < 3.0) & a.bonds.intact)


def test_softening_changes_the_impact_and_lambda_one_is_brittle():
    """λ = 1 is EDEM's brittle bond bit for bit (the same kernels' path); λ = 3 breaks fewer
    bonds in the same impact (each takes three times the work)."""
    import dataclasses

    def run(bonds):
        s = scene()
        sim = Simulation(s.state, TABLE, walls=s.walls, bonds=bonds)
        sim.run(steps=3000)
        return sim

    brittle = run(BONDS)
    one = run(dataclasses.replace(BONDS, softening_ratio=1.0))
    three = run(dataclasses.replace(BONDS, softening_ratio=3.0))
    assert np.array_equal(brittle.state.positions, one.state.positions)
    assert three.n_bonds_intact > brittle.n_bonds_intact
