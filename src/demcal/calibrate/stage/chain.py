"""The chains: which stage objects a campaign runs, in order.

:func:`single_response_chain` is the paper's chain on one measured force; with ``[[responses]]``
:func:`multi_response_chain` runs each stage's multi-response class (same stage names, so the
store, resume and the report work unchanged), the reach pre-design when the single-factor tests
are skipped, and the per-response summary at the end. :func:`chain_for` picks one from the
config; :meth:`Campaign.run <demcal.calibrate.campaign.Campaign.run>` runs it and
:meth:`Campaign.plan <demcal.calibrate.campaign.Campaign.plan>` sums its ``plan``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from demcal.calibrate.stage.base import Stage
from demcal.calibrate.stage.box_behnken import BoxBehnken, MultiBoxBehnken
from demcal.calibrate.stage.optimization import MultiOptimization, Optimization
from demcal.calibrate.stage.reach import Reach
from demcal.calibrate.stage.responses import Responses
from demcal.calibrate.stage.screening import MultiScreening, Screening
from demcal.calibrate.stage.single_factor import MultiSingleFactor, SingleFactor
from demcal.calibrate.stage.steepest_ascent import MultiSteepestAscent, SteepestAscent
from demcal.calibrate.stage.validation import Validation

if TYPE_CHECKING:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.multi import MultiChain


def single_response_chain() -> list[Stage]:
    """single_factor, screening, steepest_ascent, box_behnken, optimization, validation."""
    return [
        SingleFactor(),
        Screening(),
        SteepestAscent(),
        BoxBehnken(),
        Optimization(),
        Validation(),
    ]


def multi_response_chain(chain: MultiChain) -> list[Stage]:
    """The multi-response stages sharing ``chain`` (targets, reach, fits): single_factor, reach
    (only without single-factor tests), screening, steepest_ascent, box_behnken, optimization,
    validation (as the single-response chain), responses."""
    return [
        MultiSingleFactor(chain),
        Reach(chain),
        MultiScreening(chain),
        MultiSteepestAscent(chain),
        MultiBoxBehnken(chain),
        MultiOptimization(chain),
        Validation(),
        Responses(chain),
    ]


def chain_for(camp: Campaign) -> list[Stage]:
    """The chain the campaign's config asks for: multi-response with ``[[responses]]``."""
    if camp.cfg.responses:
        from demcal.calibrate.multi import MultiChain

        return multi_response_chain(MultiChain(camp))
    return single_response_chain()


def run_chain(camp: Campaign, stages: list[Stage]) -> None:
    """Each stage in turn on ``camp`` (its store, executor, resume)."""
    for stage in stages:
        stage.run(camp)
