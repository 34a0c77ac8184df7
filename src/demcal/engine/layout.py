"""Memory layout of the spheres: a spatial (Morton, Z-order) permutation.

Every kernel loops over spheres, pairs or bonds and reads the spheres at both ends. With the
spheres in the order a packing produced them (random in space), a bond's two spheres are far
apart in memory, so every bond and gather touches a new cache line, and on several threads half
of the bonds join spheres owned by different cores, whose caches then trade the lines every
step (measured on the paper-size half bulb: 50 % of the bonds crossed the two threads' halves).
In Morton order of cells of about one sphere diameter, neighbours in space are neighbours in
memory.
"""

from __future__ import annotations

import numpy as np

__all__ = ["spatial_order"]

_BITS = 21  # per axis: 3 x 21 bits fit a 64-bit code


def _spread(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between the low 21 bits of v (uint64): bit k moves to bit 3k."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def spatial_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """Permutation (int64 indices) that sorts the points by the Morton code of their cell.

    positions: (N, 3) m; cell: cell size (m), e.g. the mean sphere diameter. Ties keep the
    input order (stable sort), so the permutation is a pure function of the input.
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"positions: shape {x.shape}, expected (N, 3)")
    if len(x) == 0:
        return np.zeros(0, dtype=np.int64)
    if not (cell > 0.0 and np.isfinite(cell)):
        raise ValueError(f"cell = {cell!r}: expected a positive finite length (m)")
    idx = np.floor((x - x.min(axis=0)) / cell).astype(np.int64)
    idx = np.clip(idx, 0, (1 << _BITS) - 1).astype(np.uint64)
    code = _spread(idx[:, 0]) | (_spread(idx[:, 1]) << np.uint64(1))
    code |= _spread(idx[:, 2]) << np.uint64(2)
    return np.argsort(code, kind="stable").astype(np.int64)
