"""Static (load-stepped SNES) and dynamic (generalized-alpha) solvers."""

from .dynamic import BeamProblem, GeneralizedAlpha, chung_hulbert, time_setting
from .static import ConvergenceError, StaticSolver

__all__ = ["BeamProblem", "ConvergenceError", "GeneralizedAlpha", "StaticSolver", "chung_hulbert",
           "time_setting"]
