"""Experiment configuration: pydantic models of the virtual-test TOML, lab units at the edge.

An experiment file has these tables (every key carries its unit; unknown keys are refused with
the field named)::

    include = ["material.toml"]          # optional; merged first, this file fills in/overrides
    [materials.FTB]                      # contract "Material file" (docs/contracts.md)
    [interactions."FTB-steel"]           # pair of materials, order free
    [sample]                             # optional, informational
    [specimen]                           # file = "x.npz" | config = "x.toml" | inline settings
    [bonds]                              # the six calibration factors and bond damping
    [test]                               # kind = "shear" | "compression", blade, speed, travel ...
    [simulation]                         # time step, speed factor k, density factor, seed ...
    [preset.quick.simulation]            # override tables chosen by load_...(preset="quick")

``specimen = "x.npz"`` or ``specimen = "x.toml"`` (a string) is short for ``[specimen] file =`` /
``config =``. Relative paths are relative to the file that names them.

Conversion to SI happens once, in :attr:`ExperimentConfig.si` (a frozen :class:`SIParameters`),
when the model is validated; the engine-facing objects are built from it.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from demcal.errors import InputFileError, ParameterError
from demcal.units import G_PER_CM3, MM, MM_PER_MIN, MPA

BLADES = ("flat", "arc", "oblique")
MESH_SUFFIXES = (".stl", ".obj", ".ply")

#: flat names accepted by :meth:`ExperimentConfig.with_parameters` (paper factors x1..x6 first)
FACTOR_KEYS = (
    "contact_radius_mm",
    "normal_stiffness_N_per_m3",
    "shear_stiffness_N_per_m3",
    "critical_normal_stress_Pa",
    "critical_shear_stress_Pa",
    "bond_radius_mm",
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# --------------------------------------------------------------------------- materials


class MaterialSpec(_Strict):
    """One material (contract "Material file"): lab units in the keys."""

    poisson_ratio: float = Field(gt=0.0, lt=0.5)
    elastic_modulus_MPa: float = Field(gt=0.0)
    density_g_cm3: float = Field(gt=0.0)


class InteractionSpec(_Strict):
    """Properties of a pair of materials; a material file may give only some of them."""

    restitution: float | None = Field(default=None, gt=0.0, le=1.0)
    static_friction: float | None = Field(default=None, ge=0.0)
    rolling_friction: float | None = Field(default=None, ge=0.0)


def pair_key(a: str, b: str) -> tuple[str, str]:
    """Order-free key of a pair of material names."""
    return (a, b) if a <= b else (b, a)


# --------------------------------------------------------------------------- sections


class SpecimenSection(BaseModel):
    """Where the bulb comes from.

    Exactly one of: ``file`` (a built specimen, ``.npz`` from ``demcal specimen build``),
    ``config`` (a specimen TOML, e.g. ``examples/specimen_ftb_paper.toml``, built on the fly and
    cached) or inline settings (any other keys, passed to ``demcal.specimen.SpecimenConfig``).
    Inline keys may also be given together with ``config`` to override that file's values.
    ``material`` names the particles' material (default ``FTB``).
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    material: str = "FTB"
    file: str | None = None
    config: str | None = None

    @model_validator(mode="after")
    def _one_source(self) -> SpecimenSection:
        extra = dict(self.model_extra or {})
        if self.file is not None and (self.config is not None or extra):
            raise ValueError(
                "specimen.file cannot be combined with specimen.config or inline settings "
                f"(got also: {', '.join(['config'] * (self.config is not None) + list(extra))})"
            )
        if self.file is None and self.config is None and not extra:
            raise ValueError("give specimen.file, specimen.config or inline specimen settings")
        if self.file is not None and not self.file.endswith(".npz"):
            raise ValueError(f"specimen.file = {self.file!r}: a built specimen .npz is expected")
        return self

    @property
    def inline(self) -> dict[str, Any]:
        """The inline specimen settings (everything but material/file/config)."""
        return dict(self.model_extra or {})


