"""Verification cases: the engine against theory, case by case (``demcal verify``).

Every case builds a small scene, runs it, and compares a computed number with an expected value
from a formula whose source is stated. Nothing here is fitted: a case passes only if the physics
in the kernels is right.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy import integrate

from demcal.engine.recorders import Recorder
from demcal.engine.simulation import Simulation
from demcal.engine.state import ParticleState
from demcal.engine.verification_classes import case_bond_class_break
from demcal.engine.verification_fracture import case_fragment_removal
from demcal.engine.verification_softening import case_bond_softening
from demcal.engine.walls import TriangleMesh
from demcal.materials import BondParameters, Interaction, Material, MaterialTable

__all__ = ["CASES", "CaseResult", "run_case", "run_cases"]

G = 9.81
R = 1.0e-3
FTB = Material("FTB", youngs_modulus=7.93e6, poisson_ratio=0.373, density=1040.0)
STEEL = Material("steel", youngs_modulus=2.0e11, poisson_ratio=0.30, density=7850.0)


@dataclass
class CaseResult:
    """One checked quantity."""

    case: str
    quantity: str
    expected: float
    computed: float
    rel_error: float
    tolerance: float
    passed: bool
    source: str

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (keys case, quantity, expected, computed, rel_error, tolerance,
        passed, source)."""
        return asdict(self)


def _result(
    case: str,
    quantity: str,
    expected: float,
    computed: float,
    tol: float,
    source: str,
    absolute: bool = False,
) -> CaseResult:
    """rel_error = |computed − expected| / |expected| (or the absolute error when the expected
    value is zero / ``absolute``)."""
    if absolute or expected == 0.0:
        err = abs(computed - expected)
    else:
        err = abs(computed - expected) / abs(expected)
    ok = bool(np.isfinite(err) and err <= tol)
    return CaseResult(
        case, quantity, float(expected), float(computed), float(err), float(tol), ok, source
    )


def _table(e: float, mu_s: float, mu_r: float, steel: bool = False) -> MaterialTable:
    """FTB (and steel) with one interaction (e, μ_s, μ_r) for every pair."""
    mats = [FTB, STEEL] if steel else [FTB]
    inter = {("FTB", "FTB"): Interaction(e, mu_s, mu_r)}
    if steel:
        inter[("FTB", "steel")] = Interaction(e, mu_s, mu_r)
    return MaterialTable(mats, inter)


def _estar(a: Material, b: Material) -> float:
    return 1.0 / (
        (1 - a.poisson_ratio**2) / a.youngs_modulus + (1 - b.poisson_ratio**2) / b.youngs_modulus
    )


# -------------------------------------------------------------------------------- impacts
def _head_on(e: float, v0: float) -> tuple[Simulation, float]:
    table = _table(e, 0.0, 0.0)
    x = np.array([[0.0, 0.0, 0.0], [2.0 * R + 1e-7, 0.0, 0.0]])
    st = ParticleState.create(
        x, R, materials=table, velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]]
    )
    m = float(st.mass[0])
    mstar, rstar, es = 0.5 * m, 0.5 * R, _estar(FTB, FTB)
    dmax = (15.0 * mstar * v0**2 / (16.0 * es * math.sqrt(rstar))) ** 0.4
    tc = 2.0 * dmax / v0 * integrate.quad(lambda u: 1.0 / math.sqrt(1.0 - u**2.5), 0, 1)[0]
    sim = Simulation(st, table, gravity=(0, 0, 0), dt=1.0e-7)
    return sim, tc


def case_hertz_impact() -> list[CaseResult]:
    """Two equal spheres, head on, elastic (e = 1): peak force and contact duration vs Hertz.

    δ_max = (15 m* v² / (16 E* √R*))^{2/5}, F_max = 4/3 E* √R* δ_max^{3/2},
    t_c = (2 δ_max / v) ∫₀¹ du / √(1 − u^{5/2}) = 2.9432 δ_max / v (Johnson 1985, §11.4)."""
    v0 = 0.2
    sim, tc = _head_on(1.0, v0)
    st = sim.state
    mstar, rstar, es = 0.5 * st.mass[0], 0.5 * R, _estar(FTB, FTB)
    dmax = (15.0 * mstar * v0**2 / (16.0 * es * math.sqrt(rstar))) ** 0.4
    fmax = 4.0 / 3.0 * es * math.sqrt(rstar) * dmax**1.5
    peak = [0.0]
    in_contact = [0]

    def cb(s: Simulation) -> None:
        f = abs(s.state.force[1, 0])
        peak[0] = max(peak[0], f)
        d = 2 * R - (s.state.positions[1, 0] - s.state.positions[0, 0])
        if d > 0:
            in_contact[0] += 1

    sim.run(steps=3000, callback=cb, callback_interval=sim.dt)
    src = "Hertz (Johnson 1985 §11.4)"
    return [
        _result(
            "hertz_impact",
            "peak force (N)",
            fmax,
            peak[0],
            0.02,
            src + ": F_max = 4/3 E* sqrt(R*) d_max^1.5, d_max = (15 m* v^2/(16 E* sqrt R*))^0.4",
        ),
        _result(
            "hertz_impact",
            "contact duration (s)",
            tc,
            in_contact[0] * sim.dt,
            0.02,
            src + ": t_c = 2 d_max/v * int_0^1 du/sqrt(1-u^2.5) = 2.943 d_max/v",
        ),
    ]


