"""What every stage of the chain shares: the :class:`Stage` interface, the :class:`Point` a stage
asks the campaign to run, the campaign's error and the small statistics the stages report.

A stage is an object with a ``name`` (its key in the store and the report), ``plan(ctx)`` (how
many runs it will ask for, for :meth:`Campaign.plan <demcal.calibrate.campaign.Campaign.plan>`)
and ``run(ctx)``, which records either the config's "skipped" decision or the one
``decide(ctx)`` returns. ``ctx`` is the running
:class:`~demcal.calibrate.campaign.Campaign`: a stage evaluates its points with
``ctx.evaluate(name, points)`` (stored, reused on resume, run on the executor) and reads the
earlier stages' decisions from ``ctx.decisions``. Evaluating and deciding are one method
because some stages choose their next points from the responses they got (steepest ascent
walks until it passes the target).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd

from demcal.errors import DemcalError

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign


class CampaignError(DemcalError, RuntimeError):
    """A stage cannot go on (e.g. too many of its runs failed to fit its model)."""


@dataclass(frozen=True)
class Point:
    """A point a stage asks for: factor values (all campaign factors), test, replicate, seed."""

    label: str
    values: dict[str, float]
    test: str
    replicate: int = 0
    seed: int = 0


class Stage(ABC):
    """One stage of the calibration chain (see the module doc)."""

    #: the stage's key in the store, the plan and the report
    name: ClassVar[str]

    def enabled(self, ctx: Campaign) -> bool:
        """Whether the config runs this stage (``[stages.<name>] enabled``)."""
        return True

    def skipped(self, ctx: Campaign) -> dict[str, Any]:
        """The decision recorded when the config skips the stage."""
        return {"why": "skipped in the config"}

    def plan(self, ctx: Campaign) -> int | None:
        """Runs the stage will ask for (at most), before anything runs; None: not listed."""
        return None

    @abstractmethod
    def decide(self, ctx: Campaign) -> dict[str, Any]:
        """Evaluate the stage's points through ``ctx.evaluate`` and return its decision."""

    def run(self, ctx: Campaign) -> None:
        """Run the stage on ``ctx`` and record its decision (``ctx._decide``)."""
        if not self.enabled(ctx):
            ctx._decide(self.name, "skipped", self.skipped(ctx))
            return
        ctx._decide(self.name, "done", self.decide(ctx))


def per_test(ctx: Campaign, n: int | None) -> int | None:
    """A multi-response stage's runs: every point runs every test the responses need."""
    if n is None:
        return None
    return n * len({r.test_name for r in ctx.cfg.responses})


def _fit_or_explain(stage: str, rows: pd.DataFrame, names: list[str], **kw: Any) -> Any:
    """``demcal.doe.models.fit`` of the response ``F``; when it cannot be fitted because runs
    failed, say so in terms of the campaign."""
    from demcal.doe.models import fit as doe_fit

    n_ok = int(rows["F"].notna().sum())
    try:
        return doe_fit(rows, names, "F", **kw)
    except DemcalError as exc:
        raise CampaignError(
            f"{stage}: {n_ok} of {len(rows)} runs succeeded, too few to fit the "
            f"{kw.get('model', '')} model ({exc}); the failed runs and their errors are in the "
            "store: see `demcal status DIR`"
        ) from None


def _mean_or_none(vals: Sequence[float | None]) -> float | None:
    v = [float(a) for a in vals if a is not None]
    return float(np.mean(v)) if v else None


def _intervals(vals: Sequence[float | None]) -> dict[str, Any]:
    """Mean of a validation test's replicate packings with the 95 % confidence interval of the
    model's mean (x̄ ± t s/√n) and the 95 % prediction interval of one more bulb
    (x̄ ± t s √(1 + 1/n)), Student t with n − 1 degrees of freedom."""
    from scipy import stats

    v = np.array([float(a) for a in vals if a is not None])
    out: dict[str, Any] = {"n": int(v.size), "values": v.tolist()}
    if v.size < 2:
        return out
    m, s = float(v.mean()), float(v.std(ddof=1))
    t = float(stats.t.ppf(0.975, v.size - 1))
    out.update(
        {
            "sd": s,
            "cv_percent": 100.0 * s / m if m else None,
            "ci95": [m - t * s / np.sqrt(v.size), m + t * s / np.sqrt(v.size)],
            "pi95": [m - t * s * np.sqrt(1 + 1 / v.size), m + t * s * np.sqrt(1 + 1 / v.size)],
        }
    )
    return out


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _scatter(ys: Sequence[float]) -> dict[str, float | int | None]:
    """Mean, sample standard deviation s, coefficient of variation and the 95 % confidence
    interval of the mean, mean ± t(0.975, n − 1) s/√n (Student), of replicate responses."""
    a = np.asarray([v for v in ys if v is not None], float)
    if a.size == 0:
        return {"n": 0, "mean": None, "std": None, "cv_percent": None, "ci95": None}
    sd = float(a.std(ddof=1)) if a.size > 1 else None
    m = float(a.mean())
    ci = None
    if sd is not None:
        from scipy import stats

        h = float(stats.t.ppf(0.975, a.size - 1)) * sd / math.sqrt(a.size)
        ci = [m - h, m + h]
    return {
        "n": int(a.size),
        "mean": m,
        "std": sd,
        "cv_percent": (100.0 * sd / m) if (sd is not None and m) else None,
        "ci95": ci,
        "min": float(a.min()),
        "max": float(a.max()),
    }
