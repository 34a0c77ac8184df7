"""The one place where the virtual tests call the engine, specimen, tools and VTK packages.

Everything here is a thin translation from the validated config (SI view) to the objects of
``demcal.engine``, ``demcal.materials``, ``demcal.specimen``, ``demcal.tools`` and
``demcal.report.vtk`` as docs/contracts.md defines them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from demcal import __version__
from demcal.config import ExperimentConfig, pair_key
from demcal.errors import InputFileError, ParameterError
from demcal.units import MM

log = logging.getLogger(__name__)

BASE_NAME = "base"


# --------------------------------------------------------------------------- materials


def material_table(cfg: ExperimentConfig) -> Any:
    """The engine's MaterialTable with the materials and pairs this test uses (SI units)."""
    from demcal.materials import Interaction, Material, MaterialTable

    spec = cfg.specimen.material
    names = sorted({spec, cfg.test.tool_material, cfg.test.base_material})
    mats = [Material(n, **cfg.material_si(n)) for n in names]
    pairs = cfg.interaction_table()
    inter = {}
    for other in names:
        key = pair_key(spec, other)
        p = pairs[key]
        inter[key] = Interaction(
            restitution=p.restitution,
            static_friction=p.static_friction,
            rolling_friction=p.rolling_friction,
        )
    return MaterialTable(mats, inter)


def bond_parameters(cfg: ExperimentConfig, scale: float = 1.0) -> Any:
    """BondParameters in SI; with particle-radius scaling ``s``: R_B·s and S_n/s, S_t/s."""
    from demcal.materials import BondParameters

    si = cfg.si
    return BondParameters(
        normal_stiffness=si.normal_stiffness / scale,
        shear_stiffness=si.shear_stiffness / scale,
        critical_normal_stress=si.critical_normal_stress,
        critical_shear_stress=si.critical_shear_stress,
        radius=si.bond_radius * scale,
        damping_ratio=si.bond_damping_ratio,
        break_on_separation=cfg.bonds.break_on_separation,
        softening_ratio=cfg.bonds.softening_ratio,
    )


# --------------------------------------------------------------------------- specimen


def effective_seed(cfg: ExperimentConfig) -> int | None:
    """The packing seed used: ``simulation.seed`` if set, else the specimen settings' own."""
    if cfg.simulation.seed is not None:
        return cfg.simulation.seed
    settings = _specimen_settings(cfg) if cfg.specimen.file is None else {}
    seed = settings.get("seed")
    return None if seed is None else int(seed)