class JointSection(_Strict):
    """``[bonds.joint]``: the bonds across the lobe joint, a class of their own
    (:mod:`demcal.specimen.bond_classes`). The plane is in the whole specimen's frame (the
    parametric FTB's groove: point (0, 0, 0) mm, normal (1, 0, 0)); its factors multiply the
    tissue's S_n, S_t and σ_c, τ_c."""

    plane_point_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    plane_normal: tuple[float, float, float] = (1.0, 0.0, 0.0)
    stiffness_factor: float = Field(default=1.0, gt=0.0)
    strength_factor: float = Field(default=1.0, gt=0.0)


class HeterogeneitySection(_Strict):
    """``[bonds.heterogeneity]``: per-bond strength factors of mean 1, seeded by the packing
    seed (``seed`` overrides): ``"uniform"`` U(1 − s, 1 + s) (EDEM Bonding V2's range, s =
    ``spread_fraction``) or ``"weibull"`` of modulus ``weibull_modulus``."""

    distribution: Literal["none", "uniform", "weibull"] = "none"
    spread_fraction: float = Field(default=0.0, ge=0.0, lt=1.0)
    weibull_modulus: float = Field(default=5.0, gt=0.0)
    seed: int | None = Field(default=None, ge=0)


class BondsSection(_Strict):
    """Bond parameters in the paper's units (factors x1..x6) and the bond damping option.

    ``scaling = "particle_radius"`` keeps the paper's ratios when the specimen's spheres are not
    the paper's ~1 mm: with ``s = R_mean / reference_particle_radius_mm`` the contact and bond
    radii are multiplied by ``s`` and the stiffnesses per unit area divided by ``s`` (a bonded
    lattice of spacing L has modulus ~ S·πR_B²/L, which is then unchanged; the strengths σ_c, τ_c
    are stresses and stay as given). ``"absolute"`` (default) uses the values as written.
    ``contact_radius_mm`` omitted means: keep the specimen's own contact radius and bonds.
    ``break_on_separation = true`` also breaks a bond once its contact spheres stop overlapping
    (an option to test an EDEM hypothesis; docs/engine.md).
    """

    contact_radius_mm: float | None = Field(default=None, gt=0.0)
    normal_stiffness_N_per_m3: float = Field(gt=0.0)
    shear_stiffness_N_per_m3: float = Field(gt=0.0)
    critical_normal_stress_Pa: float = Field(gt=0.0)
    critical_shear_stress_Pa: float = Field(gt=0.0)
    bond_radius_mm: float = Field(gt=0.0)
    bond_damping_ratio: float = Field(default=0.0, ge=0.0, le=1.0)
    break_on_separation: bool = False
    #: the softening bond (docs/mechanism.md "Softening bonds"): λ >= 1, 1 = EDEM's brittle bond
    softening_ratio: float = Field(default=1.0, ge=1.0)
    scaling: Literal["absolute", "particle_radius"] = "absolute"
    reference_particle_radius_mm: float = Field(default=1.0, gt=0.0)
    #: bond classes (docs/mechanism.md): the lobe joint and heterogeneous strengths; left out,
    #: every bond has the values above (the homogeneous bulb)
    joint: JointSection | None = None
    heterogeneity: HeterogeneitySection | None = None


