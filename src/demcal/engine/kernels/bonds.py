"""Bonds: EDEM "Hertz–Mindlin with bonding" (Potyondy & Cundall 2004), incremental update,
breakage, optional bond damping.

* reference: :func:`_bonds_range` — scalar, readable, one bond at a time; it also handles every
  bond the fast path does not (fast spin, large tilt, breaking this step).
* fast: :func:`_bonds_blocked` — windows of ``BOND_BLOCK`` bonds: their particle data gathered
  into a contiguous block, their state read in place (rows of ``b_state``, structure of arrays),
  the branch-free vectorised :func:`_bond_block_math`, new state written back; bonds it flags
  are redone by ``_bonds_range``. Same equations, results equal to round-off
  (``tests/engine/test_bond_block.py``).
* :func:`bond_forces` — every bond through ``_bonds_blocked`` (tests, ``Simulation``);
  ``step.advance`` calls ``_bonds_blocked`` per chunk, chunks starting at
  :func:`_block_start` (multiples of ``BOND_BLOCK``, so results do not depend on the threads).

``b_out[b]`` = (force on j, torque on i, torque on j), gathered per particle by
``integration``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from demcal.engine.kernels._math import FASTMATH, _cross

#: bonds per block of the vectorised bond update (``_bonds_blocked``) and the row stride of its
#: scratch blocks (not a power of two: see ``_bonds_blocked``). Measured on the reference bulb:
#: 64-512 all within 3 %.
BOND_BLOCK = 128
BLOCK_STRIDE = BOND_BLOCK + 4

#: rows of the bond state ``b_state`` (shape (BOND_ROWS, n_bonds), one contiguous row per
#: quantity, so the vectorised update reads a window of intact bonds in place): rest length L0
#: (m), separation limit (m), F_n (N, negative in tension), M_n (N·m), F_t (3 rows, N), M_t
#: (3 rows, N·m) — the elastic (stored) parts, on the second sphere of the pair — and the
#: bond's own constants (bond classes, heterogeneous strengths; LAMMPS bond types): normal
#: stiffness k_n = S_n A (N/m), shear k_s = S_t A (N/m), twist k_t = S_t J (N·m/rad), bending
#: k_b = S_n J/2 (N·m/rad), critical normal stress σ_c (Pa), critical shear stress τ_c (Pa)
B_LEN0, B_LMAX, B_FN, B_MN, B_FT, B_MT = 0, 1, 2, 3, 4, 7
B_KN, B_KS, B_KT, B_KB, B_SIGC, B_TAUC = 10, 11, 12, 13, 14, 15
#: the softening bond's damage history κ = max over time of the failure index (row 16; 0 and
#: unread for EDEM's brittle bond, ``bond_par[10]`` = λ = 1)
B_KAPPA = 16
BOND_ROWS = 17
#: the state row of each of the first 8 result rows of ``_bond_block_math``
_STATE_ROW = np.array([B_FN, B_FT, B_FT + 1, B_FT + 2, B_MN, B_MT, B_MT + 1, B_MT + 2], np.uint64)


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
    b_state,
    b_break_t,
    b_break_x,
    b_out,
    bond_par,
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
    ``bond_par`` = [A, J, R_B, uniform, k_n, k_s, k_t, k_b, σ_c, τ_c, λ]: the section (the
    same for every bond) and, when ``uniform`` ≠ 0, the constants every bond shares (the
    homogeneous network: the loops read no per-bond rows, as fast as before bond classes);
    otherwise each bond's own k_n = S_n A, k_s = S_t A, k_t = S_t J, k_b = S_n J/2, σ_c, τ_c
    (rows ``B_KN`` ... ``B_TAUC`` of ``b_state``: bond classes).

    λ (``bond_par[10]``, absent or 1 = EDEM's brittle bond) is the **softening ratio**: with
    λ > 1 a bond does not break at its strength but softens linearly (a cohesive law, Hillerborg
    et al. 1976; the scalar-damage form of Bažant & Oh's crack band): with the failure index
    s = max((−F_n/A + 2|M_t|R_B/J)/σ_c, (|F_t|/A + |M_n|R_B/J)/τ_c) of the elastic (undamaged)
    forces and its history κ = max_t s (row ``B_KAPPA``), the bond transmits (1 − D) times its
    elastic forces, 1 − D = (λ − κ)/((λ − 1) κ) once κ > 1, and breaks at κ = λ. A compressive
    normal force is carried whole (a closed crack). The stress then falls from σ_c at the
    strength's stretch to 0 at λ times it, so the work to break a bond in tension is λ times
    the brittle bond's ½σ_c²A/S_n. Unloading follows the secant to the origin. Bonds below
    their strength are elastic and stay on the blocked path; damaged ones (κ > 1) and those
    reaching their strength go through ``_bonds_range``.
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
        b_state,
        b_break_t,
        b_break_x,
        b_out,
        bond_par,
        zeta,
        time,
        dt,
    )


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
    b_state,
    b_break_t,
    b_break_x,
    b_out,
    bond_par,
    zeta,
    time,
    dt,
):
    """Items lo..hi-1 of ``bond_forces`` (serial; called per chunk by step.advance)."""
    lam = bond_par[10] if bond_par.shape[0] > 10 else 1.0
    soft = lam > 1.0
    area = bond_par[0]
    jpol = bond_par[1]
    rb = bond_par[2]
    uniform = bond_par[3] != 0.0
    inv_a = 1.0 / area
    c_bend = rb / (0.5 * jpol)  # R_B / I = 2 R_B / J
    c_twist = rb / jpol
    hdt = 0.5 * dt
    for b in range(lo, hi):
        if not b_intact[b]:
            continue
        i = b_i[b]
        j = b_j[b]
        if uniform:  # every bond has the same constants (bond_par[4:10])
            kn = bond_par[4]
            ks = bond_par[5]
            kt = bond_par[6]
            kb = bond_par[7]
            sig = bond_par[8]
            tau = bond_par[9]
        else:
            kn = b_state[B_KN, b]
            ks = b_state[B_KS, b]
            kt = b_state[B_KT, b]
            kb = b_state[B_KB, b]
            sig = b_state[B_SIGC, b]
            tau = b_state[B_TAUC, b]
        ksdt = ks * dt
        ktdt = kt * dt
        kbdt = kb * dt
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
            b_state[B_FT, b],
            b_state[B_FT + 1, b],
            b_state[B_FT + 2, b],
            b_state[B_MT, b],
            b_state[B_MT + 1, b],
            b_state[B_MT + 2, b],
            nx,
            ny,
            nz,
            cth,
            sth,
        )
        fn = -kn * (ln - b_state[B_LEN0, b])
        ftx -= ksdt * vtx
        fty -= ksdt * vty
        ftz -= ksdt * vtz
        mn = b_state[B_MN, b] - ktdt * wn
        mtx -= kbdt * wtx
        mty -= kbdt * wty
        mtz -= kbdt * wtz
        b_state[B_FN, b] = fn
        b_state[B_FT, b] = ftx
        b_state[B_FT + 1, b] = fty
        b_state[B_FT + 2, b] = ftz
        b_state[B_MN, b] = mn
        b_state[B_MT, b] = mtx
        b_state[B_MT + 1, b] = mty
        b_state[B_MT + 2, b] = mtz
        # breakage, written without square roots:  c_bend |M_t| > sigma_c + F_n/A, and
        # |F_t|/A > tau_c - c_twist |M_n|
        keep = 1.0  # 1 − D: the share of the elastic forces the bond transmits
        if soft:
            s_n = (-fn * inv_a + c_bend * math.sqrt(mtx * mtx + mty * mty + mtz * mtz)) / sig
            s_t = (math.sqrt(ftx * ftx + fty * fty + ftz * ftz) * inv_a + abs(mn) * c_twist) / tau
            kap = max(b_state[B_KAPPA, b], s_n, s_t)
            broken = kap >= lam or ln > b_state[B_LMAX, b]
            if kap > 1.0:  # only a damaging history is kept (κ <= 1 changes nothing)
                b_state[B_KAPPA, b] = kap
                keep = (lam - kap) / ((lam - 1.0) * kap)
        else:
            rs = sig + fn * inv_a
            rt = tau - abs(mn) * c_twist
            broken = rs < 0.0 or rt < 0.0 or ln > b_state[B_LMAX, b]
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
        if keep < 1.0:  # a softening bond past its strength: (1 − D) × the elastic forces
            if fn < 0.0:  # tension softens; a compressive normal force is carried whole
                fn *= keep
            ftx *= keep
            fty *= keep
            ftz *= keep
            mn *= keep
            mtx *= keep
            mty *= keep
            mtz *= keep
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
def _bond_block_math(
    n,
    G,
    S,
    s0,
    O,
    dt,
    inv_a,
    c_bend,
    c_twist,
    hdt,
    damped,
    uniform,
    k0,
    ksdt0,
    ktdt0,
    kbdt0,
    sig0,
    tau0,
):
    """The arithmetic of ``_bonds_range`` for ``n`` bonds: their particle data gathered into
    the block ``G`` (row k of bond t at ``G[k * BLOCK_STRIDE + t]``, rows as written by
    ``_bonds_blocked``), their state at ``S[row, s0 + t]`` (rows ``B_LEN0`` ... of the bond state,
    read in place, or a gathered copy of it); results into ``O`` (rows 0-7: F_n, F_t, M_n, M_t
    before damping; 8-16: the ``b_out`` record; 17: 1.0 where the fast path holds). Branch-free,
    three arrays only, so LLVM vectorises it (SIMD over bonds). ``damped`` (ζ > 0): the bond
    damping of rows 13-16 of ``G`` is applied; without it those rows are not read (the test is
    loop-invariant, so the loop is compiled with and without it; -3 % on the reference bulb).

    Fast path: spin angle |θ| < 1e-2 (cos/sin by their Taylor series), tilt ratios p²/|v|² <
    1e-4 (length factor by its Taylor series) and no breakage; the same series and thresholds
    as the scalar code. Any other bond gets 0.0 in row 17 and is redone by ``_bonds_range``.
    """
    for t_ in range(n):
        t = np.uint64(t_)  # unsigned: no wrap-around selects in the vector body
        st = np.uint64(s0) + t
        if uniform:  # loop-invariant: the loop is compiled with and without the rows
            kn = k0
            ksdt = ksdt0
            ktdt = ktdt0
            kbdt = kbdt0
            sig = sig0
            tau = tau0
        else:
            kn = S[np.uint64(B_KN), st]
            ksdt = S[np.uint64(B_KS), st] * dt
            ktdt = S[np.uint64(B_KT), st] * dt
            kbdt = S[np.uint64(B_KB), st] * dt
            sig = S[np.uint64(B_SIGC), st]
            tau = S[np.uint64(B_TAUC), st]
        dx = G[np.uint64(0 * BLOCK_STRIDE) + t]
        dy = G[np.uint64(1 * BLOCK_STRIDE) + t]
        dz = G[np.uint64(2 * BLOCK_STRIDE) + t]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        il = 1.0 / ln
        nx = dx * il
        ny = dy * il
        nz = dz * il
        ai = 0.5 * (ln + G[np.uint64(3 * BLOCK_STRIDE) + t])
        aj = ln - ai
        wix = G[np.uint64(4 * BLOCK_STRIDE) + t]
        wiy = G[np.uint64(5 * BLOCK_STRIDE) + t]
        wiz = G[np.uint64(6 * BLOCK_STRIDE) + t]
        wjx = G[np.uint64(7 * BLOCK_STRIDE) + t]
        wjy = G[np.uint64(8 * BLOCK_STRIDE) + t]
        wjz = G[np.uint64(9 * BLOCK_STRIDE) + t]
        sx = ai * wix + aj * wjx
        sy = ai * wiy + aj * wjy
        sz = ai * wiz + aj * wjz
        vx = G[np.uint64(10 * BLOCK_STRIDE) + t] - (sy * nz - sz * ny)
        vy = G[np.uint64(11 * BLOCK_STRIDE) + t] - (sz * nx - sx * nz)
        vz = G[np.uint64(12 * BLOCK_STRIDE) + t] - (sx * ny - sy * nx)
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
        fx0 = S[np.uint64(B_FT), np.uint64(s0) + t]
        fy0 = S[np.uint64(B_FT + 1), np.uint64(s0) + t]
        fz0 = S[np.uint64(B_FT + 2), np.uint64(s0) + t]
        mx0 = S[np.uint64(B_MT), np.uint64(s0) + t]
        my0 = S[np.uint64(B_MT + 1), np.uint64(s0) + t]
        mz0 = S[np.uint64(B_MT + 2), np.uint64(s0) + t]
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
        fn = -kn * (ln - S[np.uint64(B_LEN0), np.uint64(s0) + t])
        mn = S[np.uint64(B_MN), np.uint64(s0) + t] - ktdt * wn
        rs = sig + fn * inv_a
        rt = tau - abs(mn) * c_twist
        mt2 = (mtx * mtx + mty * mty + mtz * mtz) * (c_bend * c_bend)
        ft2 = (ftx * ftx + fty * fty + ftz * ftz) * (inv_a * inv_a)
        ok = (
            (ln <= S[np.uint64(B_LMAX), np.uint64(s0) + t])
            & (abs(theta) < 1e-2)
            & (rf < 1e-4)
            & (rm < 1e-4)
            & (rs >= 0.0)
            & (rt >= 0.0)
            & (mt2 <= rs * rs)
            & (ft2 <= rt * rt)
        )
        O[np.uint64(0 * BLOCK_STRIDE) + t] = fn
        O[np.uint64(1 * BLOCK_STRIDE) + t] = ftx
        O[np.uint64(2 * BLOCK_STRIDE) + t] = fty
        O[np.uint64(3 * BLOCK_STRIDE) + t] = ftz
        O[np.uint64(4 * BLOCK_STRIDE) + t] = mn
        O[np.uint64(5 * BLOCK_STRIDE) + t] = mtx
        O[np.uint64(6 * BLOCK_STRIDE) + t] = mty
        O[np.uint64(7 * BLOCK_STRIDE) + t] = mtz
        O[np.uint64(17 * BLOCK_STRIDE) + t] = 1.0 if ok else 0.0
        if damped:  # loop-invariant: LLVM compiles the loop twice, once without this
            cn = G[np.uint64(13 * BLOCK_STRIDE) + t]
            cs = G[np.uint64(14 * BLOCK_STRIDE) + t]
            ct = G[np.uint64(15 * BLOCK_STRIDE) + t]
            cb = G[np.uint64(16 * BLOCK_STRIDE) + t]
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
        O[np.uint64(8 * BLOCK_STRIDE) + t] = fx
        O[np.uint64(9 * BLOCK_STRIDE) + t] = fy
        O[np.uint64(10 * BLOCK_STRIDE) + t] = fz
        O[np.uint64(11 * BLOCK_STRIDE) + t] = -ai * qx - mn * nx - mtx
        O[np.uint64(12 * BLOCK_STRIDE) + t] = -ai * qy - mn * ny - mty
        O[np.uint64(13 * BLOCK_STRIDE) + t] = -ai * qz - mn * nz - mtz
        O[np.uint64(14 * BLOCK_STRIDE) + t] = -aj * qx + mn * nx + mtx
        O[np.uint64(15 * BLOCK_STRIDE) + t] = -aj * qy + mn * ny + mty
        O[np.uint64(16 * BLOCK_STRIDE) + t] = -aj * qz + mn * nz + mtz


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
    b_state,
    b_break_t,
    b_break_x,
    b_out,
    bond_par,
    zeta,
    time,
    dt,
):
    """Bonds lo..hi-1, same equations and results (to round-off) as ``_bonds_range``, in the
    fixed windows [b0, b0 + BOND_BLOCK) of the bond list (b0 a multiple of BOND_BLOCK when lo
    is): gather the intact bonds' particle data into a contiguous block, run the vectorised
    ``_bond_block_math`` on it and on their state — read in place from the rows of ``b_state``
    when every bond of the window is intact, else from a gathered copy — and write the new state
    and ``b_out`` records; bonds that break or leave the fast path are redone exactly by
    ``_bonds_range``.

    The block rows are ``BLOCK_STRIDE`` = BOND_BLOCK + 4 doubles apart: with a power-of-two
    stride the row streams fall into the same L1 sets (measured 98 ns/bond instead of 26). A
    bond's result depends only on its window, so not on where the list is split (callers split
    at multiples of BOND_BLOCK) nor on the thread count.
    """
    # softening bonds (λ > 1): a bond below its strength is elastic, the same equations as the
    # brittle bond's, so it stays on the fast path; one the block flags (past its strength)
    # and one already damaged (κ > 1) go through ``_bonds_range``, which knows the damage
    soft = bond_par.shape[0] > 10 and bond_par[10] > 1.0
    G = np.empty(17 * BLOCK_STRIDE)
    if zeta <= 0.0:  # no bond damping: rows 13-16 (damping coefficients) stay zero
        G[13 * BLOCK_STRIDE : 17 * BLOCK_STRIDE] = 0.0
    O = np.empty(18 * BLOCK_STRIDE)
    C = np.empty((BOND_ROWS, BLOCK_STRIDE))  # the state of a window with broken bonds
    idx = np.empty(BOND_BLOCK, dtype=np.int64)
    area = bond_par[0]
    jpol = bond_par[1]
    rb = bond_par[2]
    uniform = bond_par[3] != 0.0
    inv_a = 1.0 / area
    c_bend = rb / (0.5 * jpol)
    c_twist = rb / jpol
    for b0 in range(lo, hi, BOND_BLOCK):
        b1 = min(b0 + BOND_BLOCK, hi)
        n = np.int64(0)  # not the literal 0: that would compile _bond_block_math twice
        u = np.uint64(0)  # n, unsigned: a signed index costs a wrap-around test per store
        for b_ in range(b0, b1):
            b = np.uint64(b_)  # unsigned indices: no negative-index wrap-around code
            if soft and b_intact[b] and b_state[B_KAPPA, b] > 1.0:
                _bonds_range(
                    b_,
                    b_ + 1,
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
                    b_state,
                    b_break_t,
                    b_break_x,
                    b_out,
                    bond_par,
                    zeta,
                    time,
                    dt,
                )
            elif b_intact[b]:
                i = np.uint64(b_i[b])
                j = np.uint64(b_j[b])
                idx[u] = b_
                G[np.uint64(0 * BLOCK_STRIDE) + u] = x[j, 0] - x[i, 0]
                G[np.uint64(1 * BLOCK_STRIDE) + u] = x[j, 1] - x[i, 1]
                G[np.uint64(2 * BLOCK_STRIDE) + u] = x[j, 2] - x[i, 2]
                G[np.uint64(3 * BLOCK_STRIDE) + u] = r[i] - r[j]
                G[np.uint64(4 * BLOCK_STRIDE) + u] = w[i, 0]
                G[np.uint64(5 * BLOCK_STRIDE) + u] = w[i, 1]
                G[np.uint64(6 * BLOCK_STRIDE) + u] = w[i, 2]
                G[np.uint64(7 * BLOCK_STRIDE) + u] = w[j, 0]
                G[np.uint64(8 * BLOCK_STRIDE) + u] = w[j, 1]
                G[np.uint64(9 * BLOCK_STRIDE) + u] = w[j, 2]
                G[np.uint64(10 * BLOCK_STRIDE) + u] = v[j, 0] - v[i, 0]
                G[np.uint64(11 * BLOCK_STRIDE) + u] = v[j, 1] - v[i, 1]
                G[np.uint64(12 * BLOCK_STRIDE) + u] = v[j, 2] - v[i, 2]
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
                    if uniform:
                        kn = bond_par[4]
                        ks = bond_par[5]
                        kt = bond_par[6]
                        kb = bond_par[7]
                    else:
                        kn = b_state[B_KN, b]
                        ks = b_state[B_KS, b]
                        kt = b_state[B_KT, b]
                        kb = b_state[B_KB, b]
                    G[np.uint64(13 * BLOCK_STRIDE) + u] = 2.0 * zeta * math.sqrt(kn * ms)
                    G[np.uint64(14 * BLOCK_STRIDE) + u] = 2.0 * zeta * math.sqrt(ks * ms)
                    G[np.uint64(15 * BLOCK_STRIDE) + u] = 2.0 * zeta * math.sqrt(kt * js)
                    G[np.uint64(16 * BLOCK_STRIDE) + u] = 2.0 * zeta * math.sqrt(kb * js)
                n += 1
                u += np.uint64(1)
        if n == 0:
            continue
        whole = n == b1 - b0
        if whole:  # every bond of the window intact: its state is read where it lies
            S = b_state
            s0 = b0
        else:
            for k_ in range(BOND_ROWS):
                k = np.uint64(k_)
                for t in range(n):
                    C[k, np.uint64(t)] = b_state[k, np.uint64(idx[t])]
            S = C
            s0 = 0
        _bond_block_math(
            n,
            G,
            S,
            s0,
            O,
            dt,
            inv_a,
            c_bend,
            c_twist,
            0.5 * dt,
            zeta > 0.0,
            uniform,
            bond_par[4],
            bond_par[5] * dt,
            bond_par[6] * dt,
            bond_par[7] * dt,
            bond_par[8],
            bond_par[9],
        )
        n_ok = 0.0
        for t in range(n):
            n_ok += O[np.uint64(17 * BLOCK_STRIDE) + np.uint64(t)]
        if whole and n_ok == n:  # the common case: row copies, vectorised
            _copy_row(b_state, B_FN, b0, O, 0, n)
            _copy_row(b_state, B_FT, b0, O, 1, n)
            _copy_row(b_state, B_FT + 1, b0, O, 2, n)
            _copy_row(b_state, B_FT + 2, b0, O, 3, n)
            _copy_row(b_state, B_MN, b0, O, 4, n)
            _copy_row(b_state, B_MT, b0, O, 5, n)
            _copy_row(b_state, B_MT + 1, b0, O, 6, n)
            _copy_row(b_state, B_MT + 2, b0, O, 7, n)
            for t_ in range(n):
                t = np.uint64(t_)
                e = np.uint64(b0) + t
                for k_ in range(9):
                    k = np.uint64(k_)
                    b_out[e, k] = O[(np.uint64(8) + k) * np.uint64(BLOCK_STRIDE) + t]
            continue
        for t_ in range(n):
            t = np.uint64(t_)
            e = b0 + t_ if whole else idx[t]
            if O[np.uint64(17 * BLOCK_STRIDE) + t] != 0.0:
                u = np.uint64(e)
                for k_ in range(8):  # new F_n, F_t, M_n, M_t: O rows 0-7 in that order
                    k = np.uint64(k_)
                    b_state[_STATE_ROW[k], u] = O[k * np.uint64(BLOCK_STRIDE) + t]
                for k_ in range(9):
                    k = np.uint64(k_)
                    b_out[u, k] = O[(np.uint64(8) + k) * np.uint64(BLOCK_STRIDE) + t]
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
                    b_state,
                    b_break_t,
                    b_break_x,
                    b_out,
                    bond_par,
                    zeta,
                    time,
                    dt,
                )


@njit(cache=True, inline="always")
def _copy_row(dst, row, d0, src, k, n):
    """dst[row, d0 : d0 + n] = src[k * BLOCK_STRIDE : k * BLOCK_STRIDE + n] (one loop LLVM
    vectorises; a slice assignment would allocate views)."""
    r = np.uint64(row)
    for t_ in range(n):
        t = np.uint64(t_)  # unsigned: a signed index stops LLVM vectorising (3x slower)
        dst[r, np.uint64(d0) + t] = src[np.uint64(k * BLOCK_STRIDE) + t]


@njit(cache=True, inline="always")
def _block_start(ch, nch, nb):
    """First bond of chunk ``ch`` of ``nch``: ch·nb/nch rounded down to a multiple of
    BOND_BLOCK (``nb`` for ch = nch), so that bond blocks do not depend on the chunking."""
    if ch >= nch:
        return nb
    return (ch * nb // nch) // BOND_BLOCK * BOND_BLOCK