def case_restitution_pp() -> list[CaseResult]:
    """Sphere–sphere head-on impact with e = 0.366: e = −v_rel,after / v_rel,before."""
    e = 0.366
    v0 = 0.2
    sim, tc = _head_on(e, v0)
    sim.run(steps=int(3.0 * tc / sim.dt))
    v = sim.state.velocities
    e_c = (v[1, 0] - v[0, 0]) / v0
    return [
        _result(
            "restitution_pp",
            "coefficient of restitution",
            e,
            e_c,
            0.02,
            "input e (damping 2 sqrt(5/6) beta sqrt(S_n m*), F_n clipped at 0, beta from "
            "restitution.clipped_beta(e))",
        )
    ]


def case_restitution_wall() -> list[CaseResult]:
    """Sphere (FTB) on a steel mesh plane with e = 0.606, no gravity: v_after / v_before."""
    e = 0.606
    v0 = 0.5
    table = _table(e, 0.0, 0.0, steel=True)
    st = ParticleState.create([[0.0, 0.0, R + 1e-7]], R, materials=table, velocities=[[0, 0, -v0]])
    plane = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.01, 0.01), "steel", name="plane")
    es = _estar(FTB, STEEL)
    m = float(st.mass[0])
    dmax = (15.0 * m * v0**2 / (16.0 * es * math.sqrt(R))) ** 0.4
    sim = Simulation(st, table, walls=[plane], gravity=(0, 0, 0), dt=dmax / v0 / 500.0)
    sim.run(steps=4000)
    e_c = st.velocities[0, 2] / v0
    return [
        _result(
            "restitution_wall",
            "coefficient of restitution",
            e,
            e_c,
            0.02,
            "input e of the FTB-steel pair (clipped F_n, beta = clipped_beta(e); wall: R* = R, "
            "m* = m)",
        )
    ]


#: aluminium-oxide sphere of Chung & Ooi (2011), benchmark test 6 (Granular Matter 13:643-656)
ALOX = Material("alumina", youngs_modulus=3.8e11, poisson_ratio=0.23, density=4000.0)
R_ALOX = 2.5e-3


def _oblique(
    theta_deg: float,
    e: float,
    mu: float = 0.092,
    v: float = 3.9,
    normal_damping: str = "clipped",
) -> dict[str, float]:
    """One impact of the alumina sphere on a steel plane at ``v`` (m/s), ``theta_deg`` from the
    normal, no gravity, no rolling friction; velocities after it (m/s), ω'R (m/s) and the
    largest attractive normal force on the sphere over the peak push (``pull``, from the plane's
    summed force)."""
    th = math.radians(theta_deg)
    vn, vt = v * math.cos(th), v * math.sin(th)
    it = Interaction(e, mu, 0.0)
    table = MaterialTable([ALOX, STEEL], {("alumina", "alumina"): it, ("alumina", "steel"): it})
    st = ParticleState.create(
        [[0.0, 0.0, R_ALOX + 1e-9]],
        R_ALOX,
        material="alumina",
        materials=table,
        velocities=[[vt, 0.0, -vn]],
    )
    plane = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="plane")
    m = float(st.mass[0])
    es = _estar(ALOX, STEEL)
    dmax = (15.0 * m * vn**2 / (16.0 * es * math.sqrt(R_ALOX))) ** 0.4
    tc = 2.943 * dmax / vn  # Hertz contact time (Johnson 1985 §11.4)
    n = 400
    sim = Simulation(
        st, table, walls=[plane], gravity=(0, 0, 0), dt=tc / n, normal_damping=normal_damping
    )
    fn: list[float] = []

    def cb(s: Simulation) -> None:
        fn.append(-float(s.walls[0].force[2]))  # on the sphere, + = push

    sim.run(steps=int(2.5 * n), callback=cb, callback_interval=sim.dt)
    f = np.asarray(fn)
    return {
        "vn": vn,
        "vt": vt,
        "vt_after": float(st.velocities[0, 0]),
        "vn_after": float(st.velocities[0, 2]),
        "wR": abs(float(st.angular_velocities[0, 1])) * R_ALOX,
        "pull": max(0.0, -float(f.min())) / float(f.max()),
    }