class TestSection(_Strict):
    """The texture-analyzer test.

    Shear: the half bulb lies cut face down; the blade starts ``start_gap_mm`` above the
    specimen's top and descends at ``speed_mm_per_min`` (× the simulation's ``speed_factor``)
    for ``travel_mm`` or, when omitted, until its edge is ``end_gap_mm`` above the base
    (omitted: one mean sphere diameter — the last layer of spheres on the base cannot be cut,
    only crushed between edge and base, and that crushing would otherwise set the maximum).
    Compression: the whole bulb under the flat probe; travel ``travel_mm`` or, when omitted,
    ``compression_strain`` × the specimen height. Settling under gravity (``settling_time_s``)
    precedes the loading; bonds form at ``bond_formation_time_s`` (0: before settling).
    Settling lasts at least ``settling_time_s`` and goes on (1 ms at a time, at most
    ``settling_max_time_s``) until the base carries the weight within
    ``settling_force_tolerance`` and the kinetic energy is below
    ``settling_energy_tolerance × weight × height``: the half bulb, released touching the base
    with one sphere, must tip onto its cut face. During settling only, PFC local damping
    ``settling_local_damping`` (default 0.5) removes the rocking and the ringing of the fresh
    bonds; loading uses ``simulation.local_damping`` (default 0, as EDEM).
    ``settling_bonds``: ``"own"`` (default) settles the specimen with the run's own bonds;
    ``"shared"`` settles it once with the bonds written in the experiment file (its ``[bonds]``
    and preset, before any campaign or command-line change) and then forms the run's bonds on
    that settled state, unloaded at the settled distances (EDEM's bond formation after the
    particles have settled): one settling per packing instead of one per parameter set
    (docs/experiments.md, "Shared settling").
    Shear only: ``slice_push_ratio`` ξ moves the blade along its edge (+y) at ξ × the cutting
    speed (Atkins' slice–push ratio, 0: a straight push); ``stop_after_break`` ends the stroke
    once the force on the blade is below ``trigger_force_N`` and no sphere lies in the region
    the edge still sweeps, even moving on at its present speed until the stroke's end; the
    indices use the stroke with a zero tail (docs/blades.md, "Stop after break").
    ``cut_through`` slots the platform under the blade's plane (``slot_width_mm``, default
    the blade's thickness + 0.4 mm, narrower than the smallest sphere) and drives the blade
    until the highest point of its edge over the specimen reaches the platform's top: an arc
    or oblique blade cuts the whole section instead of stopping at the platform.
    """

    __test__ = False  # not a pytest test class

    kind: Literal["shear", "compression"]
    blade: str = "flat"
    tool_material: str = "steel"
    base_material: str = "steel"
    speed_mm_per_min: float = Field(default=400.0, gt=0.0)
    travel_mm: float | None = Field(default=None, gt=0.0)
    end_gap_mm: float | None = Field(default=None, ge=0.0)
    compression_strain: float = Field(default=0.5, gt=0.0, lt=1.0)
    start_gap_mm: float = Field(default=0.5, ge=0.0)
    settling_time_s: float = Field(default=0.01, ge=0.0)
    settling_max_time_s: float = Field(default=0.3, ge=0.0)
    settling_force_tolerance: float = Field(default=0.01, gt=0.0)
    settling_energy_tolerance: float = Field(default=1e-6, gt=0.0)
    settling_local_damping: float = Field(default=0.5, ge=0.0, lt=1.0)
    bond_formation_time_s: float = Field(default=0.0, ge=0.0)
    settling_bonds: Literal["own", "shared"] = "own"
    record_interval_mm: float = Field(default=0.01, gt=0.0)
    trigger_force_N: float = Field(default=0.049, gt=0.0)
    rupture_drop_fraction: float = Field(default=0.10, gt=0.0, lt=1.0)
    rupture_window_mm: float = Field(default=1.0, gt=0.0)
    rupture_min_prominence_N: float | None = Field(default=None, ge=0.0)
    stiffness_low_fraction: float = Field(default=0.2, ge=0.0, lt=1.0)
    stiffness_high_fraction: float = Field(default=0.8, gt=0.0, le=1.0)
    tool_geometry: dict[str, float | bool] = Field(default_factory=dict)
    tool_mesh_units: Literal["m", "cm", "mm", "um", "in"] = "mm"
    #: shear: tangential / normal blade speed (Atkins' slice-push ratio; docs/blades.md)
    slice_push_ratio: float = Field(default=0.0, ge=0.0, le=20.0)
    #: shear: end the stroke once nothing is left to cut (docs/blades.md, "Stop after break")
    stop_after_break: bool = False
    #: shear: a slotted platform; the stroke goes on until the whole edge is below its top
    cut_through: bool = False
    #: shear, cut_through: the slot's width (default the blade's thickness + 0.4 mm)
    slot_width_mm: float | None = Field(default=None, gt=0.0)
    #: compression: end the stroke once the force has stayed below ``stop_force_fraction`` ×
    #: its largest value so far over the last ``stop_travel_mm`` of travel: the bulb has split
    #: and the probe pushes through its halves (docs/experiments.md, "Stop after rupture";
    #: measured on 96 full strokes, bench/compression_stop_rule.py)
    stop_after_rupture: bool = False
    stop_force_fraction: float = Field(default=0.5, gt=0.0, lt=1.0)
    stop_travel_mm: float = Field(default=1.0, gt=0.0)

    @model_validator(mode="after")
    def _stop_rule_of_the_kind(self) -> TestSection:
        if self.stop_after_rupture and self.kind != "compression":
            raise ParameterError(
                "test.stop_after_rupture",
                True,
                "false for a shear test (its stop rule is test.stop_after_break)",
            )
        return self

    @field_validator("blade")
    @classmethod
    def _blade(cls, v: str) -> str:
        if v in BLADES or v.lower().endswith(MESH_SUFFIXES):
            return v
        raise ValueError(
            f"blade = {v!r}: allowed: one of {', '.join(BLADES)} or a mesh file "
            f"({', '.join(MESH_SUFFIXES)})"
        )

    @model_validator(mode="after")
    def _fractions(self) -> TestSection:
        if self.stiffness_high_fraction <= self.stiffness_low_fraction:
            raise ValueError(
                f"stiffness_high_fraction = {self.stiffness_high_fraction} must be > "
                f"stiffness_low_fraction = {self.stiffness_low_fraction}"
            )
        return self