def _specimen_settings(cfg: ExperimentConfig) -> dict[str, Any]:
    """The specimen-build settings (from ``specimen.config`` then inline keys), as a dict."""
    sec = cfg.specimen
    data: dict[str, Any] = {}
    if sec.config is not None:
        try:
            with open(sec.config, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise InputFileError(sec.config, "no such file (specimen.config)") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(sec.config, f"not valid TOML: {exc}") from None
        if set(data) == {"specimen"}:
            data = data["specimen"]
    for k, v in sec.inline.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    return data


def obtain_specimen(cfg: ExperimentConfig, cache_dir: Path) -> Any:
    """Load the built specimen, or build it from settings (cached by their hash)."""
    from demcal.specimen import Specimen

    sec = cfg.specimen
    if sec.file is not None:
        if not os.path.exists(sec.file):
            raise InputFileError(sec.file, "no such file (specimen.file)")
        if cfg.simulation.seed is not None:
            log.warning("simulation.seed has no effect on a prebuilt specimen file %s", sec.file)
        return Specimen.load(sec.file)
    settings = _specimen_settings(cfg)
    if cfg.simulation.seed is not None:
        settings["seed"] = cfg.simulation.seed
    spec_cfg = _specimen_config(settings, cfg)
    key = hashlib.sha256(
        json.dumps(
            {"v": __version__, "s": spec_cfg.model_dump(mode="json")}, sort_keys=True, default=str
        ).encode()
    ).hexdigest()[:32]
    path = cache_dir / "specimens" / f"{key}.npz"
    if cfg.simulation.use_cache and path.exists():
        log.info("reusing built specimen %s", path)
        return Specimen.load(path)
    from demcal.specimen import build_specimen

    spec = build_specimen(spec_cfg)
    if cfg.simulation.use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        spec.save(tmp)
        os.replace(tmp, path)
    return spec


def specimen_provenance(cfg: ExperimentConfig, spec: Any) -> dict[str, Any]:
    """How the test's specimen was made, for the record (the campaign report shows it): where it
    came from (``source``: a built ``file``, a specimen ``config`` or ``inline`` settings), the
    shape kind and scan file, the packing seed, sphere and bond counts as built (before the test
    cuts it) and what the scan reader repaired (``surface_repairs``: a dict of counts, None for a
    parametric shape; ``surface_repairs_recorded`` False for a specimen file written before
    demcal recorded them). ``spec`` is the specimen as built or loaded."""
    from demcal.specimen.shapes import repair_summary

    sec = cfg.specimen
    summary = dict(getattr(spec, "summary", None) or {})
    settings = _specimen_settings(cfg) if sec.file is None else {}
    shape = settings.get("shape") if isinstance(settings.get("shape"), dict) else {}
    kind = summary.get("shape") or shape.get("kind") or ("mesh" if shape.get("mesh") else None)
    recorded = "surface_repairs" in summary
    repairs = summary.get("surface_repairs")
    if not recorded:
        text = "not recorded"
    elif repairs is None:
        text = "none (parametric shape)"
    else:
        text = repair_summary(repairs)
    return {
        "source": "file" if sec.file is not None else "config" if sec.config else "inline",
        "file": sec.file,
        "config": sec.config,
        "shape": kind,
        "scan": shape.get("mesh"),
        "seed": summary.get("seed"),
        "n_particles": int(len(spec.radius)),
        "n_bonds": int(len(spec.bonds)),
        "packing_fraction": summary.get("packing_fraction"),
        "surface_repairs": None if repairs is None else dict(repairs),
        "surface_repairs_recorded": recorded,
        "surface_repairs_text": text,
    }


def translated(spec: Any, offset: np.ndarray) -> Any:
    """The specimen moved rigidly by ``offset`` (m); bonds and radii unchanged."""
    import dataclasses

    offset = np.asarray(offset, dtype=np.float64).reshape(3)
    moved = np.asarray(spec.positions, dtype=np.float64) + offset
    surface = getattr(spec, "surface", None)
    if surface is not None:
        surface = surface.copy()
        surface.apply_translation(offset)
    return dataclasses.replace(spec, positions=moved, surface=surface)


def _specimen_config(settings: dict[str, Any], cfg: ExperimentConfig) -> Any:
    """Validate the settings with demcal.specimen (a relative scan path is relative to the
    specimen TOML, or to the experiment file for inline settings)."""
    from demcal.specimen.config import specimen_config_from_dict

    src = cfg.specimen.config or cfg.source
    base_dir = Path(src).parent if src else None
    try:
        return specimen_config_from_dict(settings, base_dir=base_dir)
    except ParameterError as exc:
        raise ParameterError("specimen." + exc.field, exc.value, exc.allowed, exc.hint) from None


# --------------------------------------------------------------------------- meshes


def _engine_mesh(tm: Any, material: str, name: str, motion: Any = None) -> Any:
    from demcal.engine import TriangleMesh

    return TriangleMesh(
        np.asarray(tm.vertices, dtype=np.float64),
        np.asarray(tm.faces, dtype=np.int64),
        material=material,
        name=name,
        motion=motion,
    )


def base_mesh(cfg: ExperimentConfig, spec: Any, geometry: Any = None) -> Any:
    """The base platform (``demcal.tools.base_platform``: top face at z = 0; ``geometry`` a
    ``PlatformGeometry``, default the plain plate), checked to be larger than the specimen's
    footprint."""
    from demcal.tools import base_platform

    tm = base_platform(geometry)
    lo, hi = tm.bounds
    p, r = np.asarray(spec.positions), np.asarray(spec.radius)
    if np.any((p[:, :2] - r[:, None]).min(axis=0) < lo[:2]) or np.any(
        (p[:, :2] + r[:, None]).max(axis=0) > hi[:2]
    ):
        raise ParameterError("specimen", "footprint", "inside the base platform (100 x 100 mm)")
    return _engine_mesh(tm, cfg.test.base_material, BASE_NAME)


def blade_trimesh(cfg: ExperimentConfig) -> Any:
    """The blade as a trimesh, edge lowest at z = 0, centred on x = y = 0 (blade plane x = 0).

    ``test.tool_geometry`` keys (lab units) go to ``demcal.tools.blade_geometry_mm``; a mesh
    file is imported with ``demcal.tools.load_tool`` in ``test.tool_mesh_units``.
    """
    from demcal import tools

    blade = cfg.test.blade
    if blade in tools.BLADES:
        tm = tools.blade(blade, tools.blade_geometry_mm(**cfg.test.tool_geometry))
    else:
        if not os.path.exists(blade):
            raise InputFileError(blade, "no such file (test.blade)")
        tm = tools.load_tool(blade, units=cfg.test.tool_mesh_units, place="edge_down")
    return tm


def probe_trimesh(cfg: ExperimentConfig) -> Any:
    """The flat compression probe, face at z = 0, centred on x = y = 0.

    ``test.tool_geometry`` keys: ``radius_mm``, ``height_mm``, ``sections``.
    """
    from demcal import tools

    conv = {"radius_mm": ("radius", MM), "height_mm": ("height", MM), "sections": ("sections", 1)}
    kw = {}
    for k, v in cfg.test.tool_geometry.items():
        if k not in conv:
            raise ParameterError(f"test.tool_geometry.{k}", v, "one of " + ", ".join(conv))
        name, f = conv[k]
        kw[name] = v * f if f != 1 else int(v)
    return tools.flat_probe(tools.ProbeGeometry(**kw))


# --------------------------------------------------------------------------- simulation


def new_simulation(
    cfg: ExperimentConfig, spec: Any, table: Any, walls: list[Any], bonds: Any, gravity: tuple
) -> Any:
    """A Simulation of the specimen on the walls, bonds installed or scheduled.

    The spheres enter the engine in spatial (Morton) order, bonds renumbered accordingly: the
    same specimen, laid out for the caches (``demcal.engine.spatial_order``); every later
    record (checkpoints, snapshots, broken bonds) uses that order.
    """
    from demcal.engine import ParticleState, Simulation, spatial_order

    radius = np.asarray(spec.radius, dtype=np.float64)
    perm = spatial_order(spec.positions, 2.0 * float(np.mean(radius)))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm), dtype=np.int64)
    state = ParticleState.create(
        np.asarray(spec.positions, dtype=np.float64)[perm],
        radius[perm],
        contact_radius=np.broadcast_to(
            np.asarray(spec.contact_radius, dtype=np.float64), radius.shape
        )[perm],
        material=cfg.specimen.material,
        materials=table,
    )
    t_bond = cfg.test.bond_formation_time_s
    sim = Simulation(
        state,
        table,
        walls=walls,
        bonds=bonds,
        bond_formation_time=t_bond if t_bond > 0 else None,
        gravity=gravity,
        dt=cfg.simulation.dt_s,
        dt_fraction=cfg.simulation.dt_fraction,
        max_rayleigh_fraction=cfg.simulation.max_rayleigh_fraction,
        local_damping=cfg.test.settling_local_damping,
        rolling_model=cfg.simulation.rolling_model,
        normal_damping=cfg.simulation.normal_damping,
    )
    if t_bond <= 0:
        sim.form_bonds(inv[np.asarray(spec.bonds, dtype=np.int64)])
        apply_bond_classes(sim, spec, cfg, perm, bonds)
    elif cfg.bonds.joint is not None or cfg.bonds.heterogeneity is not None:
        raise ParameterError(
            "test.bond_formation_time_s",
            t_bond,
            "0 with bonds.joint or bonds.heterogeneity (bond classes are set where the bonds "
            "form, before settling)",
        )
    return sim


