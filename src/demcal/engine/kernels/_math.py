"""Helpers shared by the kernel modules: the fast-math flags and small inlined vector maths.

Everything here is ``inline="always"`` (or a constant), so using it from another kernel module
costs nothing at run time.
"""

from __future__ import annotations

import math

from numba import njit

#: LLVM fast-math flags of the per-step kernels: fused multiply-add, reciprocal instead of
#: division, reassociation, no signed zeros. NOT "nnan"/"ninf": NaN and infinity must stay
#: detectable (divergence checks). Measured: -22 % time of the bond loop on the reference bulb;
#: every verification case gives the same verdict with and without (docs/engine.md). Results
#: stay deterministic and independent of the thread count.
FASTMATH = {"contract", "arcp", "reassoc", "nsz"}


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def _into_plane(hx, hy, hz, nx, ny, nz):
    """The stored contact vector h turned into the plane normal to the unit n: its normal
    component removed and the rest rescaled to |h| (zero stays zero; a vector along n becomes
    what is left of it, ≈ 0).

    Branch-free (a select, not an ``if``), so that it vectorises in the contact block: for
    h = 0 the removal leaves 0 exactly, and a factor 1.0 changes nothing."""
    h2 = hx * hx + hy * hy + hz * hz
    hn = hx * nx + hy * ny + hz * nz
    hx -= hn * nx
    hy -= hn * ny
    hz -= hn * nz
    p2 = hx * hx + hy * hy + hz * hz
    s = math.sqrt(h2 / (p2 if p2 > 0.0 else 1.0))
    s = s if p2 > 0.0 else 1.0
    return hx * s, hy * s, hz * s
