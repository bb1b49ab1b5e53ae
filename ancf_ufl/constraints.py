"""Pin joints between bars as dolfinx_mpc multipoint constraints (paper §5, Eq. 33-36).

A pin joint ties the positions r of two or more bar nodes that coincide in
the reference configuration; their slopes r_x, r_y stay free (the bars turn
independently about the pin). The paper removes the tied coordinates with a
transformation matrix ("master-slave" / standard matrix method, Eq. 35-36);
here the same elimination is a dolfinx_mpc ``MultiPointConstraint``: for each
joint and each component the first node is the master, every other node's
coordinate is a slave equal to it (coefficient 1). The assembled systems are
the condensed ones C^T K C, C^T M C, C^T f, i.e. exactly the reduced
equations of motion of Eq. 36 (a one-element-per-bar SLE: 28 - 2 = 26 DOFs).

Rules that keep the constraint set consistent:

- a coordinate that is Dirichlet-fixed (support, prescribed motion) at one
  node of a joint is fixed at every node of the joint, and that component is
  not coupled (dolfinx_mpc 0.11 mishandles Dirichlet conditions on masters;
  a fixed point needs no coupling anyway);
- a node belongs to at most one joint;
- constraints are built from DOF indices (never from coordinates, which
  cannot tell coincident nodes of different bars apart), with the masters'
  global indices and owners gathered on every rank, so a joint may straddle
  MPI rank boundaries.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc


def global_dofs(V, local: np.ndarray):
    """(global index, owner rank) of local (unblocked) DOF indices of V."""
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    local = np.asarray(local, dtype=np.int32)
    blocks = local // bs
    g = imap.local_to_global(blocks.astype(np.int32)) * bs + local % bs
    owners = np.full(len(local), V.mesh.comm.rank, dtype=np.int32)
    ghost = blocks >= imap.size_local
    if np.any(ghost):
        owners[ghost] = np.asarray(imap.owners)[blocks[ghost] - imap.size_local]
    return g.astype(np.int64), owners


def build_pin_constraint(model, joints, coupled):
    """A finalized MultiPointConstraint for the joints of ``model``.

    ``joints``: list of lists of (bar, fraction) nodes; ``coupled(j, comp)``
    tells whether component comp of joint j is coupled (not fixed). Returns
    (mpc, number of slave coordinates in the whole model).
    """
    import dolfinx_mpc

    V, comm = model.V, model.comm
    n_owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
    # master (global index, owner) per (joint, component), from whichever rank owns it
    table = {}
    for j, nodes in enumerate(joints):
        d = model.dofs(*nodes[0], "r")
        for comp in (0, 1):
            if len(d) and d[comp] < n_owned and coupled(j, comp):
                g, o = global_dofs(V, d[comp:comp + 1])
                table[(j, comp)] = (int(g[0]), int(o[0]))
    merged = {}
    for part in comm.allgather(table):
        merged.update(part)
    slaves, masters, owners = [], [], []
    for j, nodes in enumerate(joints):
        for node in nodes[1:]:
            d = model.dofs(*node, "r")
            for comp in (0, 1):
                if (j, comp) not in merged or not len(d) or d[comp] >= n_owned:
                    continue
                g, o = merged[(j, comp)]
                slaves.append(int(d[comp]))
                masters.append(g)
                owners.append(o)
    mpc = dolfinx_mpc.MultiPointConstraint(V)
    n = len(slaves)
    mpc.add_constraint(V, np.array(slaves, dtype=np.int32), np.array(masters, dtype=np.int64),
                       np.ones(n, dtype=PETSc.ScalarType), np.array(owners, dtype=np.int32),
                       np.arange(n + 1, dtype=np.int32))
    mpc.finalize()
    return mpc, comm.allreduce(n, op=MPI.SUM)
