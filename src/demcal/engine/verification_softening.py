"""Verification case of the softening bond (``demcal verify --case bond_softening``).

Registered in :data:`demcal.engine.verification.CASES`. The law (kernels/bonds.py): a bond past
its strength transmits (1 − D) times its elastic forces, 1 − D = (λ − κ)/((λ − 1) κ), κ the
largest failure index so far, and breaks at κ = λ; a linear cohesive law in the bond's stretch
(Hillerborg, Modéer & Petersson 1976, Cem. Concr. Res. 6: 773; the scalar damage form of the
crack band, Bažant & Oh 1983, Mater. Struct. 16: 155).
"""

from __future__ import annotations

import numpy as np

from demcal.engine.simulation import Simulation
from demcal.engine.state import ParticleState
from demcal.materials import BondParameters, Interaction, Material, MaterialTable

R = 1.0e-3
FTB = Material("FTB", youngs_modulus=7.93e6, poisson_ratio=0.373, density=1040.0)
GAP = 2.02e-3
S_N = 1.438e8  # N/m³
SIGMA_C = 2.0e4  # Pa
LAMBDA = 4.0
R_B = 1.362e-3  # m
#: the unloaded pair is drawn to KAPPA_TURN times the peak's stretch, then pushed back
KAPPA_TURN = 2.5


def _pair_sim(v: float, dt: float) -> Simulation:
    """Two pairs 10 mm apart, each a fixed sphere and one drawn along +x at ``v``."""
    table = MaterialTable([FTB], {("FTB", "FTB"): Interaction(0.5, 0.5, 0.0)})
    pos = [[0.0, 0.0, 0.0], [GAP, 0.0, 0.0], [0.0, 10e-3, 0.0], [GAP, 10e-3, 0.0]]
    vel = [[0.0, 0.0, 0.0], [v, 0.0, 0.0], [0.0, 0.0, 0.0], [v, 0.0, 0.0]]
    st = ParticleState.create(pos, R, materials=table, velocities=vel, fixed=[True] * 4)
    bonds = BondParameters(S_N, 0.447e8, SIGMA_C, 1e12, R_B, softening_ratio=LAMBDA)
    sim = Simulation(st, table, bonds=bonds, bond_formation_time=None, gravity=(0, 0, 0), dt=dt)
    sim.form_bonds([[0, 1], [2, 3]])
    return sim


def case_bond_softening() -> list:
    """Two bonds with softening ratio λ = 4 drawn apart at v = 0.02 m/s (δt = 1 µs). Bond 0 is
    drawn to its break; bond 1 to κ = 2.5 and then pushed back at the same speed.

    Theory (tension only, so the failure index is the tensile stress over σ_c): the force
    rises as S_n A δ to its peak σ_c A at δ_c = σ_c/S_n, falls linearly to zero at λ δ_c, where
    the bond breaks (t = λ δ_c / v); the work to break it is ½ σ_c A λ δ_c, λ times the brittle
    bond's. Unloading from κ follows the secant: at half the turning stretch the force is half
    the force at the turn, σ_c A (λ − κ)/(λ − 1) / 2, and the bond stays intact."""
    from demcal.engine.verification import _result

    v, dt = 2e-2, 1e-6
    sim = _pair_sim(v, dt)
    area = np.pi * R_B**2
    d_c = SIGMA_C / S_N
    t_turn = KAPPA_TURN * d_c / v
    t_end = 1.1 * LAMBDA * d_c / v
    f0, f1, s0, s1 = [0.0], [0.0], [0.0], [0.0]
    turned = False
    half_force = np.nan
    pushed = False
    while sim.time < t_end:
        if not turned and sim.time >= t_turn:
            sim.state.velocities[3, 0] = -v
            turned = True
            f_turn = f1[-1]
            s_turn = s1[-1]
        sim.run(steps=1)
        x = sim.state.positions
        s0.append(x[1, 0] - x[0, 0] - GAP)
        s1.append(x[3, 0] - x[2, 0] - GAP)
        out = sim._b_out
        f0.append(out[0, 0] if sim.bonds.intact[0] else 0.0)
        f1.append(out[1, 0] if sim.bonds.intact[1] else 0.0)
        if turned and not pushed and s1[-1] <= 0.5 * s_turn:
            # the step that crosses half the turning stretch: interpolate to it
            a = (0.5 * s_turn - s1[-2]) / (s1[-1] - s1[-2])
            half_force = f1[-2] + a * (f1[-1] - f1[-2])
            pushed = True
    f0 = -np.asarray(f0)  # the force on j along +x is negative (pulled back) in tension
    s0 = np.asarray(s0)
    bt = float(sim.bonds.break_time[0])
    work = float(np.sum(0.5 * (f0[1:] + f0[:-1]) * np.diff(s0)))
    k_peak = int(np.argmax(f0))
    src = "linear cohesive law (Hillerborg et al. 1976) in the bond's stretch, softening ratio 4"
    return [
        _result(
            "bond_softening",
            "peak force sigma_c A (N)",
            SIGMA_C * area,
            float(f0[k_peak]),
            2.0 * v * dt / d_c,
            src + ": F = S_n A delta up to delta_c = sigma_c / S_n",
        ),
        _result(
            "bond_softening",
            "stretch at the peak, delta_c (m)",
            d_c,
            float(s0[k_peak]),
            2.0 * v * dt / d_c,
            src,
        ),
        _result(
            "bond_softening",
            "break time lambda delta_c / v (s)",
            LAMBDA * d_c / v,
            bt if np.isfinite(bt) else 0.0,
            1.5 * dt / (LAMBDA * d_c / v),
            src + ": the transmitted stress reaches 0 at lambda delta_c",
        ),
        _result(
            "bond_softening",
            "work to break, 1/2 sigma_c A lambda delta_c (J)",
            0.5 * SIGMA_C * area * LAMBDA * d_c,
            work,
            1e-3,
            src + ": the triangle under the force-stretch curve, lambda times the brittle bond's",
        ),
        _result(
            "bond_softening",
            "force at half the turning stretch / force at the turn (secant unloading)",
            0.5,
            float(-half_force / -f_turn) if f_turn != 0.0 else 0.0,
            2e-3,
            "scalar damage: unloading at fixed D follows the secant to the origin",
        ),
        _result(
            "bond_softening",
            "force at the turn, sigma_c A (lambda - kappa)/(lambda - 1) (N)",
            SIGMA_C * area * (LAMBDA - KAPPA_TURN) / (LAMBDA - 1.0),
            float(-f_turn),
            2e-3,
            src,
        ),
    ]
