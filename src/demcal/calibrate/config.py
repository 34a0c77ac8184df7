"""The campaign config: one TOML file that says what to calibrate, against what, and how.

Everything is checked here, before any simulation starts: unknown keys, keys whose unit suffix is
not the one demcal expects, values that look like the wrong unit, ranges with ``low >= high``, a
target that is not positive, and a stage that needs a skipped one without the user giving its
result by hand. Every refusal is a :class:`~demcal.errors.ParameterError` naming the dotted field.

Units: factor values are in the unit their key names (``contact_radius_mm`` in mm,
``normal_stiffness_N_per_m3`` in N/m³, ``critical_normal_stress_Pa`` in Pa); forces are in N
(``target_N``, ``shear_flat_N``...). The campaign passes factor values to the experiments package
under those same keys (the contract of ``ExperimentConfig.with_parameters``), which converts to SI.

See ``docs/campaign.md`` for every key.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from demcal.errors import InputFileError, ParameterError
from demcal.results.factors import (  # the six factors (x1…x6): one source of truth
    EXTRA_UNITS,
    FACTORS,
    factor_info,
    factor_order,
)

#: Paper Table 2 (ranges) and Table 3 (single-factor levels, level 3 = base), used as defaults.
PAPER_RANGES: dict[str, tuple[float, float]] = {
    "contact_radius_mm": (1.2, 2.0),
    "normal_stiffness_N_per_m3": (1.0e7, 9.0e8),
    "shear_stiffness_N_per_m3": (1.0e7, 9.0e8),
    "critical_normal_stress_Pa": (1.0e6, 90.0e6),
    "critical_shear_stress_Pa": (1.0e6, 90.0e6),
    "bond_radius_mm": (1.2, 2.0),
}
PAPER_LEVELS: dict[str, list[float]] = {
    "contact_radius_mm": [1.2, 1.4, 1.6, 1.8, 2.0],
    "normal_stiffness_N_per_m3": [1.0e7, 5.0e7, 1.0e8, 5.0e8, 9.0e8],
    "shear_stiffness_N_per_m3": [1.0e7, 5.0e7, 1.0e8, 5.0e8, 9.0e8],
    "critical_normal_stress_Pa": [1.0e6, 5.0e6, 10.0e6, 50.0e6, 90.0e6],
    "critical_shear_stress_Pa": [1.0e6, 5.0e6, 10.0e6, 50.0e6, 90.0e6],
    "bond_radius_mm": [1.2, 1.4, 1.6, 1.8, 2.0],
}

STAGES = (
    "single_factor",
    "screening",
    "steepest_ascent",
    "box_behnken",
    "optimization",
    "validation",
)
BLADES = ("flat", "arc", "oblique")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CampaignInfo(_Strict):
    """``[campaign]``: name, base packing seed, replicates."""

    name: str = "campaign"
    description: str = ""
    seed: int = Field(1, ge=0)
    #: number of runs, each with its own packing seed (seed, seed+1, ...), at replicated points
    replicates: int = Field(3, ge=1, le=50)
    #: which points are replicated: "center" (screening and Box–Behnken centre), "optimum"
    #: (the confirmation run), "base" (the single-factor base point)
    replicate_at: list[Literal["center", "optimum", "base"]] = ["center", "optimum"]


class MaterialSection(_Strict):
    """``[material]``: material file(s) per the contract, and/or inline tables that override."""

    include: list[str] = []
    materials: dict[str, dict[str, Any]] = {}
    interactions: dict[str, dict[str, Any]] = {}


class TestSection(_Strict):
    """``[test]``: the calibration test and its target."""

    #: experiment config file (relative to the campaign file); the shear test of the contract
    config: str | None = None
    preset: str | None = None
    #: a Python callable instead of the DEM experiment: ``"pkg.module:func"`` or
    #: ``"path/file.py:func"``, called as ``func(params, test, seed) -> dict`` of indices
    #: (optionally with a ``"curve"`` entry of arrays)
    function: str | None = None
    blade: Literal["flat", "arc", "oblique"] = "flat"
    index: str = "max_force_N"
    #: required unless the campaign names its responses in ``[[responses]]``
    target_N: float | None = None
    #: standard error of the measured target, N (standard deviation of the lab trials / √n);
    #: widens the band within which the target counts as reached (docs/campaign.md §7)
    target_std_error_N: float | None = None
    #: the narrowest band, % of target_N, within which the target counts as reached (used when
    #: the measured and simulated scatter are unknown or smaller)
    target_tolerance_percent: float = 5.0
    #: changes to every experiment config of the campaign, as dotted keys of the experiment
    #: file (``"simulation.speed_factor" = 20``, ``"test.travel_mm" = 6``): a fidelity chosen
    #: by the campaign; passed to ``ExperimentConfig.with_parameters``
    overrides: dict[str, Any] = {}

    @model_validator(mode="after")
    def _check(self) -> TestSection:
        if self.target_N is not None and not (self.target_N > 0.0 and math.isfinite(self.target_N)):
            raise ParameterError("test.target_N", self.target_N, "a measured force > 0 N")
        se = self.target_std_error_N
        if se is not None and not (se >= 0.0 and math.isfinite(se)):
            raise ParameterError(
                "test.target_std_error_N", se, "a standard error >= 0 N (or leave it out)"
            )
        tp = self.target_tolerance_percent
        if not (0.0 < tp < 100.0 and math.isfinite(tp)):
            raise ParameterError("test.target_tolerance_percent", tp, "0 < percent < 100")
        for k in self.overrides:
            if k in {f"bonds.{f}" for f in FACTORS} | {"simulation.seed", "test.blade"}:
                raise ParameterError(
                    f"test.overrides.{k}",
                    self.overrides[k],
                    "a key the campaign does not set itself (not a factor, seed or blade)",
                )
            if "." not in k:
                raise ParameterError(
                    f"test.overrides.{k}", self.overrides[k], "a dotted key 'section.key'"
                )
        if (self.config is None) == (self.function is None):
            raise ParameterError(
                "test.config",
                self.config,
                "exactly one of test.config (an experiment TOML) or test.function",
            )
        return self


class ValidationMeasured(_Strict):
    """``[validation.measured]``: measured values the calibrated model is compared with: maximum
    shear forces and the compression rupture force (N), the deformation at rupture (mm, from the
    trigger point) and the elastic modulus (MPa; omitted: the specimen material's modulus in the
    compression config, i.e. the lab's value, Table 1: 7.93 MPa)."""

    shear_flat_N: float | None = None
    shear_arc_N: float | None = None
    shear_oblique_N: float | None = None
    compression_rupture_N: float | None = None
    compression_deformation_mm: float | None = Field(default=None, gt=0.0)
    elastic_modulus_MPa: float | None = Field(default=None, gt=0.0)


class ValidationSection(_Strict):
    """``[validation]``: the tests the calibrated parameters are checked in."""

    #: experiment config of the shear test (default: test.config) and its preset
    shear_config: str | None = None
    shear_preset: str | None = None
    compression_config: str | None = None
    compression_preset: str | None = None
    blades: list[Literal["flat", "arc", "oblique"]] = list(BLADES)
    shear_index: str = "max_force_N"
    compression_index: str = "rupture_force_N"
    measured: ValidationMeasured = ValidationMeasured()
    #: measured force curves for the report's figures: test -> texture-analyzer export
    #: (``shear_flat``, ``shear_arc``, ``shear_oblique``, ``compression``), read by demcal.lab
    curves: dict[str, str] = {}
    #: the export's layout, a demcal.lab.curves preset ("generic", "tms-pro", "demcal")
    curve_format: str = "generic"
    #: runs per validation test, each on its own packing: the mean, its 95 % confidence
    #: interval and the 95 % prediction interval of one bulb (Student t) are reported
    replicates: int = Field(1, ge=1, le=50)
    #: packings the calibration never used (seeds from campaign.seed + VALIDATION_SEED_OFFSET)
    #: instead of the campaign seed
    fresh_packings: bool = False


class FactorSpec(_Strict):
    """``[factors.<key>]``: the allowed range, the single-factor levels and the base value."""

    low: float
    high: float
    levels: list[float] | None = None
    base: float | None = None


class SingleFactorStage(_Strict):
    enabled: bool = True
    factors: list[str] | None = None
    #: the level (1-based) every other factor is held at
    base_level: int = Field(3, ge=1)


class ScreeningStage(_Strict):
    enabled: bool = True
    design: Literal["fractional", "full", "plackett_burman"] = "fractional"
    #: generators of the fractional factorial, e.g. ["E=ABC", "F=BCD"] (default: the doe
    #: package's minimum-aberration choice for 2^(6-2), resolution IV)
    generators: list[str] | None = None
    alpha: float = Field(0.05, gt=0.0, lt=1.0)
    center_points: int = Field(1, ge=0)
    #: screening levels: "single_factor" (from that stage's decision), "ranges" (the factor
    #: ranges) or a table factor -> [low, high]
    levels: Literal["single_factor", "ranges"] | dict[str, list[float]] = "single_factor"
    #: when no factor reaches p < alpha, the number with the largest |t| taken on
    fallback_count: int = Field(3, ge=1)
    #: at most this many significant factors (largest |t| first) go on to the steepest ascent
    #: and the response surface, the others held at their base level (the paper carried three;
    #: a Box–Behnken design of k factors has 2k(k − 1) + centre runs: 12 for 3, 24 for 4,
    #: 40 for 5); None: every significant factor
    max_significant: int | None = Field(None, ge=1)
    #: the significant factors by hand (used when this stage is skipped)
    significant: list[str] | None = None


class SteepestAscentStage(_Strict):
    enabled: bool = True
    #: factors moved (default: the significant ones from screening)
    factors: list[str] | None = None
    #: start point (actual units; default: the screening centre)
    start: dict[str, float] | None = None
    #: the user's step per factor (actual units); default: from the screening fit
    step: dict[str, float] | None = None
    #: step of the factor with the largest |coefficient|, in coded units of the screening design
    key_step_coded: float = Field(0.5, gt=0.0, le=2.0)
    max_steps: int = Field(8, ge=2, le=100)
    #: steps run at once (0 = as many as workers)
    batch: int = Field(0, ge=0)


class BoxBehnkenStage(_Strict):
    enabled: bool = True
    #: the region by hand: factor -> [low, high] (used when steepest ascent is skipped)
    bracket: dict[str, list[float]] | None = None
    center_points: int = Field(5, ge=1)
    model: Literal["linear", "2fi", "quadratic"] = "quadratic"
    reduce: bool = False
    #: [[responses]] only: at most this many designs added, each re-centred on a desirability
    #: optimum that lies on the last design's edge without meeting every target (none when a
    #: target lies outside its response's reach); the fit then uses every run
    augment: int = Field(1, ge=0, le=5)


class OptimizationStage(_Strict):
    enabled: bool = True
    starts: int = Field(20, ge=1)
    #: the calibrated values by hand (used when box_behnken is skipped)
    optimum: dict[str, float] | None = None
    confirm: bool = True


class ValidationStage(_Strict):
    enabled: bool = True
    #: calibrated values by hand (used when optimization is skipped)
    parameters: dict[str, float] | None = None


class Stages(_Strict):
    single_factor: SingleFactorStage = SingleFactorStage()
    screening: ScreeningStage = ScreeningStage()
    steepest_ascent: SteepestAscentStage = SteepestAscentStage()
    box_behnken: BoxBehnkenStage = BoxBehnkenStage()
    optimization: OptimizationStage = OptimizationStage()
    validation: ValidationStage = ValidationStage()


class Execution(_Strict):
    """``[execution]``: where runs execute."""

    #: local process-pool workers (0 = number of CPU cores)
    workers: int = Field(0, ge=0)
    #: Dask scheduler address ("tcp://host:8786"); empty = local process pool
    scheduler: str = ""
    #: how many times a failed run is tried again
    retries: int = Field(1, ge=0, le=5)


METHODS = ("chain", "bayesian", "both")
RESPONSE_TESTS = ("shear_flat", "shear_arc", "shear_oblique", "compression")


class ResponseSpec(_Strict):
    """``[[strategy.responses]]``: one measured index of the Bayesian likelihood."""

    #: the virtual test that gives the index: shear_flat, shear_arc, shear_oblique, compression
    test: str
    #: the index of that test (``max_force_N``, ``rupture_force_N``, ...)
    index: str
    #: measured mean, in the index's unit (N for forces)
    measured: float
    #: standard error of that mean (the lab's standard deviation / √trials), same unit
    std_error: float


#: the tests a ``[[responses]]`` table may name
RESPONSE_KINDS = ("shear", "compression")


#: unit suffixes an index name may end with
INDEX_UNITS = ("N", "mm", "m", "MPa", "Pa", "J", "s")


def index_unit(index: str) -> str:
    """The unit suffix of an index name: ``max_force_N`` -> ``N``,
    ``deformation_at_rupture_m`` -> ``m``, ``virtual_elastic_modulus_MPa`` -> ``MPa``; ``""``
    for a count such as ``bonds_broken``."""
    suffix = index.rsplit("_", 1)[-1] if "_" in index else ""
    return suffix if suffix in INDEX_UNITS else ""


class Response(_Strict):
    """``[[responses]]``: one measured response of a multi-response calibration.

    The measured mean and its uncertainty are given in keys named with the index's unit
    (``measured_N``, ``sd_N`` with ``n``, or ``std_error_N`` for ``max_force_N``;
    ``measured_m`` for ``deformation_at_rupture_m``); the loader moves them into ``measured``,
    ``sd``, ``std_error`` (see :meth:`_unit_keys`)."""

    #: a name for tables and warnings (default ``<test>_<index>``)
    name: str = ""
    #: ``shear`` (with ``blade``) or ``compression``
    test: str
    #: shear only: the blade of the test
    blade: str | None = None
    #: the index of the test's result (``max_force_N``, ``rupture_force_N``, ...)
    index: str
    measured: float
    #: standard deviation of the lab trials and their number (the standard error is sd/√n)
    sd: float | None = None
    n: int | None = None
    #: or the standard error of the measured mean directly
    std_error: float | None = None
    #: the narrowest band, % of the measured value, within which the response counts as met
    tolerance_percent: float = 5.0
    #: Bayesian route only: the scale of a systematic model error on this response, % of the
    #: measured value (the half-normal prior of demcal.doe.bayes.likelihood's discrepancy term,
    #: integrated out; 0: none). A judgement of the model class, fixed before running: it
    #: widens the posterior by what it states (docs/bayes.md, section 4)
    discrepancy_percent: float = Field(0.0, ge=0.0, le=100.0)
    #: compression only: experiment TOML and preset of the test (default:
    #: validation.compression_config / compression_preset)
    config: str | None = None
    preset: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _unit_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        d = dict(data)
        where = d.pop("_field", "responses")
        index = d.get("index")
        if not isinstance(index, str) or not index:
            raise ParameterError(f"{where}.index", index, "the name of an index, e.g. max_force_N")
        unit = index_unit(index)
        sfx = f"_{unit}" if unit else ""
        for stem in ("measured", "sd", "std_error"):
            keys = [k for k in d if k == stem or (k.startswith(stem + "_") and k != "std_error")]
            if stem == "sd":
                keys = [k for k in keys if not k.startswith("std_error")]
            for k in keys:
                if k != stem + sfx:
                    raise ParameterError(
                        f"{where}.{k}",
                        d[k],
                        f"{stem}{sfx} (the index {index} is in {unit or 'no unit'})",
                    )
                d[stem] = d.pop(k)
        if "measured" not in d:
            raise ParameterError(
                f"{where}.measured{sfx}", None, f"the measured mean of {index}, in {unit or '1'}"
            )
        return d

    @property
    def test_name(self) -> str:
        """The campaign's test name: ``shear_<blade>`` or ``compression``."""
        return f"shear_{self.blade or 'flat'}" if self.test == "shear" else "compression"

    @property
    def unit(self) -> str:
        return index_unit(self.index)

    @property
    def standard_error(self) -> float:
        """The standard error of the measured mean: ``std_error`` or ``sd / √n``."""
        if self.std_error is not None:
            return float(self.std_error)
        return float(self.sd) / math.sqrt(float(self.n))  # type: ignore[arg-type]


def _check_responses(cfg: CampaignConfig) -> None:
    """``[[responses]]``: each response's test, blade, values and uncertainty; the compression
    experiment; then ``[test]``'s single-response keys are filled from the first response (the
    *primary* one, whose tables the chain's single-response report shows)."""
    rs = cfg.responses
    t = cfg.test
    if not rs:
        if t.target_N is None:
            raise ParameterError(
                "test.target_N", None, "a measured force > 0 N (or [[responses]] tables)"
            )
        return
    for key in ("target_N", "target_std_error_N", "target_tolerance_percent", "index", "blade"):
        if key in t.model_fields_set:
            raise ParameterError(
                f"test.{key}",
                getattr(t, key),
                "no value when the campaign names [[responses]] (each response has its own "
                "index, measured value, uncertainty and tolerance)",
            )
    if cfg.strategy.responses:
        raise ParameterError(
            "strategy.responses",
            [r.test for r in cfg.strategy.responses],
            "no [[strategy.responses]] when [[responses]] is given (the Bayesian route uses "
            "[[responses]])",
        )
    names: set[str] = set()
    pairs: set[tuple[str, str]] = set()
    comp_files: set[tuple[str | None, str | None]] = set()
    for i, r in enumerate(rs):
        f = f"responses[{i}]"
        if r.test not in RESPONSE_KINDS:
            raise ParameterError(f"{f}.test", r.test, "one of " + ", ".join(RESPONSE_KINDS))
        if r.test == "shear":
            if r.blade is None:
                object.__setattr__(r, "blade", "flat")
            if r.blade not in BLADES:
                raise ParameterError(f"{f}.blade", r.blade, "one of " + ", ".join(BLADES))
            for key in ("config", "preset"):
                if getattr(r, key) is not None:
                    raise ParameterError(
                        f"{f}.{key}",
                        getattr(r, key),
                        "no value for a shear response (shear runs use test.config/test.preset)",
                    )
        elif r.blade is not None:
            raise ParameterError(f"{f}.blade", r.blade, "no blade for a compression response")
        u = r.unit
        sx = f"_{u}" if u else ""
        if not (math.isfinite(r.measured) and r.measured > 0.0):
            raise ParameterError(f"{f}.measured{sx}", r.measured, f"a measured value > 0 {u}")
        if r.std_error is not None:
            if r.sd is not None or r.n is not None:
                raise ParameterError(
                    f"{f}.std_error{sx}", r.std_error, f"either std_error{sx} or sd{sx} with n"
                )
            if not (math.isfinite(r.std_error) and r.std_error > 0.0):
                raise ParameterError(f"{f}.std_error{sx}", r.std_error, f"a standard error > 0 {u}")
        elif r.sd is not None or r.n is not None:
            if r.sd is None or not (math.isfinite(r.sd) and r.sd > 0.0):
                raise ParameterError(f"{f}.sd{sx}", r.sd, f"the trials' standard deviation > 0 {u}")
            if r.n is None or r.n < 2:
                raise ParameterError(f"{f}.n", r.n, "the number of lab trials, >= 2")
        else:
            raise ParameterError(
                f"{f}.std_error{sx}",
                None,
                f"the measurement's uncertainty: std_error{sx}, or sd{sx} with n (trials)",
            )
        tp = r.tolerance_percent
        if not (0.0 < tp < 100.0 and math.isfinite(tp)):
            raise ParameterError(f"{f}.tolerance_percent", tp, "0 < percent < 100")
        if not r.name:
            object.__setattr__(r, "name", f"{r.test_name}_{r.index}")
        if r.name in names:
            raise ParameterError(f"{f}.name", r.name, "a name not already used by a response")
        names.add(r.name)
        if (r.test_name, r.index) in pairs:
            raise ParameterError(
                f"{f}.index", r.index, f"an index not already given for {r.test_name}"
            )
        pairs.add((r.test_name, r.index))
        if r.test == "compression" and r.config is not None:
            comp_files.add((r.config, r.preset))
    v = cfg.validation
    if comp_files:
        if len(comp_files) > 1:
            raise ParameterError(
                "responses.config", sorted(c for c, _ in comp_files), "one compression config"
            )
        (cf, cp) = comp_files.pop()
        if v.compression_config is not None and (v.compression_config, v.compression_preset) != (
            cf,
            cp,
        ):
            raise ParameterError(
                "validation.compression_config",
                v.compression_config,
                f"the responses' compression config {cf!r} (preset {cp!r}) or nothing",
            )
        object.__setattr__(v, "compression_config", cf)
        object.__setattr__(v, "compression_preset", cp)
    if t.function is None and any(r.test == "compression" for r in rs):
        if v.compression_config is None:
            i = next(i for i, r in enumerate(rs) if r.test == "compression")
            raise ParameterError(
                f"responses[{i}].config",
                None,
                "an experiment TOML of the compression test (here or validation."
                "compression_config)",
            )
    p = rs[0]
    object.__setattr__(t, "target_N", float(p.measured))
    object.__setattr__(t, "target_std_error_N", p.standard_error)
    object.__setattr__(t, "target_tolerance_percent", float(p.tolerance_percent))
    if p.test == "shear":
        object.__setattr__(t, "index", p.index)
        object.__setattr__(t, "blade", p.blade)


class Strategy(_Strict):
    """``[strategy]``: which calibration route runs (docs/bayes.md).

    ``chain`` (default): the paper's stages. ``bayesian``: a space-filling design, a Gaussian-
    process surrogate, batches where they most reduce the posterior's uncertainty, MCMC
    posterior, posterior predictive of the validation tests. ``both``: the chain, then the
    Bayesian route in the same folder (the report puts them side by side)."""

    method: str = "chain"
    #: the measured indices of the likelihood (default: the calibration test's index with
    #: ``test.target_N`` ± ``test.target_std_error_N``)
    responses: list[ResponseSpec] = []
    #: initial design: "sobol" (scrambled Sobol) or "lhs" (Latin hypercube)
    design: str = "sobol"
    #: initial design size (0 = max(6, 2k)); campaign.replicates runs go to its centre
    initial: int = Field(0, ge=0)
    #: points per batch (0 = as many as workers)
    batch: int = Field(0, ge=0)
    #: run budget of the calibration (initial design, batches, confirmations)
    max_runs: int = Field(40, ge=3, le=10000)
    #: stop rule: surrogate variance / se² over the posterior at most this, then a confirmation
    stop_ratio: float = Field(0.25, gt=0.0)
    #: factors whose prior is uniform in log(value) (e.g. the stiffnesses, 1e7…9e8 N/m³)
    log_factors: list[str] = []
    #: simulations at posterior draws per validation test (the posterior predictive)
    posterior_draws: int = Field(4, ge=2, le=100)
    #: MCMC of the final posterior: walkers (0 = max(64, 8k)) and steps per walker
    walkers: int = Field(0, ge=0)
    steps: int = Field(1000, ge=200)


class CampaignConfig(_Strict):
    """The whole campaign, validated. Build with :func:`load_campaign_config`."""

    campaign: CampaignInfo = CampaignInfo()
    material: MaterialSection = MaterialSection()
    #: overrides merged into the experiment config's ``[specimen]`` table
    specimen: dict[str, Any] = {}
    test: TestSection
    validation: ValidationSection = ValidationSection()
    factors: dict[str, FactorSpec] = {}
    stages: Stages = Stages()
    execution: Execution = Execution()
    strategy: Strategy = Strategy()
    #: the measured responses of a multi-response calibration (``[[responses]]``); empty: the
    #: single response of ``[test]`` (``target_N``, ``index``)
    responses: list[Response] = []
    #: directory the relative paths are resolved against (set by the loader)
    base_dir: str = "."
    #: the trial sets a target was read from (``test.target_from``,
    #: ``responses[].measured_from``): source, mean, std_error, sd, n, ci95, outliers per set
    trial_sets: dict[str, Any] = {}

    # ----------------------------------------------------------------- derived views
    @property
    def factor_names(self) -> list[str]:
        """The factors of this campaign: the paper's in paper order, then the extra ones (dotted
        experiment-config keys) in the order given."""
        return factor_order(self.factors)

    def base_point(self) -> dict[str, float]:
        """Every factor at its base value (level ``base_level``, paper: level 3)."""
        return {k: float(self.factors[k].base) for k in self.factor_names}

    def path(self, rel: str) -> Path:
        """A config-relative path made absolute."""
        p = Path(rel).expanduser()
        return p if p.is_absolute() else (Path(self.base_dir) / p).resolve()

    def canonical_json(self) -> str:
        """Canonical JSON of the config (sorted keys), the basis of :meth:`config_hash`."""
        d = self.model_dump(mode="json")
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def config_hash(self) -> str:
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()

    # ----------------------------------------------------------------- checks
    @model_validator(mode="after")
    def _check_all(self) -> CampaignConfig:
        _check_responses(self)
        _check_factors(self)
        _check_stages(self)
        _check_strategy(self)
        return self


def _fmt_allowed_names() -> str:
    return (
        "one of " + ", ".join(FACTORS) + ", or a dotted experiment-config key ending in a unit "
        "suffix (" + ", ".join(EXTRA_UNITS) + "), e.g. bonds.joint.strength_factor"
    )


def _unit_hint(name: str) -> str | None:
    """If ``name`` looks like a known factor with another unit suffix, say which key to use."""
    for key in FACTORS:
        stem = key.rsplit("_", 1)[0] if key.endswith(("_mm", "_Pa")) else key.split("_N_")[0]
        if name != key and name.startswith(stem):
            return f"did you mean '{key}' (value in {FACTORS[key]['unit']})?"
    return None


def _check_factor_name(field: str, name: str) -> None:
    if factor_info(name) is None:
        raise ParameterError(field, name, _fmt_allowed_names(), _unit_hint(name))


def _check_value(field: str, name: str, value: float) -> None:
    info = factor_info(name)
    assert info is not None
    v = float(value)
    if info.get("extra"):  # an experiment-config key: the experiments package checks its value
        if not math.isfinite(v):
            raise ParameterError(field, value, f"a finite value in {info['unit']}")
        return
    lo, hi = info["plausible"]
    if not math.isfinite(v) or v <= 0.0:
        raise ParameterError(field, value, f"a finite value > 0 in {FACTORS[name]['unit']}")
    if not (lo <= v <= hi):
        raise ParameterError(
            field,
            value,
            f"a value in {FACTORS[name]['unit']} between {lo:g} and {hi:g}",
            "the value looks like it is in another unit",
        )


def _check_factors(cfg: CampaignConfig) -> None:
    if not cfg.factors:
        raise ParameterError("factors", {}, "at least one factor table, " + _fmt_allowed_names())
    for k in cfg.test.overrides:
        if k in cfg.factors:
            raise ParameterError(
                f"test.overrides.{k}",
                cfg.test.overrides[k],
                "a key that is not one of the campaign's factors",
            )
    base_level = cfg.stages.single_factor.base_level
    for name, spec in cfg.factors.items():
        f = f"factors.{name}"
        _check_factor_name("factors", name)
        _check_value(f"{f}.low", name, spec.low)
        _check_value(f"{f}.high", name, spec.high)
        if not spec.low < spec.high:
            raise ParameterError(f"{f}.low", spec.low, f"low < high = {spec.high:g}")
        if spec.levels is not None:
            if len(spec.levels) < 2:
                raise ParameterError(f"{f}.levels", spec.levels, "at least two levels")
            for i, v in enumerate(spec.levels):
                if not (spec.low <= v <= spec.high):
                    raise ParameterError(
                        f"{f}.levels[{i}]", v, f"a level within [{spec.low:g}, {spec.high:g}]"
                    )
            if list(spec.levels) != sorted(set(spec.levels)):
                raise ParameterError(f"{f}.levels", spec.levels, "strictly increasing levels")
        if spec.base is not None and not (spec.low <= spec.base <= spec.high):
            raise ParameterError(
                f"{f}.base", spec.base, f"a value within [{spec.low:g}, {spec.high:g}]"
            )
        if spec.base is None:
            if spec.levels is None:
                object.__setattr__(spec, "base", 0.5 * (spec.low + spec.high))
            else:
                if base_level > len(spec.levels):
                    raise ParameterError(
                        "stages.single_factor.base_level",
                        base_level,
                        f"a level between 1 and {len(spec.levels)} (levels of {name})",
                    )
                object.__setattr__(spec, "base", float(spec.levels[base_level - 1]))


def _check_point(field: str, cfg: CampaignConfig, point: dict[str, float]) -> None:
    for name, v in point.items():
        if name not in cfg.factors:
            raise ParameterError(
                f"{field}.{name}", v, "a factor of this campaign: " + ", ".join(cfg.factor_names)
            )
        _check_value(f"{field}.{name}", name, v)
        spec = cfg.factors[name]
        if not (spec.low <= v <= spec.high):
            raise ParameterError(
                f"{field}.{name}", v, f"a value within the range [{spec.low:g}, {spec.high:g}]"
            )


def _check_names(field: str, cfg: CampaignConfig, names: list[str]) -> None:
    for n in names:
        if n not in cfg.factors:
            raise ParameterError(
                field, n, "factors of this campaign: " + ", ".join(cfg.factor_names)
            )


def _check_stages(cfg: CampaignConfig) -> None:
    st = cfg.stages
    sf, sc, sa, bb, op, va = (
        st.single_factor,
        st.screening,
        st.steepest_ascent,
        st.box_behnken,
        st.optimization,
        st.validation,
    )
    if cfg.strategy.method == "bayesian":  # the chain's stages are not run
        sf, sc, sa, bb, op = (s.model_copy(update={"enabled": False}) for s in (sf, sc, sa, bb, op))
        va = va.model_copy(update={"parameters": va.parameters or {}})
    if sf.enabled:
        names = sf.factors if sf.factors is not None else cfg.factor_names
        _check_names("stages.single_factor.factors", cfg, names)
        for n in names:
            if cfg.factors[n].levels is None:
                raise ParameterError(
                    f"factors.{n}.levels", None, "a list of levels (the single-factor stage is on)"
                )
    if sc.enabled:
        if sc.levels == "single_factor" and not sf.enabled:
            raise ParameterError(
                "stages.screening.levels",
                "single_factor",
                "'ranges' or a table factor -> [low, high] when single_factor is skipped",
            )
        if isinstance(sc.levels, dict):
            for n, lv in sc.levels.items():
                _check_names("stages.screening.levels", cfg, [n])
                if len(lv) != 2 or not lv[0] < lv[1]:
                    raise ParameterError(
                        f"stages.screening.levels.{n}", lv, "[low, high], low < high"
                    )
                _check_point("stages.screening.levels", cfg, {n: lv[0]})
                _check_point("stages.screening.levels", cfg, {n: lv[1]})
        if len(cfg.factor_names) < 2:
            raise ParameterError("factors", cfg.factor_names, "at least 2 factors for screening")
    if sc.significant is not None:
        _check_names("stages.screening.significant", cfg, sc.significant)
    if sa.enabled:
        if sa.factors is not None:
            _check_names("stages.steepest_ascent.factors", cfg, sa.factors)
        if not sc.enabled:
            if sa.factors is None and sc.significant is None:
                raise ParameterError(
                    "stages.steepest_ascent.factors",
                    None,
                    "a list of factors (or stages.screening.significant) when screening is skipped",
                )
            if sa.step is None:
                raise ParameterError(
                    "stages.steepest_ascent.step",
                    None,
                    "a step per factor (actual units) when screening is skipped",
                )
        if sa.start is not None:
            _check_point("stages.steepest_ascent.start", cfg, sa.start)
        if sa.step is not None:
            for n, v in sa.step.items():
                _check_names("stages.steepest_ascent.step", cfg, [n])
                if not (math.isfinite(v) and v != 0.0):
                    raise ParameterError(f"stages.steepest_ascent.step.{n}", v, "a step != 0")
    if bb.enabled:
        if bb.bracket is not None:
            for n, lv in bb.bracket.items():
                _check_names("stages.box_behnken.bracket", cfg, [n])
                if len(lv) != 2 or not lv[0] < lv[1]:
                    raise ParameterError(
                        f"stages.box_behnken.bracket.{n}", lv, "[low, high] with low < high"
                    )
                _check_point("stages.box_behnken.bracket", cfg, {n: lv[0]})
                _check_point("stages.box_behnken.bracket", cfg, {n: lv[1]})
        elif not sa.enabled:
            raise ParameterError(
                "stages.box_behnken.bracket",
                None,
                "a table factor -> [low, high] when steepest_ascent is skipped",
            )
    if op.enabled:
        if op.optimum is not None:
            _check_point("stages.optimization.optimum", cfg, op.optimum)
        elif not bb.enabled:
            raise ParameterError(
                "stages.optimization.optimum",
                None,
                "the calibrated values factor -> value when box_behnken is skipped",
            )
    if va.enabled:
        if va.parameters is not None:
            _check_point("stages.validation.parameters", cfg, va.parameters)
        elif not op.enabled:
            raise ParameterError(
                "stages.validation.parameters",
                None,
                "the calibrated values factor -> value when optimization is skipped",
            )
        if cfg.test.function is None:
            if (
                "compression" in _validation_tests(cfg)
                and cfg.validation.compression_config is None
            ):
                raise ParameterError(
                    "validation.compression_config",
                    None,
                    "an experiment config for the compression test "
                    "(or leave validation.measured.compression_rupture_N out)",
                )
    for key, path in cfg.validation.curves.items():
        if key not in ("shear_flat", "shear_arc", "shear_oblique", "compression"):
            raise ParameterError(
                f"validation.curves.{key}",
                path,
                "shear_flat, shear_arc, shear_oblique or compression",
            )
        import glob as _glob

        p = cfg.path(path.split("#", 1)[0])  # file#N: one test of a multi-test export
        if not (p.is_file() or p.is_dir() or _glob.glob(str(p))):
            raise ParameterError(
                f"validation.curves.{key}",
                path,
                "an existing curve file, or a folder or glob of trial curves (drawn as a band)",
            )
    for key, v in cfg.validation.measured.model_dump().items():
        if v is not None and not (math.isfinite(v) and v > 0.0):
            raise ParameterError(f"validation.measured.{key}", v, "a measured force > 0 N")


def _check_strategy(cfg: CampaignConfig) -> None:
    """``[strategy]``: the method, the measured indices of the Bayesian route, its budget."""
    st = cfg.strategy
    if st.method not in METHODS:
        raise ParameterError("strategy.method", st.method, "one of " + ", ".join(METHODS))
    if st.design not in ("sobol", "lhs"):
        raise ParameterError("strategy.design", st.design, "sobol or lhs")
    for f in st.log_factors:
        if f not in cfg.factors:
            raise ParameterError(
                "strategy.log_factors",
                f,
                "factors of this campaign: " + ", ".join(cfg.factor_names),
            )
    if st.method == "chain":
        for i, r in enumerate(cfg.responses):
            if r.discrepancy_percent > 0.0:
                raise ParameterError(
                    f"responses[{i}].discrepancy_percent",
                    r.discrepancy_percent,
                    '0 with strategy.method = "chain" (the discrepancy term is the Bayesian '
                    'route\'s: method = "bayesian" or "both")',
                )
        return
    if not st.responses:
        se = cfg.test.target_std_error_N
        if se is None or not (math.isfinite(se) and se > 0.0):
            raise ParameterError(
                "test.target_std_error_N",
                se,
                "the standard error of test.target_N in N, > 0 for the Bayesian route (e.g. the "
                "lab's standard deviation / sqrt(trials)), or [[strategy.responses]] tables",
            )
    names = set()
    for i, r in enumerate(st.responses):
        f = f"strategy.responses[{i}]"
        if r.test not in RESPONSE_TESTS:
            raise ParameterError(f"{f}.test", r.test, "one of " + ", ".join(RESPONSE_TESTS))
        if not math.isfinite(r.measured):
            raise ParameterError(f"{f}.measured", r.measured, "a finite measured value")
        if not (math.isfinite(r.std_error) and r.std_error > 0.0):
            raise ParameterError(f"{f}.std_error", r.std_error, "a standard error > 0")
        if (r.test, r.index) in names:
            raise ParameterError(f"{f}.index", r.index, f"an index not already given for {r.test}")
        names.add((r.test, r.index))
        if r.test == "compression" and cfg.test.function is None:
            if cfg.validation.compression_config is None:
                raise ParameterError(
                    "validation.compression_config",
                    None,
                    f"an experiment config for the compression test ({f} uses it)",
                )
    k = len(cfg.factor_names)
    reps = cfg.campaign.replicates
    n0 = (st.initial or max(6, 2 * k)) + (reps if reps > 1 else 0)
    if st.max_runs < n0 + 1:
        raise ParameterError(
            "strategy.max_runs",
            st.max_runs,
            f"at least {n0 + 1} (initial design {n0} runs, with the centre replicates, "
            "and one more)",
        )


def _validation_tests(cfg: CampaignConfig) -> list[str]:
    tests = [f"shear_{b}" for b in cfg.validation.blades]
    v = cfg.validation
    if v.compression_config is not None or v.measured.compression_rupture_N is not None:
        tests.append("compression")
    return tests


def validation_tests(cfg: CampaignConfig) -> list[str]:
    """The validation tests of a campaign: ``shear_<blade>`` for each blade, ``compression``."""
    return _validation_tests(cfg)


def _pydantic_to_parameter_error(exc: ValidationError) -> ParameterError:
    err = exc.errors()[0]
    field = ".".join(str(p) for p in err["loc"]) or "(top level)"
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        return ParameterError(field, err.get("input"), "no such key (see docs/campaign.md)")
    if kind == "missing":
        return ParameterError(field, None, "a value (this key is required)")
    ctx = err.get("ctx") or {}
    if isinstance(ctx.get("error"), ParameterError):
        return ctx["error"]
    return ParameterError(field, err.get("input"), err.get("msg", "see docs/campaign.md"))


def _fill_paper_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """``factors = "paper"`` (or a factor table with only some keys) takes Tables 2 and 3."""
    factors = data.get("factors", "paper")
    if factors == "paper":
        data["factors"] = {
            k: {"low": PAPER_RANGES[k][0], "high": PAPER_RANGES[k][1], "levels": PAPER_LEVELS[k]}
            for k in FACTORS
        }
    return data


def _unit_of(index: str) -> str:
    """The unit suffix of an index name (``max_force_N`` → ``N``)."""
    return index.rsplit("_", 1)[-1] if "_" in index else ""


def _trial_target(source: Any, index: str, field: str, base_dir: Path) -> dict[str, Any]:
    """The target of a set of measured trial curves (a folder or a glob, relative to the
    campaign file), read by :func:`demcal.lab.trialset.target_from_trials`: mean, standard
    error, sd, n, 95 % interval, outliers named (kept)."""
    from demcal.lab.trialset import target_from_trials

    if not isinstance(source, str) or not source:
        raise ParameterError(field, source, "a folder or glob of measured curves")
    path = Path(source)
    if not path.is_absolute():
        path = base_dir / path
    try:
        t = target_from_trials(str(path), index)
    except (ParameterError, InputFileError) as exc:
        raise ParameterError(field, source, f"a trial set of readable curves ({exc})") from None
    if int(t["n"]) < 2:
        raise ParameterError(field, source, f"at least 2 trials (found {t['n']})")
    return t


def _targets_from_trials(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """``[test] target_from`` and ``[[responses]] measured_from``: fill the measured value and
    its standard error from a trial set, unless given by hand; the set's figures are kept
    (``trial_sets``) for the report."""
    sets: dict[str, Any] = {}
    test = data.get("test")
    if isinstance(test, dict) and "target_from" in test:
        test = dict(test)
        src = test.pop("target_from")
        index = test.get("index", "max_force_N")
        t = _trial_target(src, index, "test.target_from", base_dir)
        test.setdefault("target_N", float(t["target"]))
        test.setdefault("target_std_error_N", float(t["std_error"]))
        sets["test"] = {"source": src, **t}
        data["test"] = test
    resp = data.get("responses")
    if isinstance(resp, list):
        out = []
        for i, r in enumerate(resp):
            if isinstance(r, dict) and "measured_from" in r:
                r = dict(r)
                src = r.pop("measured_from")
                index = r.get("index", "max_force_N")
                unit = _unit_of(index)
                t = _trial_target(src, index, f"responses[{i}].measured_from", base_dir)
                r.setdefault(f"measured_{unit}", float(t["target"]))
                if not any(k.startswith(("sd_", "std_error_")) for k in r):
                    r[f"std_error_{unit}"] = float(t["std_error"])
                sets[str(r.get("name", f"responses[{i}]"))] = {"source": src, **t}
            out.append(r)
        data["responses"] = out
    if sets:
        data["trial_sets"] = sets
    return data


def campaign_config_from_dict(data: dict[str, Any], base_dir: str | Path = ".") -> CampaignConfig:
    """Validate a campaign config given as a dict (the parsed TOML)."""
    data = _targets_from_trials(dict(data), Path(base_dir).resolve())
    data = _fill_paper_defaults(data)
    if isinstance(data.get("responses"), list):  # name the table in unit-key errors
        data["responses"] = [
            {**r, "_field": f"responses[{i}]"} if isinstance(r, dict) else r
            for i, r in enumerate(data["responses"])
        ]
    data["base_dir"] = str(Path(base_dir).resolve())
    try:
        return CampaignConfig.model_validate(data)
    except ValidationError as exc:
        raise _pydantic_to_parameter_error(exc) from None


#: ``[test]`` keys the loader fills from the primary response (``_check_responses``)
_FILLED_FROM_PRIMARY = (
    "target_N",
    "target_std_error_N",
    "target_tolerance_percent",
    "index",
    "blade",
)


def campaign_config_from_stored(data: dict[str, Any]) -> CampaignConfig:
    """The config a campaign store recorded (``CampaignConfig.model_dump``, the store's meta
    ``config``), validated again: the loader's normalisations are undone first, so that what
    was accepted once is accepted again. Each response's ``measured``, ``sd``, ``std_error``
    go back to their unit keys (``measured_N``, ...), and the ``[test]`` keys filled from the
    primary response are dropped. ``base_dir`` (recorded) is the folder relative paths start
    from."""
    d = json.loads(json.dumps(data))  # a deep copy of plain JSON
    base_dir = d.pop("base_dir", ".")
    rs = d.get("responses")
    if isinstance(rs, list) and rs:
        out = []
        for r in rs:
            r = dict(r)
            sfx = (
                f"_{index_unit(str(r.get('index', '')))}"
                if index_unit(str(r.get("index", "")))
                else ""
            )
            for stem in ("measured", "sd", "std_error"):
                if stem in r:
                    v = r.pop(stem)
                    if v is not None:
                        r[stem + sfx] = v
            out.append({k: v for k, v in r.items() if v is not None or k == "blade"})
        d["responses"] = out
        t = dict(d.get("test") or {})
        for k in _FILLED_FROM_PRIMARY:
            t.pop(k, None)
        d["test"] = t
    return campaign_config_from_dict(d, base_dir)


def load_campaign_config(path: str | Path) -> CampaignConfig:
    """Read and validate a campaign TOML file; relative paths are relative to its folder."""
    p = Path(path)
    if not p.is_file():
        raise InputFileError(str(p), "no such campaign file")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(str(p), f"not valid TOML: {exc}") from None
    return campaign_config_from_dict(data, p.parent)
