"""Sphere–sphere contacts: Hertz–Mindlin (no slip, EDEM form) and rolling resistance.

* :func:`hertz_mindlin` — the contact law for one contact (normal force, damping, tangential
  spring with the Coulomb cap); the walls use the same function with R* = R, m* = m. Its body
  is :func:`_hertz_mindlin_core`, branch-free, shared by the scalar and the vectorised kernels.
* :func:`_rolling_spring` — the elastic–plastic rolling spring (EPSD, the default model), body
  :func:`_rolling_core`; the constant directional torque (CDT) is written inline in
  :func:`_pairs_range`.
* reference: :func:`_pairs_range` — scalar, readable, one pair at a time.
* fast: :func:`_pairs_blocked` — the same scan of the half neighbour list; pairs apart are
  handled in the scan, touching pairs are gathered into blocks of ``PAIR_BLOCK`` and computed
  by the vectorised :func:`_pair_block_math` (SIMD over contacts; EPSD only, CDT runs the
  scalar kernel). Same law, same order; equal to the scalar kernel to round-off
  (``tests/engine/test_pair_block.py``), and independent of the chunking.
* :func:`pair_forces` (every pair; what tests and ``Simulation._compute_forces`` call) and
  ``step.advance`` (fixed chunks inside the fused step) both run ``_pairs_blocked``.

Conventions (all pair kernels): ``n`` is the unit vector from i to j; a pair kernel writes the
force *on j* (the force on i is its negative) and the torques on i and on j into its own
``c_out`` row, so no two threads write the same memory.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from demcal.engine.kernels._math import FASTMATH, _cross, _into_plane

SQRT_5_6 = math.sqrt(5.0 / 6.0)

#: columns of the per-contact history (``c_hist``, ``w_hist``): tangential spring displacement
#: (0-2, m) and the rolling spring's moment on the first body (3-5, N m; EPSD only)
HIST_COLUMNS = 6

#: rolling models: the index in ``simulation.ROLLING_MODELS``
ROLL_CDT = 0
ROLL_EPSD = 1


@njit(cache=True, inline="always")
def _hertz_mindlin_core(
    nx, ny, nz, delta, vx, vy, vz, hx, hy, hz, estar, gstar, rstar, mstar, beta, mus, dt, clip
):
    """:func:`hertz_mindlin` on the stored tangential displacement (hx, hy, hz) given as values;
    returns (Fx, Fy, Fz, max(F_n, 0), new hx, hy, hz). Branch-free (selects), so that the same
    body vectorises in :func:`_pair_block_math`."""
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
    hx, hy, hz = _into_plane(hx, hy, hz, nx, ny, nz)
    hx += vtx * dt
    hy += vty * dt
    hz += vtz * dt
    ctd = cd * math.sqrt(st * mstar)
    ftx = -st * hx + ctd * vtx
    fty = -st * hy + ctd * vty
    ftz = -st * hz + ctd * vtz
    fnp = fn if fn > 0.0 else 0.0
    if clip:
        fn = fnp  # the damping would pull: the contact carries no normal force
    cap = mus * fnp
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    slip = ft2 > cap * cap  # Coulomb: |F_t| capped, the spring rescaled to hold it
    s = cap / math.sqrt(ft2 if ft2 > 0.0 else 1.0)
    s = (s if ft2 > 0.0 else 0.0) if slip else 1.0
    ftx *= s
    fty *= s
    ftz *= s
    hx = -ftx / st if slip else hx
    hy = -fty / st if slip else hy
    hz = -ftz / st if slip else hz
    return fn * nx + ftx, fn * ny + fty, fn * nz + ftz, fnp, hx, hy, hz


@njit(cache=True, inline="always")
def hertz_mindlin(
    nx, ny, nz, delta, vx, vy, vz, hist, k, estar, gstar, rstar, mstar, beta, mus, dt, clip
):
    """Hertz–Mindlin (no slip) force on j for one contact, EDEM damping and Coulomb cap.

    F_n = 4/3 E* √R* δ^{3/2} − 2√(5/6) β √(S_n m*) v_n (S_n = 2 E* √(R* δ)), elastic plus
    damping; with ``clip`` (the default law) F_n = max(0, ...) so that a contact never pulls (as
    LAMMPS' ``limit_damping``; ``beta`` then comes from
    :func:`demcal.engine.restitution.clipped_beta`, which keeps the restitution e), without it
    the sum as EDEM documents it (it turns attractive before separation). Tangential spring
    F_t = −S_t δ_t (S_t = 8 G* √(R* δ)) with damping −2√(5/6) β √(S_t m*) v_t, δ_t
    (``hist[k]``) rotated into the tangent plane and incremented by v_t dt, |F_t| capped at
    μ_s max(F_n, 0) with δ_t rescaled so the spring holds the capped force. (vx, vy, vz) is the
    velocity of j relative to i at the contact point. Returns (Fx, Fy, Fz, max(F_n, 0)), the
    last the normal force magnitude used by friction and rolling resistance.
    """
    fx, fy, fz, fnp, hx, hy, hz = _hertz_mindlin_core(
        nx,
        ny,
        nz,
        delta,
        vx,
        vy,
        vz,
        hist[k, 0],
        hist[k, 1],
        hist[k, 2],
        estar,
        gstar,
        rstar,
        mstar,
        beta,
        mus,
        dt,
        clip,
    )
    hist[k, 0] = hx
    hist[k, 1] = hy
    hist[k, 2] = hz
    return fx, fy, fz, fnp


@njit(cache=True, inline="always")
def _has_history(hist, k):
    """True if contact k carries any history (tangential or rolling spring)."""
    for c in range(hist.shape[1]):
        if hist[k, c] != 0.0:
            return True
    return False


@njit(cache=True, inline="always")
def _rolling_core(mx, my, mz, wx, wy, wz, nx, ny, nz, kr, cap, dt):
    """:func:`_rolling_spring` on the stored moment (mx, my, mz) given as values; returns the
    new moment. Branch-free, like :func:`_hertz_mindlin_core`."""
    mx, my, mz = _into_plane(mx, my, mz, nx, ny, nz)
    wn = wx * nx + wy * ny + wz * nz
    kdt = kr * dt
    mx -= kdt * (wx - wn * nx)
    my -= kdt * (wy - wn * ny)
    mz -= kdt * (wz - wn * nz)
    m2 = mx * mx + my * my + mz * mz
    over = m2 > cap * cap
    s = cap / math.sqrt(m2 if over else 1.0)
    s = s if over else 1.0
    return mx * s, my * s, mz * s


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
    mx, my, mz = _rolling_core(
        hist[k, 3], hist[k, 4], hist[k, 5], wx, wy, wz, nx, ny, nz, kr, cap, dt
    )
    hist[k, 3] = mx
    hist[k, 4] = my
    hist[k, 5] = mz
    return mx, my, mz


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
    clip_normal,
    mass,
    dt,
):
    """Hertz–Mindlin + rolling friction for every pair in the half neighbour list."""
    _pairs_blocked(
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
        clip_normal,
        mass,
        dt,
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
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
    clip_normal,
    mass,
    dt,
):
    """Items lo..hi-1 of ``pair_forces`` (serial; called per chunk by step.advance)."""
    one = np.uint64(1)
    for i_ in range(lo, hi):
        # unsigned indices: no negative-index wrap-around code on every load
        i = np.uint64(i_)
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = r[i]
        for k_ in range(c_ptr[i], c_ptr[i + one]):
            k = np.uint64(k_)
            j = np.uint64(c_j[k])
            dx = x[j, 0] - xi0
            dy = x[j, 1] - xi1
            dz = x[j, 2] - xi2
            rs = ri + r[j]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= rs * rs:
                # apart: the history ends. A pair inactive since the last force pass holds none
                # already (Simulation keeps that true across rebuilds and restores), so only a
                # pair that touched then is cleared: no stores for the ~all pairs of a bonded
                # packing that never touch (12,680 of 12,716 on the reference bulb)
                if c_act[k]:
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
            mi = np.uint64(mat[i])
            mj = np.uint64(mat[j])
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
                clip_normal,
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


#: active contacts per block of the vectorised pair update (:func:`_pairs_blocked`) and the row
#: stride of its scratch blocks (not a power of two, as in ``bonds``)
PAIR_BLOCK = 64
PAIR_STRIDE = PAIR_BLOCK + 4
#: the block arithmetic always runs a multiple of this many lanes (the pad lanes repeat the first
#: contact, their results are dropped), so that every contact goes through the same vector
#: instructions whatever block it falls in: results do not depend on the chunking (threads)
PAIR_LANES = 16
#: rows of the gathered block: d (3), r_i, r_j, v_i (3), v_j (3), ω_i (3), ω_j (3), history (6),
#: E*, G*, β, μ_s, μ_r, m*
_PAIR_IN = 29
#: rows of the results: the ``c_out`` record (9), the new history (6)
_PAIR_OUT = 15


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _pair_block_math(n, G, O, dt, clip):
    """The arithmetic of :func:`_pairs_range` for ``n`` touching pairs with the EPSD rolling
    model, their data gathered into ``G`` (row k of contact t at ``G[k * PAIR_STRIDE + t]``, rows
    as listed at ``_PAIR_IN``), results into ``O`` (``_PAIR_OUT``). The same inlined contact law
    (:func:`_hertz_mindlin_core`, :func:`_rolling_core`) in the same order, branch-free, so LLVM
    vectorises it (SIMD over contacts). With LLVM's reassociation the scalar kernel may round
    differently (measured: 1e-17 N on forces of 1e-2 N); every lane runs the same instructions,
    so a contact's numbers do not depend on its block.
    """
    for t_ in range(n):
        t = np.uint64(t_)  # unsigned: no wrap-around selects in the vector body
        dx = G[np.uint64(0 * PAIR_STRIDE) + t]
        dy = G[np.uint64(1 * PAIR_STRIDE) + t]
        dz = G[np.uint64(2 * PAIR_STRIDE) + t]
        ri = G[np.uint64(3 * PAIR_STRIDE) + t]
        rj = G[np.uint64(4 * PAIR_STRIDE) + t]
        wix = G[np.uint64(11 * PAIR_STRIDE) + t]
        wiy = G[np.uint64(12 * PAIR_STRIDE) + t]
        wiz = G[np.uint64(13 * PAIR_STRIDE) + t]
        wjx = G[np.uint64(14 * PAIR_STRIDE) + t]
        wjy = G[np.uint64(15 * PAIR_STRIDE) + t]
        wjz = G[np.uint64(16 * PAIR_STRIDE) + t]
        estar = G[np.uint64(23 * PAIR_STRIDE) + t]
        mur = G[np.uint64(27 * PAIR_STRIDE) + t]
        rs = ri + rj
        d2 = dx * dx + dy * dy + dz * dz
        dist = math.sqrt(d2)
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        delta = rs - dist
        ai = ri - 0.5 * delta
        aj = rj - 0.5 * delta
        cix, ciy, ciz = _cross(wix, wiy, wiz, ai * nx, ai * ny, ai * nz)
        cjx, cjy, cjz = _cross(wjx, wjy, wjz, -aj * nx, -aj * ny, -aj * nz)
        vx = G[np.uint64(8 * PAIR_STRIDE) + t] + cjx - G[np.uint64(5 * PAIR_STRIDE) + t] - cix
        vy = G[np.uint64(9 * PAIR_STRIDE) + t] + cjy - G[np.uint64(6 * PAIR_STRIDE) + t] - ciy
        vz = G[np.uint64(10 * PAIR_STRIDE) + t] + cjz - G[np.uint64(7 * PAIR_STRIDE) + t] - ciz
        rstar = ri * rj / (ri + rj)
        fx, fy, fz, fn, hx, hy, hz = _hertz_mindlin_core(
            nx,
            ny,
            nz,
            delta,
            vx,
            vy,
            vz,
            G[np.uint64(17 * PAIR_STRIDE) + t],
            G[np.uint64(18 * PAIR_STRIDE) + t],
            G[np.uint64(19 * PAIR_STRIDE) + t],
            estar,
            G[np.uint64(24 * PAIR_STRIDE) + t],
            rstar,
            G[np.uint64(28 * PAIR_STRIDE) + t],
            G[np.uint64(25 * PAIR_STRIDE) + t],
            G[np.uint64(26 * PAIR_STRIDE) + t],
            dt,
            clip,
        )
        tix, tiy, tiz = _cross(ai * nx, ai * ny, ai * nz, -fx, -fy, -fz)
        tjx, tjy, tjz = _cross(-aj * nx, -aj * ny, -aj * nz, fx, fy, fz)
        roll = (mur > 0.0) & (fn > 0.0)
        rr = 0.5 * (ri + rj)
        kr = 2.25 * (2.0 * estar * math.sqrt(rstar * delta)) * (mur * rr) ** 2
        m0x = G[np.uint64(20 * PAIR_STRIDE) + t]
        m0y = G[np.uint64(21 * PAIR_STRIDE) + t]
        m0z = G[np.uint64(22 * PAIR_STRIDE) + t]
        mx, my, mz = _rolling_core(
            m0x, m0y, m0z, wix - wjx, wiy - wjy, wiz - wjz, nx, ny, nz, kr, mur * fn * rr, dt
        )
        O[np.uint64(0 * PAIR_STRIDE) + t] = fx
        O[np.uint64(1 * PAIR_STRIDE) + t] = fy
        O[np.uint64(2 * PAIR_STRIDE) + t] = fz
        O[np.uint64(3 * PAIR_STRIDE) + t] = tix + mx if roll else tix
        O[np.uint64(4 * PAIR_STRIDE) + t] = tiy + my if roll else tiy
        O[np.uint64(5 * PAIR_STRIDE) + t] = tiz + mz if roll else tiz
        O[np.uint64(6 * PAIR_STRIDE) + t] = tjx - mx if roll else tjx
        O[np.uint64(7 * PAIR_STRIDE) + t] = tjy - my if roll else tjy
        O[np.uint64(8 * PAIR_STRIDE) + t] = tjz - mz if roll else tjz
        O[np.uint64(9 * PAIR_STRIDE) + t] = hx
        O[np.uint64(10 * PAIR_STRIDE) + t] = hy
        O[np.uint64(11 * PAIR_STRIDE) + t] = hz
        O[np.uint64(12 * PAIR_STRIDE) + t] = mx if roll else m0x
        O[np.uint64(13 * PAIR_STRIDE) + t] = my if roll else m0y
        O[np.uint64(14 * PAIR_STRIDE) + t] = mz if roll else m0z


@njit(cache=True, fastmath=FASTMATH)
def _pair_block_flush(n, idx, G, O, c_hist, c_out, dt, clip):
    """Run :func:`_pair_block_math` on the ``n`` contacts gathered in ``G`` (padded to a
    multiple of ``PAIR_LANES`` with copies of the first) and write their ``c_out`` records and
    histories (contact k = ``idx[t]``)."""
    m = (n + PAIR_LANES - 1) // PAIR_LANES * PAIR_LANES
    for row in range(_PAIR_IN):
        base = np.uint64(row * PAIR_STRIDE)
        first = G[base]
        for t in range(n, m):
            G[base + np.uint64(t)] = first
    _pair_block_math(m, G, O, dt, clip)
    # unsigned indices throughout: a signed one costs a wrap-around test per load and store
    for t_ in range(n):
        t = np.uint64(t_)
        k = np.uint64(idx[t])
        for c_ in range(9):
            c = np.uint64(c_)
            c_out[k, c] = O[c * np.uint64(PAIR_STRIDE) + t]
        for c_ in range(HIST_COLUMNS):
            c = np.uint64(c_)
            c_hist[k, c] = O[(np.uint64(9) + c) * np.uint64(PAIR_STRIDE) + t]


@njit(cache=True, fastmath=FASTMATH)
def _pairs_blocked(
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
    clip_normal,
    mass,
    dt,
):
    """Items lo..hi-1 of ``pair_forces``, same results to round-off as :func:`_pairs_range`:
    the pairs are scanned in the same order, pairs apart are handled in the scan, touching ones
    are gathered into blocks of ``PAIR_BLOCK`` and computed by the vectorised
    :func:`_pair_block_math` (EPSD rolling model; the constant directional torque, which
    depends on the spheres' inertia and a per-pair branch, runs the scalar kernel)."""
    if roll_model != ROLL_EPSD:
        _pairs_range(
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
            clip_normal,
            mass,
            dt,
        )
        return
    G = np.empty(_PAIR_IN * PAIR_STRIDE)
    O = np.empty(_PAIR_OUT * PAIR_STRIDE)
    idx = np.empty(PAIR_BLOCK, dtype=np.int64)
    n = np.int64(0)
    one = np.uint64(1)
    for i_ in range(lo, hi):
        i = np.uint64(i_)
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = r[i]
        for k_ in range(c_ptr[i], c_ptr[i + one]):
            k = np.uint64(k_)
            j = np.uint64(c_j[k])
            dx = x[j, 0] - xi0
            dy = x[j, 1] - xi1
            dz = x[j, 2] - xi2
            rs = ri + r[j]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= rs * rs:  # apart: as in _pairs_range
                if c_act[k]:
                    c_act[k] = 0
                    for c in range(c_hist.shape[1]):
                        c_hist[k, c] = 0.0
                continue
            c_act[k] = 1
            u = np.uint64(n)
            idx[u] = k_
            mi = np.uint64(mat[i])
            mj = np.uint64(mat[j])
            if fixed[i] and fixed[j]:
                mstar = 0.5 * (mass[i] + mass[j])
            elif fixed[i]:
                mstar = mass[j]
            elif fixed[j]:
                mstar = mass[i]
            else:
                mstar = mass[i] * mass[j] / (mass[i] + mass[j])
            G[np.uint64(0 * PAIR_STRIDE) + u] = dx
            G[np.uint64(1 * PAIR_STRIDE) + u] = dy
            G[np.uint64(2 * PAIR_STRIDE) + u] = dz
            G[np.uint64(3 * PAIR_STRIDE) + u] = ri
            G[np.uint64(4 * PAIR_STRIDE) + u] = r[j]
            S = np.uint64(PAIR_STRIDE)
            for c_ in range(3):
                c = np.uint64(c_)
                G[(np.uint64(5) + c) * S + u] = v[i, c]
                G[(np.uint64(8) + c) * S + u] = v[j, c]
                G[(np.uint64(11) + c) * S + u] = w[i, c]
                G[(np.uint64(14) + c) * S + u] = w[j, c]
            for c_ in range(HIST_COLUMNS):
                c = np.uint64(c_)
                G[(np.uint64(17) + c) * S + u] = c_hist[k, c]
            G[np.uint64(23 * PAIR_STRIDE) + u] = p_estar[mi, mj]
            G[np.uint64(24 * PAIR_STRIDE) + u] = p_gstar[mi, mj]
            G[np.uint64(25 * PAIR_STRIDE) + u] = p_beta[mi, mj]
            G[np.uint64(26 * PAIR_STRIDE) + u] = p_mus[mi, mj]
            G[np.uint64(27 * PAIR_STRIDE) + u] = p_mur[mi, mj]
            G[np.uint64(28 * PAIR_STRIDE) + u] = mstar
            n += 1
            if n == PAIR_BLOCK:
                _pair_block_flush(n, idx, G, O, c_hist, c_out, dt, clip_normal)
                n = 0
    if n > 0:
        _pair_block_flush(n, idx, G, O, c_hist, c_out, dt, clip_normal)
