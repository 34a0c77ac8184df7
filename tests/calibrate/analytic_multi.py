"""Two responses of three factors whose solution is known, for the multi-response chain.

With s2 = x2/1e8 (normal stiffness, N/m³) and v5 = x5/1e7 (critical shear stress, Pa):

    shear (flat)  max_force_N     = 10 + 4 s2 + 3 v5 + 0.1 s2 v5              [N]
    compression   rupture_force_N = 20 + 6 s2 − 2 v5 + 0.05 s2²                [N]

The bond radius x6 moves neither: no response determines it. At TRUTH (s2 = 3, v5 = 4) the
two are MEASURED = (35.2, 30.45) N; the Jacobian there is [[4.4, 3.3], [6.3, −2]], so that
point is the only one in the box with both values. Replicates (seeds other than 1) add a
deterministic offset 0.2 z(seed, test), z standard normal. ``unreachable`` is the same model
with the compression force capped: it never exceeds 80 N.
"""

from __future__ import annotations

import numpy as np

TRUTH = {"normal_stiffness_N_per_m3": 3.0e8, "critical_shear_stress_Pa": 4.0e7}


def means(p: dict) -> tuple[float, float]:
    s2 = p["normal_stiffness_N_per_m3"] / 1e8
    v5 = p["critical_shear_stress_Pa"] / 1e7
    return 10 + 4 * s2 + 3 * v5 + 0.1 * s2 * v5, 20 + 6 * s2 - 2 * v5 + 0.05 * s2**2


MEASURED = means(TRUTH)  # (35.2, 30.45)


def _offset(seed: int, test: str) -> float:
    if seed == 1:
        return 0.0
    z = np.random.default_rng([seed, len(test)]).standard_normal()
    return 0.2 * float(z)


def _curve(peak: float) -> dict:
    t = np.linspace(0.0, 1.0, 41)
    f = peak * np.where(t < 0.6, t / 0.6, np.maximum(0.0, 1.0 - (t - 0.6) / 0.2))
    return {"time_s": t, "displacement_m": t * 6.0e-3, "force_N": f}


def two_targets(params: dict, test: str, seed: int) -> dict:
    f, c = means(params)
    if test == "compression":
        v = c + _offset(seed, test)
        return {"rupture_force_N": v, "max_force_N": 1.1 * v, "curve": _curve(v)}
    k = {"flat": 1.0, "arc": 0.8, "oblique": 1.2}[params.get("blade", "flat")]
    v = k * (f + _offset(seed, test))
    return {"max_force_N": v, "curve": _curve(v)}


#: the joint model: the lobe joint's strength factor j (an extra factor, a dotted experiment-
#: config key) scales the compression force only
JOINT = "bonds.joint.strength_factor"
JOINT_TRUTH = {"normal_stiffness_N_per_m3": 3.0e8, JOINT: 0.5}


def joint_means(p: dict) -> tuple[float, float]:
    s2 = p["normal_stiffness_N_per_m3"] / 1e8
    return 10 + 4 * s2, (20 + 6 * s2) * p[JOINT]


JOINT_MEASURED = joint_means(JOINT_TRUTH)  # (22.0, 19.0)


def joint_targets(params: dict, test: str, seed: int) -> dict:
    f, c = joint_means(params)
    if test == "compression":
        return {"rupture_force_N": c + _offset(seed, test)}
    return {"max_force_N": f + _offset(seed, test)}


def proportional(params: dict, test: str, seed: int) -> dict:
    """The compression force is 3 × the flat-blade force at every setting: each target can lie
    inside its own reach while no setting meets both unless they stand in the ratio 3."""
    f, _ = means(params)
    if test == "compression":
        return {"rupture_force_N": 3.0 * f}
    return {"max_force_N": f}
