"""Numba kernels of the engine: contact laws, bonds, mesh contacts and the time-step loop.

Only arrays and scalars cross this boundary (structure of arrays, float64, int64 indices); the
Python classes in :mod:`demcal.engine.simulation` validate, allocate and call these.

Conventions
-----------
* pair (i, j): ``n`` is the unit vector from i to j; every pair kernel returns the force
  *on j* (the force on i is its negative) and the torques on i and on j.
* walls: the wall plays j; ``n`` points from the sphere centre to the closest point.
* All forces of one step are written per pair / bond / wall-row and then *gathered* per
  particle in a fixed order, so results are identical for any thread count and no two threads
  ever write the same memory.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

SQRT_5_6 = math.sqrt(5.0 / 6.0)

#: LLVM fast-math flags of the per-step kernels: fused multiply-add, reciprocal instead of
#: division, reassociation, no signed zeros. NOT "nnan"/"ninf": NaN and infinity must stay
#: detectable (divergence checks). Measured: -22 % time of the bond loop on the reference bulb;
#: every verification case gives the same verdict with and without (docs/engine.md). Results
#: stay deterministic and independent of the thread count.
FASTMATH = {"contract", "arcp", "reassoc", "nsz"}

#: bonds per block of the vectorised bond update (``_bonds_blocked``) and the row stride of its
#: scratch blocks (not a power of two: see ``_bonds_blocked``). Measured on the reference bulb:
#: 64-512 all within 3 %.
BOND_BLOCK = 128
BLOCK_STRIDE = BOND_BLOCK + 4


# status codes returned by advance()
ROLL_CDT = 0  # rolling models: the index in simulation.ROLLING_MODELS
ROLL_EPSD = 1
STATUS_DONE = 0
STATUS_REBUILD = 1
STATUS_DIVERGED = 2

# divergence reasons
BAD_NONFINITE = 1
BAD_SPEED = 2
BAD_DOMAIN = 3


# --------------------------------------------------------------------------------------------
# small vector helpers (inlined by LLVM)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def _into_plane(hx, hy, hz, nx, ny, nz):
    """The stored contact vector h turned into the plane normal to the unit n: its normal
    component removed and the rest rescaled to |h| (zero stays zero; a vector along n becomes
    what is left of it, ≈ 0)."""
    h2 = hx * hx + hy * hy + hz * hz
    if h2 > 0.0:
        hn = hx * nx + hy * ny + hz * nz
        hx -= hn * nx
        hy -= hn * ny
        hz -= hn * nz
        p2 = hx * hx + hy * hy + hz * hz
        if p2 > 0.0:
            s = math.sqrt(h2 / p2)
            hx *= s
            hy *= s
            hz *= s
    return hx, hy, hz


@njit(cache=True, inline="always")
def hertz_mindlin(
    nx, ny, nz, delta, vx, vy, vz, hist, k, estar, gstar, rstar, mstar, beta, mus, dt
):
    """Hertz–Mindlin (no slip) force on j for one contact, EDEM damping and Coulomb cap.

    F_n = 4/3 E* √R* δ^{3/2} − 2√(5/6) β √(S_n m*) v_n (S_n = 2 E* √(R* δ)); tangential
    spring F_t = −S_t δ_t (S_t = 8 G* √(R* δ)) with damping −2√(5/6) β √(S_t m*) v_t,
    δ_t (``hist[k]``) rotated into the tangent plane and incremented by v_t dt, |F_t| capped at
    μ_s F_n with δ_t rescaled so the spring holds the capped force. (vx, vy, vz) is the
    velocity of j relative to i at the contact point. Returns (Fx, Fy, Fz, F_n) with F_n >= 0
    the normal force magnitude used by friction.
    """
    sq = math.sqrt(rstar * delta)
    sn = 2.0 * estar * sq
    st = 8.0 * gstar * sq
    cd = 2.0 * SQRT_5_6 * beta  # <= 0
    vn = vx * nx + vy * ny + vz * nz
    fn = (4.0 / 3.0) * estar * sq * delta + cd * math.sqrt(sn * mstar) * vn
    vtx = vx - vn * nx
    vty = vy - vn * ny
    vtz = vz - vn * nz
    # rotate the stored tangential displacement into the current tangent plane
    hx, hy, hz = _into_plane(hist[k, 0], hist[k, 1], hist[k, 2], nx, ny, nz)
    hx += vtx * dt
    hy += vty * dt
    hz += vtz * dt
    ctd = cd * math.sqrt(st * mstar)
    ftx = -st * hx + ctd * vtx
    fty = -st * hy + ctd * vty
    ftz = -st * hz + ctd * vtz
    fnp = fn if fn > 0.0 else 0.0
    cap = mus * fnp
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    if ft2 > cap * cap:
        if ft2 > 0.0:
            s = cap / math.sqrt(ft2)
        else:
            s = 0.0
        ftx *= s
        fty *= s
        ftz *= s
        hx = -ftx / st
        hy = -fty / st
        hz = -ftz / st
    hist[k, 0] = hx
    hist[k, 1] = hy
    hist[k, 2] = hz
    return fn * nx + ftx, fn * ny + fty, fn * nz + ftz, fnp


@njit(cache=True, inline="always")
def _has_history(hist, k):
    """True if contact k carries any history (tangential or rolling spring)."""
    for c in range(hist.shape[1]):
        if hist[k, c] != 0.0:
            return True
    return False


@njit(cache=True, inline="always")
def _rolling_spring(hist, k, wx, wy, wz, nx, ny, nz, kr, cap, dt):
    """Elastic–plastic rolling spring (Ai et al. 2011, Powder Technol. 206, model C, without
    its dashpot), the moment on the first body stored in ``hist[k, 3:6]`` (N m).

    (wx, wy, wz) is the first body's spin relative to the second (rad/s); its rolling part
    w_r = w − (w·n) n turns the spring: M ← M − k_r w_r δt, with the stored M first turned into
    the current tangent plane (magnitude kept) and |M| capped at ``cap`` = μ_r F_n R_r (the
    EDEM torque limit: while rolling on, the spring holds exactly the constant directional
    torque). k_r = 2.25 k_n μ_r² R_r² with k_n the Hertz normal stiffness (Iwashita & Oda 1998).
    Returns the moment on the first body; the second gets −M.
    """
    mx, my, mz = _into_plane(hist[k, 3], hist[k, 4], hist[k, 5], nx, ny, nz)
    wn = wx * nx + wy * ny + wz * nz
    kdt = kr * dt
    mx -= kdt * (wx - wn * nx)
    my -= kdt * (wy - wn * ny)
    mz -= kdt * (wz - wn * nz)
    m2 = mx * mx + my * my + mz * mz
    if m2 > cap * cap:
        s = cap / math.sqrt(m2)
        mx *= s
        my *= s
        mz *= s
    hist[k, 3] = mx
    hist[k, 4] = my
    hist[k, 5] = mz
    return mx, my, mz


@njit(cache=True, inline="always")
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision Detection §5.1.5).

    Returns (qx, qy, qz, feature): feature 0 = face interior, 1/2/3 = edge ab/bc/ca,
    4/5/6 = vertex a/b/c. Points on an edge or vertex are classified as that feature.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 4
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 5
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 1
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 6
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 3
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 2
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0)


@njit(cache=True, inline="always")
def _tri_closest(t, px, py, pz, tri_v, tri_mesh, mesh_pose):
    """Closest point of triangle t, placed by its mesh's pose (x = R x0 + T, ``mesh_pose[m]`` =
    R row by row, then T), to p; see closest_point_triangle."""
    m = tri_mesh[t]
    r00 = mesh_pose[m, 0]
    r01 = mesh_pose[m, 1]
    r02 = mesh_pose[m, 2]
    r10 = mesh_pose[m, 3]
    r11 = mesh_pose[m, 4]
    r12 = mesh_pose[m, 5]
    r20 = mesh_pose[m, 6]
    r21 = mesh_pose[m, 7]
    r22 = mesh_pose[m, 8]
    tx = mesh_pose[m, 9]
    ty = mesh_pose[m, 10]
    tz = mesh_pose[m, 11]
    ax, ay, az = tri_v[t, 0, 0], tri_v[t, 0, 1], tri_v[t, 0, 2]
    bx, by, bz = tri_v[t, 1, 0], tri_v[t, 1, 1], tri_v[t, 1, 2]
    cx, cy, cz = tri_v[t, 2, 0], tri_v[t, 2, 1], tri_v[t, 2, 2]
    return closest_point_triangle(
        px,
        py,
        pz,
        r00 * ax + r01 * ay + r02 * az + tx,
        r10 * ax + r11 * ay + r12 * az + ty,
        r20 * ax + r21 * ay + r22 * az + tz,
        r00 * bx + r01 * by + r02 * bz + tx,
        r10 * bx + r11 * by + r12 * bz + ty,
        r20 * bx + r21 * by + r22 * bz + tz,
        r00 * cx + r01 * cy + r02 * cz + tx,
        r10 * cx + r11 * cy + r12 * cz + ty,
        r20 * cx + r21 * cy + r22 * cz + tz,
    )


@njit(cache=True, inline="always")
def _feature_kept(
    t, feat, px, py, pz, tri_v, tri_mesh, mesh_pose, tri_nbr, tri_eid, tri_vid, vt_ptr, vt_tri
):
    """Whether triangle t's contact at feature ``feat`` is the one to keep.

    A face contact is always kept. An edge contact is kept only if the closest point is a local
    minimum of the distance over the mesh (the triangle across the edge also finds that edge
    closest) and t has the lower id of the two; a vertex contact likewise over all triangles
    sharing the vertex. So a sphere over the shared edge of two coplanar triangles feels one
    contact, a sphere on a convex edge or corner one contact, and a sphere in a concave corner
    one contact per face.
    """
    if feat == 0:
        return True
    if feat <= 3:
        e = feat - 1
        nb = tri_nbr[t, e]
        if nb < 0:
            return True
        qx, qy, qz, f2 = _tri_closest(nb, px, py, pz, tri_v, tri_mesh, mesh_pose)
        if f2 >= 1 and f2 <= 3 and tri_eid[nb, f2 - 1] == tri_eid[t, e]:
            return t < nb
        return False
    vid = tri_vid[t, feat - 4]
    for q in range(vt_ptr[vid], vt_ptr[vid + 1]):
        t2 = vt_tri[q]
        if t2 == t:
            continue
        qx, qy, qz, f2 = _tri_closest(t2, px, py, pz, tri_v, tri_mesh, mesh_pose)
        if f2 < 4 or tri_vid[t2, f2 - 4] != vid:
            return False
        if t2 < t:
            return False
    return True


# --------------------------------------------------------------------------------------------
# per-step kernels
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def pair_forces(
    x,
    v,
    w,
    r,
    inertia,
    fixed,
    mat,
    c_ptr,
    c_j,
    c_hist,
    c_act,
    c_out,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    mass,
    dt,
):
    """Hertz–Mindlin + rolling friction for every pair in the half neighbour list."""
    _pairs_range(
        0,
        x.shape[0],
        x,
        v,
        w,
        r,
        inertia,
        fixed,
        mat,
        c_ptr,
        c_j,
        c_hist,
        c_act,
        c_out,
        p_estar,
        p_gstar,
        p_beta,
        p_mus,
        p_mur,
        roll_model,
        mass,
        dt,
    )


@njit(cache=True, inline="always")
def _length_factor(r):
    """1/√(1 − r) (restores the length after removing a normal component with r = p²/|v|²);
    third-order Taylor series for the tiny tilts of one step."""
    if r < 1e-4:
        return 1.0 + r * (0.5 + r * (0.375 + r * 0.3125))
    if r < 1.0:
        return 1.0 / math.sqrt(1.0 - r)
    return 0.0


@njit(cache=True, inline="always")
def _rotate_pair_into_plane(fx, fy, fz, mx, my, mz, nx, ny, nz, c, s):
    """``_rotate_into_plane`` for the bond's shear force and bending moment together, with one
    division for both length corrections."""
    mf = fx * fx + fy * fy + fz * fz
    mm = mx * mx + my * my + mz * mz
    pf = fx * nx + fy * ny + fz * nz
    pm = mx * nx + my * ny + mz * nz
    fx -= pf * nx
    fy -= pf * ny
    fz -= pf * nz
    mx -= pm * nx
    my -= pm * ny
    mz -= pm * nz
    den = mf * mm
    if den > 0.0:
        inv = 1.0 / den
        gf = _length_factor(pf * pf * mm * inv)
        gm = _length_factor(pm * pm * mf * inv)
    else:
        gf = _length_factor(pf * pf / mf) if mf > 0.0 else 0.0
        gm = _length_factor(pm * pm / mm) if mm > 0.0 else 0.0
    fx *= gf
    fy *= gf
    fz *= gf
    mx *= gm
    my *= gm
    mz *= gm
    if s != 0.0:
        kx, ky, kz = _cross(nx, ny, nz, fx, fy, fz)
        fx = fx * c + kx * s
        fy = fy * c + ky * s
        fz = fz * c + kz * s
        kx, ky, kz = _cross(nx, ny, nz, mx, my, mz)
        mx = mx * c + kx * s
        my = my * c + ky * s
        mz = mz * c + kz * s
    return fx, fy, fz, mx, my, mz


@njit(cache=True)
def bond_forces(
    x,
    v,
    w,
    r,
    mass,
    inertia,
    fixed,
    b_i,
    b_j,
    b_intact,
    b_len0,
    b_lmax,
    b_fn,
    b_ft,
    b_mn,
    b_mt,
    b_break_t,
    b_break_x,
    b_out,
    kn,
    ks,
    kt,
    kb,
    area,
    jpol,
    rb,
    sigma_c,
    tau_c,
    zeta,
    time,
    dt,
):
    """EDEM bonds: incremental forces and moments, breakage, per-bond output.

    Normal force F_n = −S_n A (L − L0) (the sum of the increments −S_n A v_n δt, taken with the
    exact change of length each step), δF_t = −S_t A v_t δt, δM_n = −S_t J ω_n δt,
    δM_t = −S_n (J/2) ω_t δt, with v the velocity of j relative to i at the contact point and ω
    the relative angular velocity; F_t and M_t are turned with the bond every step. Breaks when
    σ_c < −F_n/A + 2|M_t| R_B/J or τ_c < |F_t|/A + |M_n| R_B/J (tension has F_n < 0).
    ``b_out[b]`` = (force on j, torque on i, torque on j).
    """
    _bonds_blocked(
        0,
        b_i.shape[0],
        x,
        v,
        w,
        r,
        mass,
        inertia,
        fixed,
        b_i,
        b_j,
        b_intact,
        b_len0,
        b_lmax,
        b_fn,
        b_ft,
        b_mn,
        b_mt,
        b_break_t,
        b_break_x,
        b_out,
        kn,
        ks,
        kt,
        kb,
        area,
        jpol,
        rb,
        sigma_c,
        tau_c,
        zeta,
        time,
        dt,
    )


@njit(cache=True)
def wall_forces(
    x,
    v,
    w,
    r,
    mass,
    inertia,
    mat,
    w_rows,
    w_ptr,
    w_tri,
    w_hist,
    w_act,
    w_fp,
    w_tp,
    w_fm,
    w_tm,
    tri_v,
    tri_mesh,
    tri_nbr,
    tri_eid,
    tri_vid,
    vt_ptr,
    vt_tri,
    mesh_disp,
    mesh_pose,
    mesh_omega,
    mesh_vel,
    mesh_ref,
    mesh_mat,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    dt,
):
    """Sphere–triangle-mesh contacts (Hertz–Mindlin with R* = R, m* = m, rolling friction).

    One contact per local minimum of the sphere-centre-to-mesh distance (see
    ``_feature_kept``); the tangential history of a contact that moves from one triangle to a
    neighbour of the same mesh is handed over. Writes the force and torque on the sphere per
    row, and the force on each mesh and its torque about the mesh's reference point.
    """
    _walls_range(
        0,
        w_rows.shape[0],
        x,
        v,
        w,
        r,
        mass,
        inertia,
        mat,
        w_rows,
        w_ptr,
        w_tri,
        w_hist,
        w_act,
        w_fp,
        w_tp,
        w_fm,
        w_tm,
        tri_v,
        tri_mesh,
        tri_nbr,
        tri_eid,
        tri_vid,
        vt_ptr,
        vt_tri,
        mesh_disp,
        mesh_pose,
        mesh_omega,
        mesh_vel,
        mesh_ref,
        mesh_mat,
        p_estar,
        p_gstar,
        p_beta,
        p_mus,
        p_mur,
        roll_model,
        dt,
    )


@njit(cache=True, parallel=True)
def gather(
    f,
    tq,
    mass,
    fext,
    text,
    gravity,
    c_ptr,
    c_act,
    c_out,
    ct_ptr,
    ct_k,
    pb_ptr,
    pb_ent,
    b_intact,
    b_out,
    w_rowof,
    w_fp,
    w_tp,
):
    """Total force and torque on each particle: gravity + external + contacts + bonds + walls,
    summed in a fixed order (deterministic for any thread count)."""
    n_p = f.shape[0]
    for p in prange(n_p):
        fx = mass[p] * gravity[0] + fext[p, 0]
        fy = mass[p] * gravity[1] + fext[p, 1]
        fz = mass[p] * gravity[2] + fext[p, 2]
        tx = text[p, 0]
        ty = text[p, 1]
        tz = text[p, 2]
        for k in range(c_ptr[p], c_ptr[p + 1]):  # p is i: force -F
            if c_act[k]:
                fx -= c_out[k, 0]
                fy -= c_out[k, 1]
                fz -= c_out[k, 2]
                tx += c_out[k, 3]
                ty += c_out[k, 4]
                tz += c_out[k, 5]
        for q in range(ct_ptr[p], ct_ptr[p + 1]):  # p is j: force +F
            k = ct_k[q]
            if c_act[k]:
                fx += c_out[k, 0]
                fy += c_out[k, 1]
                fz += c_out[k, 2]
                tx += c_out[k, 6]
                ty += c_out[k, 7]
                tz += c_out[k, 8]
        for q in range(pb_ptr[p], pb_ptr[p + 1]):
            e = pb_ent[q]
            b = e >> 1
            if b_intact[b]:
                if e & 1:  # p is j of bond b
                    fx += b_out[b, 0]
                    fy += b_out[b, 1]
                    fz += b_out[b, 2]
                    tx += b_out[b, 6]
                    ty += b_out[b, 7]
                    tz += b_out[b, 8]
                else:
                    fx -= b_out[b, 0]
                    fy -= b_out[b, 1]
                    fz -= b_out[b, 2]
                    tx += b_out[b, 3]
                    ty += b_out[b, 4]
                    tz += b_out[b, 5]
        row = w_rowof[p]
        if row >= 0:
            fx += w_fp[row, 0]
            fy += w_fp[row, 1]
            fz += w_fp[row, 2]
            tx += w_tp[row, 0]
            ty += w_tp[row, 1]
            tz += w_tp[row, 2]
        f[p, 0] = fx
        f[p, 1] = fy
        f[p, 2] = fz
        tq[p, 0] = tx
        tq[p, 1] = ty
        tq[p, 2] = tz


@njit(cache=True)
def _local_damp(fc, vc, alpha):
    """PFC local damping: F − α |F| sign(v) (per component)."""
    if vc > 0.0:
        return fc - alpha * abs(fc)
    if vc < 0.0:
        return fc + alpha * abs(fc)
    return fc


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def kick_drift(x, v, w, f, tq, mass, inertia, fixed, local_damping, dt):
    """First half of velocity Verlet: v += F/m dt/2, ω += T/I dt/2, x += v dt (fixed particles
    keep their prescribed velocity)."""
    h = 0.5 * dt
    for p in prange(x.shape[0]):
        if not fixed[p]:
            im = h / mass[p]
            ii = h / inertia[p]
            for c in range(3):
                fc = f[p, c]
                tc = tq[p, c]
                if local_damping > 0.0:
                    fc = _local_damp(fc, v[p, c], local_damping)
                    tc = _local_damp(tc, w[p, c], local_damping)
                v[p, c] += fc * im
                w[p, c] += tc * ii
        x[p, 0] += v[p, 0] * dt
        x[p, 1] += v[p, 1] * dt
        x[p, 2] += v[p, 2] * dt


@njit(cache=True, parallel=True)
def kick_check(
    x,
    v,
    w,
    f,
    tq,
    mass,
    inertia,
    fixed,
    local_damping,
    dt,
    x_build,
    half_skin2,
    vmax2,
    dom_lo,
    dom_hi,
    flags,
):
    """Second half kick, then per-particle checks: flags[p] = 0 ok, 1 the next drift leaves the
    Verlet skin (rebuild), 2 non-finite, 3 faster than the speed limit, 4 outside the domain.
    Returns (number of particles needing a rebuild, number of bad particles)."""
    h = 0.5 * dt
    n_rebuild = 0
    n_bad = 0
    for p in prange(x.shape[0]):
        if not fixed[p]:
            im = h / mass[p]
            ii = h / inertia[p]
            for c in range(3):
                fc = f[p, c]
                tc = tq[p, c]
                if local_damping > 0.0:
                    fc = _local_damp(fc, v[p, c], local_damping)
                    tc = _local_damp(tc, w[p, c], local_damping)
                v[p, c] += fc * im
                w[p, c] += tc * ii
        fl = 0
        s2 = v[p, 0] * v[p, 0] + v[p, 1] * v[p, 1] + v[p, 2] * v[p, 2]
        ok = math.isfinite(s2) and math.isfinite(x[p, 0] + x[p, 1] + x[p, 2])
        if not ok:
            fl = 2
        elif s2 > vmax2:
            fl = 3
        elif (
            x[p, 0] < dom_lo[0]
            or x[p, 1] < dom_lo[1]
            or x[p, 2] < dom_lo[2]
            or x[p, 0] > dom_hi[0]
            or x[p, 1] > dom_hi[1]
            or x[p, 2] > dom_hi[2]
        ):
            fl = 4
        else:
            # predicted position after the next drift (exact: F is known)
            d2 = 0.0
            for c in range(3):
                vn = v[p, c]
                if not fixed[p]:
                    vn += f[p, c] * h / mass[p]
                dc = x[p, c] + vn * dt - x_build[p, c]
                d2 += dc * dc
            if d2 > half_skin2:
                fl = 1
        flags[p] = fl
        if fl == 1:
            n_rebuild += 1
        elif fl > 1:
            n_bad += 1
    return n_rebuild, n_bad


@njit(cache=True, fastmath=FASTMATH)
def _pairs_range(
    lo,
    hi,
    x,
    v,
    w,
    r,
    inertia,
    fixed,
    mat,
    c_ptr,
    c_j,
    c_hist,
    c_act,
    c_out,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    mass,
    dt,
):
    """Items lo..hi-1 of ``pair_forces`` (serial; called per chunk by forces_fused)."""
    for i in range(lo, hi):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = r[i]
        for k in range(c_ptr[i], c_ptr[i + 1]):
            j = c_j[k]
            dx = x[j, 0] - xi0
            dy = x[j, 1] - xi1
            dz = x[j, 2] - xi2
            rs = ri + r[j]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= rs * rs:
                c_act[k] = 0
                for c in range(c_hist.shape[1]):
                    c_hist[k, c] = 0.0
                continue
            c_act[k] = 1
            dist = math.sqrt(d2)
            nx = dx / dist
            ny = dy / dist
            nz = dz / dist
            delta = rs - dist
            rj = r[j]
            ai = ri - 0.5 * delta  # centre of i to contact point
            aj = rj - 0.5 * delta
            # velocity at the contact point: v + w x (c - x)
            cix, ciy, ciz = _cross(w[i, 0], w[i, 1], w[i, 2], ai * nx, ai * ny, ai * nz)
            cjx, cjy, cjz = _cross(w[j, 0], w[j, 1], w[j, 2], -aj * nx, -aj * ny, -aj * nz)
            vx = v[j, 0] + cjx - v[i, 0] - cix
            vy = v[j, 1] + cjy - v[i, 1] - ciy
            vz = v[j, 2] + cjz - v[i, 2] - ciz
            mi = mat[i]
            mj = mat[j]
            rstar = ri * rj / (ri + rj)
            if fixed[i] and fixed[j]:
                mstar = 0.5 * (mass[i] + mass[j])
            elif fixed[i]:
                mstar = mass[j]
            elif fixed[j]:
                mstar = mass[i]
            else:
                mstar = mass[i] * mass[j] / (mass[i] + mass[j])
            fx, fy, fz, fn = hertz_mindlin(
                nx,
                ny,
                nz,
                delta,
                vx,
                vy,
                vz,
                c_hist,
                k,
                p_estar[mi, mj],
                p_gstar[mi, mj],
                rstar,
                mstar,
                p_beta[mi, mj],
                p_mus[mi, mj],
                dt,
            )
            # torques of the contact force about each centre
            tix, tiy, tiz = _cross(ai * nx, ai * ny, ai * nz, -fx, -fy, -fz)
            tjx, tjy, tjz = _cross(-aj * nx, -aj * ny, -aj * nz, fx, fy, fz)
            mur = p_mur[mi, mj]
            if mur > 0.0 and fn > 0.0 and roll_model == ROLL_EPSD:
                # elastic-plastic rolling spring on the rolling part of w_i - w_j
                rr = 0.5 * (ri + rj)
                kr = 2.25 * (2.0 * p_estar[mi, mj] * math.sqrt(rstar * delta)) * (mur * rr) ** 2
                mx, my, mz = _rolling_spring(
                    c_hist,
                    k,
                    w[i, 0] - w[j, 0],
                    w[i, 1] - w[j, 1],
                    w[i, 2] - w[j, 2],
                    nx,
                    ny,
                    nz,
                    kr,
                    mur * fn * rr,
                    dt,
                )
                tix += mx
                tiy += my
                tiz += mz
                tjx -= mx
                tjy -= my
                tjz -= mz
            elif mur > 0.0 and fn > 0.0:
                # rolling friction: constant directional torque -mu_r F_n R w_rel_hat
                wx = w[i, 0] - w[j, 0]
                wy = w[i, 1] - w[j, 1]
                wz = w[i, 2] - w[j, 2]
                wm = math.sqrt(wx * wx + wy * wy + wz * wz)
                if wm > 0.0:
                    mi_r = mur * fn * ri
                    mj_r = mur * fn * rj
                    rate = 0.0
                    if not fixed[i]:
                        rate += mi_r / inertia[i]
                    if not fixed[j]:
                        rate += mj_r / inertia[j]
                    s = 1.0
                    if dt > 0.0 and rate * dt > wm:
                        s = wm / (rate * dt)  # never reverse the relative spin in a step
                    s /= wm
                    tix -= s * mi_r * wx
                    tiy -= s * mi_r * wy
                    tiz -= s * mi_r * wz
                    tjx += s * mj_r * wx
                    tjy += s * mj_r * wy
                    tjz += s * mj_r * wz
            c_out[k, 0] = fx
            c_out[k, 1] = fy
            c_out[k, 2] = fz
            c_out[k, 3] = tix
            c_out[k, 4] = tiy
            c_out[k, 5] = tiz
            c_out[k, 6] = tjx
            c_out[k, 7] = tjy
            c_out[k, 8] = tjz


@njit(cache=True, fastmath=FASTMATH)
def _bonds_range(
    lo,
    hi,
    x,
    v,
    w,
    r,
    mass,
    inertia,
    fixed,
    b_i,
    b_j,
    b_intact,
    b_len0,
    b_lmax,
    b_fn,
    b_ft,
    b_mn,
    b_mt,
    b_break_t,
    b_break_x,
    b_out,
    kn,
    ks,
    kt,
    kb,
    area,
    jpol,
    rb,
    sigma_c,
    tau_c,
    zeta,
    time,
    dt,
):
    """Items lo..hi-1 of ``bond_forces`` (serial; called per chunk by forces_fused)."""
    inv_a = 1.0 / area
    c_bend = rb / (0.5 * jpol)  # R_B / I = 2 R_B / J
    c_twist = rb / jpol
    ksdt = ks * dt
    ktdt = kt * dt
    kbdt = kb * dt
    hdt = 0.5 * dt
    for b in range(lo, hi):
        if not b_intact[b]:
            continue
        i = b_i[b]
        j = b_j[b]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dz = x[j, 2] - x[i, 2]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        il = 1.0 / ln
        nx = dx * il
        ny = dy * il
        nz = dz * il
        ai = 0.5 * (ln + r[i] - r[j])  # centre of i to contact point
        aj = ln - ai
        wix = w[i, 0]
        wiy = w[i, 1]
        wiz = w[i, 2]
        wjx = w[j, 0]
        wjy = w[j, 1]
        wjz = w[j, 2]
        # v_j + w_j x (-aj n) - v_i - w_i x (ai n)
        cx, cy, cz = _cross(
            ai * wix + aj * wjx, ai * wiy + aj * wjy, ai * wiz + aj * wjz, nx, ny, nz
        )
        vx = v[j, 0] - v[i, 0] - cx
        vy = v[j, 1] - v[i, 1] - cy
        vz = v[j, 2] - v[i, 2] - cz
        vn = vx * nx + vy * ny + vz * nz
        vtx = vx - vn * nx
        vty = vy - vn * ny
        vtz = vz - vn * nz
        wx = wjx - wix
        wy = wjy - wiy
        wz = wjz - wiz
        wn = wx * nx + wy * ny + wz * nz
        wtx = wx - wn * nx
        wty = wy - wn * ny
        wtz = wz - wn * nz
        theta = ((wix + wjx) * nx + (wiy + wjy) * ny + (wiz + wjz) * nz) * hdt
        if abs(theta) < 1e-2:  # Taylor series, exact to round-off here, no libm call
            t2 = theta * theta
            cth = 1.0 - 0.5 * t2 * (1.0 - t2 / 12.0)
            sth = theta * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0))
        else:
            cth = math.cos(theta)
            sth = math.sin(theta)
        ftx, fty, ftz, mtx, mty, mtz = _rotate_pair_into_plane(
            b_ft[b, 0],
            b_ft[b, 1],
            b_ft[b, 2],
            b_mt[b, 0],
            b_mt[b, 1],
            b_mt[b, 2],
            nx,
            ny,
            nz,
            cth,
            sth,
        )
        fn = -kn * (ln - b_len0[b])
        ftx -= ksdt * vtx
        fty -= ksdt * vty
        ftz -= ksdt * vtz
        mn = b_mn[b] - ktdt * wn
        mtx -= kbdt * wtx
        mty -= kbdt * wty
        mtz -= kbdt * wtz
        b_fn[b] = fn
        b_ft[b, 0] = ftx
        b_ft[b, 1] = fty
        b_ft[b, 2] = ftz
        b_mn[b] = mn
        b_mt[b, 0] = mtx
        b_mt[b, 1] = mty
        b_mt[b, 2] = mtz
        # breakage, written without square roots:  c_bend |M_t| > sigma_c + F_n/A, and
        # |F_t|/A > tau_c - c_twist |M_n|
        rs = sigma_c + fn * inv_a
        rt = tau_c - abs(mn) * c_twist
        broken = rs < 0.0 or rt < 0.0 or ln > b_lmax[b]
        if not broken:
            mt2 = (mtx * mtx + mty * mty + mtz * mtz) * (c_bend * c_bend)
            ft2 = (ftx * ftx + fty * fty + ftz * ftz) * (inv_a * inv_a)
            broken = mt2 > rs * rs or ft2 > rt * rt
        if broken:
            b_intact[b] = False
            b_break_t[b] = time
            b_break_x[b, 0] = x[i, 0] + ai * nx
            b_break_x[b, 1] = x[i, 1] + ai * ny
            b_break_x[b, 2] = x[i, 2] + ai * nz
            continue
        if zeta > 0.0:
            if fixed[i]:
                ms = mass[j]
                js = inertia[j]
            elif fixed[j]:
                ms = mass[i]
                js = inertia[i]
            else:
                ms = mass[i] * mass[j] / (mass[i] + mass[j])
                js = inertia[i] * inertia[j] / (inertia[i] + inertia[j])
            cn = 2.0 * zeta * math.sqrt(kn * ms)
            cs = 2.0 * zeta * math.sqrt(ks * ms)
            ct = 2.0 * zeta * math.sqrt(kt * js)
            cb = 2.0 * zeta * math.sqrt(kb * js)
            fn -= cn * vn
            ftx -= cs * vtx
            fty -= cs * vty
            ftz -= cs * vtz
            mn -= ct * wn
            mtx -= cb * wtx
            mty -= cb * wty
            mtz -= cb * wtz
        fx = fn * nx + ftx
        fy = fn * ny + fty
        fz = fn * nz + ftz
        # torque of F (at the contact point) about each centre: on j (-aj n) x F,
        # on i (ai n) x (-F) = -ai (n x F)
        qx, qy, qz = _cross(nx, ny, nz, fx, fy, fz)
        b_out[b, 0] = fx
        b_out[b, 1] = fy
        b_out[b, 2] = fz
        b_out[b, 3] = -ai * qx - mn * nx - mtx
        b_out[b, 4] = -ai * qy - mn * ny - mty
        b_out[b, 5] = -ai * qz - mn * nz - mtz
        b_out[b, 6] = -aj * qx + mn * nx + mtx
        b_out[b, 7] = -aj * qy + mn * ny + mty
        b_out[b, 8] = -aj * qz + mn * nz + mtz


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _bond_block_math(n, G, O, kn, ksdt, ktdt, kbdt, inv_a, c_bend, c_twist, sigma_c, tau_c, hdt):
    """The arithmetic of ``_bonds_range`` for ``n`` bonds gathered into the block ``G`` (row k
    of bond t at ``G[k * BLOCK_STRIDE + t]``, rows as written by ``_bonds_blocked``); results into
    ``O`` (rows 0-7: F_n, F_t, M_n, M_t before damping; 8-16: the ``b_out`` record; 17: 1.0 where
    the fast path holds). Branch-free, two arrays only, so LLVM vectorises it (SIMD over bonds).

    Fast path: spin angle |θ| < 1e-2 (cos/sin by their Taylor series), tilt ratios p²/|v|² <
    1e-4 (length factor by its Taylor series) and no breakage; the same series and thresholds
    as the scalar code. Any other bond gets 0.0 in row 17 and is redone by ``_bonds_range``.
    """
    for t in range(n):
        dx = G[0 * BLOCK_STRIDE + t]
        dy = G[1 * BLOCK_STRIDE + t]
        dz = G[2 * BLOCK_STRIDE + t]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        il = 1.0 / ln
        nx = dx * il
        ny = dy * il
        nz = dz * il
        ai = 0.5 * (ln + G[3 * BLOCK_STRIDE + t])
        aj = ln - ai
        wix = G[4 * BLOCK_STRIDE + t]
        wiy = G[5 * BLOCK_STRIDE + t]
        wiz = G[6 * BLOCK_STRIDE + t]
        wjx = G[7 * BLOCK_STRIDE + t]
        wjy = G[8 * BLOCK_STRIDE + t]
        wjz = G[9 * BLOCK_STRIDE + t]
        sx = ai * wix + aj * wjx
        sy = ai * wiy + aj * wjy
        sz = ai * wiz + aj * wjz
        vx = G[10 * BLOCK_STRIDE + t] - (sy * nz - sz * ny)
        vy = G[11 * BLOCK_STRIDE + t] - (sz * nx - sx * nz)
        vz = G[12 * BLOCK_STRIDE + t] - (sx * ny - sy * nx)
        vn = vx * nx + vy * ny + vz * nz
        vtx = vx - vn * nx
        vty = vy - vn * ny
        vtz = vz - vn * nz
        wx = wjx - wix
        wy = wjy - wiy
        wz = wjz - wiz
        wn = wx * nx + wy * ny + wz * nz
        wtx = wx - wn * nx
        wty = wy - wn * ny
        wtz = wz - wn * nz
        theta = ((wix + wjx) * nx + (wiy + wjy) * ny + (wiz + wjz) * nz) * hdt
        t2 = theta * theta
        cth = 1.0 - 0.5 * t2 * (1.0 - t2 / 12.0)
        sth = theta * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0))
        fx0 = G[15 * BLOCK_STRIDE + t]
        fy0 = G[16 * BLOCK_STRIDE + t]
        fz0 = G[17 * BLOCK_STRIDE + t]
        mx0 = G[18 * BLOCK_STRIDE + t]
        my0 = G[19 * BLOCK_STRIDE + t]
        mz0 = G[20 * BLOCK_STRIDE + t]
        mf = fx0 * fx0 + fy0 * fy0 + fz0 * fz0
        mm = mx0 * mx0 + my0 * my0 + mz0 * mz0
        pf = fx0 * nx + fy0 * ny + fz0 * nz
        pm = mx0 * nx + my0 * ny + mz0 * nz
        rf = pf * pf / (mf if mf > 0.0 else 1.0)
        rm = pm * pm / (mm if mm > 0.0 else 1.0)
        gf = 1.0 + rf * (0.5 + rf * (0.375 + rf * 0.3125))
        gm = 1.0 + rm * (0.5 + rm * (0.375 + rm * 0.3125))
        fx = (fx0 - pf * nx) * gf
        fy = (fy0 - pf * ny) * gf
        fz = (fz0 - pf * nz) * gf
        mx = (mx0 - pm * nx) * gm
        my = (my0 - pm * ny) * gm
        mz = (mz0 - pm * nz) * gm
        ftx = fx * cth + (ny * fz - nz * fy) * sth - ksdt * vtx
        fty = fy * cth + (nz * fx - nx * fz) * sth - ksdt * vty
        ftz = fz * cth + (nx * fy - ny * fx) * sth - ksdt * vtz
        mtx = mx * cth + (ny * mz - nz * my) * sth - kbdt * wtx
        mty = my * cth + (nz * mx - nx * mz) * sth - kbdt * wty
        mtz = mz * cth + (nx * my - ny * mx) * sth - kbdt * wtz
        fn = -kn * (ln - G[13 * BLOCK_STRIDE + t])
        mn = G[14 * BLOCK_STRIDE + t] - ktdt * wn
        rs = sigma_c + fn * inv_a
        rt = tau_c - abs(mn) * c_twist
        mt2 = (mtx * mtx + mty * mty + mtz * mtz) * (c_bend * c_bend)
        ft2 = (ftx * ftx + fty * fty + ftz * ftz) * (inv_a * inv_a)
        ok = (
            (ln <= G[25 * BLOCK_STRIDE + t])
            & (abs(theta) < 1e-2)
            & (rf < 1e-4)
            & (rm < 1e-4)
            & (rs >= 0.0)
            & (rt >= 0.0)
            & (mt2 <= rs * rs)
            & (ft2 <= rt * rt)
        )
        O[0 * BLOCK_STRIDE + t] = fn
        O[1 * BLOCK_STRIDE + t] = ftx
        O[2 * BLOCK_STRIDE + t] = fty
        O[3 * BLOCK_STRIDE + t] = ftz
        O[4 * BLOCK_STRIDE + t] = mn
        O[5 * BLOCK_STRIDE + t] = mtx
        O[6 * BLOCK_STRIDE + t] = mty
        O[7 * BLOCK_STRIDE + t] = mtz
        O[17 * BLOCK_STRIDE + t] = 1.0 if ok else 0.0
        cn = G[21 * BLOCK_STRIDE + t]
        cs = G[22 * BLOCK_STRIDE + t]
        ct = G[23 * BLOCK_STRIDE + t]
        cb = G[24 * BLOCK_STRIDE + t]
        fn -= cn * vn
        ftx -= cs * vtx
        fty -= cs * vty
        ftz -= cs * vtz
        mn -= ct * wn
        mtx -= cb * wtx
        mty -= cb * wty
        mtz -= cb * wtz
        fx = fn * nx + ftx
        fy = fn * ny + fty
        fz = fn * nz + ftz
        qx = ny * fz - nz * fy
        qy = nz * fx - nx * fz
        qz = nx * fy - ny * fx
        O[8 * BLOCK_STRIDE + t] = fx
        O[9 * BLOCK_STRIDE + t] = fy
        O[10 * BLOCK_STRIDE + t] = fz
        O[11 * BLOCK_STRIDE + t] = -ai * qx - mn * nx - mtx
        O[12 * BLOCK_STRIDE + t] = -ai * qy - mn * ny - mty
        O[13 * BLOCK_STRIDE + t] = -ai * qz - mn * nz - mtz
        O[14 * BLOCK_STRIDE + t] = -aj * qx + mn * nx + mtx
        O[15 * BLOCK_STRIDE + t] = -aj * qy + mn * ny + mty
        O[16 * BLOCK_STRIDE + t] = -aj * qz + mn * nz + mtz


@njit(cache=True, fastmath=FASTMATH)
def _bonds_blocked(
    lo,
    hi,
    x,
    v,
    w,
    r,
    mass,
    inertia,
    fixed,
    b_i,
    b_j,
    b_intact,
    b_len0,
    b_lmax,
    b_fn,
    b_ft,
    b_mn,
    b_mt,
    b_break_t,
    b_break_x,
    b_out,
    kn,
    ks,
    kt,
    kb,
    area,
    jpol,
    rb,
    sigma_c,
    tau_c,
    zeta,
    time,
    dt,
):
    """Bonds lo..hi-1, same equations and results (to round-off) as ``_bonds_range``, in blocks
    of ``BOND_BLOCK``: gather the intact bonds' inputs into a contiguous block, run the
    vectorised ``_bond_block_math``, scatter the new state and ``b_out`` records back; bonds
    that break or leave the fast path are redone exactly by ``_bonds_range``.

    The block rows are ``BLOCK_STRIDE`` = BOND_BLOCK + 4 doubles apart: with a power-of-two
    stride the 26 + 18 row streams fall into the same L1 sets (measured 98 ns/bond instead of
    26). A bond's result depends only on the block it is in; callers start blocks at multiples
    of BOND_BLOCK so that it does not depend on the thread count.
    """
    G = np.empty(26 * BLOCK_STRIDE)
    if zeta <= 0.0:  # no bond damping: rows 21-24 (damping coefficients) stay zero
        G[21 * BLOCK_STRIDE : 25 * BLOCK_STRIDE] = 0.0
    O = np.empty(18 * BLOCK_STRIDE)
    idx = np.empty(BOND_BLOCK, dtype=np.int64)
    inv_a = 1.0 / area
    c_bend = rb / (0.5 * jpol)
    c_twist = rb / jpol
    b = lo
    while b < hi:
        n = 0
        while b < hi and n < BOND_BLOCK:
            if b_intact[b]:
                i = b_i[b]
                j = b_j[b]
                idx[n] = b
                G[0 * BLOCK_STRIDE + n] = x[j, 0] - x[i, 0]
                G[1 * BLOCK_STRIDE + n] = x[j, 1] - x[i, 1]
                G[2 * BLOCK_STRIDE + n] = x[j, 2] - x[i, 2]
                G[3 * BLOCK_STRIDE + n] = r[i] - r[j]
                G[4 * BLOCK_STRIDE + n] = w[i, 0]
                G[5 * BLOCK_STRIDE + n] = w[i, 1]
                G[6 * BLOCK_STRIDE + n] = w[i, 2]
                G[7 * BLOCK_STRIDE + n] = w[j, 0]
                G[8 * BLOCK_STRIDE + n] = w[j, 1]
                G[9 * BLOCK_STRIDE + n] = w[j, 2]
                G[10 * BLOCK_STRIDE + n] = v[j, 0] - v[i, 0]
                G[11 * BLOCK_STRIDE + n] = v[j, 1] - v[i, 1]
                G[12 * BLOCK_STRIDE + n] = v[j, 2] - v[i, 2]
                G[13 * BLOCK_STRIDE + n] = b_len0[b]
                G[14 * BLOCK_STRIDE + n] = b_mn[b]
                G[15 * BLOCK_STRIDE + n] = b_ft[b, 0]
                G[16 * BLOCK_STRIDE + n] = b_ft[b, 1]
                G[17 * BLOCK_STRIDE + n] = b_ft[b, 2]
                G[18 * BLOCK_STRIDE + n] = b_mt[b, 0]
                G[19 * BLOCK_STRIDE + n] = b_mt[b, 1]
                G[20 * BLOCK_STRIDE + n] = b_mt[b, 2]
                G[25 * BLOCK_STRIDE + n] = b_lmax[b]
                if zeta > 0.0:
                    if fixed[i]:
                        ms = mass[j]
                        js = inertia[j]
                    elif fixed[j]:
                        ms = mass[i]
                        js = inertia[i]
                    else:
                        ms = mass[i] * mass[j] / (mass[i] + mass[j])
                        js = inertia[i] * inertia[j] / (inertia[i] + inertia[j])
                    G[21 * BLOCK_STRIDE + n] = 2.0 * zeta * math.sqrt(kn * ms)
                    G[22 * BLOCK_STRIDE + n] = 2.0 * zeta * math.sqrt(ks * ms)
                    G[23 * BLOCK_STRIDE + n] = 2.0 * zeta * math.sqrt(kt * js)
                    G[24 * BLOCK_STRIDE + n] = 2.0 * zeta * math.sqrt(kb * js)
                n += 1
            b += 1
        _bond_block_math(
            n, G, O, kn, ks * dt, kt * dt, kb * dt, inv_a, c_bend, c_twist, sigma_c, tau_c, 0.5 * dt
        )
        for t in range(n):
            e = idx[t]
            if O[17 * BLOCK_STRIDE + t] != 0.0:
                b_fn[e] = O[0 * BLOCK_STRIDE + t]
                b_ft[e, 0] = O[1 * BLOCK_STRIDE + t]
                b_ft[e, 1] = O[2 * BLOCK_STRIDE + t]
                b_ft[e, 2] = O[3 * BLOCK_STRIDE + t]
                b_mn[e] = O[4 * BLOCK_STRIDE + t]
                b_mt[e, 0] = O[5 * BLOCK_STRIDE + t]
                b_mt[e, 1] = O[6 * BLOCK_STRIDE + t]
                b_mt[e, 2] = O[7 * BLOCK_STRIDE + t]
                for k in range(9):
                    b_out[e, k] = O[(8 + k) * BLOCK_STRIDE + t]
            else:
                _bonds_range(
                    e,
                    e + 1,
                    x,
                    v,
                    w,
                    r,
                    mass,
                    inertia,
                    fixed,
                    b_i,
                    b_j,
                    b_intact,
                    b_len0,
                    b_lmax,
                    b_fn,
                    b_ft,
                    b_mn,
                    b_mt,
                    b_break_t,
                    b_break_x,
                    b_out,
                    kn,
                    ks,
                    kt,
                    kb,
                    area,
                    jpol,
                    rb,
                    sigma_c,
                    tau_c,
                    zeta,
                    time,
                    dt,
                )


@njit(cache=True, fastmath=FASTMATH)
def _walls_range(
    lo,
    hi,
    x,
    v,
    w,
    r,
    mass,
    inertia,
    mat,
    w_rows,
    w_ptr,
    w_tri,
    w_hist,
    w_act,
    w_fp,
    w_tp,
    w_fm,
    w_tm,
    tri_v,
    tri_mesh,
    tri_nbr,
    tri_eid,
    tri_vid,
    vt_ptr,
    vt_tri,
    mesh_disp,
    mesh_pose,
    mesh_omega,
    mesh_vel,
    mesh_ref,
    mesh_mat,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    dt,
):
    """Items lo..hi-1 of ``wall_forces`` (serial; called per chunk by forces_fused)."""
    n_mesh = mesh_disp.shape[0]
    for row in range(lo, hi):
        p = w_rows[row]
        px = x[p, 0]
        py = x[p, 1]
        pz = x[p, 2]
        rp = r[p]
        fpx = 0.0
        fpy = 0.0
        fpz = 0.0
        tpx = 0.0
        tpy = 0.0
        tpz = 0.0
        for m in range(n_mesh):
            for c in range(3):
                w_fm[row, m, c] = 0.0
                w_tm[row, m, c] = 0.0
        k0 = w_ptr[row]
        k1 = w_ptr[row + 1]
        # pass 1: which candidates touch, which are kept; free the history of the others
        n_kept = 0
        for k in range(k0, k1):
            t = w_tri[k]
            qx, qy, qz, feat = _tri_closest(t, px, py, pz, tri_v, tri_mesh, mesh_pose)
            ex = qx - px
            ey = qy - py
            ez = qz - pz
            d2 = ex * ex + ey * ey + ez * ez
            keep = False
            if d2 < rp * rp and d2 > 0.0:
                keep = _feature_kept(
                    t,
                    feat,
                    px,
                    py,
                    pz,
                    tri_v,
                    tri_mesh,
                    mesh_pose,
                    tri_nbr,
                    tri_eid,
                    tri_vid,
                    vt_ptr,
                    vt_tri,
                )
                if keep:
                    # the same point found twice (degenerate, e.g. exactly on an edge): once
                    for k2 in range(k0, k):
                        if w_act[k2] == 1 and tri_mesh[w_tri[k2]] == tri_mesh[t]:
                            q2x, q2y, q2z, f2 = _tri_closest(
                                w_tri[k2], px, py, pz, tri_v, tri_mesh, mesh_pose
                            )
                            dd = (q2x - qx) ** 2 + (q2y - qy) ** 2 + (q2z - qz) ** 2
                            if dd < (1e-9 * rp) ** 2:
                                keep = False
                                break
            if keep:
                w_act[k] = 1
                n_kept += 1
            else:
                # 2 marks "had history last step, no longer in contact" (may hand it over)
                if _has_history(w_hist, k):
                    w_act[k] = 2
                else:
                    w_act[k] = 0
        if n_kept == 0:
            for k in range(k0, k1):
                w_act[k] = 0
                for c in range(w_hist.shape[1]):
                    w_hist[k, c] = 0.0
        # pass 2: forces
        for k in range(k0, k1):
            if w_act[k] != 1:
                continue
            t = w_tri[k]
            m = tri_mesh[t]
            if not _has_history(w_hist, k):
                # a new contact: take over the history of a released neighbour on this mesh
                for k2 in range(k0, k1):
                    if w_act[k2] == 2 and tri_mesh[w_tri[k2]] == m:
                        for c in range(w_hist.shape[1]):
                            w_hist[k, c] = w_hist[k2, c]
                            w_hist[k2, c] = 0.0
                        w_act[k2] = 0
                        break
            qx, qy, qz, feat = _tri_closest(t, px, py, pz, tri_v, tri_mesh, mesh_pose)
            ex = qx - px
            ey = qy - py
            ez = qz - pz
            dist = math.sqrt(ex * ex + ey * ey + ez * ez)
            nx = ex / dist
            ny = ey / dist
            nz = ez / dist
            delta = rp - dist
            a = rp - 0.5 * delta
            cix, ciy, ciz = _cross(w[p, 0], w[p, 1], w[p, 2], a * nx, a * ny, a * nz)
            # wall velocity at the contact point: V + Ω × (c − reference point)
            cx = px + a * nx - mesh_ref[m, 0] - mesh_disp[m, 0]
            cy = py + a * ny - mesh_ref[m, 1] - mesh_disp[m, 1]
            cz = pz + a * nz - mesh_ref[m, 2] - mesh_disp[m, 2]
            ox, oy, oz = _cross(mesh_omega[m, 0], mesh_omega[m, 1], mesh_omega[m, 2], cx, cy, cz)
            vx = mesh_vel[m, 0] + ox - v[p, 0] - cix
            vy = mesh_vel[m, 1] + oy - v[p, 1] - ciy
            vz = mesh_vel[m, 2] + oz - v[p, 2] - ciz
            mi = mat[p]
            mw = mesh_mat[m]
            fx, fy, fz, fn = hertz_mindlin(
                nx,
                ny,
                nz,
                delta,
                vx,
                vy,
                vz,
                w_hist,
                k,
                p_estar[mi, mw],
                p_gstar[mi, mw],
                rp,
                mass[p],
                p_beta[mi, mw],
                p_mus[mi, mw],
                dt,
            )
            tix, tiy, tiz = _cross(a * nx, a * ny, a * nz, -fx, -fy, -fz)
            mur = p_mur[mi, mw]
            if mur > 0.0 and fn > 0.0 and roll_model == ROLL_EPSD:
                # rolling spring on the sphere's spin relative to the mesh (R* = R)
                kr = 2.25 * (2.0 * p_estar[mi, mw] * math.sqrt(rp * delta)) * (mur * rp) ** 2
                mx, my, mz = _rolling_spring(
                    w_hist,
                    k,
                    w[p, 0] - mesh_omega[m, 0],
                    w[p, 1] - mesh_omega[m, 1],
                    w[p, 2] - mesh_omega[m, 2],
                    nx,
                    ny,
                    nz,
                    kr,
                    mur * fn * rp,
                    dt,
                )
                tix += mx
                tiy += my
                tiz += mz
            elif mur > 0.0 and fn > 0.0:
                wx = w[p, 0]
                wy = w[p, 1]
                wz = w[p, 2]
                wm = math.sqrt(wx * wx + wy * wy + wz * wz)
                if wm > 0.0:
                    mr = mur * fn * rp
                    s = 1.0
                    if dt > 0.0 and mr * dt / inertia[p] > wm:
                        s = wm * inertia[p] / (mr * dt)
                    s *= mr / wm
                    tix -= s * wx
                    tiy -= s * wy
                    tiz -= s * wz
            fpx -= fx
            fpy -= fy
            fpz -= fz
            tpx += tix
            tpy += tiy
            tpz += tiz
            mx, my, mz = _cross(cx, cy, cz, fx, fy, fz)
            w_fm[row, m, 0] += fx
            w_fm[row, m, 1] += fy
            w_fm[row, m, 2] += fz
            w_tm[row, m, 0] += mx
            w_tm[row, m, 1] += my
            w_tm[row, m, 2] += mz
        for k in range(k0, k1):
            if w_act[k] == 2:
                w_act[k] = 0
                for c in range(w_hist.shape[1]):
                    w_hist[k, c] = 0.0
        w_fp[row, 0] = fpx
        w_fp[row, 1] = fpy
        w_fp[row, 2] = fpz
        w_tp[row, 0] = tpx
        w_tp[row, 1] = tpy
        w_tp[row, 2] = tpz


@njit(cache=True, fastmath=FASTMATH)
def _gather_kick_range(
    lo,
    hi,
    f,
    tq,
    mass,
    fext,
    text,
    gravity,
    c_ptr,
    c_act,
    c_out,
    ct_ptr,
    ct_k,
    pb_ptr,
    pb_ent,
    b_intact,
    b_out,
    w_rowof,
    w_fp,
    w_tp,
    x,
    v,
    w,
    inertia,
    fixed,
    local_damping,
    dt,
    x_build,
    half_skin2,
    vmax2,
    dom_lo,
    dom_hi,
    flags,
):
    """Particles lo..hi-1: gather, second half kick, checks (serial; per chunk)."""
    h = 0.5 * dt
    n_rebuild = 0
    n_bad = 0
    for p in range(lo, hi):
        fx = mass[p] * gravity[0] + fext[p, 0]
        fy = mass[p] * gravity[1] + fext[p, 1]
        fz = mass[p] * gravity[2] + fext[p, 2]
        tx = text[p, 0]
        ty = text[p, 1]
        tz = text[p, 2]
        for k in range(c_ptr[p], c_ptr[p + 1]):  # p is i: force -F
            if c_act[k]:
                fx -= c_out[k, 0]
                fy -= c_out[k, 1]
                fz -= c_out[k, 2]
                tx += c_out[k, 3]
                ty += c_out[k, 4]
                tz += c_out[k, 5]
        for q in range(ct_ptr[p], ct_ptr[p + 1]):  # p is j: force +F
            k = ct_k[q]
            if c_act[k]:
                fx += c_out[k, 0]
                fy += c_out[k, 1]
                fz += c_out[k, 2]
                tx += c_out[k, 6]
                ty += c_out[k, 7]
                tz += c_out[k, 8]
        for q in range(pb_ptr[p], pb_ptr[p + 1]):
            e = pb_ent[q]
            b = e >> 1
            if b_intact[b]:
                if e & 1:  # p is j of bond b
                    fx += b_out[b, 0]
                    fy += b_out[b, 1]
                    fz += b_out[b, 2]
                    tx += b_out[b, 6]
                    ty += b_out[b, 7]
                    tz += b_out[b, 8]
                else:
                    fx -= b_out[b, 0]
                    fy -= b_out[b, 1]
                    fz -= b_out[b, 2]
                    tx += b_out[b, 3]
                    ty += b_out[b, 4]
                    tz += b_out[b, 5]
        row = w_rowof[p]
        if row >= 0:
            fx += w_fp[row, 0]
            fy += w_fp[row, 1]
            fz += w_fp[row, 2]
            tx += w_tp[row, 0]
            ty += w_tp[row, 1]
            tz += w_tp[row, 2]
        f[p, 0] = fx
        f[p, 1] = fy
        f[p, 2] = fz
        tq[p, 0] = tx
        tq[p, 1] = ty
        tq[p, 2] = tz
        if not fixed[p]:
            im = h / mass[p]
            ii = h / inertia[p]
            for c in range(3):
                fc = f[p, c]
                tc = tq[p, c]
                if local_damping > 0.0:
                    fc = _local_damp(fc, v[p, c], local_damping)
                    tc = _local_damp(tc, w[p, c], local_damping)
                v[p, c] += fc * im
                w[p, c] += tc * ii
        fl = 0
        s2 = v[p, 0] * v[p, 0] + v[p, 1] * v[p, 1] + v[p, 2] * v[p, 2]
        ok = math.isfinite(s2) and math.isfinite(x[p, 0] + x[p, 1] + x[p, 2])
        if not ok:
            fl = 2
        elif s2 > vmax2:
            fl = 3
        elif (
            x[p, 0] < dom_lo[0]
            or x[p, 1] < dom_lo[1]
            or x[p, 2] < dom_lo[2]
            or x[p, 0] > dom_hi[0]
            or x[p, 1] > dom_hi[1]
            or x[p, 2] > dom_hi[2]
        ):
            fl = 4
        else:
            # predicted position after the next drift (exact: F is known)
            d2 = 0.0
            for c in range(3):
                vn = v[p, c]
                if not fixed[p]:
                    vn += f[p, c] * h / mass[p]
                dc = x[p, c] + vn * dt - x_build[p, c]
                d2 += dc * dc
            if d2 > half_skin2:
                fl = 1
        flags[p] = fl
        if fl == 1:
            n_rebuild += 1
        elif fl > 1:
            n_bad += 1
    return n_rebuild, n_bad


@njit(cache=True, inline="always")
def _block_start(ch, nch, nb):
    """First bond of chunk ``ch`` of ``nch``: ch·nb/nch rounded down to a multiple of
    BOND_BLOCK (``nb`` for ch = nch), so that bond blocks do not depend on the chunking."""
    if ch >= nch:
        return nb
    return (ch * nb // nch) // BOND_BLOCK * BOND_BLOCK


@njit(cache=True, parallel=True)
def forces_fused(
    nch,
    has_bonds,
    x,
    v,
    w,
    r,
    inertia,
    fixed,
    mat,
    c_ptr,
    c_j,
    c_hist,
    c_act,
    c_out,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    mass,
    dt,
    b_i,
    b_j,
    b_intact,
    b_len0,
    b_lmax,
    b_fn,
    b_ft,
    b_mn,
    b_mt,
    b_break_t,
    b_break_x,
    b_out,
    kn,
    ks,
    kt,
    kb,
    area,
    jpol,
    rb,
    sigma_c,
    tau_c,
    zeta,
    time,
    w_rows,
    w_ptr,
    w_tri,
    w_hist,
    w_act,
    w_fp,
    w_tp,
    w_fm,
    w_tm,
    tri_v,
    tri_mesh,
    tri_nbr,
    tri_eid,
    tri_vid,
    vt_ptr,
    vt_tri,
    mesh_disp,
    mesh_pose,
    mesh_omega,
    mesh_vel,
    mesh_ref,
    mesh_mat,
):
    """Pair contacts, bonds and wall rows of one step in ONE parallel region: chunk c of ``nch``
    handles the c-th slice of each list through the serial range functions (a fixed split, so
    results do not depend on the thread count)."""
    n_p = x.shape[0]
    nb = b_i.shape[0]
    n_rows = w_rows.shape[0]
    for ch in prange(nch):
        _pairs_range(
            ch * n_p // nch,
            (ch + 1) * n_p // nch,
            x,
            v,
            w,
            r,
            inertia,
            fixed,
            mat,
            c_ptr,
            c_j,
            c_hist,
            c_act,
            c_out,
            p_estar,
            p_gstar,
            p_beta,
            p_mus,
            p_mur,
            roll_model,
            mass,
            dt,
        )
        if has_bonds:
            _bonds_blocked(
                _block_start(ch, nch, nb),
                _block_start(ch + 1, nch, nb),
                x,
                v,
                w,
                r,
                mass,
                inertia,
                fixed,
                b_i,
                b_j,
                b_intact,
                b_len0,
                b_lmax,
                b_fn,
                b_ft,
                b_mn,
                b_mt,
                b_break_t,
                b_break_x,
                b_out,
                kn,
                ks,
                kt,
                kb,
                area,
                jpol,
                rb,
                sigma_c,
                tau_c,
                zeta,
                time,
                dt,
            )
        _walls_range(
            ch * n_rows // nch,
            (ch + 1) * n_rows // nch,
            x,
            v,
            w,
            r,
            mass,
            inertia,
            mat,
            w_rows,
            w_ptr,
            w_tri,
            w_hist,
            w_act,
            w_fp,
            w_tp,
            w_fm,
            w_tm,
            tri_v,
            tri_mesh,
            tri_nbr,
            tri_eid,
            tri_vid,
            vt_ptr,
            vt_tri,
            mesh_disp,
            mesh_pose,
            mesh_omega,
            mesh_vel,
            mesh_ref,
            mesh_mat,
            p_estar,
            p_gstar,
            p_beta,
            p_mus,
            p_mur,
            roll_model,
            dt,
        )


@njit(cache=True, parallel=True)
def gather_kick(
    nch,
    f,
    tq,
    mass,
    fext,
    text,
    gravity,
    c_ptr,
    c_act,
    c_out,
    ct_ptr,
    ct_k,
    pb_ptr,
    pb_ent,
    b_intact,
    b_out,
    w_rowof,
    w_fp,
    w_tp,
    x,
    v,
    w,
    inertia,
    fixed,
    local_damping,
    dt,
    x_build,
    half_skin2,
    vmax2,
    dom_lo,
    dom_hi,
    flags,
):
    """Gather, second half kick and checks of every particle in one parallel region.
    Returns (number of particles needing a rebuild, number of bad particles)."""
    n_p = f.shape[0]
    n_rebuild = 0
    n_bad = 0
    for ch in prange(nch):
        nr, nbad = _gather_kick_range(
            ch * n_p // nch,
            (ch + 1) * n_p // nch,
            f,
            tq,
            mass,
            fext,
            text,
            gravity,
            c_ptr,
            c_act,
            c_out,
            ct_ptr,
            ct_k,
            pb_ptr,
            pb_ent,
            b_intact,
            b_out,
            w_rowof,
            w_fp,
            w_tp,
            x,
            v,
            w,
            inertia,
            fixed,
            local_damping,
            dt,
            x_build,
            half_skin2,
            vmax2,
            dom_lo,
            dom_hi,
            flags,
        )
        n_rebuild += nr
        n_bad += nbad
    return n_rebuild, n_bad


@njit(cache=True)
def sum_wall_rows(w_fm, w_tm, mesh_f, mesh_t):
    """Force and torque on each mesh: the sum over wall rows (fixed order)."""
    n_mesh = mesh_f.shape[0]
    for m in range(n_mesh):
        for c in range(3):
            mesh_f[m, c] = 0.0
            mesh_t[m, c] = 0.0
    for row in range(w_fm.shape[0]):
        for m in range(n_mesh):
            for c in range(3):
                mesh_f[m, c] += w_fm[row, m, c]
                mesh_t[m, c] += w_tm[row, m, c]


@njit(cache=True)
def mesh_kinematics(
    time,
    mesh_v0,
    mesh_w0,
    mesh_t0,
    mesh_t1,
    mesh_ref,
    mesh_disp,
    mesh_vel,
    mesh_omega,
    mesh_pose,
    mesh_ang,
):
    """Rigid motion of each mesh on [t0, t1): translation d = V τ and rotation by the angle
    |Ω| τ about the axis Ω through the reference point (moving with d), τ = clamp(t, t0, t1) − t0.
    Writes d, the current V and Ω (zero outside [t0, t1)), the pose x = R x0 + T
    (T = ref + d − R ref) and the angle."""
    for m in range(mesh_v0.shape[0]):
        t0 = mesh_t0[m]
        t1 = mesh_t1[m]
        tc = time
        if tc < t0:
            tc = t0
        if tc > t1:
            tc = t1
        tau = tc - t0
        moving = time >= t0 and time < t1
        for c in range(3):
            mesh_disp[m, c] = mesh_v0[m, c] * tau
            mesh_vel[m, c] = mesh_v0[m, c] if moving else 0.0
            mesh_omega[m, c] = mesh_w0[m, c] if moving else 0.0
        wx = mesh_w0[m, 0]
        wy = mesh_w0[m, 1]
        wz = mesh_w0[m, 2]
        wm = math.sqrt(wx * wx + wy * wy + wz * wz)
        ang = wm * tau
        mesh_ang[m] = ang
        r00 = 1.0
        r01 = 0.0
        r02 = 0.0
        r10 = 0.0
        r11 = 1.0
        r12 = 0.0
        r20 = 0.0
        r21 = 0.0
        r22 = 1.0
        if ang != 0.0:
            kx = wx / wm
            ky = wy / wm
            kz = wz / wm
            co = math.cos(ang)
            si = math.sin(ang)
            oc = 1.0 - co
            r00 = co + kx * kx * oc
            r01 = kx * ky * oc - kz * si
            r02 = kx * kz * oc + ky * si
            r10 = ky * kx * oc + kz * si
            r11 = co + ky * ky * oc
            r12 = ky * kz * oc - kx * si
            r20 = kz * kx * oc - ky * si
            r21 = kz * ky * oc + kx * si
            r22 = co + kz * kz * oc
        mesh_pose[m, 0] = r00
        mesh_pose[m, 1] = r01
        mesh_pose[m, 2] = r02
        mesh_pose[m, 3] = r10
        mesh_pose[m, 4] = r11
        mesh_pose[m, 5] = r12
        mesh_pose[m, 6] = r20
        mesh_pose[m, 7] = r21
        mesh_pose[m, 8] = r22
        px = mesh_ref[m, 0]
        py = mesh_ref[m, 1]
        pz = mesh_ref[m, 2]
        mesh_pose[m, 9] = px + mesh_disp[m, 0] - (r00 * px + r01 * py + r02 * pz)
        mesh_pose[m, 10] = py + mesh_disp[m, 1] - (r10 * px + r11 * py + r12 * pz)
        mesh_pose[m, 11] = pz + mesh_disp[m, 2] - (r20 * px + r21 * py + r22 * pz)


@njit(cache=True)
def advance(
    nsteps,
    nch,
    step0,
    t_origin,
    dt,
    x,
    v,
    w,
    f,
    tq,
    r,
    mass,
    inertia,
    mat,
    fixed,
    fext,
    text,
    gravity,
    local_damping,
    x_build,
    half_skin2,
    vmax2,
    dom_lo,
    dom_hi,
    flags,
    c_ptr,
    c_j,
    c_hist,
    c_act,
    c_out,
    ct_ptr,
    ct_k,
    p_estar,
    p_gstar,
    p_beta,
    p_mus,
    p_mur,
    roll_model,
    b_i,
    b_j,
    b_intact,
    b_len0,
    b_lmax,
    b_fn,
    b_ft,
    b_mn,
    b_mt,
    b_break_t,
    b_break_x,
    b_out,
    pb_ptr,
    pb_ent,
    bond_par,
    zeta,
    w_rows,
    w_ptr,
    w_tri,
    w_hist,
    w_act,
    w_fp,
    w_tp,
    w_fm,
    w_tm,
    w_rowof,
    tri_v,
    tri_mesh,
    tri_nbr,
    tri_eid,
    tri_vid,
    vt_ptr,
    vt_tri,
    mesh_v0,
    mesh_t0,
    mesh_t1,
    mesh_disp,
    mesh_pose,
    mesh_omega,
    mesh_vel,
    mesh_ref,
    mesh_mat,
    mesh_f,
    mesh_t,
    mesh_disp_build,
    mesh_half_skin2,
    mesh_w0,
    mesh_ang,
    mesh_ang_build,
    mesh_rmax,
):
    """Run up to ``nsteps`` velocity-Verlet steps; stop early when the neighbour lists must be
    rebuilt (status 1) or the run diverged (status 2). Returns (status, steps_done, time).
    Time is t_origin + (step0 + s) dt, so how a run is cut into calls changes no number.

    Per step: kick ½ + drift → walls move to t + dt → pair contacts → bonds → mesh contacts →
    gather forces → kick ½ + checks.
    """
    kn = bond_par[0]
    ks = bond_par[1]
    kt = bond_par[2]
    kb = bond_par[3]
    area = bond_par[4]
    jpol = bond_par[5]
    rb = bond_par[6]
    sigma_c = bond_par[7]
    tau_c = bond_par[8]
    has_bonds = b_i.shape[0] > 0
    time = t_origin + step0 * dt
    for s in range(nsteps):
        kick_drift(x, v, w, f, tq, mass, inertia, fixed, local_damping, dt)
        time = t_origin + (step0 + s + 1) * dt
        mesh_kinematics(
            time,
            mesh_v0,
            mesh_w0,
            mesh_t0,
            mesh_t1,
            mesh_ref,
            mesh_disp,
            mesh_vel,
            mesh_omega,
            mesh_pose,
            mesh_ang,
        )
        forces_fused(
            nch,
            has_bonds,
            x,
            v,
            w,
            r,
            inertia,
            fixed,
            mat,
            c_ptr,
            c_j,
            c_hist,
            c_act,
            c_out,
            p_estar,
            p_gstar,
            p_beta,
            p_mus,
            p_mur,
            roll_model,
            mass,
            dt,
            b_i,
            b_j,
            b_intact,
            b_len0,
            b_lmax,
            b_fn,
            b_ft,
            b_mn,
            b_mt,
            b_break_t,
            b_break_x,
            b_out,
            kn,
            ks,
            kt,
            kb,
            area,
            jpol,
            rb,
            sigma_c,
            tau_c,
            zeta,
            time,
            w_rows,
            w_ptr,
            w_tri,
            w_hist,
            w_act,
            w_fp,
            w_tp,
            w_fm,
            w_tm,
            tri_v,
            tri_mesh,
            tri_nbr,
            tri_eid,
            tri_vid,
            vt_ptr,
            vt_tri,
            mesh_disp,
            mesh_pose,
            mesh_omega,
            mesh_vel,
            mesh_ref,
            mesh_mat,
        )
        sum_wall_rows(w_fm, w_tm, mesh_f, mesh_t)
        n_reb, n_bad = gather_kick(
            nch,
            f,
            tq,
            mass,
            fext,
            text,
            gravity,
            c_ptr,
            c_act,
            c_out,
            ct_ptr,
            ct_k,
            pb_ptr,
            pb_ent,
            b_intact,
            b_out,
            w_rowof,
            w_fp,
            w_tp,
            x,
            v,
            w,
            inertia,
            fixed,
            local_damping,
            dt,
            x_build,
            half_skin2,
            vmax2,
            dom_lo,
            dom_hi,
            flags,
        )
        if n_bad > 0:
            return STATUS_DIVERGED, s + 1, time
        # the walls' next displacement leaving the skin also forces a rebuild
        for m in range(mesh_v0.shape[0]):
            d2 = 0.0
            for c in range(3):
                dc = mesh_disp[m, c] + mesh_v0[m, c] * dt - mesh_disp_build[m, c]
                d2 += dc * dc
            # rotation: a vertex at distance rmax moves at most rmax × the angle turned
            wm = math.sqrt(mesh_w0[m, 0] ** 2 + mesh_w0[m, 1] ** 2 + mesh_w0[m, 2] ** 2)
            rot = mesh_rmax[m] * (mesh_ang[m] + wm * dt - mesh_ang_build[m])
            if math.sqrt(d2) + rot > math.sqrt(mesh_half_skin2):
                n_reb += 1
        if n_reb > 0:
            return STATUS_REBUILD, s + 1, time
    return STATUS_DONE, nsteps, time


# --------------------------------------------------------------------------------------------
# neighbour search (cell lists), history hand-over, wall candidates
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _cell_grid(x, cell):
    n = x.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for c in range(3):
        lo[c] = x[0, c]
        hi[c] = x[0, c]
    for p in range(n):
        for c in range(3):
            if x[p, c] < lo[c]:
                lo[c] = x[p, c]
            if x[p, c] > hi[c]:
                hi[c] = x[p, c]
    # cap the number of cells at ~ 8 n + 64 (a spread-out system gets bigger cells)
    h = cell
    while True:
        nc = np.empty(3, dtype=np.int64)
        for c in range(3):
            nc[c] = max(1, int((hi[c] - lo[c]) / h) + 1)
        if nc[0] * nc[1] * nc[2] <= 8 * n + 64:
            break
        h *= 1.5
    ncell = nc[0] * nc[1] * nc[2]
    cid = np.empty(n, dtype=np.int64)
    for p in range(n):
        ix = min(int((x[p, 0] - lo[0]) / h), nc[0] - 1)
        iy = min(int((x[p, 1] - lo[1]) / h), nc[1] - 1)
        iz = min(int((x[p, 2] - lo[2]) / h), nc[2] - 1)
        cid[p] = (ix * nc[1] + iy) * nc[2] + iz
    start = np.zeros(ncell + 1, dtype=np.int64)
    for p in range(n):
        start[cid[p] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for p in range(n):
        order[fill[cid[p]]] = p
        fill[cid[p]] += 1
    return nc, start, order, cid


@njit(cache=True)
def find_pairs(x, reach, extra):
    """Half neighbour list (CSR, j > i, j ascending within a row) of every pair with
    |x_j − x_i| < reach_i + reach_j + extra, by cell lists of size 2 max(reach) + extra."""
    n = x.shape[0]
    rmax = 0.0
    for p in range(n):
        if reach[p] > rmax:
            rmax = reach[p]
    nc, start, order, cid = _cell_grid(x, 2.0 * rmax + extra)
    count = np.zeros(n + 1, dtype=np.int64)
    cap = 16 * n + 16
    tmp_j = np.empty(cap, dtype=np.int64)
    tmp_i = np.empty(cap, dtype=np.int64)
    m = 0
    for i in range(n):
        c = cid[i]
        iz = c % nc[2]
        iy = (c // nc[2]) % nc[1]
        ix = c // (nc[1] * nc[2])
        for ax in range(max(ix - 1, 0), min(ix + 2, nc[0])):
            for ay in range(max(iy - 1, 0), min(iy + 2, nc[1])):
                for az in range(max(iz - 1, 0), min(iz + 2, nc[2])):
                    cc = (ax * nc[1] + ay) * nc[2] + az
                    for q in range(start[cc], start[cc + 1]):
                        j = order[q]
                        if j <= i:
                            continue
                        dx = x[j, 0] - x[i, 0]
                        dy = x[j, 1] - x[i, 1]
                        dz = x[j, 2] - x[i, 2]
                        rr = reach[i] + reach[j] + extra
                        if dx * dx + dy * dy + dz * dz < rr * rr:
                            if m == cap:
                                cap *= 2
                                nj = np.empty(cap, dtype=np.int64)
                                ni = np.empty(cap, dtype=np.int64)
                                nj[:m] = tmp_j[:m]
                                ni[:m] = tmp_i[:m]
                                tmp_j = nj
                                tmp_i = ni
                            tmp_j[m] = j
                            tmp_i[m] = i
                            m += 1
                            count[i + 1] += 1
    ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        ptr[i + 1] = ptr[i] + count[i + 1]
    cj = np.empty(m, dtype=np.int64)
    fill = ptr[:-1].copy()
    for q in range(m):
        i = tmp_i[q]
        cj[fill[i]] = tmp_j[q]
        fill[i] += 1
    for i in range(n):  # sort each row by j (rows are short: insertion sort)
        for a in range(ptr[i] + 1, ptr[i + 1]):
            key = cj[a]
            b = a - 1
            while b >= ptr[i] and cj[b] > key:
                cj[b + 1] = cj[b]
                b -= 1
            cj[b + 1] = key
    return ptr, cj


@njit(cache=True)
def transfer_rows(old_ptr, old_key, old_hist, new_ptr, new_key, new_hist, old_row_of_new):
    """Copy per-entry history from an old CSR list to a new one where (row, key) match; rows are
    sorted by key. ``old_row_of_new[r]`` is the old row of new row r (−1 if none)."""
    for r in range(new_ptr.shape[0] - 1):
        orow = old_row_of_new[r]
        if orow < 0:
            continue
        a = old_ptr[orow]
        a1 = old_ptr[orow + 1]
        for k in range(new_ptr[r], new_ptr[r + 1]):
            key = new_key[k]
            while a < a1 and old_key[a] < key:
                a += 1
            if a < a1 and old_key[a] == key:
                for c in range(new_hist.shape[1]):
                    new_hist[k, c] = old_hist[a, c]


@njit(cache=True)
def transpose_pairs(ptr, cj, n):
    """For each particle j, the entries k of the half list whose partner is j (CSR)."""
    m = cj.shape[0]
    tptr = np.zeros(n + 1, dtype=np.int64)
    for k in range(m):
        tptr[cj[k] + 1] += 1
    for p in range(n):
        tptr[p + 1] += tptr[p]
    fill = tptr[:-1].copy()
    tk = np.empty(m, dtype=np.int64)
    for i in range(n):
        for k in range(ptr[i], ptr[i + 1]):
            j = cj[k]
            tk[fill[j]] = k
            fill[j] += 1
    return tptr, tk


@njit(cache=True)
def _tri_closest_call(t, px, py, pz, tri_v, tri_mesh, mesh_pose):
    """``_tri_closest`` as a real call (for use inside a prange loop)."""
    return _tri_closest(t, px, py, pz, tri_v, tri_mesh, mesh_pose)


@njit(cache=True, parallel=True)
def wall_candidates(x, r, extra, tri_v, tri_mesh, mesh_pose, tri_lo, tri_hi):
    """For each particle the triangles nearer than R + extra (CSR over particles, ascending
    triangle id). Triangle AABBs (``tri_lo``/``tri_hi``, in the mesh's own frame) reject first:
    the sphere centre is taken into that frame, x0 = Rᵀ (x − T)."""
    n = x.shape[0]
    nt = tri_v.shape[0]
    count = np.zeros(n, dtype=np.int64)
    for p in prange(n):
        c = 0
        for t in range(nt):
            m = tri_mesh[t]
            reach = r[p] + extra
            inside = True
            ux = x[p, 0] - mesh_pose[m, 9]
            uy = x[p, 1] - mesh_pose[m, 10]
            uz = x[p, 2] - mesh_pose[m, 11]
            for a in range(3):
                xa = mesh_pose[m, a] * ux + mesh_pose[m, 3 + a] * uy + mesh_pose[m, 6 + a] * uz
                if xa < tri_lo[t, a] - reach or xa > tri_hi[t, a] + reach:
                    inside = False
            if not inside:
                continue
            qx, qy, qz, feat = _tri_closest_call(
                t, x[p, 0], x[p, 1], x[p, 2], tri_v, tri_mesh, mesh_pose
            )
            d2 = (qx - x[p, 0]) ** 2 + (qy - x[p, 1]) ** 2 + (qz - x[p, 2]) ** 2
            if d2 < reach * reach:
                c += 1
        count[p] = c
    ptr = np.zeros(n + 1, dtype=np.int64)
    for p in range(n):
        ptr[p + 1] = ptr[p] + count[p]
    tri = np.empty(ptr[n], dtype=np.int64)
    for p in prange(n):
        c = ptr[p]
        if count[p] == 0:
            continue
        for t in range(nt):
            m = tri_mesh[t]
            reach = r[p] + extra
            inside = True
            ux = x[p, 0] - mesh_pose[m, 9]
            uy = x[p, 1] - mesh_pose[m, 10]
            uz = x[p, 2] - mesh_pose[m, 11]
            for a in range(3):
                xa = mesh_pose[m, a] * ux + mesh_pose[m, 3 + a] * uy + mesh_pose[m, 6 + a] * uz
                if xa < tri_lo[t, a] - reach or xa > tri_hi[t, a] + reach:
                    inside = False
            if not inside:
                continue
            qx, qy, qz, feat = _tri_closest_call(
                t, x[p, 0], x[p, 1], x[p, 2], tri_v, tri_mesh, mesh_pose
            )
            d2 = (qx - x[p, 0]) ** 2 + (qy - x[p, 1]) ** 2 + (qz - x[p, 2]) ** 2
            if d2 < reach * reach:
                tri[c] = t
                c += 1
    return count, ptr, tri