def case_oblique_impact() -> list[CaseResult]:
    """Oblique impact of a 2.5 mm alumina sphere on a steel plane at 3.9 m/s, μ = 0.092 (Chung
    & Ooi 2011, test 6), e = 0.5 and 1.

    At 45° and 60° from the normal (tan θ above 3.5 μ (1 + e), 0.48 and 0.64: the contact slides
    throughout) rigid-body impulse theory is exact: v_t' = v_t − μ (1 + e) v_n,
    ω'R = 2.5 μ (1 + e) v_n, v_n' = e v_n. At 10° (it sticks) Newton–Euler for a solid sphere
    still fixes ω'R = 2.5 (v_t − v_t') (torque arm R − δ/2 ≈ R) and v_n' = e v_n. And the normal
    force never pulls (largest attractive force / peak push = 0)."""
    out: list[CaseResult] = []
    mu = 0.092
    src = "rigid-body impulse theory in gross sliding (Chung & Ooi 2011, test 6)"
    for e in (0.5, 1.0):
        pull = 0.0
        for th in (45.0, 60.0):
            r = _oblique(th, e, mu)
            pull = max(pull, r["pull"])
            tag = f"e = {e:g}, {th:g} deg"
            out += [
                _result(
                    "oblique_impact",
                    f"v_t after (m/s), {tag}",
                    r["vt"] - mu * (1 + e) * r["vn"],
                    r["vt_after"],
                    0.01,
                    src + ": v_t' = v_t - mu (1+e) v_n",
                ),
                _result(
                    "oblique_impact",
                    f"omega R after (m/s), {tag}",
                    2.5 * mu * (1 + e) * r["vn"],
                    r["wR"],
                    0.01,
                    src + ": omega' R = 2.5 mu (1+e) v_n",
                ),
                _result(
                    "oblique_impact",
                    f"v_n after (m/s), {tag}",
                    e * r["vn"],
                    r["vn_after"],
                    0.01,
                    src + ": v_n' = e v_n",
                ),
            ]
        r = _oblique(10.0, e, mu)
        pull = max(pull, r["pull"])
        tag = f"e = {e:g}, 10 deg (sticking)"
        out += [
            _result(
                "oblique_impact",
                f"omega R / (v_t - v_t'), {tag}",
                2.5,
                r["wR"] / (r["vt"] - r["vt_after"]),
                0.01,
                "Newton-Euler for a solid sphere: I dw = R J_t, m dv_t = J_t, I = 2/5 m R^2",
            ),
            _result(
                "oblique_impact",
                f"v_n after (m/s), {tag}",
                e * r["vn"],
                r["vn_after"],
                0.01,
                "input e (normal restitution does not depend on friction)",
            ),
        ]
        out.append(
            _result(
                "oblique_impact",
                f"largest attractive normal force / peak push, e = {e:g}",
                0.0,
                pull,
                0.0,
                "a contact never pulls: F_n = max(0, elastic + damping)",
                absolute=True,
            )
        )
    return out


# -------------------------------------------------------------------------------- inclines
def _incline(theta: float, size: float = 0.2) -> TriangleMesh:
    n = (-math.sin(theta), 0.0, math.cos(theta))
    return TriangleMesh.rectangle((0, 0, 0), n, (size, size), "steel", name="incline")


def _rest_offset(m: float, es: float, r: float, fn: float) -> float:
    """Hertz equilibrium overlap for normal load fn: fn = 4/3 E* √R δ^{3/2}."""
    return (3.0 * fn / (4.0 * es * math.sqrt(r))) ** (2.0 / 3.0)


def _slope_accel(
    sim: Simulation, theta: float, t_settle: float, t_total: float, idx: np.ndarray | None = None
) -> float:
    """Acceleration along the slope (down-slope positive) from a quadratic fit of the mean
    position along the slope between t_settle and t_total."""
    d = np.array([-math.cos(theta), 0.0, -math.sin(theta)])  # down the slope
    ts, ss = [], []

    def cb(s: Simulation) -> None:
        if s.time >= t_settle:
            xs = s.state.positions if idx is None else s.state.positions[idx]
            ts.append(s.time)
            ss.append(float(np.mean(xs @ d)))

    sim.run(until=t_total, callback=cb, callback_interval=(t_total - t_settle) / 200.0)
    c = np.polyfit(np.asarray(ts) - ts[0], np.asarray(ss), 2)
    return 2.0 * c[0]


def _sphere_on_incline(
    theta: float, mu_s: float, mu_r: float = 0.0, rolling_model: str = "epsd"
) -> tuple[Simulation, float]:
    table = _table(0.5, mu_s, mu_r, steel=True)
    m = FTB.density * 4.0 / 3.0 * math.pi * R**3
    es = _estar(FTB, STEEL)
    dl = _rest_offset(m, es, R, m * G * math.cos(theta))
    nrm = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    st = ParticleState.create([nrm * (R - dl)], R, materials=table)
    sim = Simulation(
        st, table, walls=[_incline(theta)], gravity=(0, 0, -G), rolling_model=rolling_model
    )
    return sim, m


