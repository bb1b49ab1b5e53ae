"""The rows of the pin-joint and classical-bar constraints, in global DOF indices.

Rows are collected as slave -> [(master, coefficient)] with every DOF named by its
(global index, owner rank), gathered on every rank, so that a joint may straddle MPI
rank boundaries; :func:`constraint_rows` turns them into the arrays of dolfinx_mpc's
``MultiPointConstraint.add_constraint`` for this rank (:mod:`ancf_ufl.constraints`).
Constraints are built from DOF indices, never from coordinates (which cannot tell
coincident nodes of different bars apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def global_dofs(V, local: np.ndarray):
    """(global index, owner rank) of local (unblocked) DOF indices of V.

    Parameters
    ----------
    V : dolfinx.fem.FunctionSpace
    local : array of int
        Local unblocked indices (owned or ghost).

    Returns
    -------
    (numpy.ndarray of int64, numpy.ndarray of int32)
    """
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


def _merged(comm, part: dict) -> dict:
    """The union of every rank's dict (on every rank)."""
    merged = {}
    for p in comm.allgather(part):
        merged.update(p)
    return merged


def _gather_rows(space, rows_local):
    """Rows {slave: [(master, coeff)]} in local indices -> global, merged over ranks."""
    out = {}
    for s_loc, masters in rows_local:
        idx = np.array([s_loc] + [m for m, _ in masters], dtype=np.int32)
        g, o = global_dofs(space.V, idx)
        out[(int(g[0]), int(o[0]))] = [
            ((int(gm), int(om)), c)
            for gm, om, (_, c) in zip(g[1:], o[1:], masters, strict=False)
        ]
    return _merged(space.comm, out)


def pin_rows(space, joints, coupled):
    """Joint rows in global indices: each non-first node's r equals the first node's.

    Parameters
    ----------
    space : ancf_ufl.space.Space
    joints : list of list of (int, float)
        The (bar, s/L) nodes of each joint; the first is the master.
    coupled : callable
        ``coupled(j, comp)``: whether component comp of joint j is tied (False where it
        is Dirichlet-fixed at every node of the joint).
    """
    V, n_owned = space.V, space.n_owned
    # master (global index, owner) per (joint, component), from whichever rank owns it
    table = {}
    for j, nodes in enumerate(joints):
        d = space.dofs(*nodes[0], "r")
        for comp in (0, 1):
            if len(d) and d[comp] < n_owned and coupled(j, comp):
                g, o = global_dofs(V, d[comp:comp + 1])
                table[(j, comp)] = (int(g[0]), int(o[0]))
    master = _merged(space.comm, table)
    rows = {}
    for j, nodes in enumerate(joints):
        for node in nodes[1:]:
            d = space.dofs(*node, "r")
            for comp in (0, 1):
                if (j, comp) in master and len(d) and d[comp] < n_owned:
                    g, o = global_dofs(V, d[comp:comp + 1])
                    rows[(int(g[0]), int(o[0]))] = [(master[(j, comp)], 1.0)]
    return _merged(space.comm, rows)


def weld_kinds(space, nodes) -> list:
    """The slope kinds a weld ties: r_y, and r_x where every node has it as a nodal
    coordinate (the classical element's ends)."""
    from .errors import ModelError

    kinds = ["r_y"]
    try:
        for node in nodes:
            space.dofs(*node, "r_x")
        kinds.append("r_x")
    except ModelError:
        pass
    return kinds


def _cell_length(bar, fraction) -> float:
    """Length of the cell of ``bar`` at s/L = fraction (the first one, at a vertex)."""
    v = bar.vertex_fractions
    k = min(max(int(np.searchsorted(v, fraction + 1e-12)) - 1, 0), len(v) - 2)
    return bar.length * float(v[k + 1] - v[k])