def bond_class_seed(cfg: ExperimentConfig) -> int:
    """The seed of the strength field: ``bonds.heterogeneity.seed``, else the packing seed."""
    het = cfg.bonds.heterogeneity
    if het is not None and het.seed is not None:
        return het.seed
    seed = effective_seed(cfg)
    return 0 if seed is None else seed


def apply_bond_classes(sim: Any, spec: Any, cfg: ExperimentConfig, perm: Any, bonds: Any) -> None:
    """Give the simulation's bonds their class constants (:mod:`demcal.specimen.bond_classes`)
    when ``cfg`` names a joint or heterogeneous strengths; nothing otherwise (the homogeneous
    bulb, bit for bit). ``perm``: engine sphere k is specimen sphere ``perm[k]``; ``bonds``:
    the run's BondParameters (after particle-radius scaling)."""
    from demcal.specimen.bond_classes import JointClass, StrengthDistribution, bond_constants

    jt, het = cfg.bonds.joint, cfg.bonds.heterogeneity
    if jt is None and (het is None or het.distribution == "none"):
        return
    joint = None
    if jt is not None:
        joint = JointClass(
            plane_point=tuple(v * 1e-3 for v in jt.plane_point_mm),
            plane_normal=jt.plane_normal,
            stiffness_factor=jt.stiffness_factor,
            strength_factor=jt.strength_factor,
        )
    strengths = None
    if het is not None:
        strengths = StrengthDistribution(
            kind=het.distribution, spread=het.spread_fraction, modulus=het.weibull_modulus
        )
    pairs = np.asarray(spec.bonds, dtype=np.int64)
    const = bond_constants(
        np.asarray(spec.positions, dtype=np.float64),
        pairs,
        bonds.normal_stiffness,
        bonds.shear_stiffness,
        bonds.critical_normal_stress,
        bonds.critical_shear_stress,
        joint=joint,
        strengths=strengths,
        seed=bond_class_seed(cfg),
        placement=(spec.summary or {}).get("placement_transform"),
    )
    n = len(spec.positions)
    spec_key = np.minimum(pairs[:, 0], pairs[:, 1]) * n + np.maximum(pairs[:, 0], pairs[:, 1])
    order = np.argsort(spec_key)
    ep = np.asarray(sim.bonds.pairs, dtype=np.int64)
    a, b = np.asarray(perm)[ep[:, 0]], np.asarray(perm)[ep[:, 1]]
    key = np.minimum(a, b) * n + np.maximum(a, b)
    k = order[np.searchsorted(spec_key, key, sorter=order)]
    if not np.array_equal(spec_key[k], key):
        raise ParameterError("bonds", "engine bonds", "the specimen's own bond list")
    sim.set_bond_properties(
        normal_stiffness=const["normal_stiffness"][k],
        shear_stiffness=const["shear_stiffness"][k],
        critical_normal_stress=const["critical_normal_stress"][k],
        critical_shear_stress=const["critical_shear_stress"][k],
    )
    sim.bond_class = const["bond_class"][k]


