"""The common part of every virtual texture-analyzer test: scene, settling, loading, recording.

A test is data (:class:`~demcal.config.ExperimentConfig`) turned into a scene (specimen, base
platform, tool, materials, bonds), then run in two phases:

1. **Settling** — the specimen rests on the base under gravity for ``settling_time_s``; bonds
   are installed at ``bond_formation_time_s`` (0: from the specimen's bond list before the
   first step; > 0: the engine forms them from contact-sphere overlap at that time). The
   settled state is checkpointed in the cache (key: specimen arrays + specimen material + base
   material + their interaction + bond parameters + gravity, density factor, time step and
   settling settings + demcal version), so later runs with other tools or speeds restore it
   instead of settling again.
2. **Loading** — the tool is placed ``start_gap_mm`` above the settled specimen's top and moves
   down at ``speed × speed_factor``; a recorder samples every ``record_interval_mm`` of travel.
   The run goes in chunks of steps so that progress can be reported and Ctrl-C keeps what was
   recorded (:class:`ExperimentInterrupted` carries the partial result).

Force sign: the recorder gives the z force *on the tool from the particles*; a tool pressing
down on the sample is pushed up, so ``force_N = +F_z`` is positive in compression and cutting.
Displacement: ``displacement_m = −Δz_tool`` (positive downwards, 0 at the start of loading).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demcal import __version__
from demcal.config import ExperimentConfig, pair_key
from demcal.errors import ParameterError
from demcal.experiments import _adapters as ad
from demcal.experiments.indices import DROP_KEYS
from demcal.experiments.result import ExperimentResult

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProgressInfo:
    """What a progress callback receives after each chunk of steps.

    ``phase`` is ``"settling"`` or ``"loading"``; times are simulated seconds within the phase.
    """

    phase: str
    time_s: float
    end_time_s: float
    steps_done: int
    steps_total: int
    steps_per_s: float
    wall_s: float


ProgressCallback = Callable[[ProgressInfo], None]


class ExperimentInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run; ``.result`` holds the partial :class:`ExperimentResult`."""

    def __init__(self, result: ExperimentResult):
        super().__init__("interrupted")
        self.result = result