def weld_rows(space, welds, fixed):
    """Weld rows in global indices: each non-first node's slopes are the first node's
    turned by the fixed rotation R between the bars' reference tangents,
    r_y^B = R r_y^A and r_x^B = (l_B / l_A) R r_x^A (l the element lengths there).

    Parameters
    ----------
    space : ancf_ufl.space.Space
    welds : list of list of (int, float)
        The (bar, s/L) nodes of each weld; the first is the master.
    fixed : set of (int, int)
        (global index, owner) of the Dirichlet DOFs: a master among them makes the row
        affine; a slave among them is refused (fix the weld's first node instead).
    """
    from .errors import ModelError

    V, n_owned, fw = space.V, space.n_owned, space.framework
    kinds = [weld_kinds(space, nodes) for nodes in welds]
    table = {}
    for j, nodes in enumerate(welds):
        for kind in kinds[j]:
            d = space.dofs(*nodes[0], kind)
            for comp in (0, 1):
                if len(d) and d[comp] < n_owned:
                    g, o = global_dofs(V, d[comp:comp + 1])
                    table[(j, kind, comp)] = (int(g[0]), int(o[0]))
    master = _merged(space.comm, table)
    rows = {}
    for j, nodes in enumerate(welds):
        bar_a = fw.bars[nodes[0][0]]
        for b, f in nodes[1:]:
            bar_b = fw.bars[b]
            ta, tb = bar_a.tangent, bar_b.tangent
            c, s = float(ta @ tb), float(ta[0] * tb[1] - ta[1] * tb[0])
            R = np.array([[c, -s], [s, c]])
            for kind in kinds[j]:
                scale = 1.0 if kind == "r_y" else \
                    _cell_length(bar_b, f) / _cell_length(bar_a, nodes[0][1])
                d = space.dofs(b, f, kind)
                for comp in (0, 1):
                    if not (len(d) and d[comp] < n_owned):
                        continue
                    g, o = global_dofs(V, d[comp:comp + 1])
                    if (int(g[0]), int(o[0])) in fixed:
                        raise ModelError(f"weld at (bar {b}, s/L={f:g}): its {kind} is fixed; "
                                         "fix the weld's first node instead")
                    rows[(int(g[0]), int(o[0]))] = [
                        (master[(j, kind, k)], scale * R[comp, k]) for k in (0, 1)
                        if abs(R[comp, k]) > 1e-15]
    return _merged(space.comm, rows)


def classical_rows(space):
    """The classical element (Eq. 1-2) of a bar inside the non-locking space.

    Per cell of a classical bar: r_y(mid) = (r_y(v0) + r_y(v1)) / 2 (linear
    slope), and at each interior vertex the centre line is C1. The non-locking
    cubic on xi in [0, 1] with DOFs v0, v1, m = r(1/2), dm = dr/dxi(1/2) has
    dr/dxi(0) = -5 v0 + v1 + 4 m - 2 dm and dr/dxi(1) = -v0 + 5 v1 - 4 m - 2 dm;
    equal slopes of equal cells give dm_k = dm_{k-1} + 2 m_{k-1} + 2 m_k +
    (v_{k-1} - 10 v_k + v_{k+1}) / 2, unrolled to the first cell's dm so that no
    slave is a master. The result is the Omar-Shabana space exactly (C1 cubic
    Hermite centre line, piecewise linear r_y).

    Returns
    -------
    (rows_ry, chain)
        The slope rows in local indices (owned slaves) and the C1 chain in global ones.
    """
    fw, V = space.framework, space.V
    lay = space.element.layout()
    rows_ry, cells_of = [], {}
    for b in fw.classical_bars:
        for c in np.flatnonzero(fw.cell_bar == b):
            k = int(round(fw.cell_s[c, 0] * fw.bars[b].elements))
            cr = V.sub(0).dofmap.cell_dofs(c)
            cy = V.sub(1).dofmap.cell_dofs(c)

            def two(cd, i):
                return [int(cd[2 * i]), int(cd[2 * i + 1])]

            v0, v1 = two(cr, lay.centre_value["v0"][0]), two(cr, lay.centre_value["v1"][0])
            m = two(cr, lay.centre_value["interior"][0])
            dm = two(cr, lay.centre_derivative["interior"][0])
            y0, y1, ym = (two(cy, lay.slope_value[e][0]) for e in ("v0", "v1", "interior"))
            for comp in (0, 1):
                if ym[comp] < space.n_owned:
                    rows_ry.append((ym[comp], [(y0[comp], 0.5), (y1[comp], 0.5)]))
            cells_of[(b, k)] = (v0, v1, m, dm)
    # the C1 chain needs every cell of the bar: share the DOFs' global indices
    table = {}
    for key, dofs in cells_of.items():
        flat = np.array([d for pair in dofs for d in pair], dtype=np.int32)
        g, o = global_dofs(V, flat)
        table[key] = [(int(gi), int(oi)) for gi, oi in zip(g, o, strict=False)]
    merged = _merged(space.comm, table)
    chain = {}
    for b in fw.classical_bars:
        nel = fw.bars[b].elements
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


