"""The spatial (Morton) permutation: a permutation, deterministic, and local in space."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.engine import spatial_order


def test_spatial_order_is_a_local_permutation():
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 0.02, size=(2000, 3))
    perm = spatial_order(x, 1e-3)
    assert np.array_equal(np.sort(perm), np.arange(len(x)))
    assert np.array_equal(perm, spatial_order(x, 1e-3))  # a pure function of the input
    # consecutive points in the new order are close: the mean step is a small fraction of the
    # mean distance between two random points of the cube (0.66 of its side, 13.2 mm here)
    y = x[perm]
    step = np.mean(np.linalg.norm(np.diff(y, axis=0), axis=1))
    random_step = np.mean(np.linalg.norm(np.diff(x, axis=0), axis=1))
    assert random_step == pytest.approx(0.662 * 0.02, rel=0.05)
    assert step < 0.25 * random_step


def test_morton_order_of_a_2x2x2_grid():
    """Z-order interleaves the bits x, y, z (x lowest): cell (i, j, k) has code i + 2j + 4k."""
    cells = np.array([[i, j, k] for k in (1, 0) for j in (0, 1) for i in (1, 0)], dtype=float)
    perm = spatial_order(cells + 0.5, 1.0)
    codes = cells[perm] @ np.array([1, 2, 4])
    assert np.array_equal(codes, np.arange(8))


def test_spatial_order_refuses_bad_input():
    with pytest.raises(ValueError, match="cell"):
        spatial_order(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match="shape"):
        spatial_order(np.zeros((3, 2)), 1.0)