def case_incline_roll() -> list[CaseResult]:
    """Sphere on a plane tilted by 20° (tan θ <= 7/2 μ_s, μ_r = 0): rolls without slip,
    a = 5/7 g sin θ (rigid sphere on a rough incline, e.g. Goldstein §1.6)."""
    theta = math.radians(20.0)
    sim, _ = _sphere_on_incline(theta, 0.5)
    a = _slope_accel(sim, theta, 0.005, 0.05)
    return [
        _result(
            "incline_roll",
            "acceleration (m/s^2)",
            5.0 / 7.0 * G * math.sin(theta),
            a,
            0.02,
            "rolling without slip: a = 5/7 g sin(theta), theta = 20 deg, mu_s = 0.5",
        )
    ]


def case_incline_slide() -> list[CaseResult]:
    """Sphere on a plane tilted by 30° with μ_s = 0.1 (tan θ > 7/2 μ_s): slides,
    a = g (sin θ − μ_s cos θ) (Coulomb friction)."""
    theta = math.radians(30.0)
    mu = 0.1
    sim, _ = _sphere_on_incline(theta, mu)
    a = _slope_accel(sim, theta, 0.005, 0.05)
    return [
        _result(
            "incline_slide",
            "acceleration (m/s^2)",
            G * (math.sin(theta) - mu * math.cos(theta)),
            a,
            0.02,
            "sliding: a = g (sin(theta) - mu_s cos(theta)), theta = 30 deg, mu_s = 0.1",
        )
    ]


def _clump_on_incline(theta: float, mu_s: float) -> Simulation:
    """A 3 × 3 bonded layer of spheres (flat base) resting on the incline."""
    table = _table(0.5, mu_s, 0.0, steel=True)
    es = _estar(FTB, STEEL)
    m = FTB.density * 4.0 / 3.0 * math.pi * R**3
    dl = _rest_offset(m, es, R, m * G * math.cos(theta))
    nrm = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    u = np.array([math.cos(theta), 0.0, math.sin(theta)])
    w = np.array([0.0, 1.0, 0.0])
    pts = [nrm * (R - dl) + (a * u + b * w) * 2.0 * R for a in (-1, 0, 1) for b in (-1, 0, 1)]
    st = ParticleState.create(np.array(pts), R, contact_radius=1.2 * R, materials=table)
    bonds = BondParameters(1.438e8, 0.447e8, 1e9, 1e9, 0.8 * R, damping_ratio=0.5)
    return Simulation(st, table, walls=[_incline(theta)], bonds=bonds, gravity=(0, 0, -G))


def case_incline_clump() -> list[CaseResult]:
    """Bonded 3 × 3 clump with a flat base on an incline (μ_s = 0.5, arctan μ_s = 26.6°): at
    20° it stays at rest (acceleration 0), at 35° it slides with a = g (sin θ − μ_s cos θ) —
    the virtual twin of the paper's Eq. 3 static-friction test (tan θ_slip = μ_s)."""
    mu = 0.5
    out = []
    th = math.radians(20.0)
    sim = _clump_on_incline(th, mu)
    a = _slope_accel(sim, th, 0.005, 0.05)
    out.append(
        _result(
            "incline_clump",
            "acceleration at 20 deg / (g sin 20 deg)",
            0.0,
            a / (G * math.sin(th)),
            0.01,
            "below arctan(mu_s) = 26.6 deg: at rest (absolute error)",
            absolute=True,
        )
    )
    th = math.radians(35.0)
    sim = _clump_on_incline(th, mu)
    a = _slope_accel(sim, th, 0.005, 0.05)
    out.append(
        _result(
            "incline_clump",
            "acceleration at 35 deg (m/s^2)",
            G * (math.sin(th) - mu * math.cos(th)),
            a,
            0.02,
            "above arctan(mu_s): slides, a = g (sin(theta) - mu_s cos(theta))",
        )
    )
    return out


def case_rolling_friction() -> list[CaseResult]:
    """Sphere rolling on a steel plane with μ_r = 0.1, both rolling models (the EPSD spring
    saturates at the constant directional torque μ_r F_n R once rolling): m a = F,
    I dω/dt = −μ_r m g R − F R with a = R dω/dt gives the deceleration a = 5/7 μ_r g."""
    return [_rolling_deceleration(model) for model in ("epsd", "cdt")]


