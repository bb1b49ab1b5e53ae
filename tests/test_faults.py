"""The fault cases (tests/fault_cases.py): each run as a user runs it, in a subprocess
with a timeout. The cases that launch ``mpirun -n 2`` themselves are ordinary serial
tests: they carry no ``mpi`` mark (so ``make test-mpi`` does not select them) and are
skipped when pytest itself runs under mpirun."""

import os
import subprocess
import sys

import pytest

from .fault_cases import CASES, ROOT, env, run_case

UNDER_MPI = any(k in os.environ for k in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"))


def _param(case):
    marks = [pytest.mark.skipif(UNDER_MPI, reason="launches processes itself; run serially")]
    return pytest.param(case, id=f"{case.category.split()[0].lower()}-{case.id}", marks=marks)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_fault(case, tmp_path):
    out = run_case(case, tmp_path)
    assert out.clean, out.report()


def test_cases_import_without_dolfinx():
    code = ("import sys; sys.modules['dolfinx'] = None; sys.modules['petsc4py'] = None; "
            "import tests.fault_cases as f; print(len(f.CASES))")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env(), capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0 and int(p.stdout) == len(CASES), p.stderr