def reform_bonds(sim: Any, spec: Any, bonds: Any, cfg: ExperimentConfig) -> None:
    """Replace the bonds of a settled simulation of ``spec`` by ``spec``'s own bond list with
    ``bonds`` (and its contact radii), formed unloaded at the settled positions; the spheres
    are in the engine's (Morton) order of :func:`new_simulation`."""
    from demcal.engine import spatial_order

    radius = np.asarray(spec.radius, dtype=np.float64)
    if sim.state.n != radius.shape[0]:
        raise ParameterError(
            "test.settling_bonds",
            "shared",
            f"a settled state of the same {radius.shape[0]} spheres (it has {sim.state.n}: "
            "spheres left during settling); use settling_bonds = 'own'",
        )
    perm = spatial_order(spec.positions, 2.0 * float(np.mean(radius)))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm), dtype=np.int64)
    rc = np.broadcast_to(np.asarray(spec.contact_radius, dtype=np.float64), radius.shape)[perm]
    sim.reform_bonds(bonds, pairs=inv[np.asarray(spec.bonds, dtype=np.int64)], contact_radius=rc)
    apply_bond_classes(sim, spec, cfg, perm, bonds)


def engine_source_files() -> list[Path]:
    """The files whose content decides the engine's numbers: every ``.py`` under
    ``demcal/engine/`` (its ``kernels/`` package included) and ``demcal/materials.py``."""
    from demcal.engine.fingerprint import source_files

    return source_files()