def case_rolling_incline() -> list[CaseResult]:
    """Sphere on a steel incline with rolling friction μ_r = 0.2 (EPSD model), μ_s = 0.9 (no
    slip). The rolling torque can hold the sphere while the friction force's moment
    m g sin θ R is below μ_r m g cos θ R, i.e. tan θ <= μ_r (the paper's rolling-friction
    test, Eq. 4): at 8° (tan = 0.141) it stays at rest; at 20° (tan = 0.364) it rolls with
    (m + I/R²) a = m g (sin θ − μ_r cos θ), a = 5/7 g (sin θ − μ_r cos θ)."""
    mu_r = 0.2
    th = math.radians(8.0)
    sim, _ = _sphere_on_incline(th, 0.9, mu_r)
    a_rest = _slope_accel(sim, th, 0.005, 0.05)
    th2 = math.radians(20.0)
    sim, _ = _sphere_on_incline(th2, 0.9, mu_r)
    a_roll = _slope_accel(sim, th2, 0.005, 0.05)
    return [
        _result(
            "rolling_incline",
            "acceleration at 8 deg / (g sin 8 deg)",
            0.0,
            a_rest / (G * math.sin(th)),
            0.01,
            "tan(theta) <= mu_r: held at rest by the rolling torque (absolute error)",
            absolute=True,
        ),
        _result(
            "rolling_incline",
            "acceleration at 20 deg (m/s^2)",
            5.0 / 7.0 * G * (math.sin(th2) - mu_r * math.cos(th2)),
            a_roll,
            0.02,
            "a = 5/7 g (sin(theta) - mu_r cos(theta)), mu_r = 0.2",
        ),
    ]


def _rolling_deceleration(model: str) -> CaseResult:
    mu_r = 0.1
    table = _table(0.5, 0.5, mu_r, steel=True)
    m = FTB.density * 4.0 / 3.0 * math.pi * R**3
    es = _estar(FTB, STEEL)
    dl = _rest_offset(m, es, R, m * G)
    v0 = 0.05
    st = ParticleState.create(
        [[0.0, 0.0, R - dl]],
        R,
        materials=table,
        velocities=[[v0, 0, 0]],
        angular_velocities=[[0, v0 / (R - dl), 0]],
    )
    plane = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.2, 0.2), "steel", name="plane")
    sim = Simulation(st, table, walls=[plane], gravity=(0, 0, -G), rolling_model=model)
    ts, vs = [], []
    t_stop = v0 / (5.0 / 7.0 * mu_r * G)

    def cb(s: Simulation) -> None:
        ts.append(s.time)
        vs.append(s.state.velocities[0, 0])

    sim.run(until=0.8 * t_stop, callback=cb, callback_interval=0.8 * t_stop / 200)
    sel = np.asarray(ts) > 0.1 * t_stop
    slope = np.polyfit(np.asarray(ts)[sel], np.asarray(vs)[sel], 1)[0]
    return _result(
        "rolling_friction",
        f"deceleration (m/s^2), {model}",
        5.0 / 7.0 * mu_r * G,
        -slope,
        0.05,
        "a = 5/7 mu_r g (rolling torque mu_r F_n R, no slip)",
    )


# -------------------------------------------------------------------------------- bonds
BOND = BondParameters(
    normal_stiffness=1.438e8,
    shear_stiffness=0.447e8,
    critical_normal_stress=10e6,
    critical_shear_stress=10e6,
    radius=1.362e-3,
)


def _bond_pair(
    velocity: tuple[float, float, float], bonds: BondParameters = BOND, gap: float = 2.02e-3
) -> Simulation:
    """Two bonded spheres, both prescribed (fixed): sphere 0 at rest, sphere 1 moving at
    ``velocity``. The force on sphere 0 is the bond's reaction."""
    table = _table(0.5, 0.5, 0.0)
    st = ParticleState.create(
        [[0, 0, 0], [gap, 0, 0]],
        R,
        materials=table,
        velocities=[[0, 0, 0], list(velocity)],
        fixed=[True, True],
    )
    sim = Simulation(st, table, bonds=bonds, bond_formation_time=None, gravity=(0, 0, 0), dt=1e-6)
    sim.form_bonds([[0, 1]])
    return sim


def case_bond_axial() -> list[CaseResult]:
    """Bond pulled apart by Δ: F = S_n A Δ (stiffness per unit area × bond area)."""
    sim = _bond_pair((1e-3, 0, 0))
    sim.run(steps=1000)
    delta = 1e-3 * sim.time
    k = sim.state.force[0, 0] / delta  # the bond pulls sphere 0 towards +x
    return [
        _result(
            "bond_axial",
            "axial stiffness (N/m)",
            BOND.normal_stiffness * BOND.area,
            k,
            0.01,
            "k_n = S_n A, A = pi R_B^2",
        )
    ]