def default_cache_dir() -> Path:
    """``$DEMCAL_CACHE_DIR`` or ``~/.cache/demcal``."""
    env = os.environ.get("DEMCAL_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "demcal"


def _hash_arrays(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _hash_json(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


class _StrokeDone(Exception):
    """Raised from the loading loop when :meth:`VirtualTest.stroke_done` says the stroke may
    end (the test's stop rule); carries the loading time reached (s)."""

    def __init__(self, time_s: float):
        super().__init__(time_s)
        self.time_s = float(time_s)


class VirtualTest(ABC):
    """Base of :class:`ShearTest` and :class:`CompressionTest` (one virtual test, one run).

    Subclasses set :attr:`kind` and implement :meth:`prepare_specimen` (position the specimen
    on the base, z = 0 the base's top), :meth:`tool_mesh` (tool with its lowest point at
    z = 0, centred on x = y = 0) and :meth:`travel` (m).
    """

    kind = ""
    tool_name = "tool"

    def __init__(self, config: ExperimentConfig):
        if config.test.kind != self.kind:
            raise ParameterError(
                "test.kind", config.test.kind, f"'{self.kind}' for {type(self).__name__}"
            )
        self.config = config
        self.cache_dir = (
            Path(config.simulation.cache_dir)
            if config.simulation.cache_dir
            else default_cache_dir()
        )

    # ------------------------------------------------------------------ scene parts

    @abstractmethod
    def prepare_specimen(self, specimen: Any) -> Any:
        """The specimen as this test loads it (whole bulb, or the half cut face down)."""

    @abstractmethod
    def tool_mesh(self) -> Any:
        """The loading tool as a triangle mesh (SI metres, working face lowest at z = 0)."""

    @abstractmethod
    def travel(self, top: float, lead: float, lag: float) -> float:
        """Tool travel (m) given the settled specimen's top height ``top`` (m) and the edge
        span (:meth:`edge_span`)."""

    def specimen_indices(
        self, spec: Any, curve: dict[str, np.ndarray], indices: dict[str, Any]
    ) -> dict[str, Any]:
        """Indices that need the specimen's geometry as well as the curve (none by default)."""
        return {}

    def platform_geometry(self, spec: Any) -> Any:
        """The base platform's ``PlatformGeometry`` (None: the plain 100 x 100 x 5 mm plate;
        the shear test's ``cut_through`` slots it)."""
        return None

    def tool_motion(self, speed: float, travel: float) -> tuple[tuple[float, float, float], float]:
        """The tool's velocity (m/s) and its starting offset along y (m); by default straight
        down, ``((0, 0, −speed), 0)``."""
        return (0.0, 0.0, -speed), 0.0

    def loading_started(self, sim: Any) -> None:
        """Called once with the simulation ready to load (settled state, tool in place);
        nothing by default (the shear test keeps the settled geometry for its cut area)."""
        return None

    def check_every(self, quantum: int) -> int | None:
        """The longest chunk of loading steps between two :meth:`stroke_done` checks (a
        multiple of the recorder's period ``quantum``), or None: no cap (the default)."""
        return None

    def stroke_done(self, sim: Any, t_phase: float) -> bool:
        """Whether the loading may end early at ``t_phase`` (s into loading); checked after
        every chunk of steps. Never, by default (the shear test's ``stop_after_break``)."""
        return False

    def edge_span(self, spec: Any, tool: Any) -> tuple[float, float]:
        """``(lead, lag)``: lowest and highest height (m) of the tool's working edge above the
        tool's lowest point, over the specimen's footprint. The tool starts with ``lead`` at
        ``start_gap`` above the specimen; it has passed the whole footprint after a further
        ``lag − lead``. A flat tool has (0, 0)."""
        return 0.0, 0.0

    def length_scale(self, specimen: Any) -> float:
        """``s = R_mean / R_ref`` for ``bonds.scaling = "particle_radius"``, else 1."""
        if self.config.bonds.scaling != "particle_radius":
            return 1.0
        return float(np.mean(specimen.radius)) / self.config.si.reference_particle_radius

    def specimen(self) -> tuple[Any, float]:
        """The positioned specimen with the configured contact radius, and the length scale."""
        cfg = self.config
        spec = ad.obtain_specimen(cfg, self.cache_dir)
        #: how the specimen was made, before the test cuts it (result.parameters["specimen"])
        self.specimen_provenance = ad.specimen_provenance(cfg, spec)
        s = self.length_scale(spec)
        if cfg.si.contact_radius is not None:
            rc = cfg.si.contact_radius * s
            if rc < float(np.max(spec.radius)) * (1.0 - 1e-12):
                raise ParameterError(
                    "bonds.contact_radius_mm",
                    cfg.bonds.contact_radius_mm,
                    f">= the largest particle radius ({np.max(spec.radius) / s * 1e3:.4g} mm"
                    + (" before particle-radius scaling)" if s != 1.0 else ")"),
                )
            spec = spec.with_contact_radius(rc)
        return self.prepare_specimen(spec), s

    # ------------------------------------------------------------------ running

    def run(self, progress: ProgressCallback | None = None) -> ExperimentResult:
        """Settle (or restore the settled state), load, and return the result."""
        with ad.thread_limit(self.config.simulation.threads):
            return self._run(progress)

    def _run(self, progress: ProgressCallback | None) -> ExperimentResult:
        cfg = self.config
        t_wall0 = time.perf_counter()
        timings: dict[str, float] = {}

        t0 = time.perf_counter()
        spec, scale = self.specimen()
        timings["specimen_s"] = time.perf_counter() - t0

        table = ad.material_table(cfg)
        bonds = ad.bond_parameters(cfg, scale)
        platform = self.platform_geometry(spec)
        base = ad.base_mesh(cfg, spec, platform)
        gravity = (0.0, 0.0, -cfg.si.gravity)

        # what settles: the run's own bonds, or (settling_bonds = "shared") the file's
        ref = self._settling_reference()
        if ref is cfg:
            settle_spec, settle_bonds = spec, bonds
        else:
            rc_ref = ref.si.contact_radius
            settle_spec = spec if rc_ref is None else spec.with_contact_radius(rc_ref * scale)
            settle_bonds = ad.bond_parameters(ref, scale)
        key = self._settle_key(settle_spec, settle_bonds, scale, ref, platform)
        tmpdir = None
        if cfg.simulation.use_cache:
            ckpt = self.cache_dir / "settled" / f"{key}.npz"
        else:
            tmpdir = tempfile.TemporaryDirectory(prefix="demcal-settled-")
            ckpt = Path(tmpdir.name) / f"{key}.npz"
        t0 = time.perf_counter()
        reused = ckpt.exists() and ad.checkpoint_readable(ckpt, table, base)
        if reused:
            log.info("reusing settled state %s", ckpt)
        else:
            sim = ad.new_simulation(ref, settle_spec, table, [base], settle_bonds, gravity)
            settle_info = self._settle(sim, progress)
            ckpt.parent.mkdir(parents=True, exist_ok=True)
            tmp = ckpt.with_name(f"{ckpt.stem}.{os.getpid()}.tmp.npz")
            sim.checkpoint(tmp)
            info_path = ckpt.with_suffix(".json")
            info_tmp = info_path.with_name(f"{info_path.stem}.{os.getpid()}.tmp")
            info_tmp.write_text(json.dumps(settle_info))
            os.replace(info_tmp, info_path)
            os.replace(tmp, ckpt)  # atomic: parallel runs never see half a file
            del sim
        info_path = ckpt.with_suffix(".json")
        settle_info = json.loads(info_path.read_text()) if info_path.exists() else {}
        timings["settling_s"] = time.perf_counter() - t0

        tool = self.tool_mesh()
        settled = ad.restore_simulation(ckpt, table, [ad.base_mesh(cfg, spec, platform)])
        top = ad.specimen_top(settled)
        ke_settled = float(settled.state.kinetic_energy())
        del settled
        lead, lag = self.edge_span(spec, tool)
        z_start = top + cfg.si.start_gap - lead
        self.tool_start_z = z_start  # the tool's lowest point at the start of loading (m)
        travel = self.travel(top, lead, lag)
        if travel <= 0:
            raise ParameterError("test.travel_mm", travel * 1e3, "> 0 (the tool must move)")
        v = cfg.si.tool_speed
        velocity, y_start = self.tool_motion(v, travel)
        sim, t_load0 = ad.restore_with_tool(
            ckpt,
            table,
            base,
            tool,
            cfg.test.tool_material,
            z_start,
            v,
            self.tool_name,
            cfg.simulation.local_damping,
            velocity=velocity,
            y_start=y_start,
        )
        if tmpdir is not None:
            tmpdir.cleanup()
        if ref is not cfg:  # the run's own bonds, formed on the shared settled state
            ad.reform_bonds(sim, spec, bonds, cfg)
        self.loading_started(sim)

        duration = travel / v
        interval = cfg.si.record_interval_distance / v
        rec = ad.new_recorder(sim, interval)
        self._recorder = rec  # the curve so far, for a stop rule (stroke_done)
        n_bonds0 = ad.n_bonds_intact(sim)
        snaps: list[dict[str, Any]] = []
        snap_times = (
            np.linspace(0.0, duration, cfg.simulation.snapshots)
            if cfg.simulation.snapshots
            else np.zeros(0)
        )

        def on_chunk(sim_: Any, t_phase: float) -> None:
            while (
                snap_times.size
                and len(snaps) < snap_times.size
                and (t_phase >= snap_times[len(snaps)] - 1e-12)
            ):
                snaps.append(ad.snapshot(sim_, t_phase, self.tool_name))
            if 0.0 < t_phase < duration and self.stroke_done(sim_, t_phase):
                raise _StrokeDone(t_phase)

        t0 = time.perf_counter()
        interrupted = False
        self.stopped_at_s = None
        try:
            quantum = ad.record_every(rec, sim)
            self._run_phase(
                sim,
                "loading",
                duration,
                progress,
                on_chunk,
                quantum=quantum,
                max_chunk=self.check_every(quantum),
            )
        except _StrokeDone as done:
            self.stopped_at_s = done.time_s
            log.info("stroke ended at %.4g s of %.4g s: nothing left to cut", done.time_s, duration)
        except KeyboardInterrupt:
            interrupted = True
            log.warning("interrupted: keeping the %s recorded so far", "curve")
        timings["loading_s"] = time.perf_counter() - t0
        timings["wall_time_s"] = time.perf_counter() - t_wall0

        curve = ad.curve_from_recorder(rec, self.tool_name, t_load0)
        result = self._make_result(
            curve,
            sim,
            spec,
            scale,
            n_bonds0,
            duration,
            travel,
            timings,
            reused,
            interrupted,
            t_load0,
        )
        result.parameters.update(
            {
                "tool_start_z_m": z_start,
                "edge_lead_m": lead,
                "edge_lag_m": lag,
                "top_m": top,
                "settled_kinetic_energy_J": ke_settled,
                "end_gap_m": getattr(self, "end_gap", None),
                "settling": settle_info,
                "settling_bonds": cfg.test.settling_bonds,
                # the bonds the specimen settled with when they were not the run's own
                "settling_reference_bonds": None if ref is cfg else ref.bonds.model_dump(),
            }
        )
        result.snapshots = snaps
        result.tool_meshes = ad.tool_meshes(sim, self.tool_name)
        if interrupted:
            raise ExperimentInterrupted(result)
        return result

    def _settle(self, sim: Any, progress: ProgressCallback | None) -> dict[str, Any]:
        """Settle for ``settling_time_s``, then on in 1 ms steps until the base carries the
        specimen's weight W within ``settling_force_tolerance`` and the kinetic energy is below
        ``settling_energy_tolerance × W × H`` (H the specimen height), or until
        ``settling_max_time_s``. Returns what was reached (logged as a warning if the criterion
        was not met)."""
        t = self.config.test
        w = ad.weight(sim)
        h = max(ad.specimen_top(sim), 1e-9)
        t0 = ad.sim_time(sim)
        if t.settling_time_s > 0:
            self._run_phase(sim, "settling", t.settling_time_s, progress)

        def state() -> tuple[float, float]:
            return ad.base_support(sim) / w if w > 0 else 1.0, ad.kinetic_energy(sim)

        ratio, ke = state()
        ok = abs(ratio - 1.0) <= t.settling_force_tolerance and ke <= (
            t.settling_energy_tolerance * w * h
        )
        while not ok and ad.sim_time(sim) - t0 < t.settling_max_time_s - 1e-12:
            self._run_phase(sim, "settling", 1e-3, progress)
            ratio, ke = state()
            ok = abs(ratio - 1.0) <= t.settling_force_tolerance and ke <= (
                t.settling_energy_tolerance * w * h
            )
        info = {
            "settling_time_s": ad.sim_time(sim) - t0,
            "base_force_over_weight": ratio,
            "kinetic_energy_J": ke,
            "weight_N": w,
            "converged": bool(ok),
        }
        if not ok:
            log.warning("settling did not converge within %.3g s: %s", t.settling_max_time_s, info)
        return info

    def _settling_reference(self) -> ExperimentConfig:
        """The config the specimen settles with: the run's own (``settling_bonds = "own"``,
        or when nothing differs), else the run's config with the bond settings of the
        experiment file as written (its ``[bonds]`` and preset), so every parameter set of a
        campaign shares one settled state per packing."""
        cfg = self.config
        if cfg.test.settling_bonds != "shared" or not cfg.source or not Path(cfg.source).is_file():
            return cfg
        from demcal.config import load_experiment_config

        written = load_experiment_config(cfg.source, preset=cfg.preset_name).bonds
        changes = {
            f"bonds.{k}": getattr(written, k)
            for k in type(written).model_fields
            if getattr(written, k) != getattr(cfg.bonds, k)
        }
        return cfg.with_parameters(changes) if changes else cfg

    def _settle_key(
        self,
        spec: Any,
        bonds: Any,
        scale: float,
        cfg: ExperimentConfig | None = None,
        platform: Any = None,
    ) -> str:
        cfg = self.config if cfg is None else cfg
        pairs = cfg.interaction_table()
        mat = cfg.specimen.material
        parts = {
            "version": __version__,
            "engine": ad.engine_fingerprint(),
            "specimen": _hash_arrays(spec.positions, spec.radius, spec.contact_radius, spec.bonds),
            "material": cfg.material_si(mat),
            "base_material": cfg.material_si(cfg.test.base_material),
            "pairs": {
                f"{a}-{b}": pairs[pair_key(a, b)].model_dump()
                for a, b in ((mat, mat), (mat, cfg.test.base_material))
            },
            "bonds": cfg.bonds.model_dump(),
            "bond_class_seed": ad.bond_class_seed(cfg),
            "scale": scale,
            "gravity": cfg.si.gravity,
            "settling_time_s": cfg.test.settling_time_s,
            "settling_local_damping": cfg.test.settling_local_damping,
            "settling_criteria": [
                cfg.test.settling_max_time_s,
                cfg.test.settling_force_tolerance,
                cfg.test.settling_energy_tolerance,
            ],
            "bond_formation_time_s": cfg.test.bond_formation_time_s,
            "dt_s": cfg.simulation.dt_s,
            "dt_fraction": cfg.simulation.dt_fraction,
            "rolling_model": cfg.simulation.rolling_model,
            "max_rayleigh_fraction": cfg.simulation.max_rayleigh_fraction,
            # the contact law: settled states of the unclipped law are not reused
            "normal_damping": cfg.simulation.normal_damping,
            "kind": self.kind,
            "layout": "morton",
        }
        if platform is not None:  # a slotted platform (cut_through); the plain one: no key.
            # Its thickness (the slot's depth) is left out: nothing at rest touches the plate
            # below its top face and the slot's mouth
            parts["platform"] = [platform.length, platform.width, platform.slot_width]
        return _hash_json(parts)[:32]

    def _run_phase(
        self,
        sim: Any,
        phase: str,
        duration: float,
        progress: ProgressCallback | None,
        on_chunk: Callable[[Any, float], None] | None = None,
        quantum: int = 1,
        max_chunk: int | None = None,
    ) -> None:
        """Advance ``sim`` by ``duration`` seconds in chunks of whole steps.

        The number of steps is ``ceil(duration / dt)``, fixed up front. Every chunk but the last
        ends on an absolute step that is a multiple of ``quantum`` (the recorder's sampling
        period in steps: the engine samples there anyway, and at the end of each ``run`` call),
        so the chunking, which adapts to the wall time, never changes the recorded numbers.
        ``max_chunk`` (steps, a multiple of ``quantum``) caps a chunk, so that ``on_chunk``
        runs at least that often (the stop rule's checks).
        """
        dt = ad.time_step(sim)
        n_total = int(np.ceil(duration / dt - 1e-9))
        done = 0
        quantum = max(1, int(quantum))
        chunk = quantum * max(1, 200 // quantum)
        t_start = time.perf_counter()
        target = self.config.simulation.progress_interval_s
        if on_chunk is not None:
            on_chunk(sim, 0.0)
        step0 = ad.step_count(sim)
        while done < n_total:
            end = ((step0 + done + chunk) // quantum) * quantum - step0
            if end <= done:
                end = done + quantum - (step0 + done) % quantum
            n = min(end, n_total) - done
            c0 = time.perf_counter()
            sim.run(steps=n)
            el = time.perf_counter() - c0
            done += n
            if el > 0:
                chunk = int(np.clip(chunk * target / el, 50, 200_000))
                chunk = quantum * max(1, round(chunk / quantum))
            if max_chunk is not None:
                chunk = min(chunk, max_chunk)
            if on_chunk is not None:
                on_chunk(sim, done * dt)
            if progress is not None:
                wall = time.perf_counter() - t_start
                progress(
                    ProgressInfo(
                        phase,
                        done * dt,
                        n_total * dt,
                        done,
                        n_total,
                        done / wall if wall > 0 else 0.0,
                        wall,
                    )
                )

    def _make_result(
        self,
        curve: dict[str, np.ndarray],
        sim: Any,
        spec: Any,
        scale: float,
        n_bonds0: int,
        duration: float,
        travel: float,
        timings: dict[str, float],
        reused: bool,
        interrupted: bool,
        t_load0: float = 0.0,
    ) -> ExperimentResult:
        cfg = self.config
        indices = self.indices(curve, travel)
        broken = ad.broken_bonds(sim, t_load0)
        gone = ad.removed_spheres(sim, t_load0)
        indices.update(
            {
                "bonds_broken": int(broken["count"]),
                # freed fragments that left the domain during loading (deleted, as EDEM does)
                "spheres_removed": len(gone),
                "first_removal_s": gone[0]["time_s"] if gone else None,
                "bonds_removed_with_fragments": int(getattr(sim, "n_bonds_removed", 0)),
                "n_particles": int(len(spec.radius)),
                "n_bonds": ad.n_bonds_total(sim),
                "bonds_intact_at_loading_start": int(n_bonds0),
                "wall_time_s": float(timings["wall_time_s"]),
                "loading_wall_time_s": float(timings["loading_s"]),
            }
        )
        indices.update(self.bond_indices(broken))
        indices.update(self.specimen_indices(spec, curve, indices))
        indices.update(self.state_indices(sim, curve, broken, travel))
        indices.setdefault("mean_force_N", None)
        indices.setdefault("rupture_force_N", None)
        for key in DROP_KEYS:  # the first crack and the structural rupture (demcal.rupture)
            indices.setdefault(key, None)
        dt = ad.time_step(sim)
        params = {
            "config": cfg.model_dump(mode="json"),
            "si": {k: getattr(cfg.si, k) for k in cfg.si.__dataclass_fields__},
            "blade": cfg.test.blade if self.kind == "shear" else None,
            "seed": ad.effective_seed(cfg),
            "preset": cfg.preset_name,
            "speed_factor": cfg.simulation.speed_factor,
            "density_factor": cfg.simulation.density_factor,
            "tool_speed_m_per_s": cfg.si.tool_speed,
            "lab_speed_m_per_s": cfg.si.speed,
            "length_scale": scale,
            "contact_radius_m": float(np.max(spec.contact_radius)),
            "bond_radius_m": cfg.si.bond_radius * scale,
            "normal_stiffness_N_per_m3": cfg.si.normal_stiffness / scale,
            "shear_stiffness_N_per_m3": cfg.si.shear_stiffness / scale,
            "mean_particle_radius_m": float(np.mean(spec.radius)),
            "dt_s": dt,
            "steps_loading": int(np.ceil(duration / dt - 1e-9)),
            "loading_time_s": duration,
            "travel_m": travel,
            # a stop rule ended the stroke here (s into loading; None: the full stroke)
            "stopped_at_s": getattr(self, "stopped_at_s", None),
            "settled_state_reused": reused,
            "engine_fingerprint": ad.engine_fingerprint(),
            "removed_spheres": gone,
            "specimen": getattr(self, "specimen_provenance", None),
        }
        return ExperimentResult(
            kind=self.kind,
            indices=indices,
            curve=curve,
            parameters=params,
            broken_bonds={"time_s": broken["time_s"], "position_m": broken["position_m"]},
            timings=timings,
            interrupted=interrupted,
        )

    @abstractmethod
    def indices(self, curve: dict[str, np.ndarray], travel: float) -> dict[str, Any]:
        """Curve indices of this kind of test (subclasses)."""

    def bond_indices(self, broken: dict[str, Any]) -> dict[str, Any]:
        """Extra figures from the broken bonds (subclasses may add)."""
        return {}

    def state_indices(
        self, sim: Any, curve: dict[str, np.ndarray], broken: dict[str, Any], travel: float
    ) -> dict[str, Any]:
        """Indices that need the final state of the simulation (the shear test's cutting
        indices); none by default."""
        return {}