class SimulationSection(_Strict):
    """Numerics.

    ``speed_factor`` k multiplies the tool speed (quasi-static acceleration; 1 = the lab's
    speed). ``density_factor`` f multiplies every particle density (mass scaling) and divides
    gravity by f, so the specimen's weight is unchanged while the stable step grows by √f.
    Both are recorded in every summary. ``dt_s`` overrides the automatic step (the engine
    refuses an unstable one); ``dt_fraction`` is the fraction of the critical step otherwise.
    ``seed`` selects the specimen packing when the specimen is built from settings (it overrides
    the specimen's own seed); it has no effect on a prebuilt ``.npz``. ``snapshots`` > 0 keeps
    that many particle snapshots for a ParaView ``.pvd`` series. Settled states are cached in
    ``cache_dir`` (default ``$DEMCAL_CACHE_DIR`` or ``~/.cache/demcal``). ``threads`` caps
    the engine's Numba threads for this run (default: Numba's setting; use 1 per worker when
    several runs share the cores — oversubscribed threads slow the kernels many times over).
    ``rolling_model`` is the engine's rolling resistance: ``"epsd"`` (default, the
    elastic–plastic rolling spring) or ``"cdt"`` (EDEM's constant directional torque); both
    limit the torque to μ_r F_n R (docs/engine.md, "Rolling resistance").
    ``normal_damping`` is the Hertz–Mindlin normal-force law: ``"clipped"`` (default; elastic
    plus damping never below zero, the damping factor chosen so the pair's restitution is kept)
    or ``"unclipped"`` (EDEM's formula as documented, attractive before separation);
    docs/engine.md, "Normal force never attractive".
    ``max_rayleigh_fraction`` caps the automatic step at that fraction of the Rayleigh step
    (default 0.14; ``None``: no cap): with a large ``dt_fraction`` of the bond limit, damped
    contacts would otherwise set the stability limit (docs/engine.md, "Time step").
    """

    dt_s: float | None = Field(default=None, gt=0.0)
    dt_fraction: float = Field(default=0.2, gt=0.0, le=1.0)
    speed_factor: float = Field(default=1.0, gt=0.0)
    density_factor: float = Field(default=1.0, ge=1.0)
    seed: int | None = Field(default=None, ge=0)
    gravity_m_per_s2: float = Field(default=9.81, ge=0.0)
    snapshots: int = Field(default=0, ge=0)
    cache_dir: str | None = None
    use_cache: bool = True
    progress_interval_s: float = Field(default=0.5, gt=0.0)
    threads: int | None = Field(default=None, ge=1)
    local_damping: float = Field(default=0.0, ge=0.0, lt=1.0)
    rolling_model: Literal["epsd", "cdt"] = "epsd"
    max_rayleigh_fraction: float | None = Field(default=0.14, gt=0.0, le=1.0)
    normal_damping: Literal["clipped", "unclipped"] = "clipped"


