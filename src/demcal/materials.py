"""Materials, pair interactions and bond parameters (SI units).

A :class:`Material` carries what belongs to one substance (Young's modulus, Poisson's ratio,
density). An :class:`Interaction` carries what belongs to a *pair* of substances as EDEM does
(coefficient of restitution, static friction, rolling friction): FTB–FTB, FTB–steel,
FTB–rubber. A :class:`MaterialTable` holds both and answers ``interaction(a, b)`` in either
order; an unknown pair is an error, never a silent default. :class:`BondParameters` are the
EDEM "Hertz–Mindlin with bonding" parameters (stiffness per unit area, critical stresses, bond
radius).

Everything is validated once, here, with errors that name the parameter, the value and the
allowed range (:class:`demcal.errors.ParameterError`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demcal.errors import InputFileError, ParameterError, check_positive
from demcal.units import G_PER_CM3, MPA

__all__ = [
    "BondParameters",
    "Interaction",
    "Material",
    "MaterialTable",
    "ftb_paper_table",
]


def _finite(field: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(field, value, "a finite number")
    return v


@dataclass(frozen=True)
class Material:
    """One substance.

    Parameters
    ----------
    name: key used by particles, meshes and interactions (e.g. ``"FTB"``, ``"steel"``).
    youngs_modulus: E in Pa (> 0).
    poisson_ratio: ν (−1 < ν < 0.5).
    density: ρ in kg/m³ (> 0).
    """

    name: str
    youngs_modulus: float
    poisson_ratio: float
    density: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or "-" in self.name:
            raise ParameterError("material name", self.name, "a non-empty string without '-'")
        object.__setattr__(
            self,
            "youngs_modulus",
            check_positive(
                f"{self.name}.youngs_modulus", _finite("youngs_modulus", self.youngs_modulus)
            ),
        )
        nu = _finite(f"{self.name}.poisson_ratio", self.poisson_ratio)
        if not (-1.0 < nu < 0.5):
            raise ParameterError(
                f"{self.name}.poisson_ratio", self.poisson_ratio, "-1 < poisson_ratio < 0.5"
            )
        object.__setattr__(self, "poisson_ratio", nu)
        object.__setattr__(
            self,
            "density",
            check_positive(f"{self.name}.density", _finite("density", self.density)),
        )

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + ν)) in Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def rayleigh_time_step(self, radius: float) -> float:
        """Rayleigh time step T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) in s for radius R (m)."""
        return (
            math.pi
            * radius
            * math.sqrt(self.density / self.shear_modulus)
            / (0.1631 * self.poisson_ratio + 0.8766)
        )


@dataclass(frozen=True)
class Interaction:
    """Properties of a pair of materials (EDEM's "interaction").

    Parameters
    ----------
    restitution: coefficient of restitution e, 0 < e <= 1 (1 = elastic, no damping).
    static_friction: Coulomb coefficient μ_s >= 0.
    rolling_friction: EDEM constant-directional-torque coefficient μ_r >= 0 (dimensionless,
        torque = μ_r F_n R).
    """

    restitution: float
    static_friction: float
    rolling_friction: float

    def __post_init__(self) -> None:
        e = _finite("restitution", self.restitution)
        if not (0.0 < e <= 1.0):
            raise ParameterError("restitution", self.restitution, "0 < restitution <= 1")
        object.__setattr__(self, "restitution", e)
        for field in ("static_friction", "rolling_friction"):
            v = _finite(field, getattr(self, field))
            if v < 0.0:
                raise ParameterError(field, getattr(self, field), f"{field} >= 0")
            object.__setattr__(self, field, v)

    @property
    def damping_beta(self) -> float:
        """β = ln e / √(ln² e + π²) (≤ 0), EDEM's damping factor from restitution: exact for the
        unclipped normal force (``Simulation(normal_damping="unclipped")``); the engine's default
        clipped law uses :func:`demcal.engine.restitution.clipped_beta` instead."""
        le = math.log(self.restitution)
        return le / math.sqrt(le * le + math.pi * math.pi)


def _pair_key(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


class MaterialTable:
    """Materials and the interactions between pairs of them.

    Parameters
    ----------
    materials: the substances (names unique).
    interactions: ``{(name_a, name_b): Interaction}``; order within a pair is free; a key may
        also be the string ``"a-b"`` as in the TOML material file.
    """

    def __init__(
        self,
        materials: Iterable[Material],
        interactions: Mapping[tuple[str, str] | str, Interaction],
    ) -> None:
        self._materials: dict[str, Material] = {}
        for m in materials:
            if not isinstance(m, Material):
                raise ParameterError("materials", m, "Material objects")
            if m.name in self._materials:
                raise ParameterError("materials", m.name, "unique material names")
            self._materials[m.name] = m
        self._interactions: dict[tuple[str, str], Interaction] = {}
        for key, inter in interactions.items():
            if isinstance(key, str):
                parts = key.split("-")
                if len(parts) != 2:
                    raise ParameterError("interaction", key, "a pair written 'a-b'")
                key = (parts[0], parts[1])
            a, b = key
            for name in (a, b):
                if name not in self._materials:
                    raise ParameterError(
                        "interaction material",
                        name,
                        f"one of the defined materials {sorted(self._materials)}",
                    )
            if not isinstance(inter, Interaction):
                raise ParameterError(f"interaction {a}-{b}", inter, "an Interaction")
            self._interactions[_pair_key(a, b)] = inter

    @property
    def names(self) -> list[str]:
        """Material names in definition order (their index is the material id)."""
        return list(self._materials)

    def index(self, name: str) -> int:
        """Material id of ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ParameterError(
                "material", name, f"one of the defined materials {self.names}"
            ) from None

    def material(self, name: str) -> Material:
        """The :class:`Material` called ``name``."""
        if name not in self._materials:
            raise ParameterError("material", name, f"one of the defined materials {self.names}")
        return self._materials[name]

    def has_interaction(self, a: str, b: str) -> bool:
        """Whether the pair (a, b) is defined."""
        return _pair_key(a, b) in self._interactions

    def interaction(self, a: str, b: str) -> Interaction:
        """The :class:`Interaction` of materials ``a`` and ``b`` (either order)."""
        self.material(a)
        self.material(b)
        key = _pair_key(a, b)
        if key not in self._interactions:
            defined = sorted(f"{x}-{y}" for x, y in self._interactions)
            raise ParameterError(
                "material pair",
                f"{a}-{b}",
                f"one of the defined interactions {defined}",
                hint='add an [interactions."' + f"{a}-{b}" + '"] table',
            )
        return self._interactions[key]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> MaterialTable:
        """Build from the material-file layout (docs/contracts.md): ``materials.<name>`` with
        ``poisson_ratio``, ``elastic_modulus_MPa``, ``density_g_cm3`` and
        ``interactions."a-b"`` with ``restitution``, ``static_friction``,
        ``rolling_friction``. Lab units in the keys are converted to SI here."""
        mats = []
        for name, t in dict(data.get("materials", {})).items():
            try:
                mats.append(
                    Material(
                        name,
                        youngs_modulus=float(t["elastic_modulus_MPa"]) * MPA,
                        poisson_ratio=float(t["poisson_ratio"]),
                        density=float(t["density_g_cm3"]) * G_PER_CM3,
                    )
                )
            except KeyError as exc:
                raise InputFileError(source, f"materials.{name}: missing key {exc}") from None
        inters = {}
        for key, t in dict(data.get("interactions", {})).items():
            try:
                inters[key] = Interaction(
                    float(t["restitution"]),
                    float(t["static_friction"]),
                    float(t["rolling_friction"]),
                )
            except KeyError as exc:
                raise InputFileError(source, f"interactions.{key}: missing key {exc}") from None
        return cls(mats, inters)

    @classmethod
    def from_toml(cls, path: str | Path) -> MaterialTable:
        """Read a material TOML file (layout in docs/contracts.md)."""
        p = Path(path)
        try:
            data = tomllib.loads(p.read_text())
        except FileNotFoundError:
            raise InputFileError(str(p), "file not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(str(p), f"not valid TOML: {exc}") from None
        return cls.from_dict(data, source=str(p))

    def __repr__(self) -> str:
        return f"MaterialTable(materials={self.names}, interactions={sorted(self._interactions)})"


@dataclass(frozen=True)
class BondParameters:
    """EDEM bond parameters (Potyondy & Cundall 2004 parallel bond, EDEM semantics).

    Parameters
    ----------
    normal_stiffness: S_n, normal stiffness per unit area in N/m³ (> 0).
    shear_stiffness: S_t, tangential stiffness per unit area in N/m³ (> 0).
    critical_normal_stress: σ_c in Pa (> 0).
    critical_shear_stress: τ_c in Pa (> 0).
    radius: bond radius R_B in m (> 0); A = π R_B², J = π R_B⁴ / 2, I = J / 2.
    damping_ratio: optional bond damping ζ >= 0 (0 = EDEM's undamped bond, the default): a
        dashpot −2 ζ √(k m*) v on each of the four bond springs (k = S_n A, S_t A, S_t J,
        S_n J/2 with m* the reduced mass or moment of inertia); see docs/engine.md.
    break_on_separation: also break a bond when its spheres' centres are farther apart than the
        sum of their contact radii, i.e. when the contact spheres stop overlapping (off by
        default; whether EDEM does this is not documented — an option to test, docs/engine.md).
    softening_ratio: λ >= 1, the softening bond's ratio of the breaking to the peak failure
        index (1 = EDEM's brittle bond, the default). With λ > 1 a bond past its strength
        softens linearly to zero at λ times the stretch of its peak, so breaking it in tension
        takes λ times the work (a cohesive law; kernels/bonds.py, docs/mechanism.md).
    """

    normal_stiffness: float
    shear_stiffness: float
    critical_normal_stress: float
    critical_shear_stress: float
    radius: float
    damping_ratio: float = 0.0
    break_on_separation: bool = False
    softening_ratio: float = 1.0

    def __post_init__(self) -> None:
        for field in (
            "normal_stiffness",
            "shear_stiffness",
            "critical_normal_stress",
            "critical_shear_stress",
            "radius",
        ):
            object.__setattr__(
                self, field, check_positive(field, _finite(field, getattr(self, field)))
            )
        z = _finite("damping_ratio", self.damping_ratio)
        if z < 0.0:
            raise ParameterError("damping_ratio", self.damping_ratio, "damping_ratio >= 0")
        object.__setattr__(self, "damping_ratio", z)
        if self.break_on_separation not in (True, False):
            raise ParameterError("break_on_separation", self.break_on_separation, "True or False")
        object.__setattr__(self, "break_on_separation", bool(self.break_on_separation))
        lam = _finite("softening_ratio", self.softening_ratio)
        if lam < 1.0:
            raise ParameterError(
                "softening_ratio", self.softening_ratio, "softening_ratio >= 1 (1 = brittle)"
            )
        object.__setattr__(self, "softening_ratio", lam)

    @property
    def area(self) -> float:
        """A = π R_B² (m²)."""
        return math.pi * self.radius**2

    @property
    def polar_moment(self) -> float:
        """J = π R_B⁴ / 2 (m⁴)."""
        return 0.5 * math.pi * self.radius**4

    @property
    def second_moment(self) -> float:
        """I = J / 2 = π R_B⁴ / 4 (m⁴)."""
        return 0.25 * math.pi * self.radius**4


def ftb_paper_table() -> MaterialTable:
    """FTB, stainless steel and industrial rubber after Zheng et al. (2025), Table 1.

    Measured in the paper: FTB E = 7.93 MPa, ν = 0.373, ρ = 1040 kg/m³; FTB–steel e = 0.606,
    μ_s = 0.63, μ_r = 0.14; FTB–FTB e = 0.366; FTB–rubber μ_s = 0.66. Not measured there and
    *assumed* here (change them for real work): FTB–FTB μ_s = 0.5, μ_r = 0.05 (the shared
    reference-bulb workload's values); FTB–rubber e = 0.606 and μ_r = 0.14 (the steel values);
    steel E = 2e11 Pa, ν = 0.3, ρ = 7850; rubber E = 7.8e6 Pa, ν = 0.47, ρ = 1150 (common
    EDEM library values)."""
    ftb = Material("FTB", youngs_modulus=7.93e6, poisson_ratio=0.373, density=1040.0)
    steel = Material("steel", youngs_modulus=2.0e11, poisson_ratio=0.30, density=7850.0)
    rubber = Material("rubber", youngs_modulus=7.8e6, poisson_ratio=0.47, density=1150.0)
    return MaterialTable(
        [ftb, steel, rubber],
        {
            ("FTB", "FTB"): Interaction(0.366, 0.50, 0.05),
            ("FTB", "steel"): Interaction(0.606, 0.63, 0.14),
            ("FTB", "rubber"): Interaction(0.606, 0.66, 0.14),
        },
    )