def engine_fingerprint() -> str:
    """sha256 of the engine's source (:func:`engine_source_files`, each with its path below
    ``demcal/``) as this process imported it, so a cached settled state is never reused by a
    changed engine, nor stored under the key of code the process does not run
    (:mod:`demcal.engine.fingerprint`)."""
    from demcal.engine.fingerprint import SOURCE_FINGERPRINT

    return SOURCE_FINGERPRINT


def checkpoint_readable(path: Path, table: Any, base: Any) -> bool:
    """True if the cached checkpoint restores; a stale or damaged one is removed."""
    try:
        restore_simulation(path, table, [base])
        return True
    except Exception as exc:  # any failure means: settle again
        log.warning("cached settled state %s unusable (%s); settling again", path, exc)
        with contextlib.suppress(OSError):
            path.unlink()
        return False


def restore_simulation(path: Path, table: Any, walls: list[Any]) -> Any:
    from demcal.engine import Simulation

    return Simulation.restore(path, table, walls=walls)


def sim_time(sim: Any) -> float:
    return float(sim.time)


def weight(sim: Any) -> float:
    """Weight (N) of the free spheres, ``Σ m |g|``."""
    st = sim.state
    return float(np.sum(st.mass[~np.asarray(st.fixed, dtype=bool)]) * np.linalg.norm(sim.gravity))


def base_support(sim: Any) -> float:
    """Upward force (N) the base exerts on the spheres (minus the z force on the base)."""
    for w in sim.walls:
        if w.name == BASE_NAME:
            return -float(w.force[2])
    return 0.0


def kinetic_energy(sim: Any) -> float:
    return float(sim.state.kinetic_energy())


def specimen_top(sim: Any) -> float:
    """Highest point of the particles, ``max(z + R)`` (m)."""
    st = sim.state
    return float(np.max(st.positions[:, 2] + st.radius))


def restore_with_tool(
    ckpt: Path,
    table: Any,
    base: Any,
    tool_tm: Any,
    material: str,
    z_start: float,
    speed: float,
    name: str,
    local_damping: float = 0.0,
    velocity: tuple[float, float, float] | None = None,
    y_start: float = 0.0,
) -> tuple[Any, float]:
    """Restore the settled state with the base and the tool (lowest point at ``z_start``,
    shifted by ``y_start`` along y), the tool moving at ``velocity`` (default straight down
    at ``speed``) from the restored time; returns (sim, t_start)."""
    from demcal.engine import LinearMotion, Simulation

    probe = Simulation.restore(ckpt, table, walls=[base])
    t0 = float(probe.time)
    del probe
    tm = tool_tm.copy()
    tm.apply_translation([0.0, float(y_start), z_start])
    vel = (0.0, 0.0, -speed) if velocity is None else tuple(float(c) for c in velocity)
    tool = _engine_mesh(tm, material, name, LinearMotion(velocity=vel, start_time=t0))
    sim = Simulation.restore(ckpt, table, walls=[base, tool], local_damping=local_damping)
    return sim, t0


def time_step(sim: Any) -> float:
    return float(sim.dt)


def new_recorder(sim: Any, interval: float) -> Any:
    from demcal.engine import Recorder

    rec = Recorder(interval=interval)
    sim.recorders.append(rec)
    return rec


@contextlib.contextmanager
def thread_limit(threads: int | None) -> Iterator[None]:
    """Run the block with at most ``threads`` Numba threads (None: unchanged)."""
    if threads is None:
        yield
        return
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(old)


def step_count(sim: Any) -> int:
    """Steps done by ``sim`` since it was created (absolute, kept across checkpoints)."""
    return int(sim.step)


def record_every(rec: Any, sim: Any) -> int:
    """The recorder's sampling period in steps (attaching it to ``sim`` now)."""
    if rec.every is None:
        rec.attach(sim)
    return int(rec.every)


def n_bonds_intact(sim: Any) -> int:
    b = sim.bonds
    return int(np.count_nonzero(b.intact)) if b is not None else 0