# --------------------------------------------------------------------------- SI view


@dataclass(frozen=True)
class SIParameters:
    """Every number the run needs, in SI units (converted once from the config)."""

    contact_radius: float | None  # m (before particle-radius scaling)
    normal_stiffness: float  # N/m^3
    shear_stiffness: float  # N/m^3
    critical_normal_stress: float  # Pa
    critical_shear_stress: float  # Pa
    bond_radius: float  # m (before particle-radius scaling)
    bond_damping_ratio: float
    reference_particle_radius: float  # m
    speed: float  # m/s at the lab (before speed_factor)
    tool_speed: float  # m/s used in the simulation (speed * speed_factor)
    travel: float | None  # m
    end_gap: float | None  # m (None: one mean sphere diameter of the specimen)
    start_gap: float  # m
    record_interval_distance: float  # m of tool travel between samples
    rupture_window: float  # m
    gravity: float  # m/s^2 used in the simulation (g / density_factor)


# --------------------------------------------------------------------------- root


class ExperimentConfig(_Strict):
    """A complete, validated virtual-test configuration (see the module docstring)."""

    include: list[str] = Field(default_factory=list)
    materials: dict[str, MaterialSpec]
    interactions: dict[str, InteractionSpec] = Field(default_factory=dict)
    sample: dict[str, float] = Field(default_factory=dict)
    specimen: SpecimenSection
    bonds: BondsSection
    test: TestSection
    simulation: SimulationSection = Field(default_factory=SimulationSection)
    preset_name: str | None = None
    source: str | None = None

    _si: SIParameters | None = PrivateAttr(default=None)

    @field_validator("specimen", mode="before")
    @classmethod
    def _specimen_string(cls, v: Any) -> Any:
        if isinstance(v, str):
            return {"file": v} if v.endswith(".npz") else {"config": v}
        return v

    @field_validator("interactions", mode="before")
    @classmethod
    def _pair_names(cls, v: Any) -> Any:
        if isinstance(v, dict):
            for name in v:
                if not isinstance(name, str) or len(name.split("-")) != 2 or "" in name.split("-"):
                    raise ValueError(
                        f"interaction name {name!r}: two material names joined by '-', "
                        'e.g. "FTB-steel"'
                    )
        return v

    @model_validator(mode="after")
    def _consistent(self) -> ExperimentConfig:
        used = [self.specimen.material, self.test.tool_material, self.test.base_material]
        for role, name in zip(
            ("specimen.material", "test.tool_material", "test.base_material"), used
        ):
            if name not in self.materials:
                raise ValueError(
                    f"{role} = {name!r} has no [materials.{name}] table; defined: "
                    f"{', '.join(sorted(self.materials)) or 'none'}"
                )
        pairs = self.interaction_table()
        spec = self.specimen.material
        for other in {spec, self.test.tool_material, self.test.base_material}:
            key = pair_key(spec, other)
            got = pairs.get(key)
            missing = [
                f
                for f in ("restitution", "static_friction", "rolling_friction")
                if got is None or getattr(got, f) is None
            ]
            if missing:
                raise ValueError(
                    f'interactions."{key[0]}-{key[1]}" needs {", ".join(missing)} '
                    "(the pair is used by this test)"
                )
        return self

    def model_post_init(self, __context: Any) -> None:
        b, t, s = self.bonds, self.test, self.simulation
        speed = t.speed_mm_per_min * MM_PER_MIN
        self._si = SIParameters(
            contact_radius=None if b.contact_radius_mm is None else b.contact_radius_mm * MM,
            normal_stiffness=b.normal_stiffness_N_per_m3,
            shear_stiffness=b.shear_stiffness_N_per_m3,
            critical_normal_stress=b.critical_normal_stress_Pa,
            critical_shear_stress=b.critical_shear_stress_Pa,
            bond_radius=b.bond_radius_mm * MM,
            bond_damping_ratio=b.bond_damping_ratio,
            reference_particle_radius=b.reference_particle_radius_mm * MM,
            speed=speed,
            tool_speed=speed * s.speed_factor,
            travel=None if t.travel_mm is None else t.travel_mm * MM,
            end_gap=None if t.end_gap_mm is None else t.end_gap_mm * MM,
            start_gap=t.start_gap_mm * MM,
            record_interval_distance=t.record_interval_mm * MM,
            rupture_window=t.rupture_window_mm * MM,
            gravity=s.gravity_m_per_s2 / s.density_factor,
        )

    # ------------------------------------------------------------------ views

    @property
    def si(self) -> SIParameters:
        """The SI view of this config (computed once at validation)."""
        assert self._si is not None
        return self._si

    def interaction_table(self) -> dict[tuple[str, str], InteractionSpec]:
        """Interactions keyed by order-free pair; a pair given twice ("a-b", "b-a") is merged."""
        out: dict[tuple[str, str], InteractionSpec] = {}
        for name, spec in self.interactions.items():
            a, b = name.split("-")
            key = pair_key(a, b)
            if key in out:
                merged = out[key].model_dump(exclude_none=True) | spec.model_dump(exclude_none=True)
                spec = InteractionSpec(**merged)
            out[key] = spec
        return out

    def material_si(self, name: str) -> dict[str, float]:
        """``{"youngs_modulus": Pa, "poisson_ratio": -, "density": kg/m^3}`` of one material.

        The specimen material's density is multiplied by ``simulation.density_factor``.
        """
        m = self.materials[name]
        rho = m.density_g_cm3 * G_PER_CM3
        if name == self.specimen.material:
            rho *= self.simulation.density_factor
        return {
            "youngs_modulus": m.elastic_modulus_MPa * MPA,
            "poisson_ratio": m.poisson_ratio,
            "density": rho,
        }

    # ------------------------------------------------------------------ changes

    def with_parameters(self, params: dict[str, Any]) -> ExperimentConfig:
        """A new validated config with some values replaced.

        Keys are either flat field names that occur in exactly one section (the six factors
        ``contact_radius_mm`` … ``bond_radius_mm``, ``bond_damping_ratio``, ``blade``,
        ``speed_mm_per_min``, ``seed``, ``speed_factor`` …) or dotted paths
        (``"simulation.speed_factor"``, ``"materials.FTB.elastic_modulus_MPa"``). An unknown
        key raises :class:`~demcal.errors.ParameterError` naming it.
        """
        data = self.model_dump(mode="python")
        sections = ("bonds", "test", "simulation")
        for key, value in params.items():
            if "." in key:
                path = key.split(".")
            else:
                owners = [s for s in sections if key in data[s]]
                if len(owners) != 1:
                    known = sorted(set().union(*(data[s] for s in sections)))
                    raise ParameterError(
                        key, value, "a field of bonds, test or simulation: " + ", ".join(known)
                    )
                path = [owners[0], key]
            node = data
            for part in path[:-1]:
                if not isinstance(node.get(part), dict):
                    raise ParameterError(key, value, "an existing config path")
                node = node[part]
            # specimen settings and material tables may gain keys (validated below)
            if path[-1] not in node and path[0] not in ("specimen", "materials", "interactions"):
                raise ParameterError(key, value, "an existing config path")
            node[path[-1]] = value
        return _validate(data, self.source or "<parameters>")


