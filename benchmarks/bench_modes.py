"""Cost of a modal analysis: the first 10 modes of the 100-SLE array at one angle.

The array of the scaling benchmark (Table 4 tubes, 1 m bars, 1 element per bar) with its
slider locked at theta = 80 deg (ancf_ufl/modes.py: SLEPc Krylov-Schur, shift-and-invert
at -1, LU: PETSc's on one rank, MUMPS on more). Prints one row per run: ranks, DOFs, the set-up
(gmsh, spaces, forms, constraints), the mass matrix, the solve (tangent assembly, the
factorisation and the iterations) and the first frequencies. Without --one it runs itself
under mpirun -n 1 and -n 2 and writes benchmarks/results/modes.json (benchmarks/report.py
renders it in docs/performance.md).

Run:  scripts/inenv python3 benchmarks/bench_modes.py [--n-sle 100] [--nev 10]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import mpirun_json, save  # noqa: E402

TAG = "modes-json"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n-sle", type=int, default=100)
    p.add_argument("--nev", type=int, default=10)
    p.add_argument("--theta", type=float, default=80.0)
    p.add_argument("--one", action="store_true", help="one run on this process's ranks")
    args = p.parse_args(argv)
    if not args.one:
        rows = [mpirun_json(n, Path(__file__), ["--one", "--n-sle", args.n_sle, "--nev",
                                                 args.nev, "--theta", args.theta], TAG)
                for n in (1, 2)]
        for r in rows:
            print(r["line"])
        save("modes", {"n_sle": args.n_sle, "nev": args.nev, "theta_deg": args.theta,
                       "runs": rows})
        return
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    from ancf_ufl.modes import ModalSolver
    from ancf_ufl.modes_path import lock_drive
    from ancf_ufl.structures import ScissorArray

    array = ScissorArray(n=args.n_sle, theta0=args.theta, comm=comm)
    lock_drive(array)
    array.model.compile()
    t1 = time.perf_counter()
    solver = ModalSolver(array.model, nev=args.nev)
    t2 = time.perf_counter()
    r = solver.solve()
    t3 = time.perf_counter()
    its = solver.eps.getIterationNumber()
    times = [comm.allreduce(x, op=MPI.MAX) for x in (t1 - t0, t2 - t1, t3 - t2)]
    m = array.model
    dofs, reduced = m.num_dofs, m.num_dofs_reduced
    if comm.rank == 0:
        line = (f"{args.n_sle}-SLE array, theta = {args.theta:g} deg, slider locked: "
                f"{comm.size} rank(s), {dofs} DOFs ({reduced} after joints), "
                f"{args.nev} modes: set-up {times[0]:.2f} s, mass {times[1]:.3f} s, solve "
                f"{times[2]:.3f} s ({its} Krylov-Schur restarts); f1..f3 = "
                f"{', '.join(f'{f:.6g}' for f in r.frequencies_hz[:3])} Hz")
        print(f"{TAG} " + json.dumps({
            "ranks": comm.size, "dofs": dofs, "dofs_reduced": reduced, "setup_s": times[0],
            "mass_s": times[1], "solve_s": times[2], "restarts": its,
            "frequencies_hz": [float(f) for f in r.frequencies_hz], "line": line}))


if __name__ == "__main__":
    main()
