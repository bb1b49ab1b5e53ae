"""What ``ancf-ufl info`` prints: the stack this package runs on, as lines of text.

:func:`report` is collective over ``MPI.COMM_WORLD`` (the C solve's status is decided
with :func:`ancf_ufl.solvers.native.load`, which builds its cache on rank 0 while the
others wait); every rank gets the same lines, the command prints rank 0's.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os

#: direct (LU / Cholesky) solver packages PETSc may have been configured with, by the
#: name PETSc knows them by (``-pc_factor_mat_solver_type``)
DIRECT = ("mumps", "superlu", "superlu_dist", "umfpack", "klu", "cholmod", "strumpack",
          "pastix", "mkl_pardiso", "mkl_cpardiso")
#: other external packages of PETSc that matter here (preconditioners, orderings, ...)
OTHER = ("hypre", "scalapack", "ptscotch", "parmetis", "metis", "hdf5")


def version(module: str, dist: str | None = None) -> str | None:
    """The version of an importable module: its ``__version__``, else its distribution's
    (dolfinx_mpc 0.11 has no ``__version__``); None if it does not import."""
    try:
        mod = importlib.import_module(module)
    except ImportError:
        return None
    v = getattr(mod, "__version__", None)
    if v:
        return str(v)
    try:
        return importlib.metadata.version(dist or module)
    except importlib.metadata.PackageNotFoundError:
        return "unknown version"


def petsc_packages(names) -> dict[str, bool]:
    """Which of ``names`` PETSc was configured with (``PETSc.Sys.hasExternalPackage``)."""
    from petsc4py import PETSc

    return {n: bool(PETSc.Sys.hasExternalPackage(n)) for n in names}


def ffcx_cache() -> str:
    """Where dolfinx's JIT keeps the compiled forms (XDG_CACHE_HOME moves it)."""
    try:
        import dolfinx.jit

        return str(dolfinx.jit.get_options()["cache_dir"])
    except Exception:  # noqa: BLE001 (an older or newer dolfinx: its documented default)
        base = os.getenv("XDG_CACHE_HOME", os.path.expanduser("~/.cache"))
        return os.path.join(base, "fenics")


def native_line(comm=None) -> str:
    """The C solve of the substructuring LU (solvers/native.py): built, or the fallback."""
    from .solvers import native

    ok, why = native.status(comm)
    if ok:
        return f"C solve of the parallel LU: built, {why}"
    return f"C solve of the parallel LU: fallback to NumPy: {why}"


def report() -> list[str]:
    """The lines of ``ancf-ufl info``."""
    import petsc4py
    from mpi4py import MPI
    from petsc4py import PETSc

    import ancf_ufl

    comm = MPI.COMM_WORLD
    lines = [f"ancf_ufl {ancf_ufl.__version__}"]
    stack = [("dolfinx", "fenics-dolfinx"), ("basix", "fenics-basix"), ("ufl", "fenics-ufl"),
             ("ffcx", "fenics-ffcx"), ("dolfinx_mpc", "dolfinx_mpc")]
    lines.append(", ".join(f"{m} {version(m, d) or 'not installed'}" for m, d in stack))
    pv = ".".join(map(str, PETSc.Sys.getVersion()))
    slepc = version("slepc4py")
    lines.append(f"petsc4py {petsc4py.__version__} (PETSc {pv}), "
                 f"slepc4py {slepc or 'not installed'}")
    lines.append(f"gmsh {version('gmsh') or 'not installed'}")
    lib = MPI.Get_library_version().strip().splitlines()[0].split(",")[0]
    lines.append(f"mpi4py {version('mpi4py')}, MPI {'.'.join(map(str, MPI.Get_version()))} "
                 f"({lib}), MPI size {comm.size}")
    direct = petsc_packages(DIRECT)
    other = petsc_packages(OTHER)
    lines.append("PETSc direct solvers: " + ", ".join(
        f"{n} {'yes' if have else 'no'}" for n, have in direct.items()))
    lines.append("PETSc other packages: " + ", ".join(
        f"{n} {'yes' if have else 'no'}" for n, have in other.items()))
    lines.append(native_line(comm))
    lines.append(f"FFCx cache {ffcx_cache()}")
    return lines
