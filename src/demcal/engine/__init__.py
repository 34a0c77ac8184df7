"""demcal's DEM engine: Hertz–Mindlin (no slip) contacts with rolling friction, EDEM-style
bonds, moving triangle-mesh walls, velocity-Verlet integration with an automatic time step,
recorders and checkpoints. See docs/engine.md for the equations and the verification cases.

The engine imports nothing of demcal but :mod:`demcal.materials`, :mod:`demcal.errors` and
:mod:`demcal.units`.
"""

from demcal.engine import fingerprint  # noqa: F401  (the source fingerprint, taken now)
from demcal.engine.threads import default_wait_policy

# OpenMP threads that wait at a barrier spin briefly, then sleep (GOMP_SPINCOUNT), unless the
# user set OMP_WAIT_POLICY or GOMP_SPINCOUNT: unbounded spinning burns whole time slices on a
# loaded machine, sleeping at once pays a wake-up per parallel region; which thread count is
# fastest is then measured per run (threads.ThreadTuner). Must happen before the OpenMP runtime
# starts (the first parallel kernel).
default_wait_policy()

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