def case_bond_shear() -> list[CaseResult]:
    """Bond sheared by Δ (no rotation): F = S_t A Δ."""
    sim = _bond_pair((0, 1e-3, 0))
    sim.run(steps=1000)
    delta = 1e-3 * sim.time
    k = sim.state.force[0, 1] / delta
    return [
        _result(
            "bond_shear",
            "shear stiffness (N/m)",
            BOND.shear_stiffness * BOND.area,
            k,
            0.01,
            "k_t = S_t A, A = pi R_B^2",
        )
    ]


WEAK = BondParameters(
    normal_stiffness=1.438e8,
    shear_stiffness=0.447e8,
    critical_normal_stress=2e4,
    critical_shear_stress=5e3,
    radius=1.362e-3,
)
"""Weak bonds for the breakage cases (the reference bond would need a 70 mm stretch)."""


def case_bond_break_tension() -> list[CaseResult]:
    """Pulled apart, the bond breaks when −F_n/A reaches σ_c; pushed together to a compressive
    stress of 2 σ_c it stays intact (the criterion's sign: tension is F_n < 0)."""
    v = 2e-2
    sim = _bond_pair((v, 0, 0), bonds=WEAK)
    d_break = WEAK.critical_normal_stress / WEAK.normal_stiffness
    sim.run(steps=int(1.5 * d_break / v / 1e-6))
    b = sim.bonds
    sigma = -b.normal_force[0] / WEAK.area
    out = [
        _result(
            "bond_break_tension",
            "normal stress at break (Pa)",
            WEAK.critical_normal_stress,
            sigma if not b.intact[0] else 0.0,
            0.01,
            "breaks when sigma_c < -F_n/A + 2|M_t| R_B/J (M_t = 0 here)",
        )
    ]
    d2 = 2.0 * d_break
    sim2 = _bond_pair((-v, 0, 0), bonds=WEAK, gap=2.02e-3 + d2)
    sim2.run(steps=int(d2 / v / 1e-6) + 10)
    b2 = sim2.bonds
    reached = -b2.normal_force[0] / WEAK.area < -1.9 * WEAK.critical_normal_stress
    out.append(
        _result(
            "bond_break_tension",
            "intact after compression to 2 sigma_c (1 = yes)",
            1.0,
            float(bool(b2.intact[0]) and reached),
            0.0,
            "compression (F_n > 0) lowers -F_n/A: no break",
            absolute=True,
        )
    )
    return out


def case_bond_break_separation() -> list[CaseResult]:
    """``break_on_separation``: two bonded spheres (R = 1 mm, contact radius 1.2 mm) drawn
    apart at 0.02 m/s with strengths too high to matter break when their centres are
    R_c,i + R_c,j = 2.4 mm apart; without the option the bond survives the same stretch."""
    v = 2e-2
    out = []
    for flag in (True, False):
        bp = BondParameters(1.438e8, 0.447e8, 1e12, 1e12, 1.362e-3, break_on_separation=flag)
        table = _table(0.5, 0.5, 0.0)
        st = ParticleState.create(
            [[0, 0, 0], [2.02e-3, 0, 0]],
            R,
            contact_radius=1.2 * R,
            materials=table,
            velocities=[[0, 0, 0], [v, 0, 0]],
            fixed=[True, True],
        )
        sim = Simulation(st, table, bonds=bp, bond_formation_time=None, gravity=(0, 0, 0), dt=1e-6)
        sim.form_bonds([[0, 1]])
        sim.run(steps=int(0.5e-3 / v / 1e-6))  # to 2.52 mm
        b = sim.bonds
        if flag:
            out.append(
                _result(
                    "bond_break_separation",
                    "centre distance at break (m)",
                    2.4e-3,
                    2.02e-3 + v * float(b.break_time[0]) if not b.intact[0] else 0.0,
                    1e-3,
                    "breaks when |x_j - x_i| > R_c,i + R_c,j (contact spheres separate)",
                )
            )
        else:
            out.append(
                _result(
                    "bond_break_separation",
                    "intact at 2.52 mm without the option (1 = yes)",
                    1.0,
                    float(bool(b.intact[0])),
                    0.0,
                    "off by default: only the stresses break a bond",
                    absolute=True,
                )
            )
    return out


def case_bond_break_shear() -> list[CaseResult]:
    """Sheared, the bond breaks when |F_t|/A + |M_n| R_B/J reaches τ_c."""
    v = 2e-2
    sim = _bond_pair((0, v, 0), bonds=WEAK)
    d_break = WEAK.critical_shear_stress / WEAK.shear_stiffness
    sim.run(steps=int(1.5 * d_break / v / 1e-6))
    b = sim.bonds
    tau = (
        np.linalg.norm(b.shear_force[0]) / WEAK.area
        + abs(b.twist_moment[0]) * WEAK.radius / WEAK.polar_moment
    )
    return [
        _result(
            "bond_break_shear",
            "shear stress at break (Pa)",
            WEAK.critical_shear_stress,
            tau if not b.intact[0] else 0.0,
            0.01,
            "breaks when tau_c < |F_t|/A + |M_n| R_B/J (M_n = 0 here)",
        )
    ]


