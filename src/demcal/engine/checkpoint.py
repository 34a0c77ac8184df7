"""Checkpoints: a simulation saved to one ``.npz`` file and continued from it bit for bit.

:meth:`Simulation.checkpoint <demcal.engine.simulation.Simulation.checkpoint>` and
:meth:`Simulation.restore <demcal.engine.simulation.Simulation.restore>` call these. Saved: the
particle state, the forces of the last step, the step counters and settings, the contact and
wall lists with their history, and the bonds; not saved: the wall meshes (given again).
SI units throughout.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from demcal.engine.kernels.bonds import (
    B_FN,
    B_FT,
    B_KAPPA,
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
)
from demcal.engine.kernels.contacts import HIST_COLUMNS
from demcal.engine.kernels.neighbours import transpose_pairs
from demcal.engine.state import ParticleState
from demcal.engine.walls import TriangleMesh
from demcal.materials import BondParameters, MaterialTable

if TYPE_CHECKING:
    from demcal.engine.simulation import Simulation

log = logging.getLogger(__name__)

_I64 = np.int64


def _history_columns(h: np.ndarray) -> np.ndarray:
    """A saved contact history with HIST_COLUMNS columns (older checkpoints stored three)."""
    out = np.zeros((h.shape[0], HIST_COLUMNS))
    out[:, : h.shape[1]] = h
    return out


def _bond_state_arrays(bs: np.ndarray) -> dict[str, np.ndarray]:
    """Views of the bond state rows under the checkpoint's names (the file format predates
    the structure-of-arrays state: (M,) and (M, 3) arrays)."""
    return {
        "b_len0": bs[B_LEN0],
        "b_lmax": bs[B_LMAX],
        "b_fn": bs[B_FN],
        "b_ft": bs[B_FT : B_FT + 3].T,
        "b_mn": bs[B_MN],
        "b_mt": bs[B_MT : B_MT + 3].T,
        "b_kn": bs[B_KN],
        "b_ks": bs[B_KS],
        "b_kt": bs[B_KT],
        "b_kb": bs[B_KB],
        "b_sigc": bs[B_SIGC],
        "b_tauc": bs[B_TAUC],
        "b_kappa": bs[B_KAPPA],
    }


def save_checkpoint(sim: Simulation, path: str | Path) -> Path:
    """Save everything needed to continue ``sim`` bit for bit (.npz, compressed); returns the
    path written. See :meth:`Simulation.checkpoint`."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    st = sim.state
    names = sim.materials.names
    arrays = dict(
        version=np.array(1),
        positions=st.positions,
        velocities=st.velocities,
        angular_velocities=st.angular_velocities,
        radius=st.radius,
        contact_radius=st.contact_radius,
        material=np.array([names[k] for k in sim._mat]),
        fixed=st.fixed,
        external_force=st.external_force,
        external_torque=st.external_torque,
        force=st.force,
        torque=st.torque,
        scalars=np.array(
            [
                sim.step,
                sim._step_origin,
                sim._t_origin,
                sim.time,
                sim.dt,
                sim.dt_fraction,
                sim.skin,
                sim.local_damping,
                sim.max_speed,
                -1.0 if sim._user_dt is None else sim._user_dt,
                np.nan if sim.bond_formation_time is None else sim.bond_formation_time,
                float(sim._bonds_formed),
            ]
        ),
        gravity=sim.gravity,
        domain_lo=sim.domain[0],
        domain_hi=sim.domain[1],
        c_ptr=sim._c_ptr,
        c_j=sim._c_j,
        c_hist=sim._c_hist,
        rolling_model=np.array(sim.rolling_model),
        normal_damping=np.array(sim.normal_damping),
        max_rayleigh_fraction=np.array(
            np.nan if sim.max_rayleigh_fraction is None else sim.max_rayleigh_fraction
        ),
        x_build=sim._x_build,
        b_i=sim._b_i,
        b_j=sim._b_j,
        b_intact=sim._b_intact,
        **_bond_state_arrays(sim._b_state),
        b_break_t=sim._b_break_t,
        b_break_x=sim._b_break_x,
        b_out=sim._b_out,
        wall_names=np.array([w.name for w in sim.walls] or [""]),
        wall_ntri=np.array([len(w.triangles) for w in sim.walls], dtype=_I64),
        w_rows=sim._w_rows,
        w_ptr=sim._w_ptr,
        w_tri=sim._w_tri,
        w_hist=sim._w_hist,
        w_fp=sim._w_fp,
        w_tp=sim._w_tp,
        w_fm=sim._w_fm,
        w_tm=sim._w_tm,
        particle_ids=sim.particle_ids,
        n_bonds_removed=np.array(sim.n_bonds_removed, dtype=_I64),
        removed=np.array(json.dumps(sim.removed)),
        mesh_disp_build=sim._mesh_disp_build,
        mesh_ang_build=sim._mesh_ang_build,
        mesh_f=sim._mesh_f,
        mesh_t=sim._mesh_t,
        c_out=sim._c_out,
        c_act=sim._c_act,
        w_act=sim._w_act,
        skin_max=np.array(sim.skin_max),
    )
    bp = sim.bond_params
    if bp is not None:
        arrays["bond_params"] = np.array(
            [
                bp.normal_stiffness,
                bp.shear_stiffness,
                bp.critical_normal_stress,
                bp.critical_shear_stress,
                bp.radius,
                bp.damping_ratio,
                float(bp.break_on_separation),
                bp.softening_ratio,
            ]
        )
    np.savez_compressed(p, **arrays)
    return p


