"""Rupture criteria, one definition each for measured and simulated curves.

Three criteria live here:

* :func:`first_crack` and :func:`structural_rupture` (issue 24; ``docs/rupture.md``): the
  first fall of at least 1 N and 5 % within 0.5 mm (the texture analyzers' fracturability) and
  the start of the largest fall before the force recovers (the specimen's failure), with their
  thresholds in :class:`DropThresholds`, applied alike by :func:`rupture_indices`;
* :func:`first_rupture`, the older criterion behind ``rupture_force_N`` (kept as it is: the
  Design-Expert reproduction and the single-response examples rest on it), described below.

Used by :func:`demcal.lab.curves.rupture_point` (texture-analyzer exports, the lab's reduction
of compression trials) and :func:`demcal.experiments.indices.rupture_point` (virtual tests), so
a rupture force "measured" and "simulated" means the same thing.

The *rupture point* is the first local maximum ``p`` of the force (in order along x) with

* prominence at least ``min_prominence`` (:func:`scipy.signal.find_peaks`: how far the force
  must fall on both sides before it reaches higher ground; noise and small wiggles have little),
* ``F_p >= floor``,

that is followed — before the force rises above ``F_p`` and within ``window`` of further x —
by a fall to ``(1 − q) F_p`` or below (``q`` the drop fraction, default 10 %). A slow decline
that takes longer than the window is no rupture; a later, lower peak with a sharp drop can be
(e.g. a second rupture after the first crack has arrested). A plateau maximum is reported at its
middle (``find_peaks``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import find_peaks

from demcal.errors import ParameterError


def first_rupture(
    x: ArrayLike,
    force: ArrayLike,
    drop_fraction: float = 0.10,
    window: float | None = None,
    min_prominence: float = 0.0,
    floor: float = 0.0,
) -> tuple[int, int] | None:
    """``(peak index, drop index)`` of the rupture point (module docstring), or ``None``.

    ``x`` is the abscissa (time or travel, any unit; ``window`` in the same unit, ``None`` for
    no limit), ``force`` in N, ``min_prominence`` and ``floor`` in N.
    """
    if not 0.0 < drop_fraction < 1.0:
        raise ParameterError("drop_fraction", drop_fraction, "0 < drop_fraction < 1")
    if window is not None and not window > 0.0:
        raise ParameterError("window", window, "window > 0 or None")
    f = np.asarray(force, dtype=np.float64).ravel()
    xs = np.asarray(x, dtype=np.float64).ravel()
    if f.size < 3:
        return None
    peaks, _ = find_peaks(f, prominence=min_prominence if min_prominence > 0.0 else None)
    for p in peaks:
        fp = f[p]
        if fp < floor or fp <= 0.0:
            continue
        end = f.size if window is None else int(np.searchsorted(xs, xs[p] + window, "right"))
        after = f[p + 1 : end]
        above = np.flatnonzero(after > fp)
        stop = above[0] if above.size else after.size
        low = np.flatnonzero(after[:stop] <= (1.0 - drop_fraction) * fp)
        if low.size:
            return int(p), int(p + 1 + low[0])
    return None


# ---------------------------------------------------------------------------------------------
# The two rupture indices of issue 24: the first crack and the structural rupture
# ---------------------------------------------------------------------------------------------

#: 5 gram-force in newtons, the common texture-analyzer trigger force
DEFAULT_TRIGGER_FORCE_N = 0.049


@dataclass(frozen=True)
class DropThresholds:
    """Thresholds of :func:`first_crack` and :func:`structural_rupture` (windows in metres).

    A fall of the force *counts* when it is at least ``*_min_drop_N`` (N) **and** at least
    ``*_min_drop_fraction`` of the force at its start, within ``*_window_m`` of further travel.
    The defaults and why (``docs/rupture.md``):

    * ``crack_min_drop_N = 1.0`` N: about 100 gf, far above the resolution of the lab curves
      (exported to 0.01 N) and the chatter of a simulated elastic curve (the LAMMPS reference
      compression never falls by more than 0.074 N within 0.5 mm), yet small beside a 40 N
      specimen;
    * ``crack_min_drop_fraction = 0.05``: 5 % of the force at the crack, so a 1 N wobble on a
      200 N curve is no crack, while at 40 N a 2 N fall is;
    * ``crack_window_m = 0.5e-3``: the fall must happen within 0.5 mm of travel (half the
      reference bulb's 1 mm sphere radius, 2 % of its height): a crack is sudden, a slow
      decline over millimetres is not one;
    * ``rupture_window_m = None``: the structural rupture's fall is measured to the lowest
      force before the force climbs back above its start, however far that is: the whole loss
      of load of the failing specimen. A 1 mm window (the issue-24 probes') cut the split of the
      calibrated bulb short (its force falls from 47 N to 6 N over 3.5 mm) and let a later,
      lower collapse win in three of six runs (docs/rupture.md, "Why no window");
    * ``rupture_min_drop_N = 1.0``, ``rupture_min_drop_fraction = 0.05``: the same floor as a
      crack, so that noise and wiggles that are no crack are no rupture either; a monotone
      curve has neither.
    """

    crack_min_drop_N: float = 1.0
    crack_min_drop_fraction: float = 0.05
    crack_window_m: float = 0.5e-3
    rupture_min_drop_N: float = 1.0
    rupture_min_drop_fraction: float = 0.05
    rupture_window_m: float | None = None


@dataclass(frozen=True)
class ForceDrop:
    """Where a fall of the force starts (the first crack or the structural rupture).

    ``force_N`` and ``position`` (x's unit) at sample ``index``; ``drop_N`` the fall from there
    to the lowest force before the force rises above ``force_N`` again and within the window;
    ``drop_fraction = drop_N / force_N``; ``low_index`` the sample of that lowest force.
    """

    force_N: float
    position: float
    index: int
    drop_N: float
    drop_fraction: float
    low_index: int


#: reasons an index is undefined (:func:`no_drop_reason`)
NO_DROP_REASONS = {
    "below_trigger": "the force never reaches the trigger force",
    "end_of_stroke_maximum": (
        "no fall of the stated size: the force is at (or within one window of) its maximum "
        "when the stroke ends, so the maximum is the end of the record, not a rupture"
    ),
    "no_significant_drop": (
        "the force falls after its maximum, but never by the stated force and fraction "
        "within the window (a slow decline or wiggles below the thresholds)"
    ),
    "no_travel": "the curve has no travel (distance) to measure the window on",
}


def _check_drop_args(window: float, min_drop_N: float, min_drop_fraction: float) -> None:
    if not window > 0.0:
        raise ParameterError("window", window, "window > 0 (in x's unit)")
    if not min_drop_N >= 0.0:
        raise ParameterError("min_drop_N", min_drop_N, "min_drop_N >= 0")
    if not 0.0 <= min_drop_fraction < 1.0:
        raise ParameterError("min_drop_fraction", min_drop_fraction, "0 <= fraction < 1")


def _loading_branch(x: ArrayLike, force: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The curve up to its first sample at the largest travel (a retraction is no drop), with
    x replaced by the travel reached so far (its running maximum), so that a jittering distance
    reading still gives each sample one well-defined window."""
    xs = np.asarray(x, dtype=np.float64).ravel()
    f = np.asarray(force, dtype=np.float64).ravel()
    if xs.shape != f.shape:
        raise ParameterError("x", f"{xs.size} samples", f"as many samples as force ({f.size})")
    if f.size == 0:
        return xs, f
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(f))):
        raise ParameterError("force", "non-finite samples", "finite numbers only")
    n = int(np.argmax(xs)) + 1
    return np.maximum.accumulate(xs[:n]), f[:n]


def _range_reduce(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, op: np.ufunc) -> np.ndarray:
    """``op.reduce(a[lo[k]:hi[k]])`` for every k (all ranges non-empty), by a sparse table:
    O(n log n) to build, O(1) per range, no Python loop over the samples."""
    table = [a]
    span = 1
    while 2 * span <= a.size:
        prev = table[-1]
        table.append(op(prev[: prev.size - span], prev[span:]))
        span *= 2
    length = hi - lo
    level = np.floor(np.log2(np.maximum(length, 1))).astype(np.int64)
    out = np.empty(lo.size, dtype=a.dtype)
    for j in np.unique(level):
        sel = level == j
        t = table[j]
        out[sel] = op(t[lo[sel]], t[hi[sel] - (1 << int(j))])
    return out


def _falls(
    travel: np.ndarray,
    f: np.ndarray,
    window: float,
    min_drop_N: float,
    min_drop_fraction: float,
    trigger_force_N: float,
    first_only: bool,
) -> list[tuple[int, float, int]]:
    """``(i, drop, low)`` for every sample i (in order) whose fall counts.

    The fall of sample i: the samples after i up to the first whose travel exceeds
    ``travel[i] + window`` (to a relative 1e-9 of the window, so that the unit of x does not
    decide a sample on the boundary) and before the first whose force exceeds ``f[i]``; the
    drop is ``f[i]`` minus their lowest force (at sample ``low``). It counts when
    ``f[i] >= trigger_force_N``, ``drop > 0``, ``drop >= min_drop_N`` and
    ``drop >= min_drop_fraction * f[i]``.
    """
    out: list[tuple[int, float, int]] = []
    n = f.size
    if n < 2:
        return out
    reach = window * (1.0 + 1e-9)
    ends = np.searchsorted(travel, travel + reach, side="right")
    # a sample followed at once by a higher force has no fall
    cand = np.flatnonzero((f[:-1] >= trigger_force_N) & (f[1:] <= f[:-1]))
    cand = cand[ends[cand] > cand + 1]
    if cand.size == 0:
        return out
    fi = f[cand]
    need = np.maximum(min_drop_N, min_drop_fraction * fi)
    # exact prefilter: the fall is at most f_i - min(f over the whole window)
    upper = fi - _range_reduce(f, cand + 1, ends[cand], np.minimum)
    keep = (upper > 0.0) & (upper >= need)
    for i in cand[keep]:
        fi_ = f[i]
        seg = f[i + 1 : ends[i]]
        above = np.flatnonzero(seg > fi_)
        stop = int(above[0]) if above.size else seg.size
        if stop == 0:
            continue
        j = int(np.argmin(seg[:stop]))
        drop = float(fi_ - seg[j])
        if drop > 0.0 and drop >= min_drop_N and drop >= min_drop_fraction * fi_:
            out.append((int(i), drop, int(i + 1 + j)))
            if first_only:
                break
    return out


def _as_drop(xs: np.ndarray, f: np.ndarray, hit: tuple[int, float, int]) -> ForceDrop:
    i, drop, low = hit
    return ForceDrop(float(f[i]), float(xs[i]), i, drop, drop / float(f[i]), low)


def first_crack(
    x: ArrayLike,
    force: ArrayLike,
    *,
    window: float,
    min_drop_N: float = 1.0,
    min_drop_fraction: float = 0.05,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> ForceDrop | None:
    """The **first crack** (the texture analyzer's fracturability), or ``None``.

    The first sample i along the curve (its loading branch: up to the first sample at the
    largest x) with ``F_i >= trigger_force_N`` after which the force falls by at least
    ``min_drop_N`` (N) **and** at least ``min_drop_fraction · F_i`` within ``window`` of
    further x (travel; same unit as x, required because x may be in m or mm), before it rises
    above ``F_i`` again. Where the force stays level at the top (a plateau) the crack is the
    plateau's first sample. ``position`` is ``x[i]``; the drop is the fall to the lowest force
    of that stretch. Defaults: :class:`DropThresholds` (1 N and 5 %; the window 0.5 mm is
    passed in x's unit). :func:`no_drop_reason` says why there is none.
    """
    _check_drop_args(window, min_drop_N, min_drop_fraction)
    xs = np.asarray(x, dtype=np.float64).ravel()
    travel, f = _loading_branch(xs, force)
    hits = _falls(travel, f, window, min_drop_N, min_drop_fraction, trigger_force_N, True)
    return _as_drop(xs, f, hits[0]) if hits else None


def _next_higher(f: np.ndarray) -> np.ndarray:
    """For every sample i the first later sample whose force exceeds ``f[i]`` (``f.size`` when
    none): a monotone stack, O(n)."""
    out = np.full(f.size, f.size, dtype=np.int64)
    stack: list[int] = []
    for j, v in enumerate(f.tolist()):
        while stack and f[stack[-1]] < v:
            out[stack.pop()] = j
        stack.append(j)
    return out


def structural_rupture(
    x: ArrayLike,
    force: ArrayLike,
    *,
    window: float | None = None,
    min_drop_N: float = 1.0,
    min_drop_fraction: float = 0.05,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> ForceDrop | None:
    """The **structural rupture** (the specimen's failure): the start of the largest fall.

    The fall of sample i is ``F_i`` minus the lowest force after it and before the force rises
    above ``F_i`` again — with ``window=None`` (the default) however much travel that takes,
    else within ``window`` of further x. Of all samples (on the loading branch, ``F_i >=
    trigger_force_N``) whose fall is at least ``min_drop_N`` **and** ``min_drop_fraction ·
    F_i``, the one with the largest fall in N; on equal falls (to the last bit) the earliest.
    Without a window that is the peak from which the force loses the most before it recovers:
    the split of a brittle bulb, however slowly the force then falls at a given speed factor.
    With a window, where the force takes longer than the window to fall, it is where the
    steepest window's worth of the fall starts (``docs/rupture.md``). ``None`` when no fall
    counts, e.g. a monotone curve or one whose maximum is the end of the stroke
    (:func:`no_drop_reason`: ``"end_of_stroke_maximum"``) — that maximum is not a rupture.
    """
    if window is not None:
        _check_drop_args(window, min_drop_N, min_drop_fraction)
        xs = np.asarray(x, dtype=np.float64).ravel()
        travel, f = _loading_branch(xs, force)
        hits = _falls(travel, f, window, min_drop_N, min_drop_fraction, trigger_force_N, False)
        if not hits:
            return None
        best = max(range(len(hits)), key=lambda k: (hits[k][1], -k))
        return _as_drop(xs, f, hits[best])
    _check_drop_args(1.0, min_drop_N, min_drop_fraction)
    xs = np.asarray(x, dtype=np.float64).ravel()
    _, f = _loading_branch(xs, force)
    if f.size < 2:
        return None
    nxt = _next_higher(f)
    cand = np.flatnonzero((f >= trigger_force_N) & (nxt > np.arange(f.size) + 1))
    if cand.size == 0:
        return None
    low = _range_reduce(f, cand + 1, nxt[cand], np.minimum)
    drop = f[cand] - low
    ok = (drop > 0.0) & (drop >= min_drop_N) & (drop >= min_drop_fraction * f[cand])
    if not np.any(ok):
        return None
    k = int(np.argmax(np.where(ok, drop, -np.inf)))  # the first of equal largest falls
    i = int(cand[k])
    j = i + 1 + int(np.argmin(f[i + 1 : nxt[i]]))
    return _as_drop(xs, f, (i, float(drop[k]), j))


def no_drop_reason(
    x: ArrayLike,
    force: ArrayLike,
    *,
    window: float,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> str:
    """Why :func:`first_crack` or :func:`structural_rupture` found nothing: a key of
    :data:`NO_DROP_REASONS`. ``"below_trigger"`` when the force never reaches the trigger;
    ``"end_of_stroke_maximum"`` when the loading branch ends within ``window`` of travel after
    the first sample of the force's maximum (nothing after the maximum could show a fall: a
    monotone curve is this case); else ``"no_significant_drop"``."""
    if not window > 0.0:
        raise ParameterError("window", window, "window > 0 (in x's unit)")
    travel, f = _loading_branch(x, force)
    if f.size == 0 or float(np.max(f)) < trigger_force_N:
        return "below_trigger"
    im = int(np.argmax(f))
    if travel[-1] - travel[im] <= window * (1.0 + 1e-9):
        return "end_of_stroke_maximum"
    return "no_significant_drop"


@dataclass(frozen=True)
class RuptureIndices:
    """Both indices of one curve, each with the reason when it is undefined (else ``None``)."""

    first_crack: ForceDrop | None
    first_crack_reason: str | None
    structural_rupture: ForceDrop | None
    structural_rupture_reason: str | None


def rupture_indices(
    travel: ArrayLike,
    force: ArrayLike,
    *,
    travel_unit_m: float = 1.0,
    thresholds: DropThresholds | None = None,
    trigger_force_N: float = DEFAULT_TRIGGER_FORCE_N,
) -> RuptureIndices:
    """:func:`first_crack` and :func:`structural_rupture` of one curve, the way both the
    virtual tests (:mod:`demcal.experiments.indices`, travel in m) and the lab
    (:func:`demcal.lab.curves.curve_indices`, travel in mm: ``travel_unit_m = 1e-3``) apply
    them: the windows of ``thresholds`` (metres) are converted to travel's unit."""
    th = DropThresholds() if thresholds is None else thresholds
    if not travel_unit_m > 0.0:
        raise ParameterError("travel_unit_m", travel_unit_m, "> 0")
    wc = th.crack_window_m / travel_unit_m
    wr = None if th.rupture_window_m is None else th.rupture_window_m / travel_unit_m
    crack = first_crack(
        travel,
        force,
        window=wc,
        min_drop_N=th.crack_min_drop_N,
        min_drop_fraction=th.crack_min_drop_fraction,
        trigger_force_N=trigger_force_N,
    )
    rupture = structural_rupture(
        travel,
        force,
        window=wr,
        min_drop_N=th.rupture_min_drop_N,
        min_drop_fraction=th.rupture_min_drop_fraction,
        trigger_force_N=trigger_force_N,
    )

    def reason(found: ForceDrop | None, window: float) -> str | None:
        if found is not None:
            return None
        return no_drop_reason(travel, force, window=window, trigger_force_N=trigger_force_N)

    # without a window, a maximum within the crack window of the stroke's end is its end
    return RuptureIndices(crack, reason(crack, wc), rupture, reason(rupture, wr or wc))
