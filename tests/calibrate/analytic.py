"""Responses from known functions of the six factors, for testing the campaign's stage logic.

``quadratic`` is a polynomial of total degree 2 in the factors' actual units, so a quadratic
response surface over any box reproduces it exactly; the place where it equals the target is then
known exactly and the confirmation run must hit the target to rounding.

    F = 10 + 12 s2 + 6 s3 + 8 v6 + 2 s2 s3 − s2² + 0.05 v1 + 0.04 v4 + 0.03 v5   [N]

with s2 = x2/1e8, s3 = x3/1e8 (N/m³), v6 = (x6 − 1.6)/0.2, v1 = (x1 − 1.6)/0.2 (mm),
v4 = (x4 − 1e7)/4e7, v5 = (x5 − 1e7)/4e7 (Pa). Replicates (other seeds) add a deterministic
offset 0.3·z(seed), z standard normal drawn from the seed.
"""

from __future__ import annotations

import hashlib
import os
import time

import numpy as np

BASE_SEED = 1


def poly(p: dict) -> float:
    s2 = p["normal_stiffness_N_per_m3"] / 1e8
    s3 = p["shear_stiffness_N_per_m3"] / 1e8
    v6 = (p["bond_radius_mm"] - 1.6) / 0.2
    v1 = (p["contact_radius_mm"] - 1.6) / 0.2
    v4 = (p["critical_normal_stress_Pa"] - 1e7) / 4e7
    v5 = (p["critical_shear_stress_Pa"] - 1e7) / 4e7
    return 10 + 12 * s2 + 6 * s3 + 8 * v6 + 2 * s2 * s3 - s2**2 + 0.05 * v1 + 0.04 * v4 + 0.03 * v5


def _offset(seed: int) -> float:
    if seed == BASE_SEED:
        return 0.0
    return 0.3 * float(np.random.default_rng(seed).standard_normal())


def _curve(peak: float) -> dict:
    t = np.linspace(0.0, 1.0, 51)
    f = peak * np.where(t < 0.6, t / 0.6, np.maximum(0.0, 1.0 - (t - 0.6) / 0.2))
    return {"time_s": t, "displacement_m": t * 6.667e-3, "force_N": f}


def quadratic(params: dict, test: str, seed: int) -> dict:
    """Shear: ``max_force_N`` = F (blade factor 1, 0.8, 1.2 for flat, arc, oblique);
    compression: ``rupture_force_N`` = 3 F."""
    f = poly(params) + _offset(seed)
    if test == "compression":
        return {"rupture_force_N": 3.0 * f, "curve": _curve(3.0 * f)}
    k = {"flat": 1.0, "arc": 0.8, "oblique": 1.2}[params.get("blade", "flat")]
    return {"max_force_N": k * f, "curve": _curve(k * f)}


def slow_quadratic(params: dict, test: str, seed: int) -> dict:
    """:func:`quadratic` after a pause of ``DEMCAL_TEST_SLEEP_S`` seconds (default 0.5)."""
    time.sleep(float(os.environ.get("DEMCAL_TEST_SLEEP_S", "0.5")))
    return quadratic(params, test, seed)


def failing_once(params: dict, test: str, seed: int) -> dict:
    """Fails the first time it sees a point (marker file in ``DEMCAL_TEST_MARK_DIR``), then
    answers like :func:`quadratic`: a run that needs its retry."""
    d = os.environ["DEMCAL_TEST_MARK_DIR"]
    key = hashlib.sha256(repr((sorted(params.items()), test, seed)).encode()).hexdigest()
    mark = os.path.join(d, key)
    if not os.path.exists(mark):
        open(mark, "w").close()
        raise RuntimeError("transient failure (first attempt)")
    return quadratic(params, test, seed)


def always_nan(params: dict, test: str, seed: int) -> dict:
    """A diverged run: the index is NaN."""
    return {"max_force_N": float("nan")}


def nan_at_x1_max(params: dict, test: str, seed: int) -> dict:
    """:func:`quadratic`, except that the run diverges (NaN) at contact radius 2.0 mm."""
    if params["contact_radius_mm"] >= 2.0:
        return {"max_force_N": float("nan")}
    return quadratic(params, test, seed)


def undefined_at_x1_max(params: dict, test: str, seed: int) -> dict:
    """:func:`quadratic`, except that the index is undefined (None, e.g. no rupture within the
    travel) at contact radius 2.0 mm, with a curve."""
    if params["contact_radius_mm"] >= 2.0:
        t = np.linspace(0.0, 1.0, 11)
        return {"max_force_N": None, "curve": {"time_s": t, "force_N": 5.0 * t}}
    return quadratic(params, test, seed)
