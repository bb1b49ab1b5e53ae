import gc
import os
import subprocess
import sys
from pathlib import Path

import pytest
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _collect_garbage():
    """Free PETSc objects at the same point on every rank (collective destroys)."""
    yield
    gc.collect()


@pytest.fixture
def fresh(tmp_path):
    """A folder two levels below tmp_path that does not exist yet: outputs must make it."""
    d = tmp_path / "not" / "yet"
    assert not d.parent.exists()
    return d


@pytest.fixture
def comm():
    return MPI.COMM_WORLD


def script_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def run_script(args, cwd=None, timeout=900):
    """Run a demo or CLI as a user would; returns CompletedProcess (text)."""
    return subprocess.run([sys.executable, *map(str, args)], cwd=cwd or ROOT, env=script_env(),
                          capture_output=True, text=True, timeout=timeout)


def matrix_info(A) -> str:
    """PETSc's ASCII_INFO view of a sequential matrix (a factor's only view) as text:
    whether it uses the I-node routines, its nonzeros."""
    import tempfile

    from petsc4py import PETSc

    with tempfile.TemporaryDirectory() as d:
        path = f"{d}/info.txt"
        v = PETSc.Viewer().createASCII(path, comm=PETSc.COMM_SELF)
        v.pushFormat(PETSc.Viewer.Format.ASCII_INFO)
        A.view(v)
        v.destroy()
        return open(path).read()
