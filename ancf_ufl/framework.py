"""The framework: bars, their mesh, the bar of each cell, node fractions and named points.

The first stage after the scene (scene -> **framework** -> space -> forms -> constrained
system -> solver -> results; docs/theory.md). A :class:`Framework` is made by one of two
factories, :meth:`Framework.from_bars` (the bars meshed here) and
:meth:`Framework.from_gmsh` (a gmsh model, :mod:`ancf_ufl.gmsh_io`), and answers one
question for everything downstream: which node of which local cell sits at
(bar index, s/L) (:meth:`Framework.node_entity`). Nodes are addressed as (bar, s/L) on
every rank alike; cells are local to a rank.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from .bars import Bar, bar_mesh_arrays
from .elements import BeamElement, element_by_name
from .errors import FrameworkError, ModelError
from .partition import coordinate_partitioner

#: how far (in s/L) a fraction may be from a node and still name it
NODE_TOL = 1e-9


def nodes_on_vertices(element: BeamElement, vertices) -> np.ndarray:
    """s/L of the nodes of a bar meshed with vertices at s/L = ``vertices``: the vertices,
    and for the non-locking element the mid-cell nodes too."""
    v = np.asarray(vertices, dtype=float)
    if element.name == "classical":
        return v
    return np.sort(np.concatenate([v, 0.5 * (v[1:] + v[:-1])]))


def nearest_node(fractions: np.ndarray, s: float) -> tuple[int, float]:
    """(index, distance in s/L) of the node fraction closest to ``s``."""
    m = int(np.argmin(np.abs(fractions - s)))
    return m, float(abs(fractions[m] - s))


@dataclass(frozen=True)
class BarElements:
    """The bars and their element types.

    Attributes
    ----------
    bars : list of Bar
    per_bar : list of BeamElement
        The element of each bar (``Bar.element``, or the model's default).
    space : BeamElement
        The element of the function space: classical if every bar is classical, else the
        non-locking one. A classical bar in the non-locking space is the classical element
        by constraints (C1 centre line, linear r_y:
        :func:`ancf_ufl.constraint_rows.classical_rows`).
    classical : list of int
        The classical bars inside a non-locking space (those that need such constraints).
    """

    bars: list
    per_bar: list
    space: BeamElement
    classical: list

    @classmethod
    def of(cls, bars, element="nonlocking") -> BarElements:
        """Resolve the element of each bar of ``bars`` (Bar or (p0, p1, ...) tuples).

        Parameters
        ----------
        bars : sequence of Bar or tuple
            At least one bar.
        element : str or BeamElement
            The default element ("nonlocking" | "classical").
        """
        if not bars:
            raise ModelError("bars: a model needs at least one bar")
        bars = [b if isinstance(b, Bar) else Bar(*b) for b in bars]
        default = element_by_name(element)
        per_bar = [default if b.element is None else element_by_name(b.element) for b in bars]
        names = {e.name for e in per_bar}
        space = element_by_name("classical" if names == {"classical"} else "nonlocking")
        classical = [b for b, e in enumerate(per_bar)
                     if e.name == "classical" and space.name == "nonlocking"]
        return cls(bars, per_bar, space, classical)


class Framework:
    """Bars meshed as interval cells in the plane, with the bar of each local cell.

    Parameters
    ----------
    elements : BarElements
        The bars and their element types.
    mesh : dolfinx.mesh.Mesh
        Interval cells in the plane (gdim 2), each on one bar, oriented from the bar's
        start to its end.
    cell_bar : numpy.ndarray of int32
        The bar index of each local cell (owned and ghost), in the mesh's local cell
        numbering.
    points : dict, optional
        Named points {name: (x, y)} (joints, supports, loads, outputs), e.g. from gmsh.
    comm : MPI communicator, optional
        The communicator of the model's reductions (default ``mesh.comm``).
    """

    def __init__(self, elements: BarElements, mesh, cell_bar, points: dict | None = None,
                 comm=None):
        self.comm = mesh.comm if comm is None else comm
        self.bars = elements.bars
        self.bar_element = elements.per_bar
        self.element = elements.space
        self.classical_bars = elements.classical
        self.mesh = mesh
        self.cell_bar = np.asarray(cell_bar, dtype=np.int32)
        self.points = dict(points or {})
        tdim = mesh.topology.dim
        mesh.topology.create_connectivity(tdim, 0)
        mesh.topology.create_connectivity(0, tdim)
        self.cell_s = self._cell_intervals()

    @classmethod
    def from_bars(cls, bars, element="nonlocking", comm=MPI.COMM_WORLD) -> Framework:
        """Mesh the bars (rank 0 builds the input, dolfinx distributes it).

        Parameters
        ----------
        bars : BarElements or sequence of Bar
            Each bar keeps its own vertices (:mod:`ancf_ufl.bars`).
        element : str
            The default element of bars that name none (ignored for BarElements).
        comm : MPI communicator
        """
        import dolfinx
        import ufl

        els = bars if isinstance(bars, BarElements) else BarElements.of(bars, element)
        pts, cells, owner = bar_mesh_arrays(els.bars)
        if comm.rank != 0:
            pts, cells = np.zeros((0, 2)), np.zeros((0, 2), dtype=np.int64)
        coord_el = ufl.Mesh(_coordinate_element())
        mesh = dolfinx.mesh.create_mesh(comm, cells, coord_el, pts,
                                        partitioner=coordinate_partitioner(pts))
        orig = np.asarray(mesh.topology.original_cell_index, dtype=np.int64)
        return cls(els, mesh, owner[orig] if len(owner) else owner, comm=comm)

    @classmethod
    def from_gmsh(cls, comm=MPI.COMM_WORLD, path=None, builder=None,
                  element="nonlocking") -> Framework:
        """Bars, mesh and named points of a gmsh model (:func:`ancf_ufl.gmsh_io.model_from_gmsh`).

        Parameters
        ----------
        comm : MPI communicator
            gmsh runs on rank 0; the mesh is distributed by dolfinx.
        path : path-like, optional
            A ``.msh`` or ``.geo`` file.
        builder : callable, optional
            Builds the gmsh model in the current session (exactly one of path, builder).
        element : str
            The default element of the bars.
        """
        from .gmsh_io import model_from_gmsh

        bars, points, mesh, cell_bar = model_from_gmsh(comm, path=path, builder=builder)
        return cls(BarElements.of(bars, element), mesh, cell_bar, points, comm=comm)

    def _cell_intervals(self) -> np.ndarray:
        """s/L of both vertices of every local cell along its bar; checks orientation."""
        x = self.mesh.geometry.x[:, :2]
        gd = self.mesh.geometry.dofmaps[0]
        cell_s = np.zeros((len(self.cell_bar), 2))
        for b, bar in enumerate(self.bars):
            cells = np.flatnonzero(self.cell_bar == b)
            if not len(cells):
                continue
            p = x[gd[cells]]  # (n, 2 vertices, 2)
            t = bar.tangent
            s = ((p - np.asarray(bar.p0)) @ t) / bar.length
            off = np.abs((p - np.asarray(bar.p0)) @ np.array([-t[1], t[0]])).max()
            if off > 1e-9 * bar.length or np.any(s[:, 1] <= s[:, 0]):
                raise ModelError(
                    f"bar {b} ({bar.name or 'unnamed'}): its cells must lie on the segment "
                    f"{bar.p0} -> {bar.p1} and run from p0 to p1; re-mesh the bar as one "
                    "straight curve oriented from its start to its end")
            cell_s[cells] = s
        # shared Hermite slopes need equal cell lengths along a bar (see elements.py)
        for b in range(len(self.bars)):
            if self.bar_element[b].name != "classical":
                continue
            ls = np.diff(cell_s[self.cell_bar == b], axis=1)
            if len(ls) and np.ptp(ls) > 1e-9:
                raise ModelError(f"bar {b}: the classical element needs a uniform mesh along "
                                 "each bar (equal cell lengths); use a uniform subdivision")
        return cell_s

    # -- nodes ----------------------------------------------------------------------
    def check_bar(self, bar) -> int:
        """``bar`` as an int; ModelError unless it is a bar index."""
        if isinstance(bar, bool) or not isinstance(bar, (int, np.integer)) or \
                not 0 <= bar < len(self.bars):
            raise ModelError(f"bar={bar!r}: allowed 0..{len(self.bars) - 1}")
        return int(bar)

    def node_fractions(self, bar: int) -> np.ndarray:
        """s/L of the nodes of a bar: its element's nodes on its mesh vertices (the
        non-locking element adds the mid-cell nodes)."""
        b, el = self.bars[bar], self.bar_element[bar]
        if b.vertices is None:
            return el.node_fractions(b.elements)
        return nodes_on_vertices(el, b.vertex_fractions)

    def check_node(self, bar, fraction) -> int:
        """Index of the node at s/L = fraction of a bar along it; ModelError if it is no node.

        Parameters
        ----------
        bar : int
            Bar index, 0..len(bars)-1.
        fraction : float
            s/L along the bar, within :data:`NODE_TOL` of a node.
        """
        bar = self.check_bar(bar)
        fr = self.node_fractions(bar)
        try:
            fraction = float(fraction)
        except (TypeError, ValueError):
            raise ModelError(f"node s/L={fraction!r}: must be a number in [0, 1]") from None
        m, dist = nearest_node(fr, fraction)
        if dist > NODE_TOL:
            el = self.bar_element[bar]
            raise ModelError(
                f"node at s/L={fraction} of bar {bar}: not a node of a {el.name} bar of "
                f"{self.bars[bar].elements} elements (nodes at s/L = "
                f"{', '.join(f'{f:g}' for f in fr)}); choose the element count so that joints "
                "fall on nodes"
            )
        return m

    def node_entity(self, bar: int, fraction: float):
        """Where a node is in the local mesh.

        Returns
        -------
        (cell, entity) : (int, str) or (None, None)
            A local cell holding the node and its entity there: "v0" | "v1" (the cell's
            first or second vertex) | "interior" (the mid-cell node); (None, None) on a
            rank without a cell of that bar at that node.
        """
        self.check_node(bar, fraction)
        bar, fraction = int(bar), float(fraction)
        sc = self.cell_s
        for c in np.flatnonzero(self.cell_bar == bar):
            s0, s1 = sc[c]
            if abs(fraction - s0) < NODE_TOL:
                return int(c), "v0"
            if abs(fraction - s1) < NODE_TOL:
                return int(c), "v1"
            if abs(fraction - 0.5 * (s0 + s1)) < NODE_TOL:
                return int(c), "interior"
        return None, None

    def locate(self, points: dict | None = None) -> dict:
        """{name: [(bar, s/L), ...]} of named points (default: the framework's own);
        see :func:`locate_points`."""
        return locate_points(self.bars, self.points if points is None else points,
                             self.node_fractions)


def locate_points(bars, points: dict, nodes_of_bar, tol=1e-9) -> dict:
    """{name: [(bar, s/L), ...]}: the bars each named point lies on (gmsh_io's convention).

    Parameters
    ----------
    bars : sequence of Bar
    points : dict
        {name: (x, y)}.
    nodes_of_bar : callable
        ``nodes_of_bar(k)`` gives the node fractions of bar k; a point on a bar must be at
        one of its nodes (within 1e-7 in s/L), else FrameworkError.
    tol : float
        Relative distance (of the bar length) within which a point lies on a bar.
    """
    out = {}
    for name, p in points.items():
        p = np.asarray(p, dtype=float)
        on = []
        for k, bar in enumerate(bars):
            t = bar.tangent
            d = p - np.asarray(bar.p0)
            s = float(d @ t) / bar.length
            off = abs(float(d @ np.array([-t[1], t[0]])))
            if off <= tol * bar.length and -tol <= s <= 1 + tol:
                fr = nodes_of_bar(k)
                m, dist = nearest_node(fr, s)
                if dist > 1e-7:
                    raise FrameworkError(
                        f"point {name!r} lies on bar {k} ({bar.name}) at s/L={s:.6g}, "
                        f"which is not a node (nodes at {', '.join(f'{f:g}' for f in fr)}); "
                        "change the bar's element count")
                on.append((k, float(fr[m])))
        if not on:
            raise FrameworkError(f"point {name!r} at {tuple(p)} lies on no bar; move it onto a "
                                 "bar or remove its physical point")
        out[name] = on
    return out


def _coordinate_element():
    import basix.ufl

    return basix.ufl.element("Lagrange", "interval", 1, shape=(2,))
