"""The six calibration factors of the paper (x1…x6): names, symbols, labels, units.

One source of truth for the campaign (:mod:`demcal.calibrate.config` imports it) and for the
report (:mod:`demcal.report`), which reads results and knows nothing of how they were made.
"""

from __future__ import annotations

from typing import Any

#: The six calibration factors of the paper (x1…x6), in paper order, with their unit and a range
#: of plausible magnitudes in that unit (a value outside it almost surely has the wrong unit).
FACTORS: dict[str, dict[str, Any]] = {
    "contact_radius_mm": {
        "symbol": "x1",
        "label": "particle contact radius",
        "unit": "mm",
        "plausible": (0.01, 100.0),
    },
    "normal_stiffness_N_per_m3": {
        "symbol": "x2",
        "label": "normal stiffness per unit area",
        "unit": "N/m^3",
        "plausible": (1.0e2, 1.0e16),
    },
    "shear_stiffness_N_per_m3": {
        "symbol": "x3",
        "label": "tangential stiffness per unit area",
        "unit": "N/m^3",
        "plausible": (1.0e2, 1.0e16),
    },
    "critical_normal_stress_Pa": {
        "symbol": "x4",
        "label": "critical normal stress",
        "unit": "Pa",
        "plausible": (1.0e1, 1.0e11),
    },
    "critical_shear_stress_Pa": {
        "symbol": "x5",
        "label": "critical tangential stress",
        "unit": "Pa",
        "plausible": (1.0e1, 1.0e11),
    },
    "bond_radius_mm": {
        "symbol": "x6",
        "label": "bonding radius",
        "unit": "mm",
        "plausible": (0.01, 100.0),
    },
}
