"""The ``ancf-ufl`` command (entry point reserved; scene runs come with the front-end issue).

Today: ``ancf-ufl info`` prints the stack's versions, the MPI size and the FFCx cache.
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ancf-ufl", description="planar ANCF beams on FEniCSx 0.11")
    sub = p.add_subparsers(dest="cmd")
    sub.add_parser("info", help="versions of the stack, MPI size, FFCx cache")
    args = p.parse_args(argv)
    if args.cmd != "info":
        p.print_help()
        return 2
    try:
        import ancf_ufl  # noqa: F401  (checks the stack)
    except ImportError as err:
        print(f"ancf-ufl: {err}", file=sys.stderr)
        return 2
    import os

    import basix
    import dolfinx
    import petsc4py
    import ufl
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(f"ancf_ufl {ancf_ufl.__version__}")
        print(f"dolfinx {dolfinx.__version__}, basix {basix.__version__}, ufl {ufl.__version__}, "
              f"petsc4py {petsc4py.__version__}")
        print(f"MPI size {MPI.COMM_WORLD.size}")
        print(f"FFCx cache {os.path.expanduser('~/.cache/fenics')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
