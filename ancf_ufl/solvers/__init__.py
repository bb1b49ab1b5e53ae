"""Static (load-stepped SNES) and dynamic (generalized-alpha) solvers."""

from .static import ConvergenceError, StaticSolver

__all__ = ["ConvergenceError", "StaticSolver"]
