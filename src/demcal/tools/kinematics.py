"""The blade's motion in the shear test: pushing and slicing (SI units).

A texture analyzer pushes the blade straight down at the cutting speed ``v`` (m/s). A slicing
blade also moves along its own edge: the tool frame's +y at the tangential speed ``ξ v``, where
``ξ`` is the **slice–push ratio** of Atkins, Xu & Jeronimidis (2004), ξ = tangential speed /
normal speed (0: pure push; ξ → ∞: pure slice). The velocity of every point of the blade is

    V = (0, ξ v, −v),

a constant translation (``demcal.engine.LinearMotion``); the relative motion of the edge and the
material makes the angle ``θ_s = atan ξ`` with the edge's normal. Atkins, Xu & Jeronimidis
(2004) show that the force needed to cut falls as ξ grows; without friction, the energy
balance ``F_n v + F_t ξ v = R b v`` (R the fracture toughness, J/m², b the edge length in
contact) with the resultant along the relative motion (``F_t = ξ F_n``) gives
``F_n = R b / (1 + ξ²)`` (docs/blades.md, "Slice–push"); friction on the blade's faces
limits the fall at large ξ.

:func:`swept_mask` finds the spheres that lie in the region the blade's edge still has to pass
through: used by the shear test's stop rule (``test.stop_after_break``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from demcal.errors import ParameterError, check_positive, check_range

#: the largest slice–push ratio accepted (the blade would travel 20 m along its edge per metre
#: of depth; Atkins' ξ = 10 already leaves 1 % of the pushing force)
MAX_SLICE_PUSH_RATIO = 20.0


@dataclass(frozen=True)
class SlicingMotion:
    """Constant-velocity stroke: normal (cutting) speed ``speed`` (m/s, along −z) and the
    slice–push ratio ``slice_push_ratio`` ξ (tangential / normal speed, along +y)."""

    speed: float
    slice_push_ratio: float = 0.0

    def __post_init__(self) -> None:
        check_positive("speed_m_per_s", self.speed)
        check_range("slice_push_ratio", self.slice_push_ratio, 0.0, MAX_SLICE_PUSH_RATIO)

    @property
    def velocity(self) -> tuple[float, float, float]:
        """``(0, ξ v, −v)`` (m/s)."""
        return (0.0, self.slice_push_ratio * self.speed, -self.speed)

    @property
    def blade_speed(self) -> float:
        """``|V| = v √(1 + ξ²)`` (m/s)."""
        return self.speed * float(np.hypot(1.0, self.slice_push_ratio))

    @property
    def slice_angle(self) -> float:
        """Obliquity of the motion to the edge normal, ``atan ξ`` (rad)."""
        return float(np.arctan(self.slice_push_ratio))

    def tangential_travel(self, depth: float) -> float:
        """Distance (m) the blade moves along +y while it descends ``depth`` (m): ``ξ depth``."""
        return self.slice_push_ratio * depth


def required_length(span_y: float, depth: float, slice_push_ratio: float) -> float:
    """Shortest blade (m) whose edge covers a footprint ``span_y`` (m) wide for the whole
    stroke of ``depth`` (m) when the blade slides ``ξ depth`` along its length, starting
    ``ξ depth / 2`` on the −y side: ``L ≥ span_y + ξ depth``."""
    return float(span_y + slice_push_ratio * depth)


def swept_mask(
    centres: np.ndarray,
    radii: np.ndarray,
    profile: Callable[[np.ndarray], np.ndarray],
    half_length: float,
    x_range: tuple[float, float],
    origin: tuple[float, float],
    d_now: float,
    d_end: float,
    slice_push_ratio: float = 0.0,
    samples: int = 257,
    body_height: float = 0.0,
) -> np.ndarray:
    """Which spheres lie in the region the blade's edge still sweeps (boolean mask).

    The blade's lowest point starts at ``origin = (y0, z0)`` (m) and, after a normal
    displacement ``d`` (m), its edge over the world column ``y`` is at

        Z(y, d) = z0 − d + h(y − y0 − ξ d),   defined where |y − y0 − ξ d| ≤ L/2,

    with ``h = profile`` the edge height above the lowest point in the blade frame (m). A sphere
    (centre ``x, y, z``, radius R) lies in the remaining swept region when it is within the
    blade's extent across its plane, ``x_range[0] − R < x < x_range[1] + R``, and the edge still
    passes through its height: over the remaining stroke ``d_now ≤ d ≤ d_end`` (``samples``
    values, the ends included) where the blade covers ``y`` (± R), ``max Z ≥ z − R`` and
    ``min Z ≤ z + R`` (Z is continuous in d, so its range over the stroke is an interval).
    A sphere beside the blade (above the edge, against a face) or below the edge's final
    position is not in it. The edge line stands for the whole bevel: conservative (a sphere
    under a bevel face counts as ahead). With ``body_height`` H > 0 (m) the region is the one the
    whole blade still sweeps, edge to top, ``Z ≤ z' ≤ Z + H``: a sphere against a face counts
    too (``max Z + H ≥ z − R``)."""
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] != r.shape[0]:
        raise ParameterError("radii", f"{r.size} values", f"one per centre ({c.shape[0]})")
    if int(samples) < 2:
        raise ParameterError("samples", samples, "an integer >= 2")
    if not d_end >= d_now:
        return np.zeros(c.shape[0], dtype=bool)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    across = (x > x_range[0] - r) & (x < x_range[1] + r)
    out = np.zeros(c.shape[0], dtype=bool)
    idx = np.flatnonzero(across)
    if idx.size == 0:
        return out
    y0, z0 = origin
    d = np.linspace(d_now, d_end, int(samples))
    yb = y[idx, None] - y0 - slice_push_ratio * d[None, :]  # blade-frame y of each column
    covered = np.abs(yb) <= half_length + r[idx, None]
    h = profile(np.clip(yb, -half_length, half_length).ravel()).reshape(yb.shape)
    zed = z0 - d[None, :] + h
    zmax = np.where(covered, zed, -np.inf).max(axis=1)
    zmin = np.where(covered, zed, np.inf).min(axis=1)
    out[idx] = (zmax + float(body_height) >= z[idx] - r[idx]) & (zmin <= z[idx] + r[idx])
    return out
