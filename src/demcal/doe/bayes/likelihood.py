"""The multi-response Gaussian likelihood of a calibration, on a surrogate of the model.

Measured: r indices (e.g. the flat-blade maximum force and the compression rupture force), each
as a mean ``y_j`` with its standard error ``se_j`` (the lab's standard deviation over √n
trials). The model's mean response at parameters θ is f_j(θ) (the mean over packings); the
surrogate knows it as N(μ_j(θ), σ_j²(θ)). The measurement errors of different indices are
independent, so

    log p(y | θ) = Σ_j [ −½ (y_j − μ_j(θ))² / v_j(θ) − ½ log(2π v_j(θ)) ],
    v_j(θ) = se_j² + σ_j²(θ)

(the surrogate's uncertainty about f is integrated out: where the surrogate is unsure the
likelihood is flatter, so it never claims more than the runs show). The model's run-to-run
scatter enters through σ_j²: it is the GP's noise term, learned from the replicates, and sets
how well a finite number of runs pins f down.

**Model discrepancy (optional, issue 27).** When the lab's process lies outside the model class
(no θ reproduces it), the measured mean is y_j = f_j(θ) + δ_j + ε_j with a per-index systematic
error δ_j ~ N(0, d_j²) and d_j unknown, with the weak prior d_j ~ half-normal(λ_j)
(``Observation.discrepancy_scale`` = λ_j, in the value's unit; 0: no term). Integrating d_j out
(the factors' marginal posterior is that of sampling d_j with them),

    p(y_j | θ) = ∫ N(y_j; μ_j(θ), se_j² + σ_j²(θ) + d²) p(d) dd,

by the mid-point rule on 48 equal-probability quantiles of the half-normal (d_g = λ_j
Φ⁻¹((1 + (g − ½)/48)/2)). With as many indices as factors the data cannot tell d_j (the model
reaches any y at some θ): its posterior is its prior, and the intervals widen by what λ_j
states — the user's assessment of the model's systematic error, not something the runs learn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from demcal.errors import ParameterError

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class Observation:
    """One measured index: its name, the measured mean and the mean's standard error
    (same unit, e.g. N)."""

    name: str
    value: float
    std_error: float
    discrepancy_scale: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.value):
            raise ParameterError(f"{self.name}.value", self.value, "a finite measured value")
        if not (np.isfinite(self.std_error) and self.std_error > 0.0):
            raise ParameterError(f"{self.name}.std_error", self.std_error, "a standard error > 0")
        d = self.discrepancy_scale
        if not (np.isfinite(d) and d >= 0.0):
            raise ParameterError(
                f"{self.name}.discrepancy_scale", d, "a scale >= 0 (0: no discrepancy term)"
            )


def observation_arrays(obs: Sequence[Observation]) -> tuple[np.ndarray, np.ndarray]:
    """``(values, standard errors)`` as two (r,) arrays."""
    if not obs:
        raise ParameterError("observations", [], "at least one measured index")
    return np.array([o.value for o in obs], float), np.array([o.std_error for o in obs], float)


#: equal-probability nodes of the half-normal(1) for the discrepancy's integral
DISCREPANCY_NODES = 48
_HALF_NORMAL_Q = stats.norm.ppf(
    0.5 * (1.0 + (np.arange(DISCREPANCY_NODES) + 0.5) / DISCREPANCY_NODES)
)


def discrepancy_scales(obs: Sequence[Observation]) -> np.ndarray:
    """The observations' discrepancy prior scales λ_j, (r,) (0 where there is no term)."""
    return np.array([o.discrepancy_scale for o in obs], float)


def log_likelihood(
    mean: np.ndarray,
    var: np.ndarray,
    values: np.ndarray,
    std_errors: np.ndarray,
    discrepancy: np.ndarray | None = None,
) -> np.ndarray:
    """log p(y | θ) of the module doc for m parameter points: ``mean``, ``var`` (m, r) are the
    surrogate's μ and σ² there; ``discrepancy`` (r,) the half-normal scales λ_j of the
    discrepancy term (None or 0: none); returns (m,)."""
    v = np.asarray(var, float) + np.asarray(std_errors, float) ** 2
    d = np.asarray(values, float) - np.asarray(mean, float)
    lam = None if discrepancy is None else np.asarray(discrepancy, float)
    if lam is None or not np.any(lam > 0.0):
        return -0.5 * np.sum(d * d / v + np.log(v) + _LOG_2PI, axis=-1)
    vg = v[..., None] + (lam[:, None] * _HALF_NORMAL_Q[None, :]) ** 2  # (m, r, G)
    lg = -0.5 * (d[..., None] ** 2 / vg + np.log(vg) + _LOG_2PI)
    per = special.logsumexp(lg, axis=-1) - np.log(DISCREPANCY_NODES)
    return np.sum(per, axis=-1)


def standardized_misfit(mean: np.ndarray, values: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """max_j |y_j − m_j| / scale_j for each row of ``mean`` (m, r): how many standard
    deviations the worst index is off."""
    return np.max(np.abs(np.asarray(mean, float) - values) / scale, axis=-1)
