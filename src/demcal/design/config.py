"""The blade-design study file (``demcal design CONFIG``), validated by pydantic.

Lab units in the keys, as everywhere in demcal. Example: ``examples/ftb_blade_design.toml``;
every key is in docs/blades.md ("The study file").

```toml
[design]
experiment = "ftb_shear.toml"     # the virtual shear test (relative to this file)
preset = "full"
blade = "oblique"                 # the family the factors vary
kind = "bbd"                      # bbd, ccd, factorial or lhs (space-filling)
n_center = 3                      # centre points, each on its own packing (seeds seed, seed+1 ...)
seed = 1

[bulb]
campaign = "../runs/ftb_calibration"   # its summary.json "calibrated"; or parameters = {...}

[factors.edge_angle_deg]
low = 0.0
high = 45.0

[[goals]]
response = "max_force_N"
kind = "minimize"
```
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from demcal.errors import InputFileError, ParameterError

#: factors that are blade geometry (``test.tool_geometry`` keys of demcal.tools)
GEOMETRY_FACTORS = (
    "edge_angle_deg",
    "bevel_angle_deg",
    "thickness_mm",
    "height_mm",
    "length_mm",
    "arc_radius_mm",
)
#: factors that are test settings: the slice–push ratio and the cutting speed
TEST_FACTORS = {
    "slice_push_ratio": "test.slice_push_ratio",
    "speed_mm_per_min": "test.speed_mm_per_min",
}
#: the responses fitted for every study (indices of demcal.experiments.shear / cutting)
RESPONSES = (
    "max_force_N",
    "mean_force_N",
    "work_J",
    "damage_bonds",
    "specific_cutting_energy_J_per_m2",
)
#: the paper's three blades (Zheng et al. 2025, Fig. 16), always run as reference points
PAPER_BLADES = ("flat", "arc", "oblique")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class DesignSection(_Strict):
    """``[design]``: the experiment, the blade family, the design and its packings."""

    name: str = "blade design"
    experiment: str
    preset: str | None = None
    blade: Literal["flat", "arc", "oblique"] = "oblique"
    kind: Literal["bbd", "ccd", "factorial", "lhs"] = "bbd"
    n_center: int = Field(default=3, ge=1)
    lhs_points: int = Field(default=12, ge=4)
    replicates: int = Field(default=1, ge=1)
    seed: int = Field(default=1, ge=0)
    model: Literal["linear", "2fi", "quadratic"] | None = None
    reduce: bool = True
    alpha_out: float = Field(default=0.10, gt=0.0, lt=1.0)
    geometry: dict[str, float | bool] = Field(default_factory=dict)
    stop_after_break: bool = True
    overrides: dict[str, Any] = Field(default_factory=dict)


class BulbSection(_Strict):
    """``[bulb]``: the calibrated bulb — a campaign folder (its ``summary.json``
    ``calibrated`` values and the model its ``campaign.toml`` ran, ``[test.overrides]``:
    bond classes, heterogeneity, friction) and/or explicit ``parameters`` (these win)."""

    campaign: str | None = None
    parameters: dict[str, float] = Field(default_factory=dict)


class FactorSpec(_Strict):
    """``[factors.NAME]``: the factor's range (actual units of its name)."""

    low: float
    high: float

    @model_validator(mode="after")
    def _range(self) -> FactorSpec:
        if not self.high > self.low:
            raise ValueError(f"high = {self.high} must be > low = {self.low}")
        return self


class GoalSpec(_Strict):
    """``[[goals]]``: one response's goal of the Derringer–Suich desirability."""

    response: str
    kind: Literal["minimize", "maximize", "target", "in_range"] = "minimize"
    target: float | None = None
    low: float | None = None
    high: float | None = None
    weight: float = Field(default=1.0, ge=0.1, le=10.0)
    importance: int = Field(default=3, ge=1, le=5)


class ConfirmationSection(_Strict):
    """``[confirmation]``: the recommended blade run again on fresh packings."""

    packings: int = Field(default=3, ge=1)
    first_seed: int = Field(default=101, ge=0)


class ExecutionSection(_Strict):
    """``[execution]``: local processes (``workers``, 0 = one per core) or a Dask scheduler."""

    workers: int = Field(default=0, ge=0)
    scheduler: str | None = None


class ReferencesSection(_Strict):
    """``[references]``: blades run as they are in the experiment file, at the centre
    packings (the paper's three always; more may be added)."""

    blades: list[Literal["flat", "arc", "oblique"]] = Field(default_factory=lambda: [])


