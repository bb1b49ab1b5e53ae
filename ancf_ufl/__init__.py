"""ancf_ufl: planar ANCF beams as UFL forms for FEniCSx 0.11.

Li, Peng, Wang, Zhu, Gantes: a non-locking planar ANCF beam element and the
deployment dynamics of a scissor linear array. See README.md.
"""

import time as _time

#: when the package started to load (before dolfinx): the start of a run's set-up clock
T_IMPORT = _time.perf_counter()

import os as _os  # noqa: E402

# UCX's memory hooks (libucs, loaded with Open MPI) take 0.4 s when MPI loads and serve
# RDMA registration caches only; a run on one machine (shared memory) does not use them.
# Set UCX_MEM_EVENTS=yes before starting to keep them (benchmarks/bench_scaling.py).
_os.environ.setdefault("UCX_MEM_EVENTS", "no")

from ._stack import check_stack  # noqa: E402

check_stack()

from .bars import Bar  # noqa: E402
from .elements import ClassicalBeam, NonLockingBeam  # noqa: E402
from .energy import TABLE1, TABLE4, Material  # noqa: E402
from .model import BeamModel, ModelError  # noqa: E402
from .sections import HollowSection, RectangularSection, Section  # noqa: E402
from .solvers import ConvergenceError, StaticSolver  # noqa: E402

__version__ = "0.1.0"
__all__ = [
    "Bar", "BeamModel", "ClassicalBeam", "ConvergenceError", "HollowSection", "Material",
    "ModelError", "NonLockingBeam", "RectangularSection", "Section", "StaticSolver",
    "TABLE1", "TABLE4",
]
