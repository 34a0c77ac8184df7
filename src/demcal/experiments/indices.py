"""Indices of texture-analyzer curves: arrays in, numbers out (no DEM here).

Every function takes the tool's displacement ``z`` (m, positive downwards, 0 at the start of
the test) and the force on the tool ``F`` (N, positive when the tool presses into or cuts the
sample), sampled in time order, and returns plain numbers in SI units.

Definitions (the way texture-analyzer software such as TMS-Pro / Texture Exponent reports
them; they are restated in ``docs/experiments.md``):

* **Trigger point** — the first sample whose force reaches the *trigger force*
  ``F_trig`` (default 0.049 N = 5 gf, the usual TA trigger). Displacement and deformation are
  measured from here; a curve that never reaches ``F_trig`` has no trigger point.
* **Maximum force** — ``max F`` over the whole record.
* **Cutting stroke** — from the trigger point to the *end of the stroke*: the first sample where
  the blade has reached the stated end displacement (blade at the base), or, when no end
  displacement is given or it is never reached, the last sample at or above ``F_trig``.
* **Mean force** — the time average of ``F`` over the cutting stroke,
  ``F_mean = ∫ F dt / (t_1 − t_0)`` (trapezoidal rule). At constant tool speed this equals the
  displacement average ``∫ F dz / (z_1 − z_0)``; the displacement form is used when no time
  array is given.
* **Work** (energy of cutting or of compression) — ``W = ∫ F dz`` over the stroke (J).
* **Rupture point** (compression and shear; :mod:`demcal.rupture`, the same definition as for
  measured curves) — the first local maximum of ``F`` with prominence at least
  ``min_prominence_N`` and ``F ≥ F_trig`` that is followed, before the tool has moved a further
  ``window_m``, by a fall of the force to ``(1 − drop_fraction)·F_peak`` or below, without the
  force first rising above the peak. Defaults: 10 % drop within 1 mm; ``min_prominence_N``
  defaults to ``max(F_trig, 0.05·max F)`` so that numerical noise is not taken for a peak.
* **First crack** and **structural rupture** (:func:`demcal.rupture.first_crack`,
  :func:`demcal.rupture.structural_rupture`, defined in ``docs/rupture.md``; thresholds
  :class:`demcal.rupture.DropThresholds`) — the first sample from which the force falls by at
  least 1 N and 5 % within 0.5 mm before rising above it again (the texture analyzer's
  fracturability), and the start of the largest fall before the force recovers, however long
  it takes (the specimen's failure).
  Keys ``first_crack_*`` and ``structural_rupture_*`` (force, displacement, drop in N and as a
  fraction, and ``*_reason`` when undefined); ``rupture_force_N`` above is kept unchanged.
* **Deformation at rupture** — ``z_rupture − z_trigger`` (m).
* **Apparent stiffness** — the slope (N/m) of the least-squares line ``F = k z + c`` through the
  samples between the trigger and the rupture point whose force lies between
  ``low·F_rupture`` and ``high·F_rupture`` (defaults 20 % and 80 %).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demcal.errors import ParameterError, check_positive, check_range
from demcal.rupture import DEFAULT_TRIGGER_FORCE_N, DropThresholds, first_rupture, rupture_indices


def _as_curve(z: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=np.float64).ravel()
    force = np.asarray(force, dtype=np.float64).ravel()
    if z.shape != force.shape:
        raise ParameterError(
            "displacement", f"{z.size} samples", f"as many samples as force ({force.size})"
        )
    if z.size == 0:
        raise ParameterError("force", "an empty curve", "at least one sample")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(force))):
        raise ParameterError("force", "non-finite samples", "finite numbers only")
    return z, force


def max_force(force: np.ndarray) -> float:
    """Largest force of the record, ``max F`` (N)."""
    f = np.asarray(force, dtype=np.float64)
    if f.size == 0:
        raise ParameterError("force", "an empty curve", "at least one sample")
    return float(np.max(f))


def trigger_index(
    force: np.ndarray, trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N
) -> int | None:
    """Index of the first sample with ``F >= trigger_force_N``, or ``None`` if there is none."""
    check_positive("trigger_force_N", trigger_force_N)
    f = np.asarray(force, dtype=np.float64)
    hits = np.flatnonzero(f >= trigger_force_N)
    return int(hits[0]) if hits.size else None


def cutting_stroke(
    z: np.ndarray,
    force: np.ndarray,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
    end_displacement_m: float | None = None,
) -> tuple[int, int] | None:
    """Sample indices ``(i0, i1)`` (inclusive) of the cutting stroke, or ``None`` without trigger.

    ``i0`` is the trigger point; ``i1`` is the first sample with ``z >= end_displacement_m``
    (the blade at the base) if that is given and reached, else the last sample with
    ``F >= trigger_force_N``.
    """
    z, force = _as_curve(z, force)
    i0 = trigger_index(force, trigger_force_N)
    if i0 is None:
        return None
    i1 = None
    if end_displacement_m is not None:
        reached = np.flatnonzero(z[i0:] >= end_displacement_m)
        if reached.size:
            i1 = i0 + int(reached[0])
    if i1 is None:
        i1 = int(np.flatnonzero(force >= trigger_force_N)[-1])
    return i0, i1


def work(z: np.ndarray, force: np.ndarray, i0: int = 0, i1: int | None = None) -> float:
    """``W = ∫ F dz`` (J) over samples ``i0..i1`` inclusive, trapezoidal rule."""
    z, force = _as_curve(z, force)
    i1 = z.size - 1 if i1 is None else i1
    if i1 <= i0:
        return 0.0
    return float(np.trapezoid(force[i0 : i1 + 1], z[i0 : i1 + 1]))


def mean_force(
    z: np.ndarray,
    force: np.ndarray,
    time: np.ndarray | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
    end_displacement_m: float | None = None,
) -> float | None:
    """Mean force over the cutting stroke (N): ``∫ F dt / (t1 − t0)`` (or ``∫ F dz / Δz``).

    Returns ``None`` when the force never reaches the trigger; a one-sample stroke returns
    that sample's force.
    """
    stroke = cutting_stroke(z, force, trigger_force_N, end_displacement_m)
    if stroke is None:
        return None
    z, force = _as_curve(z, force)
    i0, i1 = stroke
    x = z if time is None else np.asarray(time, dtype=np.float64).ravel()
    if x.shape != force.shape:
        raise ParameterError(
            "time", f"{x.size} samples", f"as many samples as force ({force.size})"
        )
    span = x[i1] - x[i0]
    if i1 == i0 or span <= 0.0:
        return float(force[i0])
    return float(np.trapezoid(force[i0 : i1 + 1], x[i0 : i1 + 1]) / span)


@dataclass(frozen=True)
class RupturePoint:
    """The rupture point of a compression curve.

    Attributes: ``index`` (sample), ``force_N``, ``displacement_m`` (tool travel from the start
    of the test), ``drop_index`` (first sample where the drop criterion is met).
    """

    index: int
    force_N: float
    displacement_m: float
    drop_index: int


def rupture_point(
    z: np.ndarray,
    force: np.ndarray,
    drop_fraction: float = 0.10,
    window_m: float = 1.0e-3,
    min_prominence_N: float | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> RupturePoint | None:
    """First maximum followed by a drop of at least ``drop_fraction`` within ``window_m`` (m).

    The criterion of :mod:`demcal.rupture` (the same as for measured curves,
    :func:`demcal.lab.curves.rupture_point`): the first local maximum of the force with
    prominence at least ``min_prominence_N`` (default ``max(trigger_force_N, 0.05·max F)``, so
    that noise is not taken for a peak) and ``F >= trigger_force_N``, after which the force falls
    to ``(1 − drop_fraction)·F_peak`` or lower before it exceeds ``F_peak`` and within
    ``window_m`` of further travel. ``None`` if none.
    """
    z, force = _as_curve(z, force)
    check_range("drop_fraction", drop_fraction, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    check_positive("window_m", window_m)
    check_positive("trigger_force_N", trigger_force_N)
    if min_prominence_N is None:
        min_prominence_N = max(trigger_force_N, 0.05 * float(np.max(force)))
    else:
        check_positive("min_prominence_N", min_prominence_N, allow_zero=True)
    found = first_rupture(
        z, force, drop_fraction, window_m, float(min_prominence_N), trigger_force_N
    )
    if found is None:
        return None
    p, j = found
    return RupturePoint(int(p), float(force[p]), float(z[p]), int(j))


def apparent_stiffness(
    z: np.ndarray,
    force: np.ndarray,
    rupture_index: int,
    low: float = 0.2,
    high: float = 0.8,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> float | None:
    """Slope ``k`` (N/m) of a least-squares line through the loading branch.

    Uses the samples from the trigger point to ``rupture_index`` with
    ``low·F_r <= F <= high·F_r`` (``F_r`` the force at ``rupture_index``); ``None`` with fewer
    than two such samples.
    """
    z, force = _as_curve(z, force)
    check_range("low", low, 0.0, 1.0)
    check_range("high", high, 0.0, 1.0)
    if high <= low:
        raise ParameterError("high", high, f"> low ({low})")
    i0 = trigger_index(force, trigger_force_N)
    if i0 is None or rupture_index <= i0:
        return None
    fr = force[rupture_index]
    seg = slice(i0, rupture_index + 1)
    zz, ff = z[seg], force[seg]
    sel = (ff >= low * fr) & (ff <= high * fr)
    if np.count_nonzero(sel) < 2 or np.ptp(zz[sel]) == 0.0:
        return None
    slope, _ = np.polyfit(zz[sel], ff[sel], 1)
    return float(slope)


def peak_drop(z: np.ndarray, force: np.ndarray, index: int, window_m: float = 1.0e-3) -> float:
    """Largest relative fall of the force after sample ``index`` within ``window_m`` (m) of
    further travel: ``(F[index] − min F) / F[index]`` over ``z[index] < z <= z[index] + window``
    (0 when nothing follows or ``F[index] <= 0``)."""
    z, force = _as_curve(z, force)
    fp = float(force[index])
    sel = (z > z[index]) & (z <= z[index] + window_m)
    sel[: index + 1] = False
    if fp <= 0.0 or not np.any(sel):
        return 0.0
    return max(0.0, (fp - float(np.min(force[sel]))) / fp)


#: the keys :func:`drop_indices` adds to the shear and compression indices
DROP_KEYS = tuple(
    f"{name}_{what}"
    for name in ("first_crack", "structural_rupture")
    for what in ("force_N", "displacement_m", "drop_N", "drop_fraction", "reason")
)


def drop_indices(
    z: np.ndarray,
    force: np.ndarray,
    thresholds: DropThresholds | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> dict[str, float | str | None]:
    """The first crack and the structural rupture of a curve, z in m
    (:func:`demcal.rupture.rupture_indices`).

    Keys ``first_crack_force_N``, ``first_crack_displacement_m``, ``first_crack_drop_N``,
    ``first_crack_drop_fraction``, ``first_crack_reason`` and the same five
    ``structural_rupture_*``. Where an index is undefined its values are ``None`` and its
    ``*_reason`` names why (a key of :data:`demcal.rupture.NO_DROP_REASONS`), else the reason
    is ``None``.
    """
    z, force = _as_curve(z, force)
    check_positive("trigger_force_N", trigger_force_N)
    ri = rupture_indices(z, force, thresholds=thresholds, trigger_force_N=trigger_force_N)
    out: dict[str, float | str | None] = {}
    for name, found, reason in (
        ("first_crack", ri.first_crack, ri.first_crack_reason),
        ("structural_rupture", ri.structural_rupture, ri.structural_rupture_reason),
    ):
        out[f"{name}_force_N"] = None if found is None else found.force_N
        out[f"{name}_displacement_m"] = None if found is None else found.position
        out[f"{name}_drop_N"] = None if found is None else found.drop_N
        out[f"{name}_drop_fraction"] = None if found is None else found.drop_fraction
        out[f"{name}_reason"] = reason
    return out


#: a shear maximum in the last this fraction of the cutting stroke is the end-of-stroke crush
END_OF_STROKE_FRACTION = 0.10


def shear_indices(
    z: np.ndarray,
    force: np.ndarray,
    time: np.ndarray | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
    end_displacement_m: float | None = None,
    drop_fraction: float = 0.10,
    window_m: float = 1.0e-3,
    min_prominence_N: float | None = None,
    thresholds: DropThresholds | None = None,
) -> dict[str, float | str | None]:
    """All shear indices of one curve.

    Keys: ``max_force_N``, ``peak_displacement_m``, ``mean_force_N``, ``cutting_work_J``,
    ``trigger_displacement_m``, ``stroke_end_displacement_m``; where the maximum lies and what
    it is: ``peak_stroke_fraction`` ((z_peak − z_trigger)/(z_end − z_trigger)),
    ``peak_drop_fraction`` (:func:`peak_drop` within ``window_m``) and ``peak_kind``:
    ``"end_of_stroke"`` (the maximum lies in the last :data:`END_OF_STROKE_FRACTION` of the
    stroke: the crush of what is left under the edge, not a rupture, whatever follows),
    else ``"rupture"`` (the force falls by ``drop_fraction`` or more within ``window_m`` after
    the maximum) or ``"no_drop"``; and the first rupture point of the curve (:func:`rupture_point`,
    the same criterion as compression): ``rupture_force_N``, ``rupture_displacement_m``
    (``None`` where undefined); the first crack and the structural rupture (:func:`drop_indices`
    with ``thresholds``, default :class:`~demcal.rupture.DropThresholds`).
    """
    z, force = _as_curve(z, force)
    stroke = cutting_stroke(z, force, trigger_force_N, end_displacement_m)
    ip = int(np.argmax(force))
    out: dict[str, float | str | None] = {
        "max_force_N": max_force(force),
        "peak_displacement_m": float(z[ip]),
        "mean_force_N": mean_force(z, force, time, trigger_force_N, end_displacement_m),
        "cutting_work_J": None,
        "trigger_displacement_m": None,
        "stroke_end_displacement_m": None,
        "peak_stroke_fraction": None,
        "peak_drop_fraction": peak_drop(z, force, ip, window_m),
        "peak_kind": None,
        "rupture_force_N": None,
        "rupture_displacement_m": None,
    }
    kind = "rupture" if out["peak_drop_fraction"] >= drop_fraction else "no_drop"
    if stroke is not None:
        i0, i1 = stroke
        out["cutting_work_J"] = work(z, force, i0, i1)
        out["trigger_displacement_m"] = float(z[i0])
        out["stroke_end_displacement_m"] = float(z[i1])
        span = float(z[i1] - z[i0])
        if span > 0.0:
            frac = (float(z[ip]) - float(z[i0])) / span
            out["peak_stroke_fraction"] = frac
            if frac >= 1.0 - END_OF_STROKE_FRACTION:
                kind = "end_of_stroke"
    out["peak_kind"] = kind
    rp = rupture_point(z, force, drop_fraction, window_m, min_prominence_N, trigger_force_N)
    if rp is not None:
        out["rupture_force_N"] = rp.force_N
        out["rupture_displacement_m"] = rp.displacement_m
    out.update(drop_indices(z, force, thresholds, trigger_force_N))
    return out


def compression_indices(
    z: np.ndarray,
    force: np.ndarray,
    drop_fraction: float = 0.10,
    window_m: float = 1.0e-3,
    min_prominence_N: float | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
    stiffness_low: float = 0.2,
    stiffness_high: float = 0.8,
    thresholds: DropThresholds | None = None,
) -> dict[str, float | str | None]:
    """All compression indices of one curve.

    Keys: ``max_force_N``, ``rupture_force_N``, ``rupture_displacement_m``,
    ``deformation_at_rupture_m`` (from the trigger point), ``apparent_stiffness_N_per_m``,
    ``work_to_rupture_J``, ``trigger_displacement_m`` (``None`` where undefined, e.g. no
    rupture within the record); and the first crack and the structural rupture
    (:func:`drop_indices` with ``thresholds``, default :class:`~demcal.rupture.DropThresholds`).
    The ``rupture_*``, stiffness and work keys keep the first-peak criterion of
    :func:`rupture_point`.
    """
    z, force = _as_curve(z, force)
    i0 = trigger_index(force, trigger_force_N)
    rp = rupture_point(z, force, drop_fraction, window_m, min_prominence_N, trigger_force_N)
    out: dict[str, float | str | None] = {
        "max_force_N": max_force(force),
        "rupture_force_N": None,
        "rupture_displacement_m": None,
        "deformation_at_rupture_m": None,
        "apparent_stiffness_N_per_m": None,
        "work_to_rupture_J": None,
        "trigger_displacement_m": None if i0 is None else float(z[i0]),
    }
    if rp is not None and i0 is not None:
        out["rupture_force_N"] = rp.force_N
        out["rupture_displacement_m"] = rp.displacement_m
        out["deformation_at_rupture_m"] = rp.displacement_m - float(z[i0])
        out["apparent_stiffness_N_per_m"] = apparent_stiffness(
            z, force, rp.index, stiffness_low, stiffness_high, trigger_force_N
        )
        out["work_to_rupture_J"] = work(z, force, i0, rp.index)
    out.update(drop_indices(z, force, thresholds, trigger_force_N))
    return out
