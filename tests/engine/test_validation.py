"""Bad parameters raise errors that name the parameter, the value and the allowed range."""

import numpy as np
import pytest

from demcal.engine import ParticleState, Simulation, TriangleMesh
from demcal.errors import ParameterError, SimulationDiverged
from demcal.materials import BondParameters, Interaction, Material, MaterialTable

FTB = Material("FTB", 7.93e6, 0.373, 1040.0)
STEEL = Material("steel", 2e11, 0.3, 7850.0)


def table():
    return MaterialTable([FTB, STEEL], {("FTB", "FTB"): Interaction(0.366, 0.5, 0.05)})


def _msg(exc):
    return str(exc.value)


def test_negative_radius():
    with pytest.raises(ParameterError) as e:
        ParticleState.create([[0, 0, 0]], -1e-3, materials=table())
    assert "radius" in _msg(e) and "-0.001" in _msg(e) and "> 0" in _msg(e)


@pytest.mark.parametrize("e_val", [0.0, -0.1, 1.3])
def test_restitution_range(e_val):
    with pytest.raises(ParameterError) as e:
        Interaction(e_val, 0.5, 0.05)
    assert "restitution" in _msg(e) and repr(e_val) in _msg(e) and "0 < restitution <= 1" in _msg(e)


@pytest.mark.parametrize(
    "field,args", [("static_friction", (0.5, -0.1, 0.0)), ("rolling_friction", (0.5, 0.1, -0.2))]
)
def test_negative_friction(field, args):
    with pytest.raises(ParameterError) as e:
        Interaction(*args)
    assert field in _msg(e) and ">= 0" in _msg(e)


def test_contact_radius_below_radius():
    with pytest.raises(ParameterError) as e:
        ParticleState.create([[0, 0, 0]], 1e-3, contact_radius=0.9e-3, materials=table())
    assert "contact_radius" in _msg(e) and "0.0009" in _msg(e) and ">= radius" in _msg(e)


def test_unknown_pair():
    t = table()
    st = ParticleState.create([[0, 0, 0.002]], 1e-3, materials=t)
    wall = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.01, 0.01), "steel", name="floor")
    with pytest.raises(ParameterError) as e:
        Simulation(st, t, walls=[wall])
    assert "FTB-steel" in _msg(e) and "FTB-FTB" in _msg(e)


def test_unknown_material():
    with pytest.raises(ParameterError) as e:
        ParticleState.create([[0, 0, 0]], 1e-3, material="wood", materials=table())
    assert "wood" in _msg(e)


def test_bond_parameters():
    with pytest.raises(ParameterError) as e:
        BondParameters(-1.0, 1e8, 1e6, 1e6, 1e-3)
    assert "normal_stiffness" in _msg(e)
    with pytest.raises(ParameterError) as e:
        BondParameters(1e8, 1e8, 1e6, 1e6, 1e-3, softening_ratio=0.5)
    assert "softening_ratio" in _msg(e) and "0.5" in _msg(e)


def test_user_dt_above_stable_limit_is_refused():
    t = table()
    st = ParticleState.create(
        [[0, 0, 0], [2.02e-3, 0, 0]], 1e-3, contact_radius=1.2e-3, materials=t
    )
    bonds = BondParameters(1.438e8, 0.447e8, 1e7, 1e7, 1.362e-3)
    sim = Simulation(st, t, bonds=bonds)
    with pytest.raises(ParameterError) as e:
        Simulation(st, t, bonds=bonds, dt=2.0 * sim.dt_stable)
    assert "dt" in _msg(e) and "stable limit" in _msg(e)
    # the automatic step is dt_fraction of the smaller of the two limits
    assert sim.dt == pytest.approx(0.2 * min(sim.dt_rayleigh, sim.dt_bond), rel=1e-12)
    # Rayleigh step from its formula (independent computation)
    g = FTB.youngs_modulus / (2 * (1 + FTB.poisson_ratio))
    tr = np.pi * 1e-3 * np.sqrt(FTB.density / g) / (0.1631 * FTB.poisson_ratio + 0.8766)
    assert sim.dt_rayleigh == pytest.approx(tr, rel=1e-12)


def test_rayleigh_cap_of_the_automatic_step(tmp_path):
    """max_rayleigh_fraction caps dt at that fraction of T_R (the contact-damping limit), acts
    only when it is the smaller, survives a checkpoint, and refuses values outside (0, 1]."""
    t = table()
    free = ParticleState.create([[0, 0, 0], [5e-3, 0, 0]], 1e-3, materials=t)
    sim = Simulation(free, t, dt_fraction=0.5, max_rayleigh_fraction=0.12)
    assert sim.dt == pytest.approx(0.12 * sim.dt_rayleigh, rel=1e-12)
    assert Simulation(free, t, dt_fraction=0.1, max_rayleigh_fraction=0.12).dt == pytest.approx(
        0.1 * sim.dt_rayleigh, rel=1e-12
    )
    sim.checkpoint(tmp_path / "c.npz")
    back = Simulation.restore(tmp_path / "c.npz", t, dt_fraction=0.5)
    assert back.max_rayleigh_fraction == 0.12
    assert back.dt == pytest.approx(0.12 * sim.dt_rayleigh, rel=1e-12)
    for bad in (0.0, 1.5):
        with pytest.raises(ParameterError) as e:
            Simulation(free, t, max_rayleigh_fraction=bad)
        assert "max_rayleigh_fraction" in _msg(e)


def test_unknown_rolling_model_is_refused():
    t = table()
    st = ParticleState.create([[0, 0, 0]], 1e-3, materials=t)
    with pytest.raises(ParameterError) as e:
        Simulation(st, t, rolling_model="rvd")
    assert "rolling_model" in _msg(e) and "epsd" in _msg(e)


def test_divergence_message_names_step_and_limit():
    t = table()
    st = ParticleState.create([[0, 0, 0]], 1e-3, materials=t, velocities=[[500.0, 0, 0]])
    sim = Simulation(st, t, gravity=(0, 0, 0))
    with pytest.raises(SimulationDiverged) as e:
        sim.run(steps=10)
    msg = _msg(e)
    assert "step 1" in msg and "stable limit" in msg and "max_speed" in msg


def test_leaving_domain_removes_the_sphere_and_the_last_one_stops_the_run():
    t = table()
    dom = ((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01))
    # one of two spheres flies out: it is removed (a freed fragment, issue 11), the run goes on
    st = ParticleState.create(
        [[0, 0, 0], [0, 0.005, 0]], 1e-3, materials=t, velocities=[[50.0, 0, 0], [0, 0, 0]]
    )
    sim = Simulation(st, t, gravity=(0, 0, 0), domain=dom)
    sim.run(until=1e-3)
    assert sim.state.n == 1 and len(sim.removed) == 1
    assert sim.removed[0]["particle_id"] == 0
    # when the last sphere leaves there is nothing left to simulate: the run stops and says why
    st = ParticleState.create([[0, 0, 0]], 1e-3, materials=t, velocities=[[50.0, 0, 0]])
    sim = Simulation(st, t, gravity=(0, 0, 0), domain=dom)
    with pytest.raises(SimulationDiverged) as e:
        sim.run(until=1e-3)
    assert "left the domain" in _msg(e)
