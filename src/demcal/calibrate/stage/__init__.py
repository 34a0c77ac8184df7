"""The stages of the calibration chain, one module each, all with the interface of
:class:`~demcal.calibrate.stage.base.Stage` (``name``, ``plan``, ``run``, ``decide``).

=================  ===================================================================
module             stage (single-response class; multi-response class)
=================  ===================================================================
single_factor      ``SingleFactor``; ``MultiSingleFactor``
reach              ``Reach`` (multi-response only: reach without single-factor tests)
screening          ``Screening``; ``MultiScreening`` (and ``screening_design``)
steepest_ascent    ``SteepestAscent``; ``MultiSteepestAscent``
box_behnken        ``BoxBehnken``; ``MultiBoxBehnken`` (and ``rsm_design``)
optimization       ``Optimization``; ``MultiOptimization`` (and ``optimize_to_target``)
validation         ``Validation`` (both chains)
responses          ``Responses`` (multi-response only: the per-response summary)
chain              the stage lists a config runs (:func:`~.chain.chain_for`)
=================  ===================================================================

The decision rules themselves are functions of numbers in :mod:`demcal.calibrate.stages`; the
multi-response numerics and the state the multi-response stages share are in
:mod:`demcal.calibrate.multi`. This package's ``__init__`` imports nothing, so
:mod:`demcal.calibrate.multi` can use :mod:`~demcal.calibrate.stage.base` without a cycle.
"""
