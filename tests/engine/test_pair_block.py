"""The vectorised pair update (``_pairs_blocked``) against the scalar reference loop
(``_pairs_range``): the same contact law (Hertz–Mindlin, Coulomb cap, EPSD rolling spring), so
the same numbers to round-off, for pairs apart, touching, sliding and rolling on the cap, fixed
spheres and two materials; and results that do not depend on where the particle range is
split (the blocks are padded to a fixed number of lanes)."""

from __future__ import annotations

import numpy as np

from demcal.engine.kernels import contacts as K


def _pair_system(seed: int = 3, n: int = 400):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 0.012, (n, 3))
    r = rng.uniform(0.9e-3, 1.1e-3, n)
    v = rng.normal(0.0, 0.05, (n, 3))
    w = rng.normal(0.0, 30.0, (n, 3))
    mass = 1040.0 * 4.0 / 3.0 * np.pi * r**3
    inertia = 0.4 * mass * r**2
    fixed = np.zeros(n, dtype=np.bool_)
    fixed[::37] = True
    mat = (np.arange(n) % 2).astype(np.int64)
    # half neighbour list: every pair closer than 1.2 (r_i + r_j), sorted by i then j
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    near = (d < 1.2 * (r[:, None] + r[None, :])) & (np.arange(n)[:, None] < np.arange(n)[None, :])
    ii, jj = np.nonzero(near)
    c_ptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(c_ptr, ii + 1, 1)
    c_ptr = np.cumsum(c_ptr)
    m = ii.size
    hist = rng.normal(0.0, 1e-6, (m, K.HIST_COLUMNS))
    hist[:, 3:] = rng.normal(0.0, 1e-8, (m, 3))
    hist[::4] = 0.0  # fresh contacts
    hist[1::9, 0:3] = rng.normal(0.0, 1e-4, (hist[1::9].shape[0], 3))  # far past the cap
    hist[2::7, 3:] = rng.normal(0.0, 1e-3, (hist[2::7].shape[0], 3))  # past the rolling cap
    act = (rng.uniform(size=m) < 0.5).astype(np.uint8)
    hist[act == 0] = 0.0  # the engine's invariant: a pair that did not touch holds no history
    arrays = dict(
        x=x, v=v, w=w, r=r, inertia=inertia, fixed=fixed, mat=mat, c_ptr=c_ptr,
        c_j=jj.astype(np.int64), c_hist=hist, c_act=act, c_out=np.zeros((m, 9)),
    )  # fmt: skip
    e = np.array([7.93e6, 5.0e6])
    nu = np.array([0.373, 0.47])
    estar = 1.0 / ((1 - nu[:, None] ** 2) / e[:, None] + (1 - nu[None, :] ** 2) / e[None, :])
    g = e / (2 * (1 + nu))
    gstar = 1.0 / ((2 - nu[:, None]) / g[:, None] + (2 - nu[None, :]) / g[None, :])
    beta = np.full((2, 2), -0.3)
    mus = np.array([[0.5, 0.6], [0.6, 0.3]])
    mur = np.array([[0.05, 0.14], [0.14, 0.0]])  # one material pair without rolling friction
    tables = (estar, gstar, beta, mus, mur)
    return arrays, tables, mass


def _run(fn_ranges, arrays, tables, mass, clip=True, roll=K.ROLL_EPSD, dt=1e-6):
    a = {k: np.copy(v) for k, v in arrays.items()}
    for fn, lo, hi in fn_ranges:
        fn(lo, hi, *a.values(), *tables, roll, clip, mass, dt)
    return a


def _on_caps(a, tables, on):
    """Touching pairs whose friction force and rolling moment sit on their caps."""
    _estar, _gstar, _beta, mus, mur = tables
    i = np.repeat(np.arange(a["x"].shape[0]), np.diff(a["c_ptr"]))[on]
    j = a["c_j"][on]
    d = a["x"][j] - a["x"][i]
    nrm = d / np.linalg.norm(d, axis=1)[:, None]
    f = a["c_out"][on, :3]
    fn = np.sum(f * nrm, axis=1)
    ft = np.linalg.norm(f - fn[:, None] * nrm, axis=1)
    mi, mj = a["mat"][i], a["mat"][j]
    rr = 0.5 * (a["r"][i] + a["r"][j])
    slid = np.isclose(ft, mus[mi, mj] * fn, rtol=1e-9) & (fn > 0)
    mr = np.linalg.norm(a["c_hist"][on, 3:], axis=1)
    rolled = np.isclose(mr, mur[mi, mj] * fn * rr, rtol=1e-9) & (fn > 0) & (mur[mi, mj] > 0)
    return int(slid.sum()), int(rolled.sum())


