"""Neighbour search: cell lists, the half pair list, history hand-over between lists, the
transposed list, and the sphere–triangle candidate lists of the walls.

Called from Python at list rebuilds (``Simulation._rebuild_lists``), never inside the step.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from demcal.engine.kernels.walls import _tri_closest


@njit(cache=True)
def _cell_hash(ix, iy, iz, mask):
    """Bucket of cell (ix, iy, iz) in a table of mask + 1 (a power of two) buckets."""
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
    return h & mask


@njit(cache=True)
def _hashed_cells(x, h):
    """Cells of edge ``h`` (m) keyed by a spatial hash: integer cell coordinates of every
    sphere, and the spheres sorted by bucket (counting sort; ``start``/``order`` CSR).

    The table has the next power of two ≥ 2 n buckets whatever the system's extent, so a
    fragment flown far from the specimen costs nothing (a dense grid over the bounding box
    would need either ~extent³ cells or cells so large that the search turns quadratic)."""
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
    return cell, start, order, mask


@njit(cache=True)
def find_pairs(x, reach, extra):
    """Half neighbour list (CSR, j > i, j ascending within a row) of every pair with
    |x_j − x_i| < reach_i + reach_j + extra, by hashed cell lists of edge 2 max(reach) + extra.

    Each of the 27 cells around a sphere's cell is looked up by its hash; a sphere in the
    bucket counts only if its own cell is that cell (two cells sharing a bucket are then
    neither missed nor found twice). Cost O(n), independent of how far the spheres spread."""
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
    cell, start, order, mask = _hashed_cells(x, h)
    count = np.zeros(n + 1, dtype=np.int64)
    cap = 16 * n + 16
    tmp_j = np.empty(cap, dtype=np.int64)
    tmp_i = np.empty(cap, dtype=np.int64)
    m = 0
    for i in range(n):
        ix = cell[i, 0]
        iy = cell[i, 1]
        iz = cell[i, 2]
        for ax in range(ix - 1, ix + 2):
            for ay in range(iy - 1, iy + 2):
                for az in range(iz - 1, iz + 2):
                    b = _cell_hash(ax, ay, az, mask)
                    for q in range(start[b], start[b + 1]):
                        j = order[q]
                        if j <= i:
                            continue
                        if cell[j, 0] != ax or cell[j, 1] != ay or cell[j, 2] != az:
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
                                for q in range(m):  # (a loop: a slice copy compiles
                                    nj[q] = tmp_j[q]  # Numba's shape-error machinery, ~5 s)
                                    ni[q] = tmp_i[q]
                                tmp_j = nj
                                tmp_i = ni
                            tmp_j[m] = j
                            tmp_i[m] = i
                            m += 1
                            count[i + 1] += 1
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
