"""demcal's DEM engine: Hertz–Mindlin (no slip) contacts with rolling friction, EDEM-style
bonds, moving triangle-mesh walls, velocity-Verlet integration with an automatic time step,
recorders and checkpoints. See docs/engine.md for the equations and the verification cases.

The engine imports nothing of demcal but :mod:`demcal.materials`, :mod:`demcal.errors` and
:mod:`demcal.units`.
"""

import os

# Numba's OpenMP threads spin while waiting by default; on a loaded machine (more runnable
# processes than cores) a spinning thread that waits for a descheduled one burns whole time
# slices (measured 40 ms/step instead of 1.2 ms on the reference bulb). Sleep instead, unless
# the user chose otherwise. Must be set before the OpenMP runtime starts.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from demcal.engine.layout import spatial_order  # noqa: E402
from demcal.engine.recorders import Recorder  # noqa: E402
from demcal.engine.simulation import BondView, Simulation  # noqa: E402
from demcal.engine.state import ParticleState  # noqa: E402
from demcal.engine.timestep import bond_time_step, rayleigh_time_step  # noqa: E402
from demcal.engine.walls import LinearMotion, TriangleMesh  # noqa: E402

__all__ = [
    "BondView",
    "LinearMotion",
    "ParticleState",
    "Recorder",
    "Simulation",
    "TriangleMesh",
    "bond_time_step",
    "rayleigh_time_step",
    "spatial_order",
]