def removed_spheres(sim: Any, since: float) -> list[dict[str, Any]]:
    """Spheres deleted after leaving the domain (``Simulation.removed``) at or after ``since``:
    time (s, from ``since``), position (m) and velocity (m/s) when removed."""
    return [
        {
            "time_s": float(r["time_s"]) - since,
            "position_m": list(r["position_m"]),
            "velocity_m_per_s": list(r["velocity_m_per_s"]),
        }
        for r in getattr(sim, "removed", [])
        if float(r["time_s"]) >= since
    ]


def broken_bonds(sim: Any, since: float) -> dict[str, Any]:
    """Count, time (s, from ``since``) and position (m) of the bonds broken after ``since``,
    in order of breaking."""
    b = sim.bonds
    if b is None or len(b) == 0:
        return {"count": 0, "time_s": np.zeros(0), "position_m": np.zeros((0, 3))}
    t = np.asarray(b.break_time, dtype=np.float64)
    broken = (~np.asarray(b.intact, dtype=bool)) & (t >= since)
    order = np.argsort(t[broken], kind="stable")
    return {
        "count": int(np.count_nonzero(broken)),
        "time_s": (t[broken] - since)[order],
        "position_m": np.asarray(b.break_position, dtype=np.float64)[broken][order],
    }


def n_bonds_total(sim: Any) -> int:
    return int(sim.n_bonds_total)


def curve_from_recorder(rec: Any, tool: str, t0: float) -> dict[str, np.ndarray]:
    """Tool force/displacement curve from the recorder's columns (see module base)."""
    d = rec.data
    if len(d.get("time_s", ())) == 0:
        return {k: np.zeros(0) for k in ("time_s", "displacement_m", "force_N")}
    curve = {
        "time_s": np.asarray(d["time_s"], dtype=np.float64) - t0,
        "displacement_m": -np.asarray(d[f"{tool}_dz_m"], dtype=np.float64),
        "force_N": np.asarray(d[f"{tool}_fz_N"], dtype=np.float64),
    }
    dy = d.get(f"{tool}_dy_m")
    if dy is not None and np.any(np.asarray(dy) != 0.0):  # a slicing stroke (test.slice_push_ratio)
        curve["tangential_displacement_m"] = np.asarray(dy, dtype=np.float64)
        curve["tangential_force_N"] = -np.asarray(d[f"{tool}_fy_N"], dtype=np.float64)
    for k in ("bonds_intact", "bonds_broken", "kinetic_energy_J"):
        if k in d:
            curve[k] = np.asarray(d[k], dtype=np.float64)
    if "bonds_broken" in curve and curve["bonds_broken"].size:
        curve["bonds_broken"] = curve["bonds_broken"] - curve["bonds_broken"][0]  # in loading
    if f"{BASE_NAME}_fz_N" in d:
        curve["base_force_N"] = -np.asarray(d[f"{BASE_NAME}_fz_N"], dtype=np.float64)
    return curve


# --------------------------------------------------------------------------- snapshots


def snapshot(sim: Any, t: float, tool: str) -> dict[str, Any]:
    st = sim.state
    b = sim.bonds
    walls = {w.name: w for w in sim.walls}
    return {
        "time_s": float(t),
        "positions": np.array(st.positions, copy=True),
        "radius": np.array(st.radius, copy=True),
        "bonds": None if b is None else np.array(b.pairs, copy=True),
        "intact": None if b is None else np.array(b.intact, copy=True),
        "tool_vertices": (
            np.asarray(walls[tool].vertices) + np.asarray(walls[tool].displacement)
            if tool in walls
            else None
        ),
    }


def tool_meshes(sim: Any, tool: str) -> dict[str, Any]:
    walls = {w.name: w for w in sim.walls}
    return {n: np.array(w.triangles, copy=True) for n, w in walls.items() if n == tool}


def write_snapshot_series(
    folder: Path, snaps: list[dict[str, Any]], meshes: dict[str, Any]
) -> Path:
    """A ParaView ``.pvd`` series of the particle snapshots (via demcal.report.vtk)."""
    from demcal.report import vtk

    faces = next(iter(meshes.values()), None)
    return vtk.write_series(folder, snaps, tool_faces=faces)