def load_checkpoint(
    cls: type[Simulation],
    path: str | Path,
    materials: MaterialTable,
    walls: Sequence[TriangleMesh] = (),
    bonds: BondParameters | None = None,
    **overrides: Any,
) -> Simulation:
    """A simulation of class ``cls`` continued from :func:`save_checkpoint`.

    ``walls`` are given again (meshes are not stored); if their names and triangle counts
    match the saved ones the wall contact history is restored, otherwise wall contacts
    start afresh. ``bonds`` overrides the saved bond parameters (default: the saved ones).
    ``overrides`` may set gravity, local_damping, max_speed, domain, dt, dt_fraction.
    """
    try:
        z = np.load(Path(path), allow_pickle=False)
    except FileNotFoundError:
        from demcal.errors import InputFileError

        raise InputFileError(str(path), "checkpoint file not found") from None
    sc = z["scalars"]
    names = [str(s) for s in z["material"]]
    state = ParticleState.create(
        z["positions"],
        z["radius"],
        z["contact_radius"],
        material=names,
        materials=materials,
        velocities=z["velocities"],
        angular_velocities=z["angular_velocities"],
        fixed=z["fixed"],
    )
    state.external_force[:] = z["external_force"]
    state.external_torque[:] = z["external_torque"]
    if bonds is None and "bond_params" in z:
        b = z["bond_params"]
        bonds = BondParameters(
            b[0],
            b[1],
            b[2],
            b[3],
            b[4],
            b[5],
            break_on_separation=len(b) > 6 and bool(b[6]),
            softening_ratio=float(b[7]) if len(b) > 7 else 1.0,
        )
    user_dt = None if sc[9] < 0 else float(sc[9])
    kw: dict[str, Any] = dict(
        gravity=z["gravity"],
        dt=user_dt,
        dt_fraction=float(sc[5]),
        skin=float(sc[6]),
        local_damping=float(sc[7]),
        max_speed=float(sc[8]),
        domain=(z["domain_lo"], z["domain_hi"]),
        time=float(sc[3]),
        # checkpoints written before the EPSD model existed ran constant directional torque
        rolling_model=str(z["rolling_model"]) if "rolling_model" in z else "cdt",
        # checkpoints written before the clipped normal force existed ran the unclipped law
        normal_damping=str(z["normal_damping"]) if "normal_damping" in z else "unclipped",
        max_rayleigh_fraction=(
            None
            if "max_rayleigh_fraction" not in z or np.isnan(z["max_rayleigh_fraction"])
            else float(z["max_rayleigh_fraction"])
        ),
    )
    kw.update(overrides)
    sim = cls(state, materials, walls=walls, bonds=bonds, bond_formation_time=None, **kw)
    # bonds exactly as saved
    sim._b_i = z["b_i"].astype(_I64)
    sim._b_j = z["b_j"].astype(_I64)
    sim._alloc_bonds(len(sim._b_i))
    for name in ("b_intact", "b_break_t", "b_break_x", "b_out"):
        getattr(sim, "_" + name)[...] = z[name]
    if bonds is not None and len(sim._b_i):
        # older checkpoints have no per-bond constants: every bond had the parameters' values
        sim._fill_bond_constants(
            np.full(len(sim._b_i), bonds.normal_stiffness),
            np.full(len(sim._b_i), bonds.shear_stiffness),
            np.full(len(sim._b_i), bonds.critical_normal_stress),
            np.full(len(sim._b_i), bonds.critical_shear_stress),
        )
    for name, view in _bond_state_arrays(sim._b_state).items():
        if name in z:  # older checkpoints have no b_lmax: no separation limit (inf)
            view[...] = z[name]
    if bonds is not None and len(sim._b_i):
        sim._mark_uniform()  # the saved constants decide whether the kernels read rows
    if "particle_ids" in z:  # older checkpoints: nothing was ever removed
        sim.particle_ids = z["particle_ids"].astype(_I64)
        sim.n_bonds_removed = int(z["n_bonds_removed"])
        sim.removed = json.loads(str(z["removed"]))
    # the automatic skin goes on adapting (older checkpoints: the saved skin, fixed)
    sim.skin_max = float(z["skin_max"]) if "skin_max" in z else sim.skin
    sim._bonds_formed = bool(sc[11])
    sim.bond_formation_time = None if math.isnan(sc[10]) else float(sc[10])
    if "dt" not in overrides and "dt_fraction" not in overrides:
        if len(sim._b_i) and bonds is not None:
            sim.dt_bond = sim._bond_time_step()
        sim.dt_stable = min(sim.dt_rayleigh, sim.dt_bond)
        sim.dt = float(sc[4])
        sim.step = int(sc[0])
        sim._step_origin = int(sc[1])
        sim._t_origin = float(sc[2])
    else:
        sim._choose_dt()
        sim.step = int(sc[0])
        sim._step_origin = sim.step
        sim._t_origin = float(sc[3])
    sim.time = float(sc[3])
    # contact lists and history exactly as saved
    sim._c_ptr, sim._c_j = z["c_ptr"], z["c_j"]
    sim._c_hist = _history_columns(z["c_hist"])
    # a pair with history counts as touching (older checkpoints: saved right after a rebuild)
    sim._c_act = z["c_act"] | np.any(sim._c_hist != 0.0, axis=1).astype(np.uint8)
    sim._c_out = z["c_out"].copy()
    sim._ct_ptr, sim._ct_k = transpose_pairs(sim._c_ptr, sim._c_j, state.n)
    sim._x_build = z["x_build"].copy()
    saved_walls = [str(s) for s in z["wall_names"]] if len(z["wall_ntri"]) else []
    same = saved_walls == [w.name for w in sim.walls] and list(z["wall_ntri"]) == [
        len(w.triangles) for w in sim.walls
    ]
    if same and sim.walls:
        sim._w_rows, sim._w_ptr, sim._w_tri = z["w_rows"], z["w_ptr"], z["w_tri"]
        sim._w_hist = _history_columns(z["w_hist"])
        sim._w_act = z["w_act"].copy()
        sim._w_fp, sim._w_tp = z["w_fp"].copy(), z["w_tp"].copy()
        sim._w_fm, sim._w_tm = z["w_fm"].copy(), z["w_tm"].copy()
        sim._w_rowof = -np.ones(state.n, _I64)
        sim._w_rowof[sim._w_rows] = np.arange(len(sim._w_rows), dtype=_I64)
        sim._mesh_disp_build = z["mesh_disp_build"].copy()
        sim._mesh_ang_build = z["mesh_ang_build"].copy()
    elif sim.walls:
        log.info("walls differ from the checkpoint: wall contact history starts afresh")
    sim._kinematics()
    if same:
        # forces exactly as saved (the next step's first half kick uses them)
        state.force[...] = z["force"]
        state.torque[...] = z["torque"]
        sim._mesh_f[...] = z["mesh_f"]
        sim._mesh_t[...] = z["mesh_t"]
        sim._sync_walls()
    else:
        sim._rebuild()
        sim._compute_forces()
    sim._flags = np.zeros(state.n, dtype=_I64)
    return sim
