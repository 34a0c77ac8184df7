"""Velocity-Verlet integration: the half kicks, the drift, the force gather and the
per-particle checks (non-finite, speed limit, domain, Verlet skin).

* :func:`_kick_drift_range` — the first half kick and the drift of a chunk of particles (every
  step's first parallel loop in ``step.advance``).
* reference: :func:`gather` (serial; the setup's force evaluation) and :func:`kick_check` —
  one loop each.
* fast: :func:`_gather_kick_range` — gather + second half kick + checks of a chunk of particles
  in one pass (the step's last parallel loop); the same arithmetic in the same order.

The gather sums each particle's pair, bond and wall records in a fixed order, so the forces do
not depend on the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from demcal.engine.kernels._math import FASTMATH


@njit(cache=True)
def _local_damp(fc, vc, alpha):
    """PFC local damping: F − α |F| sign(v) (per component)."""
    if vc > 0.0:
        return fc - alpha * abs(fc)
    if vc < 0.0:
        return fc + alpha * abs(fc)
    return fc


@njit(cache=True, fastmath=FASTMATH)
def _kick_drift_range(lo, hi, x, v, w, f, tq, mass, inertia, fixed, local_damping, dt):
    """First half of velocity Verlet for particles lo..hi-1: v += F/m dt/2, ω += T/I dt/2,
    x += v dt (fixed particles keep their prescribed velocity). Serial; ``step.advance`` runs it
    per chunk in a parallel loop."""
    h = 0.5 * dt
    for p_ in range(lo, hi):
        p = np.uint64(p_)
        if not fixed[p]:
            im = h / mass[p]
            ii = h / inertia[p]
            for c_ in range(3):
                c = np.uint64(c_)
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
        im = h / mass[p]
        if not fixed[p]:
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
                    vn += f[p, c] * im  # the next kick (without local damping)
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


@njit(cache=True)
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
    summed in a fixed order (deterministic for any thread count). Serial: it runs once per
    force evaluation outside the time loop (setup, restore, bond formation), where compiling a
    parallel loop costs more than it could save."""
    n_p = f.shape[0]
    for p in range(n_p):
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
        for q in range(pb_ptr[2 * p], pb_ptr[2 * p + 1]):  # p is j of bond b: +F
            b = pb_ent[q] >> 1
            if b_intact[b]:
                fx += b_out[b, 0]
                fy += b_out[b, 1]
                fz += b_out[b, 2]
                tx += b_out[b, 6]
                ty += b_out[b, 7]
                tz += b_out[b, 8]
        for q in range(pb_ptr[2 * p + 1], pb_ptr[2 * p + 2]):  # p is i of bond b: -F
            b = pb_ent[q] >> 1
            if b_intact[b]:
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
    """Particles lo..hi-1: gather, second half kick, checks (serial; ``step.advance`` runs it
    per chunk in a parallel loop, then sums the returned counts). Returns (number of particles
    needing a rebuild, number of bad particles); ``flags`` as in :func:`kick_check`."""
    h = 0.5 * dt
    n_rebuild = 0
    n_bad = 0
    one = np.uint64(1)
    for p_ in range(lo, hi):
        # unsigned indices: no negative-index wrap-around code on every load (-6 % in the bonds)
        p = np.uint64(p_)
        fx = mass[p] * gravity[0] + fext[p, 0]
        fy = mass[p] * gravity[1] + fext[p, 1]
        fz = mass[p] * gravity[2] + fext[p, 2]
        tx = text[p, 0]
        ty = text[p, 1]
        tz = text[p, 2]
        for k_ in range(c_ptr[p], c_ptr[p + one]):  # p is i: force -F
            k = np.uint64(k_)
            if c_act[k]:
                fx -= c_out[k, 0]
                fy -= c_out[k, 1]
                fz -= c_out[k, 2]
                tx += c_out[k, 3]
                ty += c_out[k, 4]
                tz += c_out[k, 5]
        for q in range(ct_ptr[p], ct_ptr[p + one]):  # p is j: force +F
            k = np.uint64(ct_k[np.uint64(q)])
            if c_act[k]:
                fx += c_out[k, 0]
                fy += c_out[k, 1]
                fz += c_out[k, 2]
                tx += c_out[k, 6]
                ty += c_out[k, 7]
                tz += c_out[k, 8]
        two = np.uint64(2)
        for q in range(pb_ptr[two * p], pb_ptr[two * p + one]):  # p is j of bond b: +F
            b = np.uint64(pb_ent[np.uint64(q)] >> 1)
            if b_intact[b]:
                fx += b_out[b, 0]
                fy += b_out[b, 1]
                fz += b_out[b, 2]
                tx += b_out[b, 6]
                ty += b_out[b, 7]
                tz += b_out[b, 8]
        for q in range(pb_ptr[two * p + one], pb_ptr[two * p + two]):  # p is i: -F
            b = np.uint64(pb_ent[np.uint64(q)] >> 1)
            if b_intact[b]:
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
        im = h / mass[p]
        if not fixed[p]:
            ii = h / inertia[p]
            for c_ in range(3):
                c = np.uint64(c_)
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
            for c_ in range(3):
                c = np.uint64(c_)
                vn = v[p, c]
                if not fixed[p]:
                    vn += f[p, c] * im  # the next kick (without local damping)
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
