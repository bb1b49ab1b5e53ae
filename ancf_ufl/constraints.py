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


def _local_of_global(V, g):
    """Local index of an owned global (unblocked) DOF index."""
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    return (g // bs - imap.local_range[0]) * bs + g % bs


def _gather_rows(model, rows_local):
    """Rows {slave: [(master, coeff)]} in local indices -> global, merged over ranks."""
    V, comm = model.V, model.comm
    out = {}
    for s_loc, masters in rows_local:
        idx = np.array([s_loc] + [m for m, _ in masters], dtype=np.int32)
        g, o = global_dofs(V, idx)
        out[(int(g[0]), int(o[0]))] = [
            ((int(gm), int(om)), c)
            for gm, om, (_, c) in zip(g[1:], o[1:], masters, strict=False)
        ]
    merged = {}
    for part in comm.allgather(out):
        merged.update(part)
    return merged


def pin_rows(model, joints, coupled):
    """Joint rows in global indices: each non-first node's r equals the first node's."""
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
    master = {}
    for part in comm.allgather(table):
        master.update(part)
    rows = {}
    for j, nodes in enumerate(joints):
        for node in nodes[1:]:
            d = model.dofs(*node, "r")
            for comp in (0, 1):
                if (j, comp) in master and len(d) and d[comp] < n_owned:
                    g, o = global_dofs(V, d[comp:comp + 1])
                    rows[(int(g[0]), int(o[0]))] = [(master[(j, comp)], 1.0)]
    merged = {}
    for part in comm.allgather(rows):
        merged.update(part)
    return merged


def classical_rows(model):
    """The classical element (Eq. 1-2) of a bar inside the non-locking space.

    Per cell of a classical bar: r_y(mid) = (r_y(v0) + r_y(v1)) / 2 (linear
    slope), and at each interior vertex the centre line is C1. The non-locking
    cubic on xi in [0, 1] with DOFs v0, v1, m = r(1/2), dm = dr/dxi(1/2) has
    dr/dxi(0) = -5 v0 + v1 + 4 m - 2 dm and dr/dxi(1) = -v0 + 5 v1 - 4 m - 2 dm;
    equal slopes of equal cells give dm_k = dm_{k-1} + 2 m_{k-1} + 2 m_k +
    (v_{k-1} - 10 v_k + v_{k+1}) / 2, unrolled to the first cell's dm so that no
    slave is a master. The result is the Omar-Shabana space exactly (C1 cubic
    Hermite centre line, piecewise linear r_y).
    """
    lay = model.element.layout()
    rows_ry, cells_of = [], {}
    n_owned = model.V.dofmap.index_map.size_local * model.V.dofmap.index_map_bs
    for b in model.classical_bars:
        mine = np.flatnonzero(model.cell_bar == b)
        for c in mine:
            k = int(round(model.cell_s[c, 0] * model.bars[b].elements))
            cr = model.V.sub(0).dofmap.cell_dofs(c)
            cy = model.V.sub(1).dofmap.cell_dofs(c)

            def two(cd, i):
                return [int(cd[2 * i]), int(cd[2 * i + 1])]

            v0, v1 = two(cr, lay.centre_value["v0"][0]), two(cr, lay.centre_value["v1"][0])
            m = two(cr, lay.centre_value["interior"][0])
            dm = two(cr, lay.centre_derivative["interior"][0])
            y0, y1, ym = (two(cy, lay.slope_value[e][0]) for e in ("v0", "v1", "interior"))
            for comp in (0, 1):
                if ym[comp] < n_owned:
                    rows_ry.append((ym[comp], [(y0[comp], 0.5), (y1[comp], 0.5)]))
            cells_of[(b, k)] = (v0, v1, m, dm)
    # the C1 chain needs every cell of the bar: share the DOFs' global indices
    V = model.V
    table = {}
    for key, dofs in cells_of.items():
        flat = np.array([d for pair in dofs for d in pair], dtype=np.int32)
        g, o = global_dofs(V, flat)
        table[key] = [(int(gi), int(oi)) for gi, oi in zip(g, o, strict=False)]
    merged = {}
    for part in model.comm.allgather(table):
        merged.update(part)
    chain = {}
    for b in model.classical_bars:
        nel = model.bars[b].elements
        for comp in (0, 1):
            def G(k, what, b=b, comp=comp):
                # (global, owner) of v0 | v1 | m | dm of cell k, this component
                i = {"v0": 0, "v1": 1, "m": 2, "dm": 3}[what]
                return merged[(b, k)][2 * i + comp]

            acc = {G(0, "dm"): 1.0}
            for k in range(1, nel):
                for key, c in ((G(k - 1, "m"), 2.0), (G(k, "m"), 2.0), (G(k - 1, "v0"), 0.5),
                               (G(k, "v0"), -5.0), (G(k, "v1"), 0.5)):
                    acc[key] = acc.get(key, 0.0) + c
                chain[G(k, "dm")] = [(gm, c) for gm, c in acc.items()]
    return rows_ry, chain


def build_constraint(model, joints, coupled):
    """One finalized MultiPointConstraint for pin joints and classical bars.

    Rows are collected as slave -> masters in global indices, masters that
    are themselves slaves (a joined end of a classical bar) are substituted,
    and each rank adds the rows of the slaves it owns or has as ghosts. Returns (mpc,
    number of slave coordinates in the whole model).
    """
    import dolfinx_mpc

    V, comm = model.V, model.comm
    rows = pin_rows(model, joints, coupled)
    if model.classical_bars:
        rows_ry, chain = classical_rows(model)
        rows.update(_gather_rows(model, rows_ry))
        rows.update(chain)

    def resolve(masters, depth=0):
        out = {}
        for gm, c in masters:
            if gm in rows and depth < 50:
                for gm2, c2 in resolve(rows[gm], depth + 1):
                    out[gm2] = out.get(gm2, 0.0) + c * c2
            else:
                out[gm] = out.get(gm, 0.0) + c
        return [(gm, c) for gm, c in out.items() if c != 0.0]

    # Dirichlet DOFs may not be masters of dolfinx_mpc 0.11 (its condensation is then
    # wrong: measured 2e-4 off on a clamped classical bar). Their share of a row is kept
    # out of the MPC and added to the slave after back-substitution (an affine row).
    fixed_local = np.asarray(model.fixed_dofs, dtype=np.int32)
    n_owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
    g_fixed, _ = global_dofs(V, fixed_local[fixed_local < n_owned])
    fixed = set()
    for part in comm.allgather([int(g) for g in g_fixed]):
        fixed.update(part)
    # dolfinx_mpc wants the rows of the slaves each rank sees: owned, and ghosts (a
    # joint on a node that cells of two ranks share, e.g. where the partition cuts a bar);
    # with owned slaves only, the condensed matrices are wrong there (mass 2 % off).
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    ghost_block = {int(g): imap.size_local + k for k, g in enumerate(imap.ghosts)}
    slaves, masters, coeffs, owners, offsets = [], [], [], [], [0]
    affine = []  # (slave local, [(fixed master global, coeff)])
    for (gs, os_), ms in sorted(rows.items()):
        if os_ == comm.rank:
            local = _local_of_global(V, gs)
        elif gs // bs in ghost_block:
            local = ghost_block[gs // bs] * bs + gs % bs
        else:
            continue
        res = resolve(ms)
        slaves.append(local)
        fixed_part = [(gm, c) for (gm, om), c in res if gm in fixed]
        if fixed_part and os_ == comm.rank:
            affine.append((slaves[-1], fixed_part))
        for (gm, om), c in res:
            if gm in fixed:
                continue
            masters.append(gm)
            owners.append(om)
            coeffs.append(c)
        offsets.append(len(masters))
    model._affine = _AffineRows(model, affine)
    mpc = dolfinx_mpc.MultiPointConstraint(V)
    mpc.add_constraint(V, np.array(slaves, dtype=np.int32), np.array(masters, dtype=np.int64),
                       np.array(coeffs, dtype=PETSc.ScalarType), np.array(owners, dtype=np.int32),
                       np.array(offsets, dtype=np.int32))
    mpc.finalize()
    return mpc, len(rows)


class _AffineRows:
    """The Dirichlet part of constraint rows: slave += sum c g, g the fixed value."""

    def __init__(self, model, rows):
        self.model = model
        self.rows = rows
        self.active = model.comm.allreduce(len(rows), op=MPI.SUM) > 0
        # the owned fixed DOFs some rank needs, as (global, local) pairs, found once
        wanted = set()
        for part in model.comm.allgather(sorted({g for _, fp in rows for g, _ in fp})):
            wanted.update(part)
        V = model.V
        n_owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
        loc = np.asarray(model.fixed_dofs, dtype=np.int32)
        loc = loc[loc < n_owned]
        g, _ = global_dofs(V, loc)
        self._mine = [(int(gi), int(li)) for gi, li in zip(g, loc, strict=False)
                      if int(gi) in wanted]

    def values(self, array):
        """{global fixed DOF: its entry in the local array} for the DOFs some rank needs."""
        m = self.model
        own = {g: float(array[li]) for g, li in self._mine}
        if m.comm.size == 1:
            return own
        out = {}
        for part in m.comm.allgather(own):
            out.update(part)
        return out

    def apply(self, array):
        """Add the fixed DOFs' share to the slaves (owned and ghost) of a local array, from the
        array's own entries at the fixed DOFs: for positions the supports' and drives'
        values, for rates (velocities, accelerations) theirs."""
        if not self.active:
            return
        vals = self.values(array)
        for s, fp in self.rows:
            array[s] += sum(c * vals[g] for g, c in fp)
