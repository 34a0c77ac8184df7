"""Neighbour search: cell lists, the half pair list, history hand-over between lists, the
transposed list, and the sphere–triangle candidate lists of the walls.

Called from Python at list rebuilds (``Simulation._rebuild_lists``), never inside the step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from demcal.engine.kernels.walls import _tri_closest

#: the 13 neighbour cells after a cell, (dx, dy, dz) lexicographically > (0, 0, 0)
_HALF = np.array(
    [(1, dy, dz) for dy in (-1, 0, 1) for dz in (-1, 0, 1)]
    + [(0, 1, -1), (0, 1, 0), (0, 1, 1), (0, 0, 1)],
    dtype=np.int64,
)


@njit(cache=True)
def _cell_hash(ix, iy, iz, mask):
    """Bucket of cell (ix, iy, iz) in a table of mask + 1 (a power of two) buckets."""
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
    return h & mask


@njit(cache=True)
def _cell_before(cell, p, q):
    """True if the cell of sphere p comes before that of sphere q (lexicographic)."""
    for c in range(3):
        if cell[p, c] != cell[q, c]:
            return cell[p, c] < cell[q, c]
    return False


@njit(cache=True)
def _sorted_cells(x, h):
    """The spheres sorted by cell of edge ``h`` (m), cell (ix, iy, iz) = ⌊(x − x_min)/h⌋
    and the occupied cells in a hash table.

    Returns ``order`` (sphere of each sorted place), ``cell_xyz`` and ``cell_start`` (the
    occupied cells, each a run ``order[cell_start[c]:cell_start[c + 1]]``), ``bucket_cell``
    (CSR: the cells of hash bucket b are ``bucket_cell[b]..bucket_cell[b + 1]``) and the bucket
    mask. The table has the next power of two ≥ 2 n buckets whatever the system's extent, so a
    fragment flown far from the specimen costs nothing (a dense grid over the bounding box would
    need either ~extent³ cells or cells so large that the search turns quadratic)."""
    n = x.shape[0]
    lo = np.empty(3)
    for c in range(3):
        lo[c] = x[0, c]
    for p in range(n):
        for c in range(3):
            if x[p, c] < lo[c]:
                lo[c] = x[p, c]
    nb = 1
    while nb < 2 * n:
        nb *= 2
    mask = nb - 1
    cell = np.empty((n, 3), dtype=np.int64)
    bucket = np.empty(n, dtype=np.int64)
    for p in range(n):
        for c in range(3):
            cell[p, c] = int((x[p, c] - lo[c]) / h)
        bucket[p] = _cell_hash(cell[p, 0], cell[p, 1], cell[p, 2], mask)
    start = np.zeros(nb + 1, dtype=np.int64)
    for p in range(n):
        start[bucket[p] + 1] += 1
    for b in range(nb):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for p in range(n):
        order[fill[bucket[p]]] = p
        fill[bucket[p]] += 1
    # within a bucket (a few spheres), sort by cell: each cell's spheres become one run
    for b in range(nb):
        for a in range(start[b] + 1, start[b + 1]):
            p = order[a]
            q = a - 1
            while q >= start[b] and _cell_before(cell, p, order[q]):
                order[q + 1] = order[q]
                q -= 1
            order[q + 1] = p
    cell_xyz = np.empty((n, 3), dtype=np.int64)
    cell_start = np.empty(n + 1, dtype=np.int64)
    bucket_cell = np.zeros(nb + 1, dtype=np.int64)
    nc = 0
    for a in range(n):
        p = order[a]
        q = order[a - 1] if a > 0 else p
        if (
            a == 0
            or cell[p, 0] != cell[q, 0]
            or cell[p, 1] != cell[q, 1]
            or cell[p, 2] != cell[q, 2]
        ):
            for c in range(3):
                cell_xyz[nc, c] = cell[p, c]
            cell_start[nc] = a
            bucket_cell[bucket[p] + 1] += 1
            nc += 1
    cell_start[nc] = n
    for b in range(nb):
        bucket_cell[b + 1] += bucket_cell[b]
    return order, cell_xyz[:nc], cell_start[: nc + 1], bucket_cell, mask


@njit(cache=True)
def find_pairs(x, reach, extra):
    """Half neighbour list (CSR, j > i, j ascending within a row) of every pair with
    |x_j − x_i| < reach_i + reach_j + extra, by cell lists of edge 2 max(reach) + extra.

    The spheres are sorted by cell (:func:`_sorted_cells`); each occupied cell is paired with
    itself and with the 13 neighbour cells after it (a half stencil: each pair of cells once,
    found through the hash table, so no per-sphere test of whom a bucket holds), and every
    sphere pair of a cell pair is tested, the pair kept branch-free. Cost O(n), independent of
    how far the spheres spread."""
    n = x.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    if n == 0:
        return ptr, np.empty(0, dtype=np.int64)
    rmax = 0.0
    for p in range(n):
        if reach[p] > rmax:
            rmax = reach[p]
    h = 2.0 * rmax + extra
    if not h > 0.0:
        h = 1.0
    order, cell_xyz, cell_start, bucket_cell, mask = _sorted_cells(x, h)
    nc = cell_xyz.shape[0]
    # pass 1: each cell's neighbours after it (half stencil) and the number of tests
    nbr = np.full((nc, 13), -1, dtype=np.int64)
    tests = np.empty(nc, dtype=np.int64)
    for c in range(nc):
        na = cell_start[c + 1] - cell_start[c]
        tests[c] = na * (na - 1) // 2
        for o in range(13):
            jx = cell_xyz[c, 0] + _HALF[o, 0]
            jy = cell_xyz[c, 1] + _HALF[o, 1]
            jz = cell_xyz[c, 2] + _HALF[o, 2]
            b = _cell_hash(jx, jy, jz, mask)
            for e in range(bucket_cell[b], bucket_cell[b + 1]):
                if cell_xyz[e, 0] == jx and cell_xyz[e, 1] == jy and cell_xyz[e, 2] == jz:
                    nbr[c, o] = e
                    tests[c] += na * (cell_start[e + 1] - cell_start[e])
    # pass 2: every test, its pair kept (branch-free) when the spheres are in reach
    xs = np.empty((n, 3))
    rs = np.empty(n)
    for a in range(n):
        p = order[a]
        xs[a, 0] = x[p, 0]
        xs[a, 1] = x[p, 1]
        xs[a, 2] = x[p, 2]
        rs[a] = reach[p]
    cap = 8 * n + 16  # the store of every test: grown (x2) before a cell that would overflow it
    tmp_i = np.empty(cap, dtype=np.int64)
    tmp_j = np.empty(cap, dtype=np.int64)
    m = 0
    for c in range(nc):
        if m + tests[c] > cap:
            while m + tests[c] > cap:
                cap *= 2
            ni = np.empty(cap, dtype=np.int64)
            nj = np.empty(cap, dtype=np.int64)
            for q in range(m):  # (a loop: a slice copy compiles
                ni[q] = tmp_i[q]  # Numba's shape-error machinery, ~5 s)
                nj[q] = tmp_j[q]
            tmp_i = ni
            tmp_j = nj
        a0 = cell_start[c]
        a1 = cell_start[c + 1]
        for o in range(14):
            if o == 0:
                c2 = c
            else:
                c2 = nbr[c, o - 1]
                if c2 < 0:
                    continue
            s0 = cell_start[c2]
            s1 = cell_start[c2 + 1]
            for a in range(a0, a1):
                xi = xs[a, 0]
                yi = xs[a, 1]
                zi = xs[a, 2]
                ri = rs[a]
                i = order[a]
                t0 = a + 1 if o == 0 else s0
                for t in range(t0, s1):
                    dx_ = xs[t, 0] - xi
                    dy_ = xs[t, 1] - yi
                    dz_ = xs[t, 2] - zi
                    rr = ri + rs[t] + extra
                    j = order[t]
                    tmp_i[m] = min(i, j)
                    tmp_j[m] = max(i, j)
                    m += 1 if dx_ * dx_ + dy_ * dy_ + dz_ * dz_ < rr * rr else 0
    count = np.zeros(n + 1, dtype=np.int64)
    for q in range(m):
        count[tmp_i[q] + 1] += 1
    for i in range(n):
        ptr[i + 1] = ptr[i] + count[i + 1]
    cj = np.empty(m, dtype=np.int64)
    fill = ptr[:-1].copy()
    for q in range(m):
        i = tmp_i[q]
        cj[fill[i]] = tmp_j[q]
        fill[i] += 1
    for i in range(n):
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
def wall_candidates(x, r, extra, tri_v, tri_mesh, mesh_pose, tri_lo, tri_hi):
    """For each particle the triangles nearer than R + extra (CSR over particles, ascending
    triangle id). Triangle AABBs (``tri_lo``/``tri_hi``, in the mesh's own frame) reject first:
    the sphere centre is taken into that frame, x0 = Rᵀ (x − T).

    One serial pass that appends (sphere, triangle) in that order, so the list is CSR as it
    grows. (It was a parallel count pass and a parallel fill pass: the same lists, 0.2 ms
    instead of 0.35 ms on the half bulb's 28 blade and base triangles, but 3.9 s of a cold
    start's compilation instead of 1: docs/engine.md, "The pair search by cell pairs".)"""
    n = x.shape[0]
    nt = tri_v.shape[0]
    count = np.zeros(n, dtype=np.int64)
    ptr = np.zeros(n + 1, dtype=np.int64)
    cap = n + 16
    tri = np.empty(cap, dtype=np.int64)
    m = 0
    for p in range(n):
        reach = r[p] + extra
        for t in range(nt):
            g = tri_mesh[t]
            ux = x[p, 0] - mesh_pose[g, 9]
            uy = x[p, 1] - mesh_pose[g, 10]
            uz = x[p, 2] - mesh_pose[g, 11]
            inside = True
            for a in range(3):
                xa = mesh_pose[g, a] * ux + mesh_pose[g, 3 + a] * uy + mesh_pose[g, 6 + a] * uz
                if xa < tri_lo[t, a] - reach or xa > tri_hi[t, a] + reach:
                    inside = False
            if not inside:
                continue
            qx, qy, qz, feat = _tri_closest(
                t, x[p, 0], x[p, 1], x[p, 2], tri_v, tri_mesh, mesh_pose
            )
            d2 = (qx - x[p, 0]) ** 2 + (qy - x[p, 1]) ** 2 + (qz - x[p, 2]) ** 2
            if d2 < reach * reach:
                if m == cap:
                    cap *= 2
                    grown = np.empty(cap, dtype=np.int64)
                    for q in range(m):  # (a loop: a slice copy compiles
                        grown[q] = tri[q]  # Numba's shape-error machinery, ~5 s)
                    tri = grown
                tri[m] = t
                m += 1
                count[p] += 1
        ptr[p + 1] = m
    out = np.empty(m, dtype=np.int64)
    for q in range(m):
        out[q] = tri[q]
    return count, ptr, out
