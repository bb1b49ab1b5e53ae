"""How the cells of a bar framework are shared between MPI ranks.

dolfinx's default graph partitioner (SCOTCH) sees a framework as many separate
pieces: the bars are tied by pin-joint constraints, not by shared mesh nodes. It
balances cells but scatters the bars, so that most joints straddle two ranks; on
a 100-SLE array it leaves 304 constraint ghosts per rank, and every residual,
matrix-vector product and solve pays for them.

:func:`coordinate_partitioner` cuts the framework along its longest extent
instead (recursive coordinate bisection in one step): the cell midpoints are
sorted along the axis of the largest spread of the bounding box and dealt out in
equal contiguous blocks. A linear scissor array is cut across its length, so
neighbouring ranks share only the joints at the cuts.
"""

from __future__ import annotations

import numpy as np


def coordinate_partitioner(x: np.ndarray):
    """A dolfinx cell partitioner (for ``create_mesh`` / ``model_to_mesh``) that deals
    the cells out in blocks along the longest extent of the node coordinates ``x``
    (the input nodes, on the rank that holds the input cells; empty elsewhere)."""
    import dolfinx.graph

    x = np.asarray(x, dtype=float)

    def partition(comm, nparts, cell_types, cells):
        c = np.asarray(cells[0], dtype=np.int64)
        nv = 2  # interval cells: the partitioner sees their two vertices
        n = len(c) // nv
        dest = np.zeros(n, dtype=np.int32)
        if n and nparts > 1:
            mid = x[c.reshape(n, nv)][:, :, :2].mean(axis=1)
            axis = int(np.argmax(np.ptp(mid, axis=0)))
            order = np.argsort(mid[:, axis], kind="stable")
            dest[order] = (np.arange(n, dtype=np.int64) * nparts // n).astype(np.int32)
        return dolfinx.graph.adjacencylist(dest)._cpp_object

    return partition