def case_bond_cantilever() -> list[CaseResult]:
    """Chain of 20 bonded spheres (19 bonds, L = 2 mm), sphere 0 clamped, tip load P: static tip
    deflection vs a Timoshenko cantilever of the bond's equivalent beam: length ℓ = 19 L,
    E = S_n L, G = S_t L, I = π R_B⁴/4, A = π R_B² (shear coefficient 1):
    δ = P ℓ³ / (3 E I) + P ℓ / (G A). (The discrete chain differs from the continuous
    bending term by 1/(4 n²) = 0.07 %.)"""
    n = 20
    lb = 2.0e-3
    bonds = BondParameters(1.438e8, 0.447e8, 1e12, 1e12, 1.0e-3, damping_ratio=0.5)
    table = _table(0.5, 0.0, 0.0)
    x = np.zeros((n, 3))
    x[:, 0] = np.arange(n) * lb
    fixed = np.zeros(n, dtype=bool)
    fixed[0] = True
    st = ParticleState.create(x, 0.999 * lb / 2, materials=table, fixed=fixed)
    sim = Simulation(
        st, table, bonds=bonds, bond_formation_time=None, gravity=(0, 0, 0), local_damping=0.3
    )
    sim.form_bonds(np.stack([np.arange(n - 1), np.arange(1, n)], axis=1))
    ell = (n - 1) * lb
    e_eq, g_eq = bonds.normal_stiffness * lb, bonds.shear_stiffness * lb
    i_b, a_b = bonds.second_moment, bonds.area
    p = 2e-6  # small deflection (0.4 % of the length): linear theory applies
    expected = p * ell**3 / (3 * e_eq * i_b) + p * ell / (g_eq * a_b)
    st.external_force[n - 1, 2] = -p
    last = [0.0]

    def cb(s: Simulation) -> bool:
        dz = -s.state.positions[n - 1, 2]
        done = abs(dz - last[0]) < 1e-6 * abs(dz) and s.kinetic_energy() < 1e-8 * p * expected
        last[0] = dz
        return done

    sim.run(until=5.0, callback=cb, callback_interval=2e-3)
    return [
        _result(
            "bond_cantilever",
            "tip deflection (m)",
            expected,
            -st.positions[n - 1, 2],
            0.05,
            "Timoshenko cantilever: P l^3/(3 E I) + P l/(G A), E = S_n L, G = S_t L, "
            "I = pi R_B^4/4, A = pi R_B^2, l = 19 L",
        )
    ]


