"""Calibration campaigns: the paper's workflow from one config, resumable, local or on Dask.

```python
from demcal.calibrate import load_campaign_config, Campaign
cfg = load_campaign_config("examples/ftb_quick.toml")
summary = Campaign(cfg, "runs/ftb_quick", workers=2).run()
```

Modules: :mod:`~demcal.calibrate.config` (the TOML, validated before anything runs),
:mod:`~demcal.calibrate.store` (SQLite + NPZ curves), :mod:`~demcal.calibrate.executors`
(local process pool, Dask), :mod:`~demcal.calibrate.evaluate` (one run in a worker),
:mod:`~demcal.calibrate.resolve` (fully resolved run inputs and their hash),
:mod:`~demcal.calibrate.stages` (decision rules), :mod:`~demcal.calibrate.stage` (one module
per stage of the chain, single- and multi-response), :mod:`~demcal.calibrate.multi` (what the
multi-response stages share), :mod:`~demcal.calibrate.campaign` (the orchestration). See
docs/campaign.md.
"""

from demcal.calibrate.campaign import Campaign, Point, build_summary, optimize_to_target
from demcal.calibrate.config import (
    FACTORS,
    PAPER_LEVELS,
    PAPER_RANGES,
    CampaignConfig,
    campaign_config_from_dict,
    load_campaign_config,
)
from demcal.calibrate.executors import DaskExecutor, Executor, LocalExecutor, make_executor
from demcal.calibrate.store import Store, input_hash

__all__ = [
    "Campaign",
    "Point",
    "build_summary",
    "optimize_to_target",
    "FACTORS",
    "PAPER_LEVELS",
    "PAPER_RANGES",
    "CampaignConfig",
    "campaign_config_from_dict",
    "load_campaign_config",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "make_executor",
    "Store",
    "input_hash",
]
