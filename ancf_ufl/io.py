"""Results on disk: files appear complete or not at all, written by rank 0 only."""

from __future__ import annotations

import json
import os
from pathlib import Path


def write_json(path, data, comm=None) -> None:
    """Write JSON atomically (temporary file, then rename) from rank 0."""
    if comm is None:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
    if comm.rank == 0:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1)
        os.replace(tmp, path)
        print(f"json: {path}")
    comm.barrier()