# --------------------------------------------------------------------------- loading


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputFileError(str(path), "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(str(path), f"not valid TOML: {exc}") from None


def _resolve_paths(data: dict[str, Any], base: Path) -> None:
    """Make the file paths a config names absolute (relative to the file naming them)."""
    spec = data.get("specimen")
    if isinstance(spec, str):
        data["specimen"] = str((base / spec).resolve())
    elif isinstance(spec, dict):
        for k in ("file", "config"):
            if isinstance(spec.get(k), str):
                spec[k] = str((base / spec[k]).resolve())
    test = data.get("test")
    if isinstance(test, dict) and isinstance(test.get("blade"), str):
        if test["blade"].lower().endswith(MESH_SUFFIXES):
            test["blade"] = str((base / test["blade"]).resolve())
    for pre in (data.get("preset") or {}).values():
        if isinstance(pre, dict):
            _resolve_paths(pre, base)
    sim = data.get("simulation")
    if isinstance(sim, dict) and isinstance(sim.get("cache_dir"), str):
        sim["cache_dir"] = str((base / sim["cache_dir"]).expanduser().resolve())


def _load_with_includes(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    path = path.resolve()
    if path in seen:
        raise InputFileError(str(path), "include cycle: " + " -> ".join(str(p) for p in seen))
    data = _read_toml(path)
    _resolve_paths(data, path.parent)
    includes = data.get("include", [])
    if not isinstance(includes, list) or not all(isinstance(i, str) for i in includes):
        raise ParameterError("include", includes, "a list of file names")
    merged: dict[str, Any] = {}
    resolved = []
    for inc in includes:
        p = (path.parent / inc).resolve()
        resolved.append(str(p))
        merged = _deep_merge(merged, _load_with_includes(p, (*seen, path)))
    merged.pop("include", None)
    merged = _deep_merge(merged, {k: v for k, v in data.items() if k != "include"})
    if resolved:
        merged["include"] = resolved
    return merged


def _validate(data: dict[str, Any], source: str) -> ExperimentConfig:
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "config"
        value = err.get("input")
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            raise ParameterError(
                field, value, "no such key here (unknown keys are refused)"
            ) from None
        if err["type"] == "missing":
            raise ParameterError(field, "<missing>", "a value is required") from None
        if isinstance(value, dict):
            value = f"the table [{field}]"
        raise ParameterError(field, value, msg.removeprefix("Value error, ")) from None


def load_experiment_config(path: str | Path, preset: str | None = None) -> ExperimentConfig:
    """Read, merge (``include``, then ``[preset.<name>]``) and validate an experiment TOML.

    Parameters
    ----------
    path:
        The experiment file.
    preset:
        Name of a ``[preset.<name>]`` table whose sub-tables override the file's (deep merge);
        ``None`` uses the file as written.

    Raises
    ------
    InputFileError
        Missing file or invalid TOML.
    ParameterError
        Unknown key, value out of range, unknown preset (each names the field).
    """
    path = Path(path)
    data = _load_with_includes(path)
    presets = data.pop("preset", {}) or {}
    if not isinstance(presets, dict):
        raise ParameterError("preset", presets, "tables [preset.<name>]")
    if preset is not None:
        if preset not in presets:
            raise ParameterError(
                "preset", preset, "one of " + (", ".join(sorted(presets)) or "(none defined)")
            )
        data = _deep_merge(data, presets[preset])
        data["preset_name"] = preset
    data["source"] = str(path.resolve())
    return _validate(data, str(path))


def available_presets(path: str | Path) -> list[str]:
    """Names of the ``[preset.*]`` tables of an experiment file (after includes)."""
    data = _load_with_includes(Path(path))
    return sorted((data.get("preset") or {}).keys())
