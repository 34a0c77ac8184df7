"""demcal: calibration and validation of bonded-particle DEM models of agricultural products.

Packages, one concern each (dependencies point one way, top to bottom):

- ``demcal.engine``      the DEM engine (Hertz–Mindlin, EDEM-style bonds, mesh walls); imports
                         nothing else of demcal but ``materials``, ``errors`` and ``units``
- ``demcal.specimen``    bulb shapes (scan import, parametric FTB), sphere filling, bond network
- ``demcal.tools``       blades, probe and base platform as triangle meshes
- ``demcal.experiments`` virtual texture-analyzer tests (shear, compression) and their indices
- ``demcal.doe``         designed experiments, response-surface fits, ANOVA, optimisation;
                         pure statistics, imports no DEM
- ``demcal.lab``         reduction of physical trials (paper Eqs 1–6) and texture-analyzer curves
- ``demcal.calibrate``   calibration campaigns (stages, store, executors)
- ``demcal.results``     what a finished campaign holds, read-only (factor names, stage
                         decisions, ``CampaignResults`` over a campaign folder): the ground
                         that ``calibrate`` writes and ``report`` reads; imports neither
- ``demcal.report``      figures, HTML/Markdown report, VTK export; reads ``demcal.results``,
                         never ``demcal.calibrate``
- ``demcal.cli``         the ``demcal`` command
"""

__version__ = "0.1.0"
