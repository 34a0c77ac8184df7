"""The vectorised bond update (``_bonds_blocked``) against the scalar reference loop
(``_bonds_range``): the same equations, so the same numbers to round-off, for intact, already
broken, breaking and fast-spinning bonds (the latter two leave the fast path and are redone by
the scalar code); and results that do not depend on where the bond list is split."""

from __future__ import annotations

import numpy as np

from demcal.engine.kernels import bonds as K


def _bond_system(seed: int = 7, n: int = 60, nb: int = 300, broken_from: int = 0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 0.01, (n, 3))
    v = rng.normal(0.0, 0.05, (n, 3))
    w = rng.normal(0.0, 20.0, (n, 3))
    r = rng.uniform(0.9e-3, 1.1e-3, n)
    mass = 1040.0 * 4.0 / 3.0 * np.pi * r**3
    inertia = 0.4 * mass * r**2
    fixed = np.zeros(n, dtype=np.bool_)
    fixed[0] = True
    b_i = rng.integers(0, n // 2, nb)
    b_j = rng.integers(n // 2, n, nb)
    order = np.lexsort((b_j, b_i))
    b_i, b_j = b_i[order].astype(np.int64), b_j[order].astype(np.int64)
    ln = np.linalg.norm(x[b_j] - x[b_i], axis=1)
    b_len0 = ln * rng.uniform(0.95, 1.05, nb)
    b_lmax = np.full(nb, np.inf)
    b_lmax[3::11] = 0.99 * ln[3::11]  # break_on_separation: these separate in this step
    b_intact = np.ones(nb, dtype=np.bool_)
    b_intact[broken_from::17] = False  # broken before this step
    b_ft = rng.normal(0.0, 1e-3, (nb, 3))
    b_mt = rng.normal(0.0, 1e-7, (nb, 3))
    b_ft[::5] = 0.0  # fresh bonds: zero shear history
    b_mt[::7] = 0.0
    b_fn = np.zeros(nb)
    b_mn = rng.normal(0.0, 1e-7, nb)
    w[3] = (4.0e4, -3.0e4, 2.0e4)  # |θ| = |ω·n| dt / 2 > 1e-2: the exact (cos, sin) path
    b_state = np.zeros((K.BOND_ROWS, nb))
    b_state[K.B_LEN0], b_state[K.B_LMAX] = b_len0, b_lmax
    b_state[K.B_FN], b_state[K.B_MN] = b_fn, b_mn
    b_state[K.B_FT : K.B_FT + 3], b_state[K.B_MT : K.B_MT + 3] = b_ft.T, b_mt.T
    arrays = dict(
        x=x, v=v, w=w, r=r, mass=mass, inertia=inertia, fixed=fixed, b_i=b_i, b_j=b_j,
        b_intact=b_intact, b_state=b_state,
        b_break_t=np.full(nb, np.nan), b_break_x=np.full((nb, 3), np.nan),
        b_out=np.zeros((nb, 9)),
    )  # fmt: skip
    # S_n, S_t in N/m^3 times A, J as the engine forms them, each bond its own (bond classes:
    # ±30 % around 1.4e8 / 0.45e8); σ_c, τ_c around 2e4 Pa, low enough that some break
    rb = 1.0e-3
    area = np.pi * rb**2
    jpol = 0.5 * np.pi * rb**4
    sn = 1.4e8 * rng.uniform(0.7, 1.3, nb)
    st = 0.45e8 * rng.uniform(0.7, 1.3, nb)
    b_state[K.B_KN], b_state[K.B_KS] = sn * area, st * area
    b_state[K.B_KT], b_state[K.B_KB] = st * jpol, sn * 0.5 * jpol
    b_state[K.B_SIGC] = 2.0e4 * rng.uniform(0.7, 1.3, nb)
    b_state[K.B_TAUC] = 2.0e4 * rng.uniform(0.7, 1.3, nb)
    # bond_par = [A, J, R_B, uniform, k_n, k_s, k_t, k_b, σ_c, τ_c]: per-bond rows here
    scalars = (np.array([area, jpol, rb, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),)
    return arrays, scalars


def _run(fn_ranges, arrays, scalars, zeta, dt=1e-6, time=0.5):
    a = {k: np.copy(v) for k, v in arrays.items()}
    for fn, lo, hi in fn_ranges:
        fn(lo, hi, *a.values(), *scalars, zeta, time, dt)
    return a


def test_blocked_bonds_match_scalar_loop():
    # broken bonds in every window (state copied) / only from the third window on (the first
    # two windows read their state in place)
    for broken_from in (0, 2 * K.BOND_BLOCK + 1):
        _check_blocked_against_scalar(*_bond_system(broken_from=broken_from))


def _check_blocked_against_scalar(arrays, scalars):
    nb = arrays["b_i"].shape[0]
    for zeta in (0.0, 0.3):
        ref = _run([(K._bonds_range, 0, nb)], arrays, scalars, zeta)
        new = _run([(K._bonds_blocked, 0, nb)], arrays, scalars, zeta)
        # the test system exercises every path: broken before, breaking now, intact
        broke_now = arrays["b_intact"] & ~ref["b_intact"]
        assert broke_now.sum() > 5 and ref["b_intact"].sum() > nb // 2
        # every bond stretched past its separation limit broke (and the same in both paths)
        sep = np.zeros(nb, dtype=bool)
        sep[3::11] = True
        assert not np.any(ref["b_intact"][sep]) and np.any(arrays["b_intact"][sep])
        np.testing.assert_array_equal(new["b_intact"], ref["b_intact"])
        np.testing.assert_array_equal(new["b_break_t"], ref["b_break_t"])
        np.testing.assert_allclose(new["b_break_x"], ref["b_break_x"], rtol=0, atol=1e-15)
        ok = ref["b_intact"]
        rows = {"b_fn": [K.B_FN], "b_ft": [4, 5, 6], "b_mn": [K.B_MN], "b_mt": [7, 8, 9]}
        for k in ("b_fn", "b_ft", "b_mn", "b_mt", "b_out"):
            if k != "b_out":
                assert rows[k][0] == getattr(K, "B_" + k[2:].upper())
                new[k] = new["b_state"][rows[k]].T
                ref[k] = ref["b_state"][rows[k]].T
            scale = np.max(np.abs(ref[k][ok]))
            # same equations; the fast path computes the length factor as p²/|F|² instead of
            # p²|M|²/(|F|²|M|²): round-off only
            np.testing.assert_allclose(new[k][ok], ref[k][ok], rtol=0, atol=1e-13 * scale)


def test_blocked_bonds_independent_of_split():
    """Blocks start at multiples of BOND_BLOCK (as forces_fused splits the list), so any split
    at block starts gives bit-identical results."""
    arrays, scalars = _bond_system(nb=3 * K.BOND_BLOCK + 41)
    nb = arrays["b_i"].shape[0]
    whole = _run([(K._bonds_blocked, 0, nb)], arrays, scalars, 0.0)
    for nch in (2, 3, 8):
        cuts = [K._block_start(c, nch, nb) for c in range(nch + 1)]
        parts = _run(
            [(K._bonds_blocked, cuts[c], cuts[c + 1]) for c in range(nch)], arrays, scalars, 0.0
        )
        for k in whole:
            np.testing.assert_array_equal(parts[k], whole[k])


def test_blocked_bonds_whole_windows_match_scalar_loop():
    """Every bond intact and none leaving the fast path (strong bonds, slow spin): each window's
    new state is copied back row by row (the common case of a loaded specimen)."""
    arrays, scalars = _bond_system(nb=2 * K.BOND_BLOCK + 17, broken_from=10**6)
    arrays["w"][3] = 0.0  # no fast spin
    arrays["b_state"][K.B_LMAX] = np.inf
    arrays["b_state"][K.B_SIGC] = arrays["b_state"][K.B_TAUC] = 1.0e12  # strong bonds
    nb = arrays["b_i"].shape[0]
    ref = _run([(K._bonds_range, 0, nb)], arrays, scalars, 0.0)
    new = _run([(K._bonds_blocked, 0, nb)], arrays, scalars, 0.0)
    assert ref["b_intact"].all() and new["b_intact"].all()
    for k in ("b_state", "b_out"):
        scale = np.max(np.abs(ref[k][np.isfinite(ref[k])]))
        np.testing.assert_allclose(new[k], ref[k], rtol=0, atol=1e-13 * scale)
    # the rows the update writes did change (the test would pass on a no-op otherwise)
    assert np.all(new["b_state"][K.B_FT] != arrays["b_state"][K.B_FT])


def test_uniform_constants_give_the_bits_of_equal_rows():
    """A homogeneous network (bond_par[3] = 1: the kernels read the shared constants, no rows)
    gives exactly the numbers of the same constants written into every bond's rows."""
    arrays, (bp,) = _bond_system()
    nb = arrays["b_i"].shape[0]
    bs = arrays["b_state"]
    area, jpol = bp[0], bp[1]
    shared = [1.4e8 * area, 0.45e8 * area, 0.45e8 * jpol, 1.4e8 * 0.5 * jpol, 2.0e4, 2.0e4]
    for r, v in zip((K.B_KN, K.B_KS, K.B_KT, K.B_KB, K.B_SIGC, K.B_TAUC), shared):
        bs[r] = v
    uni = bp.copy()
    uni[3] = 1.0
    uni[4:] = shared
    for zeta in (0.0, 0.3):
        for fn in (K._bonds_range, K._bonds_blocked):
            rows = _run([(fn, 0, nb)], arrays, (bp,), zeta)
            flag = _run([(fn, 0, nb)], arrays, (uni,), zeta)
            assert (~rows["b_intact"]).sum() > (~arrays["b_intact"]).sum()  # some broke now
            for k in rows:
                np.testing.assert_array_equal(flag[k], rows[k])


def test_softening_bonds_blocked_match_scalar_loop():
    """Softening bonds (bond_par[10] = λ = 3): the blocked path keeps the elastic ones and hands
    the damaged (κ > 1) and the newly overloaded ones to the scalar loop, so both paths give
    the same damage history, breaks and transmitted forces; some bonds soften without breaking
    (1 < κ < λ), and their forces are (1 − D) of the elastic ones."""
    arrays, (bp,) = _bond_system(broken_from=10**6)
    nb = arrays["b_i"].shape[0]
    soft = np.concatenate([bp, [3.0]])
    # a damage history on some bonds (as after earlier steps)
    arrays["b_state"][K.B_KAPPA, 1::9] = 1.7
    for zeta in (0.0, 0.3):
        ref = _run([(K._bonds_range, 0, nb)], arrays, (soft,), zeta)
        new = _run([(K._bonds_blocked, 0, nb)], arrays, (soft,), zeta)
        brittle = _run([(K._bonds_range, 0, nb)], arrays, (bp,), zeta)
        np.testing.assert_array_equal(new["b_intact"], ref["b_intact"])
        np.testing.assert_array_equal(new["b_state"][K.B_KAPPA], ref["b_state"][K.B_KAPPA])
        ok = ref["b_intact"]
        scale = np.max(np.abs(ref["b_out"][ok]))
        np.testing.assert_allclose(new["b_out"][ok], ref["b_out"][ok], rtol=0, atol=1e-13 * scale)
        kap = ref["b_state"][K.B_KAPPA]
        damaged = ok & (kap > 1.0)
        # fewer bonds break than with the brittle law, and some carry load while damaged
        assert ref["b_intact"].sum() > brittle["b_intact"].sum()
        assert damaged.sum() > 5 and np.all(kap[damaged] < 3.0)
    # without damping the transmitted shear force is (1 − D) × the stored elastic one
    ref = _run([(K._bonds_range, 0, nb)], arrays, (soft,), 0.0)
    kap = ref["b_state"][K.B_KAPPA]
    d = ref["b_intact"] & (kap > 1.0)
    keep = (3.0 - kap[d]) / (2.0 * kap[d])
    bs = ref["b_state"]
    i, j = arrays["b_i"][d], arrays["b_j"][d]
    nvec = arrays["x"][j] - arrays["x"][i]
    nvec /= np.linalg.norm(nvec, axis=1)[:, None]
    f = ref["b_out"][d, :3]
    f_t = f - np.sum(f * nvec, axis=1)[:, None] * nvec
    np.testing.assert_allclose(f_t, keep[:, None] * bs[K.B_FT : K.B_FT + 3, d].T, atol=1e-12)
