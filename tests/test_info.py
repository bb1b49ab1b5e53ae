"""``ancf-ufl info`` (ancf_ufl/info.py): its lines against independent checks."""

import importlib.metadata
import os
import subprocess
import sys

import pytest
from mpi4py import MPI
from petsc4py import PETSc

from ancf_ufl.info import DIRECT, report
from ancf_ufl.solvers import native

from .conftest import ROOT, script_env


@pytest.fixture(scope="module")
def lines():
    return report()


def line(lines, start):
    hits = [s for s in lines if s.startswith(start)]
    assert len(hits) == 1, (start, lines)
    return hits[0]


def factorises(solver: str) -> bool:
    """Whether PETSc factorises and solves a 2x2 system with ``solver`` (LU; Cholesky
    for cholmod): whether that package works, found without asking PETSc's configuration."""
    A = PETSc.Mat().createAIJ([2, 2], nnz=2, comm=PETSc.COMM_SELF)
    A.setValues([0, 1], [0, 1], [[4.0, 1.0], [1.0, 3.0]])
    A.assemble()
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("cholesky" if solver == "cholmod" else "lu")
    pc.setFactorSolverType(solver)
    b, x = A.createVecs()
    b.set(1.0)
    try:
        ksp.setUp()
        ksp.solve(b, x)
        return abs(x.getArray()[0] - 2.0 / 11.0) < 1e-12
    except PETSc.Error:
        return False
    finally:
        for o in (ksp, A, b, x):
            o.destroy()


@pytest.mark.mpi
def test_names_dolfinx_mpc_and_its_version(lines):
    import dolfinx_mpc

    v = importlib.metadata.version("dolfinx_mpc")
    # dolfinx_mpc 0.11 has no __version__; where it has one, the two must agree
    assert getattr(dolfinx_mpc, "__version__", v) == v
    assert f"dolfinx_mpc {v}" in line(lines, "dolfinx ")
    import dolfinx

    assert f"dolfinx {dolfinx.__version__}," in line(lines, "dolfinx ")


@pytest.mark.mpi
def test_gmsh_and_mpi(lines):
    import gmsh

    assert line(lines, "gmsh ") == f"gmsh {gmsh.__version__}"
    assert line(lines, "mpi4py ").endswith(f"MPI size {MPI.COMM_WORLD.size}")


@pytest.mark.mpi
def test_direct_solvers_match_a_factorisation(lines):
    text = line(lines, "PETSc direct solvers: ").removeprefix("PETSc direct solvers: ")
    said = dict(item.rsplit(" ", 1) for item in text.split(", "))
    assert set(said) == set(DIRECT)
    for solver in ("mumps", "superlu", "superlu_dist", "umfpack", "klu", "cholmod",
                   "strumpack", "pastix"):
        assert (said[solver] == "yes") == factorises(solver), solver


@pytest.mark.mpi
def test_native_line_agrees_with_load(lines):
    built = native.load(MPI.COMM_WORLD) is not None
    text = line(lines, "C solve of the parallel LU: ")
    if built:
        assert text.startswith("C solve of the parallel LU: built, "), text
        assert os.path.exists(text.split("built, ", 1)[1])
    else:
        assert "fallback to NumPy: " in text, text


def test_native_line_switched_off():
    env = script_env()
    env["ANCF_UFL_NATIVE_SOLVE"] = "0"
    out = subprocess.run([sys.executable, "-m", "ancf_ufl", "info"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert ("C solve of the parallel LU: fallback to NumPy: switched off by "
            "ANCF_UFL_NATIVE_SOLVE=0") in out.stdout.splitlines()


@pytest.mark.mpi
def test_ffcx_cache(lines):
    import dolfinx.jit

    assert line(lines, "FFCx cache ") == f"FFCx cache {dolfinx.jit.get_options()['cache_dir']}"
