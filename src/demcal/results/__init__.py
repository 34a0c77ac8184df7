"""Campaign results, neutral ground between the campaign and the report.

:mod:`demcal.calibrate` writes a campaign folder and imports this package; :mod:`demcal.report`
reads a campaign folder through it and never imports :mod:`demcal.calibrate`. Nothing here knows
of DEM runs:

- :data:`FACTORS`: the six factors' names, symbols, labels, units (one source of truth);
- :func:`decision_line`: a stage decision in one line;
- :class:`CampaignResults`: a read-only snapshot of a campaign folder (store, summary, curves).
"""

from demcal.results.campaign import CampaignResults, RunRecord, Slot, run_from_row
from demcal.results.decisions import decision_line
from demcal.results.factors import FACTORS

__all__ = ["FACTORS", "CampaignResults", "RunRecord", "Slot", "decision_line", "run_from_row"]
