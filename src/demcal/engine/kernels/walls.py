"""Sphere–triangle-mesh contacts and the rigid motion of the meshes.

* geometry: :func:`closest_point_triangle` (Ericson §5.1.5), :func:`_tri_closest` (a triangle
  placed by its mesh's pose), :func:`_feature_kept` (one contact per local minimum of the
  distance: no double counting at shared edges and vertices).
* reference / fast: :func:`wall_forces` (every wall row) runs :func:`_walls_range` over all
  rows; ``step.advance`` runs ``_walls_range`` per chunk. The contact law is
  ``contacts.hertz_mindlin`` (the wall plays j; ``n`` points from the sphere centre to the
  closest point).
* :func:`sum_wall_rows` (force and torque on each mesh, fixed order) and
  :func:`mesh_kinematics` (translation and rotation of each mesh at a time).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from demcal.engine.kernels._math import FASTMATH, _cross
from demcal.engine.kernels.contacts import ROLL_EPSD, _has_history, _rolling_spring, hertz_mindlin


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


@njit(cache=True, fastmath=FASTMATH)
def _tri_closest_fm(t, px, py, pz, tri_v, tri_mesh, mesh_pose):
    """``_tri_closest`` compiled once, with the wall kernels' fast-math flags, and *called*
    (LLVM may still inline it): Numba-level inlining at each of the five call sites made the wall
    kernel the slowest one to compile. Results unchanged (bit for bit on the reference bulb)."""
    return _tri_closest(t, px, py, pz, tri_v, tri_mesh, mesh_pose)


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
        qx, qy, qz, f2 = _tri_closest_fm(nb, px, py, pz, tri_v, tri_mesh, mesh_pose)
        if f2 >= 1 and f2 <= 3 and tri_eid[nb, f2 - 1] == tri_eid[t, e]:
            return t < nb
        return False
    vid = tri_vid[t, feat - 4]
    for q in range(vt_ptr[vid], vt_ptr[vid + 1]):
        t2 = vt_tri[q]
        if t2 == t:
            continue
        qx, qy, qz, f2 = _tri_closest_fm(t2, px, py, pz, tri_v, tri_mesh, mesh_pose)
        if f2 < 4 or tri_vid[t2, f2 - 4] != vid:
            return False
        if t2 < t:
            return False
    return True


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
    clip_normal,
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
        clip_normal,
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
    clip_normal,
    dt,
):
    """Items lo..hi-1 of ``wall_forces`` (serial; called per chunk by step.advance)."""
    n_mesh = mesh_disp.shape[0]
    for row_ in range(lo, hi):
        # unsigned indices: no negative-index wrap-around code on every load
        row = np.uint64(row_)
        p = np.uint64(w_rows[row])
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
        k1 = w_ptr[row + np.uint64(1)]
        # pass 1: which candidates touch, which are kept; free the history of the others
        n_kept = 0
        for k_ in range(k0, k1):
            k = np.uint64(k_)
            t = w_tri[k]
            qx, qy, qz, feat = _tri_closest_fm(t, px, py, pz, tri_v, tri_mesh, mesh_pose)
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
                            q2x, q2y, q2z, f2 = _tri_closest_fm(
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
        for k_ in range(k0, k1):
            k = np.uint64(k_)
            if w_act[k] != 1:
                continue
            t = w_tri[k]
            m = np.uint64(tri_mesh[t])
            if not _has_history(w_hist, k):
                # a new contact: take over the history of a released neighbour on this mesh
                for k2 in range(k0, k1):
                    if w_act[k2] == 2 and tri_mesh[w_tri[k2]] == m:
                        for c in range(w_hist.shape[1]):
                            w_hist[k, c] = w_hist[k2, c]
                            w_hist[k2, c] = 0.0
                        w_act[k2] = 0
                        break
            qx, qy, qz, feat = _tri_closest_fm(t, px, py, pz, tri_v, tri_mesh, mesh_pose)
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
            mi = np.uint64(mat[p])
            mw = np.uint64(mesh_mat[m])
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
                clip_normal,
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