class DesignConfig(_Strict):
    """A complete study file."""

    design: DesignSection
    bulb: BulbSection = Field(default_factory=BulbSection)
    factors: dict[str, FactorSpec]
    goals: list[GoalSpec] = Field(default_factory=list)
    confirmation: ConfirmationSection = Field(default_factory=ConfirmationSection)
    execution: ExecutionSection = Field(default_factory=ExecutionSection)
    references: ReferencesSection = Field(default_factory=ReferencesSection)
    source: str | None = None

    @model_validator(mode="after")
    def _consistent(self) -> DesignConfig:
        allowed = (*GEOMETRY_FACTORS, *TEST_FACTORS)
        for name in self.factors:
            if name not in allowed:
                raise ValueError(f"factor {name!r}: allowed: one of {', '.join(allowed)}")
        if not self.factors:
            raise ValueError("no [factors.NAME] table: at least one factor")
        k = len(self.factors)
        if self.design.kind == "bbd" and k < 3:
            raise ValueError(f"kind = 'bbd' needs at least 3 factors (got {k}); use ccd")
        if self.design.kind == "ccd" and k < 2:
            raise ValueError(f"kind = 'ccd' needs at least 2 factors (got {k})")
        for g in self.goals:
            if g.response not in RESPONSES:
                raise ValueError(
                    f"goal response {g.response!r}: allowed: one of {', '.join(RESPONSES)}"
                )
        return self

    @property
    def base_dir(self) -> Path:
        return Path(self.source).parent if self.source else Path.cwd()

    def path(self, rel: str) -> Path:
        """A path of the file, relative to the file's folder."""
        p = Path(rel)
        return p if p.is_absolute() else self.base_dir / p

    @property
    def reference_blades(self) -> list[str]:
        """The paper's three blades, then any extra ones, each once."""
        out = list(PAPER_BLADES)
        out += [b for b in self.references.blades if b not in out]
        return out

    def bulb_model(self) -> dict[str, Any]:
        """The calibrated model's experiment overrides: the ``[test.overrides]`` the campaign
        ran (its store's recorded config; else the folder's ``campaign.toml``), e.g.
        ``bonds.joint``, ``bonds.heterogeneity``, ``interactions.FTB-FTB.static_friction``,
        the speed factor; {} without a campaign. A
        bulb calibrated with a weak lobe joint and Weibull strengths is that bulb only with
        them, so the study runs them too; ``[design.overrides]`` wins where both set a key."""
        if not self.bulb.campaign:
            return {}
        folder = self.path(self.bulb.campaign)
        db = folder / "campaign.sqlite"
        if db.is_file():  # the config the campaign ran, as its store recorded it
            import sqlite3

            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            try:
                row = con.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
            finally:
                con.close()
            if row is not None:
                return dict((json.loads(row[0]).get("test") or {}).get("overrides") or {})
        toml_path = folder / "campaign.toml"
        if not toml_path.is_file():
            raise InputFileError(
                str(toml_path),
                "no campaign.toml nor campaign.sqlite in the campaign folder (bulb.campaign): "
                "the model it calibrated is unknown; run the campaign with `demcal run`, or "
                "give [bulb] parameters and the model in [design.overrides] without "
                "bulb.campaign",
            )
        try:
            data = tomllib.loads(toml_path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(str(toml_path), f"not valid TOML: {exc}") from None
        return dict((data.get("test") or {}).get("overrides") or {})

    def bulb_parameters(self) -> dict[str, float]:
        """The bulb's parameters: the campaign folder's ``summary.json`` ``calibrated``
        values, overridden by ``[bulb] parameters``; {} when neither is given (the experiment
        file's own bonds)."""
        out: dict[str, float] = {}
        if self.bulb.campaign:
            folder = self.path(self.bulb.campaign)
            summary = folder / "summary.json"
            if not summary.is_file():
                raise InputFileError(
                    str(summary),
                    "no summary.json in the campaign folder (bulb.campaign): run the "
                    "campaign first, or give [bulb] parameters",
                )
            data = json.loads(summary.read_text())
            cal = data.get("calibrated")
            if not cal:
                raise InputFileError(
                    str(summary), "no 'calibrated' parameters (did the campaign finish?)"
                )
            out.update({k: float(v) for k, v in cal.items()})
        out.update(self.bulb.parameters)
        return out


def load_design_config(path: str | Path) -> DesignConfig:
    """Read and validate a study file; errors name the field, the value and what is allowed."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(str(path), "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(str(path), f"not valid TOML: {exc}") from None
    data["source"] = str(path.resolve())
    try:
        return DesignConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "design file"
        value = err.get("input")
        if err["type"] == "extra_forbidden":
            raise ParameterError(
                field, value, "no such key here (unknown keys are refused)"
            ) from None
        if err["type"] == "missing":
            raise ParameterError(field, "<missing>", "a value is required") from None
        if isinstance(value, dict):
            value = f"the table [{field}]"
        raise ParameterError(field, value, err["msg"].removeprefix("Value error, ")) from None
