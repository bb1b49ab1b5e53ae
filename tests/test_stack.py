"""The FEniCSx 0.11 stack inside the root: the pieces ancf_ufl stands on.

Run serially and under mpirun -n 2 (make test-mpi).
"""

import basix.ufl
import dolfinx
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
import dolfinx_mpc
import numpy as np
import pytest
import ufl
from mpi4py import MPI
from petsc4py import PETSc

pytestmark = pytest.mark.mpi


def test_versions():
    assert dolfinx.__version__.startswith("0.11.")
    assert basix.__version__.startswith("0.11.")
    assert ufl.__version__.startswith("2026.1")
    import petsc4py

    assert petsc4py.__version__.startswith("3.25")


def two_bars(comm):
    # bar A: (0,0)-(1,0) in 2 cells; bar B: (1,0)-(1,2) in 1 cell; the point (1,0) duplicated
    x = np.array([[0, 0], [0.5, 0], [1, 0], [1, 0], [1, 2]], dtype=float)
    cells = np.array([[0, 1], [1, 2], [3, 4]], dtype=np.int64)
    if comm.rank != 0:
        x, cells = np.zeros((0, 2)), np.zeros((0, 2), dtype=np.int64)
    el = ufl.Mesh(basix.ufl.element("Lagrange", "interval", 1, shape=(2,)))
    return dolfinx.mesh.create_mesh(comm, cells, el, x)


def test_disconnected_bars_mixed_space_form(comm):
    mesh = two_bars(comm)
    nverts = mesh.topology.index_map(0).size_global
    assert nverts == 5  # coincident points stay separate nodes
    me = basix.ufl.mixed_element([
        basix.ufl.element("Lagrange", "interval", 3, shape=(2,)),
        basix.ufl.element("Lagrange", "interval", 2, shape=(2,)),
    ])
    V = fem.functionspace(mesh, me)
    # P3 vector: 2*(5 vertices + 2*3 interior) = 22; P2 vector: 2*(5 + 3) = 16
    assert V.dofmap.index_map.size_global * V.dofmap.index_map_bs == 38
    # total length by a form: 1 + 2 = 3; int |x|^2 ds by hand: int_0^1 s^2 + int_0^2 (1 + s^2)
    X = ufl.SpatialCoordinate(mesh)
    length = comm.allreduce(fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=mesh))), MPI.SUM)
    moment = comm.allreduce(fem.assemble_scalar(fem.form(ufl.dot(X, X) * ufl.dx(domain=mesh))),
                            MPI.SUM)
    assert length == pytest.approx(3.0, rel=1e-14)
    assert moment == pytest.approx(1 / 3 + 2 + 8 / 3, rel=1e-13)


def test_mpc_explicit_dofs_and_snes(comm):
    """Two springs u'' = f on two bars, tied at the duplicated node by an MPC.

    -u'' = 1 on [0, 3] (bar A then bar B unrolled as one line of length 3 via
    the tie), u = 0 at both far ends: u(s) = s (3 - s)/2, so u(1) = 1.
    """
    mesh = two_bars(comm)
    V = fem.functionspace(mesh, ("Lagrange", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    L = fem.form(1.0 * v * ufl.dx)
    x = V.tabulate_dof_coordinates()[:, :2]
    n_local = V.dofmap.index_map.size_local
    # The two nodes at (1, 0): bar A's end and bar B's start, told apart by their cells.
    mesh.topology.create_connectivity(1, 0)
    orig = mesh.topology.original_cell_index
    table = {}
    for c, o in enumerate(orig):
        d = V.dofmap.cell_dofs(c)
        if o == 1:
            table["A_end"] = d[1]
        if o == 2:
            table["B_start"], table["B_end"] = d[0], d[1]
        if o == 0:
            table["A_start"] = d[0]
    gmap = V.dofmap.index_map

    def global_owner(key):
        if key in table and table[key] < n_local:
            return int(gmap.local_to_global(np.array([table[key]], dtype=np.int32))[0]), comm.rank
        return -1, -1

    info = comm.allgather({k: global_owner(k) for k in ("A_end", "B_start")})
    master_g, master_owner = max(i["A_end"] for i in info)
    mpc = dolfinx_mpc.MultiPointConstraint(V)
    slaves, masters, coeffs, owners, offsets = [], [], [], [], [0]
    if "B_start" in table and table["B_start"] < n_local:
        slaves.append(table["B_start"])
        masters.append(master_g)
        coeffs.append(1.0)
        owners.append(master_owner)
        offsets.append(1)
    mpc.add_constraint(V, np.array(slaves, dtype=np.int32), np.array(masters, dtype=np.int64),
                       np.array(coeffs, dtype=PETSc.ScalarType),
                       np.array(owners, dtype=np.int32), np.array(offsets, dtype=np.int32))
    mpc.finalize()
    ends = [table[k] for k in ("A_start", "B_end") if k in table]
    bc = fem.dirichletbc(0.0, np.array(ends, dtype=np.int32), V)
    A = dolfinx_mpc.assemble_matrix(a, mpc, bcs=[bc])
    A.assemble()
    b = dolfinx_mpc.assemble_vector(L, mpc)
    fem_petsc.apply_lifting(b, [a], [[bc]])  # zero bcs: no-op, kept for the pattern
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem_petsc.set_bc(b, [bc])

    # a linear SNES solve of the condensed system
    uh = fem.Function(mpc.function_space)
    snes = PETSc.SNES().create(comm)
    r = b.duplicate()

    def F(snes, xv, fv):
        A.mult(xv, fv)
        fv.axpy(-1.0, b)

    snes.setFunction(F, r)
    snes.setJacobian(lambda s, xv, J, P: None, A)
    snes.setType("ksponly")
    snes.getKSP().setType("preonly")
    snes.getKSP().getPC().setType("lu")
    xsol = b.duplicate()
    xsol.set(0.0)
    snes.solve(None, xsol)
    assert snes.getConvergedReason() > 0
    xsol.copy(uh.x.petsc_vec)
    uh.x.scatter_forward()
    mpc.backsubstitution(uh)
    # the exact solution is quadratic; nodal values of P1 are exact in 1D
    s_of = {"A_start": 0.0, "A_end": 1.0, "B_start": 1.0, "B_end": 3.0}
    for k, s in s_of.items():
        if k in table and table[k] < n_local:
            assert uh.x.array[table[k]] == pytest.approx(s * (3 - s) / 2, abs=1e-12)
    # the middle of bar A, at s = 0.5
    for i in range(n_local):
        if abs(x[i, 0] - 0.5) < 1e-12 and abs(x[i, 1]) < 1e-12:
            assert uh.x.array[i] == pytest.approx(0.5 * 2.5 / 2, abs=1e-12)
    for o in (snes, A, b, r, xsol):
        o.destroy()


def test_import_fails_clearly_on_wrong_dolfinx():
    import subprocess
    import sys

    code = ("import sys, types; m = types.ModuleType('dolfinx'); m.__version__ = '0.10.0'; "
            "sys.modules['dolfinx'] = m; import ancf_ufl")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode != 0
    assert "dolfinx 0.10.0 found, but 0.11.x is required" in p.stderr
    assert "scripts/inenv" in p.stderr
