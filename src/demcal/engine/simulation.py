"""The simulation: a state, the contact and bond laws, walls and recorders, advanced in time.

A scene is data (:class:`~demcal.engine.state.ParticleState`, :class:`~demcal.materials.
MaterialTable`, :class:`~demcal.engine.walls.TriangleMesh`, :class:`~demcal.materials.
BondParameters`); :class:`Simulation` runs it; recorders are appended to ``sim.recorders``.
Nothing is global: two simulations never share state.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from time import perf_counter
from typing import Any

import numba
import numpy as np

from demcal.engine.checkpoint import load_checkpoint, save_checkpoint
from demcal.engine.energy import potential_energy
from demcal.engine.kernels.bonds import (
    B_FN,
    B_FT,
    B_KB,
    B_KN,
    B_KS,
    B_KT,
    B_LEN0,
    B_LMAX,
    B_MN,
    B_MT,
    B_SIGC,
    B_TAUC,
    BOND_ROWS,
)
from demcal.engine.kernels.contacts import HIST_COLUMNS
from demcal.engine.kernels.neighbours import (
    find_pairs,
    transfer_rows,
    transpose_pairs,
    wall_candidates,
)
from demcal.engine.kernels.step import STATUS_DIVERGED, STATUS_REBUILD, advance
from demcal.engine.kernels.walls import mesh_kinematics
from demcal.engine.pairs import TableView, pair_tables
from demcal.engine.precompile import ensure_compiled
from demcal.engine.recorders import Recorder
from demcal.engine.removal import remove_spheres
from demcal.engine.setup_forces import setup_forces
from demcal.engine.state import ParticleState
from demcal.engine.threads import Threads, ThreadTuner, thread_candidates
from demcal.engine.timestep import bond_time_step, rayleigh_time_step
from demcal.engine.walls import TriangleMesh, triangle_tables
from demcal.errors import ParameterError, SimulationDiverged
from demcal.materials import BondParameters, MaterialTable

__all__ = ["BondView", "Simulation"]

log = logging.getLogger(__name__)

_I64 = np.int64

#: Hertz–Mindlin normal-force laws: "clipped" (never attractive; the default) or "unclipped"
#: (EDEM's formula as documented, LAMMPS' default); see the ``normal_damping`` parameter
NORMAL_DAMPING = ("clipped", "unclipped")

#: rolling-resistance models (index = the kernels' ``roll_model`` code): "cdt", EDEM's constant
#: directional torque; "epsd", the elastic–plastic spring (Ai et al. 2011, model C) with the
#: same torque limit. See docs/engine.md, "Rolling resistance".
ROLLING_MODELS = ("cdt", "epsd")


#: the automatic Verlet skin grows when lists last fewer steps than this ...
SKIN_GROW_STEPS = 25
#: ... up to this many smallest radii (docs/engine.md, "Neighbour lists")
SKIN_MAX_FRACTION = 1.2


@dataclass
class BondView:
    """The bonds of a simulation (arrays are live views, do not modify).

    pairs (M, 2) int64; intact (M,) bool; break_time (M,) s, NaN while intact;
    break_position (M, 3) m (contact point at the break), NaN while intact; length0 (M,) m;
    normal_force (M,) N (negative in tension), shear_force (M, 3) N, twist_moment (M,) N·m,
    bending_moment (M, 3) N·m — the elastic (stored) parts, on the second sphere of the pair;
    each bond's own constants (copies): normal_stiffness, shear_stiffness (M,) N/m³ per unit
    area, critical_normal_stress, critical_shear_stress (M,) Pa.
    """

    pairs: np.ndarray
    intact: np.ndarray
    break_time: np.ndarray
    break_position: np.ndarray
    length0: np.ndarray
    normal_force: np.ndarray
    shear_force: np.ndarray
    twist_moment: np.ndarray
    bending_moment: np.ndarray
    normal_stiffness: np.ndarray
    shear_stiffness: np.ndarray
    critical_normal_stress: np.ndarray
    critical_shear_stress: np.ndarray

    def __len__(self) -> int:
        return len(self.intact)


class Simulation:
    """A DEM simulation (SI units).

    Parameters
    ----------
    state: the spheres.
    materials: materials and pair interactions; every pair that can meet (particle–particle,
        particle–wall) must be defined.
    walls: triangle meshes (names unique).
    bonds: bond parameters, or None for an unbonded system.
    bond_formation_time: time (s) at which bonds form between every pair whose *contact*
        spheres overlap (|x_j − x_i| < R_c,i + R_c,j); None = only by :meth:`form_bonds`.
    gravity: acceleration (m/s²).
    dt: time step (s); None = ``dt_fraction`` × min(Rayleigh step, bond limit). A dt above the
        stable limit min(Rayleigh, bond) is refused.
    dt_fraction: fraction of the limit used when dt is None, 0 < f <= 1.
    skin: Verlet skin (m); lists are rebuilt when a sphere or wall would move more than skin/2
        since the last build. Default (None): 0.3 R_min, grown ×1.5 at a rebuild that comes
        less than ``SKIN_GROW_STEPS`` steps after the previous one, up to
        ``SKIN_MAX_FRACTION`` R_min (fragments flying off a broken specimen; the contacts found
        are the same, only the lists are longer: results do not change). A given skin is fixed.
    local_damping: PFC local damping α in [0, 1) (0 = off, the default; EDEM has none).
    domain: ((xmin, ymin, zmin), (xmax, ymax, zmax)) m; a sphere leaving it stops the run.
        Default: the box around the spheres and walls, grown by its largest size on each side.
    max_speed: a sphere faster than this (m/s) stops the run (runaway kinetic energy).
    time: start time (s).
    threads: Numba threads for the kernels. None (default): chosen while running — the
        candidates (1, and up to ``numba.get_num_threads()`` while each thread keeps ≥ 500
        spheres; 1 only below 1000 spheres) are timed on the run's own chunks of steps and
        the fastest is kept, re-checked every few seconds (:class:`~demcal.engine.threads.
        ThreadTuner`, ``sim.thread_tuner``), so a shared machine falls back to one thread. An
        int fixes the count. Results do not depend on it.
    max_rayleigh_fraction: if set, the automatic step is also at most this fraction of the
        Rayleigh step. Contacts with EDEM damping, whose tangential mode is coupled to the
        spheres' rotation, go unstable near 0.2 T_R in bonded specimens although the bond limit
        allows more (measured; docs/engine.md, "Time step"); the virtual tests set 0.14.
    rolling_model: "epsd" (default; elastic–plastic spring–dashpot rolling resistance, Ai et al.
        2011 model C, without the dashpot) or "cdt" (EDEM's constant directional torque).
        Both limit the rolling torque to μ_r F_n R; see docs/engine.md, "Rolling resistance".
    normal_damping: "clipped" (default): the Hertz–Mindlin normal force, elastic plus damping,
        is clipped at zero (a contact never pulls; friction is capped by the same force) and the
        damping factor is the one that gives the pair's restitution with the clip
        (:func:`~demcal.engine.restitution.clipped_beta`). "unclipped": EDEM's law as
        documented, elastic plus damping with β = ln e/√(ln² e + π²), which turns attractive
        before separation (friction capped by max(F_n, 0)); LAMMPS' granular default (no
        ``limit_damping``). See docs/engine.md, "Contact model".
    """

    def __init__(
        self,
        state: ParticleState,
        materials: MaterialTable,
        walls: Sequence[TriangleMesh] = (),
        bonds: BondParameters | None = None,
        bond_formation_time: float | None = 0.0,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        dt: float | None = None,
        dt_fraction: float = 0.2,
        skin: float | None = None,
        local_damping: float = 0.0,
        domain: Any = None,
        max_speed: float = 100.0,
        time: float = 0.0,
        threads: int | None = None,
        rolling_model: str = "epsd",
        max_rayleigh_fraction: float | None = None,
        normal_damping: str = "clipped",
    ) -> None:
        if not isinstance(state, ParticleState):
            raise ParameterError("state", state, "a ParticleState (ParticleState.create)")
        if not isinstance(materials, MaterialTable):
            raise ParameterError("materials", materials, "a MaterialTable")
        if bonds is not None and not isinstance(bonds, BondParameters):
            raise ParameterError("bonds", bonds, "BondParameters or None")
        ensure_compiled()  # a cold Numba cache: the kernels compile in parallel first
        self.state = state
        self.materials = materials
        self.thread_tuner: ThreadTuner | None = None
        if threads is None:
            cands = thread_candidates(state.n, numba.get_num_threads())
            self.threads = cands[-1]
            if len(cands) > 1:
                self.thread_tuner = ThreadTuner(cands)
        else:
            if not (1 <= int(threads) <= numba.config.NUMBA_NUM_THREADS):
                raise ParameterError(
                    "threads", threads, f"1 <= threads <= {numba.config.NUMBA_NUM_THREADS}"
                )
            self.threads = int(threads)
        self.walls: list[TriangleMesh] = list(walls)
        self.bond_params = bonds
        self.recorders: list[Recorder] = []
        #: spheres deleted after leaving the domain (``demcal.engine.removal``): one dict each
        self.removed: list[dict[str, Any]] = []
        #: intact bonds deleted with a removed sphere (they never failed: not counted broken)
        self.n_bonds_removed = 0
        #: index of each current sphere in the state the simulation was built with
        self.particle_ids = np.arange(state.n, dtype=_I64)
        self.step = 0
        self._t_origin = float(time)
        self._step_origin = 0
        self.time = float(time)
        names = [m.name for m in self.walls]
        if len(set(names)) != len(names):
            raise ParameterError("walls", names, "unique wall names")
        # material ids of the particles in *this* table
        self._mat = np.array(
            [materials.index(state.material_names[k]) for k in state.material_id], dtype=_I64
        )
        self._check_pairs()
        if normal_damping not in NORMAL_DAMPING:
            raise ParameterError(
                "normal_damping", normal_damping, "one of " + ", ".join(map(repr, NORMAL_DAMPING))
            )
        self.normal_damping = normal_damping
        self._clip_normal = normal_damping == "clipped"
        self._tables = pair_tables(materials, clipped=self._clip_normal)
        if rolling_model not in ROLLING_MODELS:
            raise ParameterError(
                "rolling_model", rolling_model, "one of " + ", ".join(map(repr, ROLLING_MODELS))
            )
        self.rolling_model = rolling_model
        self._roll_model = ROLLING_MODELS.index(rolling_model)
        g = np.asarray(gravity, dtype=np.float64).reshape(-1)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ParameterError("gravity", gravity, "three finite numbers (m/s²)")
        self.gravity = g
        if not (0.0 < float(dt_fraction) <= 1.0):
            raise ParameterError("dt_fraction", dt_fraction, "0 < dt_fraction <= 1")
        self.dt_fraction = float(dt_fraction)
        if max_rayleigh_fraction is not None and not (0.0 < float(max_rayleigh_fraction) <= 1.0):
            raise ParameterError(
                "max_rayleigh_fraction", max_rayleigh_fraction, "0 < max_rayleigh_fraction <= 1"
            )
        self.max_rayleigh_fraction = (
            None if max_rayleigh_fraction is None else float(max_rayleigh_fraction)
        )
        if not (0.0 <= float(local_damping) < 1.0):
            raise ParameterError("local_damping", local_damping, "0 <= local_damping < 1")
        self.local_damping = float(local_damping)
        if not (float(max_speed) > 0.0):
            raise ParameterError("max_speed", max_speed, "max_speed > 0 (m/s)")
        self.max_speed = float(max_speed)
        rmin = float(state.radius.min())
        self.skin = 0.3 * rmin if skin is None else float(skin)
        if not (self.skin > 0.0 and math.isfinite(self.skin)):
            raise ParameterError("skin", skin, "skin > 0 (m)")
        #: the largest skin the automatic one may grow to (= skin when it was given)
        self.skin_max = SKIN_MAX_FRACTION * rmin if skin is None else self.skin
        self._last_build_step: int | None = None
        self._user_dt = None if dt is None else float(dt)
        if self._user_dt is not None and not (self._user_dt > 0.0):
            raise ParameterError("dt", dt, "dt > 0 (s) or None for the automatic step")
        self._setup_walls()
        self.domain = (
            self._default_domain()
            if domain is None
            else (
                np.asarray(domain[0], dtype=float).reshape(3),
                np.asarray(domain[1], dtype=float).reshape(3),
            )
        )
        self._init_bond_arrays()
        self.dt_rayleigh = rayleigh_time_step(
            state.radius, state.material_id, TableView(state.material_names, materials)
        )
        self.dt_bond = math.inf
        self.dt = 0.0
        self._choose_dt()
        self._flags = np.zeros(state.n, dtype=_I64)
        self._contacts_empty()
        self._wall_rows_empty()
        self._bonds_formed = False
        self.bond_formation_time = (
            None if bond_formation_time is None else float(bond_formation_time)
        )
        self._rebuild()
        if (
            bonds is not None
            and self.bond_formation_time is not None
            and self.bond_formation_time <= self.time
        ):
            self.form_bonds()
        self._compute_forces()

    # ------------------------------------------------------------------ setup helpers
    def _check_pairs(self) -> None:
        names = self.materials.names
        pmats = sorted({names[k] for k in self._mat})
        for a in pmats:
            for b in pmats:
                self.materials.interaction(a, b)
            for w in self.walls:
                self.materials.interaction(a, w.material)

    def _setup_walls(self) -> None:
        walls = self.walls
        nm = len(walls)
        # the kernels' triangle tables: _tri_v, _tri_mesh, _tri_nbr, _tri_eid, _tri_vid,
        # _vt_ptr, _vt_tri, _tri_lo, _tri_hi (see walls.triangle_tables)
        for key, arr in triangle_tables(walls).items():
            setattr(self, "_" + key, arr)
        self._mesh_v0 = np.zeros((nm, 3))
        self._mesh_w0 = np.zeros((nm, 3))
        self._mesh_t0 = np.zeros(nm)
        self._mesh_t1 = np.full(nm, np.inf)
        for m, w in enumerate(walls):
            if w.motion is not None:
                self._mesh_v0[m] = w.motion.velocity
                self._mesh_w0[m] = w.motion.angular_velocity
                self._mesh_t0[m] = w.motion.start_time
                self._mesh_t1[m] = w.motion.stop_time
        self._mesh_ref = np.array([w.reference_point for w in walls]).reshape(nm, 3)
        self._mesh_mat = np.array([self.materials.index(w.material) for w in walls], dtype=_I64)
        self._mesh_disp = np.zeros((nm, 3))
        self._mesh_vel = np.zeros((nm, 3))
        self._mesh_omega = np.zeros((nm, 3))
        self._mesh_pose = np.zeros((nm, 12))
        self._mesh_ang = np.zeros(nm)
        self._mesh_rmax = np.array(
            [float(np.max(np.linalg.norm(w.vertices - w.reference_point, axis=1))) for w in walls]
        ).reshape(nm)
        self._kinematics()
        self._mesh_f = np.zeros((nm, 3))
        self._mesh_t = np.zeros((nm, 3))
        self._mesh_disp_build = self._mesh_disp.copy()
        self._mesh_ang_build = self._mesh_ang.copy()

    def _default_domain(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [
            self.state.positions - self.state.radius[:, None],
            self.state.positions + self.state.radius[:, None],
        ]
        if len(self._tri_v):
            pts.append(
                self._tri_v.reshape(-1, 3) + np.repeat(self._mesh_disp[self._tri_mesh], 3, axis=0)
            )
        allp = np.concatenate(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        size = float(np.max(hi - lo))
        return lo - size, hi + size

    def _init_bond_arrays(self) -> None:
        self._b_i = np.zeros(0, _I64)
        self._b_j = np.zeros(0, _I64)
        self._alloc_bonds(0)

    def _alloc_bonds(self, m: int) -> None:
        self._b_intact = np.ones(m, dtype=np.bool_)
        self._b_state = np.zeros((BOND_ROWS, m))  # rows B_LEN0 ... (kernels/bonds.py)
        self._b_state[B_LMAX] = np.inf
        self._b_break_t = np.full(m, np.nan)
        self._b_break_x = np.full((m, 3), np.nan)
        self._b_out = np.zeros((m, 9))
        self._index_bonds()

    def _index_bonds(self) -> None:
        n = self.state.n
        m = len(self._b_i)
        ends = np.concatenate([self._b_i, self._b_j])
        ent = np.concatenate([np.arange(m, dtype=_I64) * 2, np.arange(m, dtype=_I64) * 2 + 1])
        live = ends >= 0  # −1: that end's sphere was removed (left the domain)
        ends, ent = ends[live], ent[live]
        # per sphere p: first the bonds where it is j (slot 2p), then those where it is i (slot
        # 2p + 1), each by bond index; pb_ptr[2p] .. pb_ptr[2p + 2] bound the two runs, so the
        # gather needs no per-entry branch on the end (a mispredicted branch per sphere and run)
        is_i = 1 - (ent & 1)
        order = np.lexsort((ent, is_i, ends))
        self._pb_ent = np.ascontiguousarray(ent[order])
        self._pb_ptr = np.zeros(2 * n + 1, dtype=_I64)
        np.add.at(self._pb_ptr, 2 * ends + is_i + 1, 1)
        self._pb_ptr = np.cumsum(self._pb_ptr)
        bp = self.bond_params
        if bp is None:
            self._bond_par = np.zeros(11)
            self._zeta = 0.0
        else:
            # [A, J, R_B, uniform, k_n, k_s, k_t, k_b, σ_c, τ_c, λ] (kernels/bonds.py): the section,
            # the same for every bond, and the constants every bond shares while the network is
            # homogeneous; per-bond rows B_KN ... B_TAUC otherwise (set_bond_properties)
            a, j = bp.area, bp.polar_moment
            sn, st = bp.normal_stiffness, bp.shear_stiffness
            self._bond_par = np.array(
                [
                    a,
                    j,
                    bp.radius,
                    1.0,
                    sn * a,
                    st * a,
                    st * j,
                    0.5 * sn * j,
                    bp.critical_normal_stress,
                    bp.critical_shear_stress,
                    bp.softening_ratio,
                ]
            )
            self._zeta = bp.damping_ratio
            if len(self._b_i):
                self._mark_uniform()

    def _bond_time_step(self) -> float:
        """The bond network's stability limit (s) over the live bonds, each with its own
        stiffness (:func:`~demcal.engine.timestep.bond_time_step`)."""
        st = self.state
        live = (self._b_i >= 0) & (self._b_j >= 0)  # −1: a removed sphere's end
        bp = self.bond_params
        kn, ks = self._b_state[B_KN, live], self._b_state[B_KS, live]
        homogeneous = np.all(kn == bp.normal_stiffness * bp.area) and np.all(
            ks == bp.shear_stiffness * bp.area
        )
        return bond_time_step(
            st.mass,
            st.inertia,
            st.radius,
            st.fixed,
            self._b_i[live],
            self._b_j[live],
            self._b_state[B_LEN0, live],
            bp,
            None if homogeneous else kn / bp.area,
            None if homogeneous else ks / bp.area,
        )

    def _choose_dt(self) -> None:
        if len(self._b_i) and self.bond_params is not None:
            self.dt_bond = self._bond_time_step()
        limit = min(self.dt_rayleigh, self.dt_bond)
        self.dt_stable = limit
        if self._user_dt is not None:
            if self._user_dt > limit:
                raise ParameterError(
                    "dt",
                    self._user_dt,
                    f"dt <= the stable limit {limit:.4g} s (Rayleigh {self.dt_rayleigh:.4g} s, "
                    f"bond {self.dt_bond:.4g} s)",
                    hint=f"use dt=None for {self.dt_fraction:g} x the limit, or a smaller dt",
                )
            new_dt = self._user_dt
        else:
            new_dt = self.dt_fraction * limit
            if self.max_rayleigh_fraction is not None:
                new_dt = min(new_dt, self.max_rayleigh_fraction * self.dt_rayleigh)
        if new_dt != self.dt:
            # keep time exact: t = t_origin + (step - step_origin) dt
            self._t_origin = self.time
            self._step_origin = self.step
            self.dt = new_dt
            for rec in getattr(self, "recorders", []):
                rec.attach(self)

    def _contacts_empty(self) -> None:
        n = self.state.n
        self._c_ptr = np.zeros(n + 1, _I64)
        self._c_j = np.zeros(0, _I64)
        self._c_hist = np.zeros((0, HIST_COLUMNS))

    def _wall_rows_empty(self) -> None:
        self._w_rows = np.zeros(0, _I64)
        self._w_ptr = np.zeros(1, _I64)
        self._w_tri = np.zeros(0, _I64)
        self._w_hist = np.zeros((0, HIST_COLUMNS))
        self._w_rowof = -np.ones(self.state.n, _I64)

    # ------------------------------------------------------------------ neighbour lists
    def _rebuild(self) -> None:
        last = self._last_build_step
        if last is not None and self.skin < self.skin_max and self.step - last < SKIN_GROW_STEPS:
            self.skin = min(1.5 * self.skin, self.skin_max)
        self._last_build_step = self.step
        with Threads(self._threads_now()):
            self._rebuild_lists()

    def _rebuild_lists(self) -> None:
        """Rebuild the pair list and the wall candidate lists (cell lists, Verlet skin),
        carrying the tangential history of every surviving pair over."""
        st = self.state
        n = st.n
        ptr, cj = find_pairs(st.positions, st.radius, self.skin)
        hist = np.zeros((len(cj), HIST_COLUMNS))
        transfer_rows(self._c_ptr, self._c_j, self._c_hist, ptr, cj, hist, np.arange(n, dtype=_I64))
        self._c_ptr, self._c_j, self._c_hist = ptr, cj, hist
        # a pair carrying history counts as touching until the next force pass clears it
        self._c_act = np.any(hist != 0.0, axis=1).astype(np.uint8)
        self._c_out = np.zeros((len(cj), 9))
        self._ct_ptr, self._ct_k = transpose_pairs(ptr, cj, n)
        nm = len(self.walls)
        if nm:
            count, wptr, wtri = wall_candidates(  # pose: rotated meshes too
                st.positions,
                st.radius,
                self.skin,
                self._tri_v,
                self._tri_mesh,
                self._mesh_pose,
                self._tri_lo,
                self._tri_hi,
            )
            rows = np.flatnonzero(count).astype(_I64)
            w_ptr = np.concatenate([wptr[rows], wptr[n:]]).astype(_I64)
            whist = np.zeros((len(wtri), HIST_COLUMNS))
            old_row_of_new = self._w_rowof[rows].copy()
            transfer_rows(
                self._w_ptr, self._w_tri, self._w_hist, w_ptr, wtri, whist, old_row_of_new
            )
            self._w_rows, self._w_ptr, self._w_tri, self._w_hist = rows, w_ptr, wtri, whist
            self._w_rowof = -np.ones(n, _I64)
            self._w_rowof[rows] = np.arange(len(rows), dtype=_I64)
        nr = len(self._w_rows)
        self._w_act = np.zeros(len(self._w_tri), dtype=np.uint8)
        self._w_fp = np.zeros((nr, 3))
        self._w_tp = np.zeros((nr, 3))
        self._w_fm = np.zeros((nr, nm, 3))
        self._w_tm = np.zeros((nr, nm, 3))
        self._x_build = st.positions.copy()
        self._mesh_disp_build = self._mesh_disp.copy()
        self._mesh_ang_build = self._mesh_ang.copy()
        self.n_rebuilds = getattr(self, "n_rebuilds", 0) + 1

    # ------------------------------------------------------------------ bonds
    def form_bonds(self, pairs: Any = None) -> BondView:
        """Form the bonds now: between the given (M, 2) pairs of sphere indices, or (pairs
        None) between every pair whose contact spheres overlap. Bonds start unloaded at the
        current centre distance; they form once and broken bonds never re-form."""
        if self.bond_params is None:
            raise ParameterError("bonds", None, "BondParameters (the simulation has none)")
        if self._bonds_formed:
            raise ParameterError("form_bonds", "called again", "bonds form once per simulation")
        st = self.state
        if pairs is None:
            ptr, cj = find_pairs(st.positions, st.contact_radius, 0.0)
            bi = np.repeat(np.arange(st.n, dtype=_I64), np.diff(ptr))
            bj = cj.astype(_I64)
        else:
            pr = np.asarray(pairs, dtype=_I64)
            if pr.size == 0:
                pr = pr.reshape(0, 2)
            if pr.ndim != 2 or pr.shape[1] != 2:
                raise ParameterError("pairs", f"array of shape {pr.shape}", "an (M, 2) array")
            if len(pr) and (pr.min() < 0 or pr.max() >= st.n or np.any(pr[:, 0] == pr[:, 1])):
                raise ParameterError(
                    "pairs",
                    "indices out of range or i == j",
                    f"pairs of distinct indices in 0..{st.n - 1}",
                )
            lo = np.minimum(pr[:, 0], pr[:, 1])
            hi = np.maximum(pr[:, 0], pr[:, 1])
            key = np.unique(lo * st.n + hi)
            bi, bj = (key // st.n).astype(_I64), (key % st.n).astype(_I64)
        self._b_i = np.ascontiguousarray(bi)
        self._b_j = np.ascontiguousarray(bj)
        self._alloc_bonds(len(bi))
        d = st.positions[bj] - st.positions[bi]
        self._b_state[B_LEN0] = np.sqrt(np.einsum("ij,ij->i", d, d))
        self._fill_bond_constants(
            np.full(len(bi), self.bond_params.normal_stiffness),
            np.full(len(bi), self.bond_params.shear_stiffness),
            np.full(len(bi), self.bond_params.critical_normal_stress),
            np.full(len(bi), self.bond_params.critical_shear_stress),
        )
        if self.bond_params.break_on_separation:
            # the bond lives while the contact spheres overlap (EDEM-style contact bond)
            self._b_state[B_LMAX] = st.contact_radius[bi] + st.contact_radius[bj]
        self._bonds_formed = True
        self._choose_dt()
        log.info(
            "formed %d bonds at t = %.6g s; dt = %.4g s (stable limit %.4g s)",
            len(bi),
            self.time,
            self.dt,
            self.dt_stable,
        )
        return self.bonds

    def reform_bonds(
        self, params: BondParameters, pairs: Any = None, contact_radius: Any = None
    ) -> BondView:
        """Replace every bond (intact or broken) by bonds formed now with ``params``, between
        ``pairs`` ((M, 2), or None: overlapping contact spheres), unloaded at the current
        distances, after setting ``contact_radius`` (m) if given; the step is chosen anew. A
        state settled once then serves every bond parameter set (docs/experiments.md)."""
        if not isinstance(params, BondParameters):
            raise ParameterError("params", type(params).__name__, "a BondParameters")
        st = self.state
        if contact_radius is not None:
            cr = np.broadcast_to(np.asarray(contact_radius, dtype=float), (st.n,)).copy()
            if not (np.all(np.isfinite(cr)) and np.all(cr > 0.0)):
                raise ParameterError("contact_radius", contact_radius, "> 0 m for every sphere")
            st.contact_radius[:] = cr
        self.bond_params = params
        self.bond_formation_time = None
        self._bonds_formed = False
        self._init_bond_arrays()
        return self.form_bonds(pairs)

    def _fill_bond_constants(
        self, sn: np.ndarray, st: np.ndarray, sigma: np.ndarray, tau: np.ndarray
    ) -> None:
        """Rows B_KN ... B_TAUC of the bond state from per-bond S_n, S_t (N/m³), σ_c, τ_c (Pa):
        k_n = S_n A, k_s = S_t A, k_t = S_t J, k_b = S_n J/2 (the products the scalar law
        used, so a homogeneous network gives the same bits)."""
        bp = self.bond_params
        a, j = bp.area, bp.polar_moment
        bs = self._b_state
        bs[B_KN] = sn * a
        bs[B_KS] = st * a
        bs[B_KT] = st * j
        bs[B_KB] = 0.5 * sn * j
        bs[B_SIGC] = sigma
        bs[B_TAUC] = tau
        self._mark_uniform()

    def _mark_uniform(self) -> None:
        """bond_par[3] = 1 when every live bond's constants equal the shared ones in
        bond_par[4:10] (the kernels then read no per-bond rows), else 0."""
        bs = self._b_state
        bp = self._bond_par
        rows = (B_KN, B_KS, B_KT, B_KB, B_SIGC, B_TAUC)
        same = all(np.all(bs[r] == bp[4 + k]) for k, r in enumerate(rows))
        bp[3] = 1.0 if same else 0.0

    def set_bond_properties(
        self,
        normal_stiffness: Any = None,
        shear_stiffness: Any = None,
        critical_normal_stress: Any = None,
        critical_shear_stress: Any = None,
    ) -> None:
        """Give each bond its own constants (bond classes; heterogeneous strengths): S_n, S_t
        (N/m³) and σ_c, τ_c (Pa), each a scalar or an (M,) array over the bonds in the order of
        :attr:`bonds`; ``None`` keeps the current values. Call after :meth:`form_bonds`, before
        the bonds carry load (they keep their stored forces; the step is chosen anew from the
        stiffest bonds). A homogeneous network never needs this: ``form_bonds`` gives every bond
        the :class:`BondParameters` values."""
        if not self._bonds_formed:
            raise ParameterError("set_bond_properties", "before form_bonds", "formed bonds")
        m = len(self._b_i)
        bp = self.bond_params
        a, j = bp.area, bp.polar_moment
        bs = self._b_state
        new = {}
        given = {
            "normal_stiffness": normal_stiffness,
            "shear_stiffness": shear_stiffness,
            "critical_normal_stress": critical_normal_stress,
            "critical_shear_stress": critical_shear_stress,
        }
        for name, val in given.items():
            if val is None:
                new[name] = None
                continue
            arr = np.asarray(val, dtype=np.float64)
            if arr.ndim == 0:
                arr = np.full(m, float(arr))
            if arr.shape != (m,):
                raise ParameterError(name, f"shape {arr.shape}", f"a scalar or ({m},) per bond")
            if not (np.all(np.isfinite(arr)) and np.all(arr > 0.0)):
                bad = int(np.flatnonzero(~(np.isfinite(arr) & (arr > 0.0)))[0])
                raise ParameterError(f"{name}[{bad}]", float(arr[bad]), "> 0 and finite")
            new[name] = arr
        # stiffness rows are products of S with A and J: recompute them only where S changed,
        # so untouched bonds keep their bits
        if new["normal_stiffness"] is not None:
            bs[B_KN] = new["normal_stiffness"] * a
            bs[B_KB] = 0.5 * new["normal_stiffness"] * j
        if new["shear_stiffness"] is not None:
            bs[B_KS] = new["shear_stiffness"] * a
            bs[B_KT] = new["shear_stiffness"] * j
        if new["critical_normal_stress"] is not None:
            bs[B_SIGC] = new["critical_normal_stress"]
        if new["critical_shear_stress"] is not None:
            bs[B_TAUC] = new["critical_shear_stress"]
        self._mark_uniform()
        self._choose_dt()

    @property
    def bonds(self) -> BondView:
        """The bonds (see :class:`BondView`)."""
        return BondView(
            np.stack([self._b_i, self._b_j], axis=1),
            self._b_intact,
            self._b_break_t,
            self._b_break_x,
            self._b_state[B_LEN0],
            self._b_state[B_FN],
            self._b_state[B_FT : B_FT + 3].T,
            self._b_state[B_MN],
            self._b_state[B_MT : B_MT + 3].T,
            self._b_state[B_KN] / area if (area := self._bond_par[0]) > 0 else np.zeros(0),
            self._b_state[B_KS] / area if area > 0 else np.zeros(0),
            self._b_state[B_SIGC].copy(),
            self._b_state[B_TAUC].copy(),
        )

    @property
    def n_bonds_total(self) -> int:
        """Bonds formed."""
        return len(self._b_i)

    @property
    def n_bonds_intact(self) -> int:
        """Bonds still intact."""
        return int(np.count_nonzero(self._b_intact))

    # ------------------------------------------------------------------ forces and stepping
    def _compute_forces(self) -> None:
        with Threads(self._threads_now()):
            self._compute_forces_now()

    def _compute_forces_now(self) -> None:
        """Forces and torques at the current state without advancing any history (setup)."""
        self._kinematics()
        setup_forces(self)
        self._sync_walls()

    def _kinematics(self) -> None:
        mesh_kinematics(
            self.time,
            self._mesh_v0,
            self._mesh_w0,
            self._mesh_t0,
            self._mesh_t1,
            self._mesh_ref,
            self._mesh_disp,
            self._mesh_vel,
            self._mesh_omega,
            self._mesh_pose,
            self._mesh_ang,
        )

    def _sync_walls(self) -> None:
        for m, w in enumerate(self.walls):
            w.rotation = self._mesh_pose[m, :9].reshape(3, 3).copy()
            w.force = self._mesh_f[m].copy()
            w.torque = self._mesh_t[m].copy()
            w.displacement = self._mesh_disp[m].copy()

    def _threads_now(self) -> int:
        """Threads for work outside the timed chunks: the tuner's current best, else fixed."""
        return self.threads if self.thread_tuner is None else self.thread_tuner.best

    def _advance(self, nsteps: int) -> tuple[int, int]:
        """Up to ``nsteps`` steps (fewer when the tuner times a chunk); the step's parallel loops
        run ``self.threads`` chunks (the largest thread count tried) whatever count runs them.

        One chunk per thread: the loops are scheduled statically, so more chunks gave each thread
        the same half of every list at the cost of more scratch allocations and partial blocks
        (reference bulb, 2 threads, interleaved: 4 × threads → 1 × threads chunks 464.3 → 422.9
        µs/step, median of 6; the results are the same bits for any chunk count)."""
        tuner = self.thread_tuner
        if tuner is None:
            with Threads(self.threads):
                return self._advance_now(nsteps)
        n, k = tuner.plan(nsteps)
        t0 = perf_counter()
        with Threads(n):
            status, done = self._advance_now(k)
        tuner.record(n, done, perf_counter() - t0)
        return status, done

    def _advance_now(self, nsteps: int) -> tuple[int, int]:
        st = self.state
        estar, gstar, beta, mus, mur = self._tables
        status, done, _t = advance(
            nsteps,
            self.threads,
            self.step - self._step_origin,
            self._t_origin,
            self.dt,
            st.positions,
            st.velocities,
            st.angular_velocities,
            st.force,
            st.torque,
            st.radius,
            st.mass,
            st.inertia,
            self._mat,
            st.fixed,
            st.external_force,
            st.external_torque,
            self.gravity,
            self.local_damping,
            self._x_build,
            (0.5 * self.skin) ** 2,
            self.max_speed**2,
            self.domain[0],
            self.domain[1],
            self._flags,
            self._c_ptr,
            self._c_j,
            self._c_hist,
            self._c_act,
            self._c_out,
            self._ct_ptr,
            self._ct_k,
            estar,
            gstar,
            beta,
            mus,
            mur,
            self._roll_model,
            self._clip_normal,
            self._b_i,
            self._b_j,
            self._b_intact,
            self._b_state,
            self._b_break_t,
            self._b_break_x,
            self._b_out,
            self._pb_ptr,
            self._pb_ent,
            self._bond_par,
            self._zeta,
            self._w_rows,
            self._w_ptr,
            self._w_tri,
            self._w_hist,
            self._w_act,
            self._w_fp,
            self._w_tp,
            self._w_fm,
            self._w_tm,
            self._w_rowof,
            self._tri_v,
            self._tri_mesh,
            self._tri_nbr,
            self._tri_eid,
            self._tri_vid,
            self._vt_ptr,
            self._vt_tri,
            self._mesh_v0,
            self._mesh_t0,
            self._mesh_t1,
            self._mesh_disp,
            self._mesh_pose,
            self._mesh_omega,
            self._mesh_vel,
            self._mesh_ref,
            self._mesh_mat,
            self._mesh_f,
            self._mesh_t,
            self._mesh_disp_build,
            (0.5 * self.skin) ** 2,
            self._mesh_w0,
            self._mesh_ang,
            self._mesh_ang_build,
            self._mesh_rmax,
        )
        self.step += int(done)
        self.time = self._t_origin + (self.step - self._step_origin) * self.dt
        return int(status), int(done)

    def _remove_escaped(self) -> bool:
        """Delete the spheres that left the domain (``demcal.engine.removal``) when that is all
        the step's checks found; False when anything else is wrong (NaN, runaway speed)."""
        bad = self._flags >= 2
        if not np.any(bad) or np.any(self._flags[bad] != 4) or np.all(bad):
            return False  # (every sphere gone: nothing left to simulate, reported as such)
        remove_spheres(self, bad)
        return True

    def _diverged(self) -> SimulationDiverged:
        bad = np.flatnonzero(self._flags >= 2)
        p = int(bad[0]) if len(bad) else -1
        code = int(self._flags[p]) if p >= 0 else 0
        x = self.state.positions[p] if p >= 0 else np.full(3, np.nan)
        v = self.state.velocities[p] if p >= 0 else np.full(3, np.nan)
        what = {
            2: "a position or velocity became NaN/infinite",
            3: f"runaway kinetic energy: sphere {p} reached {np.linalg.norm(v):.4g} m/s > "
            f"max_speed {self.max_speed:g} m/s",
            4: f"sphere {p} left the domain {self.domain[0].tolist()}..."
            f"{self.domain[1].tolist()} m at {x.tolist()}",
        }.get(code, "unknown")
        return SimulationDiverged(
            f"simulation diverged at step {self.step} (t = {self.time:.6g} s): {what} "
            f"({len(bad)} sphere(s) affected). dt = {self.dt:.4g} s, stable limit "
            f"{self.dt_stable:.4g} s (Rayleigh {self.dt_rayleigh:.4g} s, bond "
            f"{self.dt_bond:.4g} s). Change: a smaller dt or dt_fraction (e.g. "
            f"{0.5 * self.dt / max(self.dt_stable, 1e-300):.3g}), remove initial overlaps, "
            f"lower wall speeds, or enlarge domain / max_speed if the motion is real."
        )

    def run(
        self,
        until: float | None = None,
        steps: int | None = None,
        callback: Callable[[Simulation], Any] | None = None,
        callback_interval: float | None = None,
    ) -> None:
        """Advance to time ``until`` (s) or by ``steps`` steps.

        One step, in this order (velocity Verlet; forces F(t) are known at the start)::

            v += F/m dt/2 ; ω += T/I dt/2 ; x += v dt          # kick ½ + drift
            t += dt ; walls move to d(t)                       # prescribed motion
            if a sphere or wall moved > skin/2 since the last build:
                rebuild cell lists, pair list, wall candidates  # neighbours (history kept)
            contacts: Hertz–Mindlin + rolling friction, every overlapping pair
            bonds:    incremental F_n, F_t, M_n, M_t; break on σ_c / τ_c
            walls:    sphere–triangle contacts; force and torque on each mesh summed
            F = m g + F_ext + Σ contacts + Σ bonds + Σ walls  (fixed order)
            v += F/m dt/2 ; ω += T/I dt/2                      # kick ½
            check: NaN, speed > max_speed, outside domain → SimulationDiverged
            record: each recorder whose interval has elapsed samples the state
            callback(sim) every callback_interval s (default: at recorder samples, else every
            1000 steps); a callback returning True stops the run.

        (The rebuild test is made at the end of the previous step with the exactly predicted
        next position, so the list is always rebuilt before it could miss a contact.)
        """
        if (until is None) == (steps is None):
            raise ParameterError(
                "run", f"until={until}, steps={steps}", "exactly one of until (s) or steps"
            )
        if steps is not None:
            if int(steps) < 0:
                raise ParameterError("steps", steps, "steps >= 0")
            target = self.step + int(steps)
        else:
            n = math.ceil((float(until) - self.time) / self.dt - 1e-9)
            target = self.step + max(0, n)
        for rec in self.recorders:
            if rec.every is None:
                rec.attach(self)
            if rec._last_step is None:
                rec.sample(self)
        next_cb = None
        if callback is not None and callback_interval is not None:
            cb_every = max(1, int(round(float(callback_interval) / self.dt)))
        else:
            cb_every = None
        while self.step < target:
            stop = target
            for rec in self.recorders:
                nxt = (self.step // rec.every + 1) * rec.every
                stop = min(stop, nxt)
            if callback is not None:
                every = cb_every or (None if self.recorders else 1000)
                if every:
                    next_cb = (self.step // every + 1) * every
                    stop = min(stop, next_cb)
            if (
                self.bond_params is not None
                and not self._bonds_formed
                and self.bond_formation_time is not None
            ):
                sb = self._step_origin + math.ceil(
                    (self.bond_formation_time - self._t_origin) / self.dt - 1e-9
                )
                if sb <= self.step:
                    self.form_bonds()
                    continue
                stop = min(stop, sb)
            status, _done = self._advance(stop - self.step)
            self._sync_walls()
            if status == STATUS_DIVERGED:
                if not self._remove_escaped():
                    raise self._diverged()
            if status == STATUS_REBUILD:
                self._rebuild()
            sampled = False
            for rec in self.recorders:
                if self.step % rec.every == 0 or self.step == target:
                    rec.sample(self)
                    sampled = True
            if callback is not None:
                due = (
                    self.step == target
                    or (next_cb is not None and self.step >= next_cb)
                    or (cb_every is None and sampled)
                )
                if due and callback(self) is True:
                    break

    # ------------------------------------------------------------------ diagnostics
    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy (J) at the current (full) step."""
        return self.state.kinetic_energy()

    def potential_energy(self) -> float:
        """Elastic energy (J) stored in intact bonds (½F_n²/k_n + ½|F_t|²/k_s + ½M_n²/k_t +
        ½|M_t|²/k_b), in Hertz normal overlaps of sphere pairs ((8/15) E* √R* δ^{5/2}) and in
        their tangential springs (½ S_t |δ_t|²), plus the gravitational energy −m g·x
        (:func:`demcal.engine.energy.potential_energy`)."""
        return potential_energy(self)

    def total_energy(self) -> float:
        """kinetic_energy() + potential_energy() (J)."""
        return self.kinetic_energy() + self.potential_energy()

    # ------------------------------------------------------------------ checkpoint
    def checkpoint(self, path: str | Path) -> Path:
        """Save everything needed to continue this run bit for bit (.npz); returns the path.
        (:func:`demcal.engine.checkpoint.save_checkpoint`)"""
        return save_checkpoint(self, path)

    @classmethod
    def restore(
        cls,
        path: str | Path,
        materials: MaterialTable,
        walls: Sequence[TriangleMesh] = (),
        bonds: BondParameters | None = None,
        **overrides: Any,
    ) -> Simulation:
        """A simulation continued from :meth:`checkpoint`.

        ``walls`` are given again (meshes are not stored); if their names and triangle counts
        match the saved ones the wall contact history is restored, otherwise wall contacts
        start afresh. ``bonds`` overrides the saved bond parameters (default: the saved ones).
        ``overrides`` may set gravity, local_damping, max_speed, domain, dt, dt_fraction.
        (:func:`demcal.engine.checkpoint.load_checkpoint`)
        """
        return load_checkpoint(cls, path, materials, walls, bonds, **overrides)

    def __repr__(self) -> str:
        return (
            f"Simulation(n={self.state.n}, bonds={self.n_bonds_intact}/{self.n_bonds_total},"
            f" walls={[w.name for w in self.walls]}, dt={self.dt:.4g} s, t={self.time:.6g} s)"
        )