# -------------------------------------------------------------------------------- invariants
def _cluster(
    seed: int, nx: int = 3, e: float = 1.0, mu_s: float = 0.0, mu_r: float = 0.0, vel: float = 2e-3
) -> Simulation:
    rng = np.random.default_rng(seed)
    table = _table(e, mu_s, mu_r)
    g = np.stack(np.meshgrid(*[np.arange(nx)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = g * 2.02e-3 + rng.normal(0, 2e-6, g.shape)
    v = rng.normal(0, vel, x.shape)
    v -= v.mean(axis=0)
    w = rng.normal(0, vel / R, x.shape)
    st = ParticleState.create(
        x, R, contact_radius=1.2 * R, materials=table, velocities=v, angular_velocities=w
    )
    return Simulation(st, table, bonds=BOND, gravity=(0, 0, 0))


def case_energy_conservation() -> list[CaseResult]:
    """Undamped, frictionless, elastic bonded 3×3×3 cluster, no gravity, 10⁵ steps: total
    energy (kinetic + bond elastic) conserved within 0.1 %. Checked twice: end vs start at
    dt = 0.05 × the limit, and the drift of the mean energy (first vs last 10 % of the run) at
    the default 0.2 × the limit. (Velocity Verlet's energy *fluctuates* by O((ω dt)²) about a
    constant; it does not drift.)"""
    sim = _cluster(1)
    st = sim.state
    sim = Simulation(st, sim.materials, bonds=BOND, gravity=(0, 0, 0), dt_fraction=0.05)
    e0 = sim.total_energy()
    sim.run(steps=100_000)
    e1 = sim.total_energy()
    out = [
        _result(
            "energy_conservation",
            "total energy after 1e5 steps, dt = 0.05 limit (J)",
            e0,
            e1,
            1e-3,
            "conservation of energy (no dissipation: e = 1, mu = 0, no bond damping)",
        )
    ]
    sim = _cluster(1)
    e0 = sim.total_energy()
    es = []

    def cb(s: Simulation) -> None:
        es.append(s.total_energy())

    sim.run(steps=100_000, callback=cb, callback_interval=500 * sim.dt)
    k = max(1, len(es) // 10)
    drift = (np.mean(es[-k:]) - np.mean(es[:k])) / e0
    out.append(
        _result(
            "energy_conservation",
            "drift of mean energy over 1e5 steps, dt = 0.2 limit (relative)",
            0.0,
            drift,
            1e-3,
            "conservation of energy: no secular drift",
            absolute=True,
        )
    )
    return out


def case_momentum_conservation() -> list[CaseResult]:
    """Free cluster with damping, friction, rolling friction and contacts (two clusters
    colliding), no gravity, no walls: linear momentum is conserved to round-off (Newton's
    third law is exact pair by pair)."""
    a = _cluster(2, nx=3, e=0.366, mu_s=0.5, mu_r=0.05)
    st0 = a.state
    x = np.concatenate([st0.positions, st0.positions + [7.0e-3, 0.5e-3, 0.0]])
    v = np.concatenate([st0.velocities + [0.1, 0, 0], st0.velocities - [0.1, 0, 0]])
    table = _table(0.366, 0.5, 0.05)
    st = ParticleState.create(x, R, contact_radius=1.2 * R, materials=table, velocities=v)
    sim = Simulation(st, table, bonds=BOND, gravity=(0, 0, 0))
    p0 = st.momentum()
    scale = float(np.sum(st.mass * np.linalg.norm(st.velocities, axis=1)))
    sim.run(steps=20_000)
    dp = float(np.linalg.norm(st.momentum() - p0)) / scale
    return [
        _result(
            "momentum_conservation",
            "|P - P0| / sum(m |v|)",
            0.0,
            dp,
            1e-12,
            "conservation of linear momentum (to round-off)",
            absolute=True,
        )
    ]


def case_determinism() -> list[CaseResult]:
    """Two identical runs (the second with one thread) give bit-identical recorder arrays."""
    import numba

    def once(threads: int) -> dict[str, np.ndarray]:
        sim = _cluster(3, nx=3, e=0.366, mu_s=0.5, mu_r=0.05, vel=0.05)
        table = sim.materials
        st = sim.state
        st.velocities[:, 2] -= 0.1
        st2 = ParticleState.create(
            st.positions + [0, 0, 3e-3],
            R,
            contact_radius=1.2 * R,
            materials=_table(0.366, 0.5, 0.05, steel=True),
            velocities=st.velocities,
            angular_velocities=st.angular_velocities,
        )
        floor = TriangleMesh.rectangle((0, 0, 0), (0, 0, 1), (0.05, 0.05), "steel", name="floor")
        del table
        sim = Simulation(
            st2, _table(0.366, 0.5, 0.05, steel=True), walls=[floor], bonds=BOND, threads=threads
        )
        rec = Recorder(1e-4)
        sim.recorders.append(rec)
        sim.run(steps=5000)
        return rec.data

    nt = numba.config.NUMBA_NUM_THREADS
    d1 = once(nt)
    d2 = once(1)
    same = all(np.array_equal(d1[k], d2[k]) for k in d1) and d1.keys() == d2.keys()
    return [
        _result(
            "determinism",
            f"recorders bit-identical ({nt} vs 1 thread; 1 = yes)",
            1.0,
            float(same),
            0.0,
            "same input and seed give the same numbers",
            absolute=True,
        )
    ]


CASES: dict[str, Callable[[], list[CaseResult]]] = {
    "hertz_impact": case_hertz_impact,
    "restitution_pp": case_restitution_pp,
    "restitution_wall": case_restitution_wall,
    "oblique_impact": case_oblique_impact,
    "incline_roll": case_incline_roll,
    "incline_slide": case_incline_slide,
    "incline_clump": case_incline_clump,
    "rolling_friction": case_rolling_friction,
    "rolling_incline": case_rolling_incline,
    "bond_axial": case_bond_axial,
    "bond_shear": case_bond_shear,
    "bond_break_tension": case_bond_break_tension,
    "bond_break_shear": case_bond_break_shear,
    "bond_break_separation": case_bond_break_separation,
    "bond_class_break": case_bond_class_break,
    "bond_softening": case_bond_softening,
    "fragment_removal": case_fragment_removal,
    "bond_cantilever": case_bond_cantilever,
    "energy_conservation": case_energy_conservation,
    "momentum_conservation": case_momentum_conservation,
    "determinism": case_determinism,
}


def run_case(name: str) -> list[CaseResult]:
    """Run one case by name."""
    from demcal.errors import ParameterError

    if name not in CASES:
        raise ParameterError("case", name, f"one of {', '.join(CASES)}")
    return CASES[name]()


def run_cases(names: list[str] | None = None) -> list[CaseResult]:
    """Run the named cases (all by default) and return every checked quantity."""
    out: list[CaseResult] = []
    for n in names or list(CASES):
        out.extend(run_case(n))
    return out