def test_blocked_pairs_match_scalar_loop():
    arrays, tables, mass = _pair_system()
    n = arrays["x"].shape[0]
    for clip in (True, False):
        ref = _run([(K._pairs_range, 0, n)], arrays, tables, mass, clip)
        new = _run([(K._pairs_blocked, 0, n)], arrays, tables, mass, clip)
        np.testing.assert_array_equal(new["c_act"], ref["c_act"])
        on = ref["c_act"].astype(bool)
        # the system has every case: apart with and without history, touching, sliding
        assert 100 < on.sum() < on.size - 100
        assert np.any(~on & arrays["c_act"].astype(bool))
        if clip:  # sliding (|F_t| = μ_s F_n) and rolling on the cap (|M_r| = μ_r F_n R_r)
            slid, rolled = _on_caps(ref, tables, on)
            assert slid > 10 and rolled > 10
        for k in ("c_out", "c_hist"):
            scale = np.max(np.abs(ref[k][on]), axis=0)
            np.testing.assert_allclose(new[k], ref[k], rtol=0, atol=1e-12 * np.max(scale))
        # pairs apart carry no history, in both
        assert not np.any(new["c_hist"][~on])


def test_blocked_pairs_independent_of_split():
    """A contact's numbers do not depend on which block it falls in, so any split of the
    particle range (as forces_fused makes per thread count) gives bit-identical results."""
    arrays, tables, mass = _pair_system(seed=5)
    n = arrays["x"].shape[0]
    whole = _run([(K._pairs_blocked, 0, n)], arrays, tables, mass)
    for nch in (2, 3, 8, 16):
        cuts = [c * n // nch for c in range(nch + 1)]
        parts = _run(
            [(K._pairs_blocked, cuts[c], cuts[c + 1]) for c in range(nch)], arrays, tables, mass
        )
        for k in whole:
            np.testing.assert_array_equal(parts[k], whole[k])


def test_cdt_rolling_runs_the_scalar_kernel():
    arrays, tables, mass = _pair_system(seed=8)
    n = arrays["x"].shape[0]
    ref = _run([(K._pairs_range, 0, n)], arrays, tables, mass, roll=K.ROLL_CDT)
    new = _run([(K._pairs_blocked, 0, n)], arrays, tables, mass, roll=K.ROLL_CDT)
    for k in ref:
        np.testing.assert_array_equal(new[k], ref[k])


def test_block_lanes_do_not_depend_on_position_or_block_size():
    """The padding argument in numbers: a contact's results are the same bits in any lane of a
    block of 64 and in a block of 16 (no lane runs other instructions)."""
    rng = np.random.default_rng(11)
    m = K.PAIR_BLOCK
    S = K.PAIR_STRIDE
    rows = np.zeros((K._PAIR_IN, m))
    r = rng.uniform(0.9e-3, 1.1e-3, (2, m))
    d = rng.normal(size=(3, m))
    d *= (0.97 * (r[0] + r[1]) / np.linalg.norm(d, axis=0))[None, :]  # 3 % overlap
    rows[0:3], rows[3], rows[4] = d, r[0], r[1]
    rows[5:11] = rng.normal(0.0, 0.05, (6, m))  # v_i, v_j
    rows[11:17] = rng.normal(0.0, 30.0, (6, m))  # ω_i, ω_j
    rows[17:20] = rng.normal(0.0, 1e-6, (3, m))
    rows[20:23] = rng.normal(0.0, 1e-7, (3, m))
    rows[17:20, ::5] = rng.normal(0.0, 1e-4, (3, rows[17, ::5].size))  # sliding
    rows[23], rows[24], rows[25] = 4.6e6, 1.7e6, -0.3
    rows[26], rows[27], rows[28] = 0.5, 0.05, 2.0e-6

    def run(cols, n):
        G = np.zeros(K._PAIR_IN * S)
        for k in range(K._PAIR_IN):
            G[k * S : k * S + n] = rows[k, cols]
        O = np.zeros(K._PAIR_OUT * S)
        K._pair_block_math(np.int64(n), G, O, 1e-6, True)
        return np.array([O[k * S : k * S + n] for k in range(K._PAIR_OUT)])

    ref = run(np.arange(m), m)
    assert np.all(np.isfinite(ref)) and np.any(ref[0] != 0.0)
    rev = run(np.arange(m)[::-1], m)
    np.testing.assert_array_equal(rev[:, ::-1], ref)
    for start in (0, 16, 48):
        part = run(np.arange(start, start + K.PAIR_LANES), K.PAIR_LANES)
        np.testing.assert_array_equal(part, ref[:, start : start + K.PAIR_LANES])
