"""Virtual compression test: a flat probe compresses the whole bulb on the base platform.

Geometry (SI, z up): base top face z = 0; the whole bulb centred on x = y = 0, lowest sphere
touching z = 0, resting as it lies (major axis on x, height on z). The flat probe (a cylinder
from ``demcal.tools.flat_probe``) starts ``start_gap_mm`` above the settled bulb's highest point
and moves along −z at ``speed_mm_per_min × speed_factor`` for ``travel_mm`` or, by default,
``start_gap + compression_strain × height``.

Stop after rupture (``test.stop_after_rupture``): the stroke ends once the force has stayed
below ``stop_force_fraction`` × its largest value so far over the last ``stop_travel_mm`` of
travel (:func:`rupture_stop_reached`, checked every 0.1 mm); the curve and its indices are the
stroke up to there. Not exact by construction — a split bulb's halves could load the probe
again — so it is measured: on 96 full paper-size strokes the rupture indices of the stopped
strokes equal the full strokes' for every rule from (0.25, 1 mm) to (0.7, 0.3 mm), while (0.8,
0.2 mm) changed 5; at the default also on the 31 strokes of the main job under the 12.7 mm probe
(bench/compression_stop_rule.py, docs/experiments.md). The maximum force is not kept: a reload
later in the stroke can pass it (10 of the 96 at the default), so calibrate on a rupture index.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from demcal.errors import ParameterError
from demcal.experiments import _adapters as ad
from demcal.experiments.base import VirtualTest
from demcal.experiments.indices import compression_indices
from demcal.experiments.shear import place_on_base


def rupture_stop_reached(
    x: np.ndarray, force: np.ndarray, fraction: float, travel_m: float, min_drop_N: float = 1.0
) -> bool:
    """The compression stop rule on the curve so far (x the probe's displacement, m; force, N):
    True once every sample of the last ``travel_m`` of travel is below ``fraction`` × the
    largest force so far, and that fall, (1 − fraction) × the largest force, is at least
    ``min_drop_N`` (so the structural rupture, docs/rupture.md, is defined on what is kept)."""
    f = np.asarray(force, dtype=np.float64)
    if f.size < 2:
        return False
    fmax = float(np.max(f))
    if (1.0 - fraction) * fmax < min_drop_N:
        return False
    travel = np.asarray(x, dtype=np.float64) - float(x[0])
    if travel[-1] < travel_m:
        return False
    lo = int(np.searchsorted(travel, travel[-1] - travel_m))
    return bool(np.all(f[lo:] < fraction * fmax))


class CompressionTest(VirtualTest):
    """Whole bulb on the base under a flat probe (see the module docstring)."""

    kind = "compression"
    tool_name = "probe"
    #: with ``stop_after_rupture``, the stop rule is checked every this many recorder samples
    STOP_CHECK_SAMPLES = 10

    def check_every(self, quantum: int) -> int | None:
        """With ``stop_after_rupture``: every :data:`STOP_CHECK_SAMPLES` samples (0.1 mm of
        travel at the default ``record_interval_mm``)."""
        return self.STOP_CHECK_SAMPLES * quantum if self.config.test.stop_after_rupture else None

    def stroke_done(self, sim: Any, t_phase: float) -> bool:
        """``stop_after_rupture``: :func:`rupture_stop_reached` on the curve recorded so far."""
        t = self.config.test
        if not t.stop_after_rupture:
            return False
        c = ad.curve_from_recorder(self._recorder, self.tool_name, 0.0)
        return rupture_stop_reached(
            c["displacement_m"], c["force_N"], t.stop_force_fraction, t.stop_travel_mm * 1e-3
        )

    def prepare_specimen(self, specimen: Any) -> Any:
        return place_on_base(specimen)

    def tool_mesh(self) -> Any:
        return ad.probe_trimesh(self.config)

    def travel(self, top: float, lead: float, lag: float) -> float:
        """``travel_mm``, or ``start_gap + compression_strain × top`` (top = bulb height)."""
        si = self.config.si
        if si.travel is not None:
            return si.travel
        return si.start_gap + self.config.test.compression_strain * top

    def indices(self, curve: dict[str, np.ndarray], travel: float) -> dict[str, Any]:
        t = self.config.test
        if curve["force_N"].size == 0:
            return {"max_force_N": None, "rupture_force_N": None}
        out = compression_indices(
            curve["displacement_m"],
            curve["force_N"],
            drop_fraction=t.rupture_drop_fraction,
            window_m=self.config.si.rupture_window,
            min_prominence_N=t.rupture_min_prominence_N,
            trigger_force_N=t.trigger_force_N,
            stiffness_low=t.stiffness_low_fraction,
            stiffness_high=t.stiffness_high_fraction,
        )
        out["mean_force_N"] = None
        return out

    def specimen_indices(
        self, spec: Any, curve: dict[str, np.ndarray], indices: dict[str, Any]
    ) -> dict[str, Any]:
        """The virtual bulb's elastic modulus by the lab's own reduction (paper Eq. 2, as
        :mod:`demcal.lab` applies it to a measured compression curve): E = F L / (S ΔL) with L
        the bulb's height, S = π a b / 4 its cross-section (a, b its extents along x and y), F and
        ΔL at the upper end of the elastic range (``stiffness_high_fraction`` of the rupture
        force, deformation from the trigger point); and E = k L / S from the slope k of that
        range (``apparent_stiffness_N_per_m``). ``None`` without a rupture point."""
        from demcal.lab import equations as eq
        from demcal.lab.curves import linear_region_fit

        out: dict[str, Any] = {
            "virtual_elastic_modulus_MPa": None,
            "virtual_elastic_modulus_slope_MPa": None,
            "specimen_height_mm": None,
            "specimen_cross_section_mm2": None,
        }
        lo = np.min(spec.positions - spec.radius[:, None], axis=0)
        hi = np.max(spec.positions + spec.radius[:, None], axis=0)
        ext_mm = (hi - lo) * 1e3
        length, area = float(ext_mm[2]), float(eq.ellipse_area(ext_mm[0], ext_mm[1]))
        out["specimen_height_mm"], out["specimen_cross_section_mm2"] = length, area
        rz, z0 = indices.get("rupture_displacement_m"), indices.get("trigger_displacement_m")
        if rz is None or z0 is None:
            return out
        z_mm = np.asarray(curve["displacement_m"]) * 1e3
        f = np.asarray(curve["force_N"])
        end = int(np.searchsorted(z_mm, rz * 1e3))
        t = self.config.test
        try:
            fit = linear_region_fit(
                z_mm, f, t.stiffness_low_fraction, t.stiffness_high_fraction, end_index=end
            )
        except ParameterError:  # too few samples in the elastic range: no modulus
            return out
        d_l = float(z_mm[fit.i1] - z0 * 1e3)
        if d_l > 0.0:
            out["virtual_elastic_modulus_MPa"] = float(
                eq.elastic_modulus_secant(f[fit.i1], length, area, d_l)
            )
        out["virtual_elastic_modulus_slope_MPa"] = float(
            eq.elastic_modulus_slope(fit.slope, length, area)
        )
        return out