@dataclass
class ConstraintArrays:
    """This rank's rows in the arguments of dolfinx_mpc's ``add_constraint``.

    Attributes
    ----------
    slaves : list of int
        Local indices of V (owned slaves and ghost slaves).
    masters : list of int
        Global indices of the masters (no Dirichlet DOF among them).
    coeffs, owners : list
        Coefficient and owner rank of each master.
    offsets : list of int
        ``masters[offsets[i]:offsets[i + 1]]`` are the masters of ``slaves[i]``.
    affine : list of (int, list of (int, float))
        (local slave, [(global fixed DOF, coefficient)]) of owned slaves: the Dirichlet
        part of their rows, kept out of the MPC.
    n_rows : int
        Number of slave coordinates in the whole model.
    """

    slaves: list
    masters: list
    coeffs: list
    owners: list
    offsets: list
    affine: list
    n_rows: int


def constraint_rows(space, joints, coupled, fixed_dofs, welds=()) -> ConstraintArrays:
    """The rows of pin joints, welds and classical bars for this rank.

    Masters that are themselves slaves (a joined end of a classical bar) are substituted;
    each rank keeps the rows of the slaves it owns or has as ghosts.

    Parameters
    ----------
    space : ancf_ufl.space.Space
    joints, coupled
        As for :func:`pin_rows`.
    fixed_dofs : array of int32
        Local indices of the Dirichlet DOFs (owned and ghost).
    welds : list of list of (int, float)
        As for :func:`weld_rows`.
    """
    V, comm = space.V, space.comm
    # Dirichlet DOFs may not be masters of dolfinx_mpc 0.11 (its condensation is then
    # wrong: measured 2e-4 off on a clamped classical bar). Their share of a row is kept
    # out of the MPC and added to the slave after back-substitution (an affine row).
    fixed_local = np.asarray(fixed_dofs, dtype=np.int32)
    fixed_local = fixed_local[fixed_local < space.n_owned]
    g_fixed, o_fixed = global_dofs(V, fixed_local)
    fixed_owned = set()
    for part in comm.allgather([(int(g), int(o)) for g, o in zip(g_fixed, o_fixed,
                                                                 strict=True)]):
        fixed_owned.update(part)
    fixed = {g for g, _ in fixed_owned}
    rows = pin_rows(space, joints, coupled)
    if welds:
        rows.update(weld_rows(space, welds, fixed_owned))
    if space.framework.classical_bars:
        rows_ry, chain = classical_rows(space)
        rows.update(_gather_rows(space, rows_ry))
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

    # dolfinx_mpc wants the rows of the slaves each rank sees: owned, and ghosts (a
    # joint on a node that cells of two ranks share, e.g. where the partition cuts a bar);
    # with owned slaves only, the condensed matrices are wrong there (mass 2 % off).
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    ghost_block = {int(g): imap.size_local + k for k, g in enumerate(imap.ghosts)}
    out = ConstraintArrays([], [], [], [], [0], [], len(rows))
    for (gs, os_), ms in sorted(rows.items()):
        if os_ == comm.rank:
            local = _local_of_global(V, gs)
        elif gs // bs in ghost_block:
            local = ghost_block[gs // bs] * bs + gs % bs
        else:
            continue
        res = resolve(ms)
        out.slaves.append(local)
        fixed_part = [(gm, c) for (gm, om), c in res if gm in fixed]
        if fixed_part and os_ == comm.rank:
            out.affine.append((local, fixed_part))
        for (gm, om), c in res:
            if gm in fixed:
                continue
            out.masters.append(gm)
            out.owners.append(om)
            out.coeffs.append(c)
        out.offsets.append(len(out.masters))
    return out
