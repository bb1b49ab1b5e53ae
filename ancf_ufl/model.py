"""A planar ANCF beam model: bars (each with its element type), material, section, loads.

This is the Python API that scene files map to (docs/scenes.md; the theory in docs/theory.md)::

    model = BeamModel([Bar((0, 0), (1, 0), elements=4)], element="nonlocking",
                      material=Material(E=2e8, nu=0, rho=7750),
                      section=RectangularSection(b=0.02, h=0.02))
    model.clamp(0, 0.0)                 # r and r_y fixed at s = 0 of bar 0
    model.add_force(0, 1.0, (0, -1.0))  # point force at the tip
    StaticSolver(model).solve()

Nodes are addressed as (bar index, s/L). The unknown is one mixed Function
``q`` holding the centre line r_c (sub-space 0) and the slope r_y (sub-space
1); ``q0`` is the reference configuration (the straight bars, r_y = n).
Forms are built and compiled once (:meth:`BeamModel.compile`).
"""

from __future__ import annotations

import math

import dolfinx
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from .bars import Bar, bar_mesh_arrays
from .elements import BeamElement, element_by_name
from .energy import (
    Material,
    constitutive_constants,
    frame,
    mass_density,
    strain_energy_density,
)
from .partition import coordinate_partitioner
from .sections import Section

KINDS = ("r", "r_x", "r_y")


class ModelError(ValueError):
    """Bad model input: the message names the input, the allowed range and a fix."""


class BeamModel:
    """Bars of planar ANCF beam elements in one mixed function space."""

    def __init__(
        self,
        bars,
        element="nonlocking",
        material: Material | None = None,
        section: Section | None = None,
        poisson: str = "zero",
        quadrature_degree: int | None = None,
        section_points: int = 3,
        gravity=(0.0, 0.0),
        comm=MPI.COMM_WORLD,
        mesh=None,
        cell_bar=None,
    ):
        if not bars:
            raise ModelError("bars: a model needs at least one bar")
        self.bars = [b if isinstance(b, Bar) else Bar(*b) for b in bars]
        default = element_by_name(element)
        #: the element of each bar (Bar.element, or the model's)
        self.bar_element = [default if b.element is None else element_by_name(b.element)
                            for b in self.bars]
        # The space: classical if every bar is classical, else the non-locking one; a
        # classical bar in the non-locking space is the classical element by constraints
        # (C1 centre line, linear r_y: ancf_ufl.constraints.classical_rows).
        names = {e.name for e in self.bar_element}
        self.element: BeamElement = element_by_name("classical" if names == {"classical"}
                                                    else "nonlocking")
        self.classical_bars = [b for b, e in enumerate(self.bar_element)
                               if e.name == "classical" and self.element.name == "nonlocking"]
        if material is None or section is None:
            raise ModelError("material and section are required, e.g. Material(E=2e8, nu=0, "
                             "rho=7750) and RectangularSection(b=0.02, h=0.02)")
        self.material = material
        self.section = section
        self.poisson = poisson
        self.constants = constitutive_constants(material, poisson)
        qd = (self.element.default_quadrature_degree() if quadrature_degree is None
              else quadrature_degree)
        if isinstance(qd, bool) or not isinstance(qd, int) or not 1 <= qd <= 30:
            raise ModelError(f"quadrature_degree={quadrature_degree!r}: allowed 1..30 "
                             f"(default {self.element.default_quadrature_degree()}, exact)")
        self.quadrature_degree = qd
        self.section_rule = section.quadrature(section_points)
        g = tuple(float(c) for c in gravity)
        if len(g) != 2 or not all(math.isfinite(c) for c in g):
            raise ModelError(f"gravity={gravity!r}: must be 2 finite numbers (gx, gy) in m/s^2")
        self.gravity = g
        self.comm = comm

        if mesh is None:
            pts, cells, owner = bar_mesh_arrays(self.bars)
            if comm.rank != 0:
                pts, cells = np.zeros((0, 2)), np.zeros((0, 2), dtype=np.int64)
            coord_el = ufl.Mesh(_coordinate_element())
            self.mesh = dolfinx.mesh.create_mesh(comm, cells, coord_el, pts,
                                                 partitioner=coordinate_partitioner(pts))
            orig = np.asarray(self.mesh.topology.original_cell_index, dtype=np.int64)
            self.cell_bar = owner[orig] if len(owner) else owner  # bar of each local cell
        else:  # e.g. from gmsh (ancf_ufl.gmsh_io): cell_bar from the physical curves
            self.mesh, self.cell_bar = mesh, np.asarray(cell_bar, dtype=np.int32)
        tdim = self.mesh.topology.dim
        self.mesh.topology.create_connectivity(tdim, 0)
        self.mesh.topology.create_connectivity(0, tdim)
        self._cell_intervals()
        self._dof_cache = {}
        self.V = fem.functionspace(self.mesh, self.element.ufl_element())
        self.q = fem.Function(self.V, name="q")
        self.q0 = fem.Function(self.V, name="q0")
        self.t, self.n = frame(self.mesh)
        self._fixed_nodes: dict[tuple, float | None] = {}
        self._prescribed: dict[tuple, object] = {}
        self._joints: list[list[tuple]] = []
        self._joint_names: list[str] = []
        self._forces: list[tuple[int, float, np.ndarray]] = []
        self._moments: list[tuple[int, float, float]] = []
        self._line_loads: list[tuple[int, np.ndarray]] = []
        self.mpc = None
        self._compiled = False
        self._reference_configuration()

    def _cell_intervals(self):
        """s/L of both vertices of every local cell along its bar; checks orientation."""
        x = self.mesh.geometry.x[:, :2]
        gd = self.mesh.geometry.dofmaps[0]
        n_cells = len(self.cell_bar)
        self.cell_s = np.zeros((n_cells, 2))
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
            self.cell_s[cells] = s
        if self.element.name == "classical" or self.classical_bars:
            # shared Hermite slopes need equal cell lengths along a bar (see elements.py)
            for b, _bar in enumerate(self.bars):
                if self.bar_element[b].name != "classical":
                    continue
                ls = np.diff(self.cell_s[self.cell_bar == b], axis=1)
                if len(ls) and np.ptp(ls) > 1e-9:
                    raise ModelError(f"bar {b}: the classical element needs a uniform mesh along "
                                     "each bar (equal cell lengths); use a uniform subdivision")

    # -- nodes and DOFs ---------------------------------------------------
    def _check_bar(self, bar):
        if isinstance(bar, bool) or not isinstance(bar, (int, np.integer)) or \
                not 0 <= bar < len(self.bars):
            raise ModelError(f"bar={bar!r}: allowed 0..{len(self.bars) - 1}")
        return int(bar)

    def check_node(self, bar, fraction) -> int:
        """Index of the node at s/L = fraction of a bar; ModelError if it is no node."""
        bar = self._check_bar(bar)
        nel = self.bars[bar].elements
        el = self.bar_element[bar]
        fr = el.node_fractions(nel)
        try:
            fraction = float(fraction)
        except (TypeError, ValueError):
            raise ModelError(f"node s/L={fraction!r}: must be a number in [0, 1]") from None
        m = int(np.argmin(np.abs(fr - fraction)))
        if abs(fr[m] - fraction) > 1e-9:
            raise ModelError(
                f"node at s/L={fraction} of bar {bar}: not a node of a {el.name} bar of "
                f"{nel} elements (nodes at s/L = {', '.join(f'{f:g}' for f in fr)}); choose the "
                "element count so that joints fall on nodes"
            )
        return m

    def node_entity(self, bar: int, fraction: float):
        """(local cell, local entity "v0" | "v1" | "interior") of a node; cell None off-rank."""
        self.check_node(bar, fraction)
        bar = int(bar)
        fraction = float(fraction)
        sc = self.cell_s
        mine = np.flatnonzero(self.cell_bar == bar)
        tol = 1e-9
        for c in mine:
            s0, s1 = sc[c]
            if abs(fraction - s0) < tol:
                return int(c), "v0"
            if abs(fraction - s1) < tol:
                return int(c), "v1"
            if abs(fraction - 0.5 * (s0 + s1)) < tol:
                return int(c), "interior"
        return None, None

    def dofs(self, bar: int, fraction: float, kind: str = "r") -> np.ndarray:
        """Local indices (x, y components) of a nodal coordinate; empty off this rank.

        kind: "r" (position), "r_x" (reference derivative DOF, l_e * dr/ds) or "r_y".
        """
        key = (bar, fraction, kind)
        hit = self._dof_cache.get(key)
        if hit is not None:
            return hit
        if kind not in KINDS:
            raise ModelError(f"DOF kind {kind!r}: allowed {list(KINDS)}")
        c, ent = self.node_entity(bar, fraction)
        lay = self.element.layout()
        sub, table = {"r": (0, lay.centre_value), "r_x": (0, lay.centre_derivative),
                      "r_y": (1, lay.slope_value)}[kind]
        # vertex or mid-cell node, from the fraction alone: every rank raises alike (a rank
        # without the node that went on to value()'s reduction left the others waiting)
        k = float(fraction) * self.bars[int(bar)].elements
        if not table["interior" if abs(k - round(k)) > 1e-9 else "v0"]:
            raise ModelError(
                f"{kind} is not a nodal coordinate of the {self.element.name} element at "
                f"s/L={fraction} (paper {self.element.equations})"
            )
        if c is None:
            self._dof_cache[key] = np.zeros(0, dtype=np.int32)
            return self._dof_cache[key]
        local = table[ent]
        cd = self.V.sub(sub).dofmap.cell_dofs(c)
        d = local[0]
        out = np.array([cd[2 * d], cd[2 * d + 1]], dtype=np.int32)
        self._dof_cache[key] = out
        return out

    def _owned(self, dofs):
        n = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        return dofs[dofs < n]

    def value(self, bar, fraction, kind="r", f=None) -> np.ndarray:
        """The (x, y) value of a nodal coordinate of f (a Function or a PETSc Vec of the
        unknowns; default q), on every rank."""
        return self.values([(bar, fraction)], kind, f)[0]

    def values(self, nodes, kind="r", f=None) -> np.ndarray:
        """(x, y) values of a nodal coordinate at several (bar, s/L) nodes, shape
        (len(nodes), 2), on every rank: one reduction for all of them."""
        return self._gather(len(nodes), self._node_index(nodes, kind), f)

    def _node_index(self, nodes, kind):
        """(positions in ``nodes``, their two local DOFs) of the nodes owned here."""
        rows, cols = [], []
        for i, (bar, fraction) in enumerate(nodes):
            d = self._owned(self.dofs(bar, fraction, kind))
            if len(d) == 2:
                rows.append(i)
                cols.append(d)
        return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64).reshape(-1, 2)

    def _gather(self, n, index, f=None) -> np.ndarray:
        """The (n, 2) values of f at a :meth:`_node_index`, summed over the ranks."""
        f = self.q if f is None else f
        arr = f.array_r if isinstance(f, PETSc.Vec) else f.x.array
        rows, cols = index
        out = np.zeros((n, 2))
        out[rows] = arr[cols]
        if self.comm.size == 1:
            return out
        red = np.empty_like(out)
        self.comm.Allreduce(out, red, op=MPI.SUM)  # on the buffer: no pickling per call
        return red

    def joint_gap(self, f=None) -> float:
        """Largest distance between the nodes of one pin joint in f (0 up to round-off).

        One reduction for all joints (the owned positions of every joint node, indexed
        once): an output row of a 100-SLE array makes one reduction, not one per joint."""
        self.compile()
        if self._gap_index is None:
            nodes, first = [], []
            for js in self._joints:
                first += [len(nodes)] * len(js)
                nodes += list(js)
            self._gap_index = (len(nodes), self._node_index(nodes, "r"), np.array(first))
        n, index, first = self._gap_index
        if n == 0:
            return 0.0
        p = self._gather(n, index, f)
        return float(np.linalg.norm(p - p[first], axis=1).max())

    # -- reference configuration -------------------------------------------
    def _reference_configuration(self):
        """q0: r_c = X, r_y = n (the straight bars), by :meth:`project` (exact)."""
        self.project(ufl.SpatialCoordinate(self.mesh), self.n, self.q0)
        self.q.x.array[:] = self.q0.x.array

    def project(self, rc_expr, ry_expr, f):
        """L2-project a centre line and a slope field (UFL expressions) into Function f.

        Exact for fields that lie in the element's spaces (rigid motions of the
        straight reference, linear fields); this is also how rigid-motion tests
        and initial velocities are set without touching DOFs one by one.
        """
        if not hasattr(self, "_proj"):
            u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
            uc, uy = ufl.split(u)
            vc, vy = ufl.split(v)
            dx = ufl.dx(metadata={"quadrature_degree": 6})
            A = fem_petsc.assemble_matrix(fem.form((ufl.dot(uc, vc) + ufl.dot(uy, vy)) * dx))
            A.assemble()
            ksp = PETSc.KSP().create(self.comm)
            ksp.setOperators(A)
            ksp.setType("preonly")
            ksp.getPC().setType("lu")
            self._proj = (ksp, A)
        ksp, _ = self._proj
        v = ufl.TestFunction(self.V)
        vc, vy = ufl.split(v)
        dx = ufl.dx(metadata={"quadrature_degree": 6})
        b = fem_petsc.assemble_vector(fem.form((ufl.dot(rc_expr, vc) + ufl.dot(ry_expr, vy)) * dx))
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        ksp.solve(b, f.x.petsc_vec)
        f.x.scatter_forward()
        b.destroy()
        return f

    # -- supports and loads --------------------------------------------------
    def fix(self, bar, fraction, kinds=("r",), components=(0, 1), value=None):
        """Fix nodal coordinates (Dirichlet): at their reference values, or at ``value``.

        ``value`` (x, y) prescribes the coordinate, for one kind only: e.g. a
        rotated section vector r_y at a beam end (displacement-controlled
        bending, paper Table 3).
        """
        if value is not None and len(kinds) != 1:
            raise ModelError("fix(..., value=...) prescribes one kind of coordinate at a time")
        self.check_node(bar, fraction)
        for k in kinds:
            if k not in KINDS:
                raise ModelError(f"DOF kind {k!r}: allowed {list(KINDS)}")
            self.dofs(bar, fraction, k)  # the kind must exist at that node
            for c in components:
                if c not in (0, 1):
                    raise ModelError(f"component={c!r}: allowed 0 (x) or 1 (y)")
                v = None if value is None else float(value[c])
                self._fixed_nodes[(int(bar), float(fraction), k, int(c))] = v
        self._compiled = False

    def clamp(self, bar, fraction):
        """Clamped end: r and r_y fixed (paper Eq. 39-40 assume this)."""
        self.fix(bar, fraction, kinds=("r", "r_y"))

    def pin(self, bar, fraction):
        """Pinned to the ground: position fixed, slopes free."""
        self.fix(bar, fraction, kinds=("r",))

    def slider(self, bar, fraction, direction):
        """A slider: the node moves along the global axis ``direction`` ("x" or "y") only."""
        if direction not in ("x", "y"):
            raise ModelError(f"slider direction={direction!r}: allowed 'x' or 'y'")
        self.fix(bar, fraction, kinds=("r",), components=(1 if direction == "x" else 0,))

    def prescribe(self, bar, fraction, component, position):
        """Prescribed motion: coordinate ``component`` of r at a node equals position(t) (m).

        ``position`` is a callable of time returning the absolute coordinate;
        a drive such as the experiment's motor and ball screw (paper §7.2).
        """
        if not callable(position):
            raise ModelError("prescribe(..., position): must be a callable t -> coordinate (m)")
        if component not in (0, 1):
            raise ModelError(f"component={component!r}: allowed 0 (x) or 1 (y)")
        self.check_node(bar, fraction)
        self._prescribed[(int(bar), float(fraction), "r", int(component))] = position
        self._compiled = False

    def join(self, nodes, name=""):
        """A pin joint: the positions r of the given (bar, s/L) nodes are equal; slopes free.

        The nodes must coincide in the reference configuration and belong to
        different bars; a node can be in one joint only.
        """
        nodes = [(self._check_bar(b), float(f)) for b, f in nodes]
        label = name or f"joint {len(self._joints)}"
        if len(nodes) < 2:
            raise ModelError(f"{label}: a pin joint needs at least two bar nodes, got {len(nodes)}")
        for b, f in nodes:
            self.check_node(b, f)
        if len({b for b, _ in nodes}) != len(nodes):
            raise ModelError(f"{label}: each bar may enter a joint once; got bars "
                             f"{[b for b, _ in nodes]}")
        p = [self.bars[b].point(f) for b, f in nodes]
        scale = max(bar.length for bar in self.bars)
        for (b, f), pi in zip(nodes[1:], p[1:], strict=False):
            d = float(np.linalg.norm(pi - p[0]))
            if d > 1e-9 * scale:
                raise ModelError(
                    f"{label}: node (bar {b}, s/L={f:g}) at {tuple(pi)} is {d:.3g} m from "
                    f"(bar {nodes[0][0]}, s/L={nodes[0][1]:g}) at {tuple(p[0])}; joined nodes "
                    "must coincide in the reference configuration")
        used = {n: k for k, js in enumerate(self._joints) for n in js}
        for n in nodes:
            if n in used:
                raise ModelError(f"{label}: node (bar {n[0]}, s/L={n[1]:g}) is already in "
                                 f"{self._joint_names[used[n]]}; list all its bars in one joint")
        self._joints.append(nodes)
        self._joint_names.append(label)
        self._compiled = False

    def add_force(self, bar, fraction, force):
        """A point force (N) at a node; it scales with the load factor."""
        f = np.asarray(force, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"force={force!r}: must be 2 finite numbers (Fx, Fy) in N")
        self.check_node(bar, fraction)
        self._forces.append((int(bar), float(fraction), f))
        self._compiled = False

    def add_line_load(self, bar, load):
        """A distributed load (N/m) along the whole of a bar, in global (x, y); scales with
        the load factor. Its work is the integral of q . r_c over the bar."""
        f = np.asarray(load, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"line load={load!r}: must be 2 finite numbers (qx, qy) in N/m")
        self._line_loads.append((self._check_bar(bar), f))
        self._compiled = False

    def add_moment(self, bar, fraction, moment):
        """A point moment (N m, counter-clockwise) at a bar end (s/L = 0 or 1).

        Its potential is -M theta(r_y) with theta = atan2(-r_y1, r_y2), the
        section's rotation: the generalised force is M (-r_y2, r_y1)/|r_y|^2.
        """
        if fraction not in (0, 0.0, 1, 1.0):
            raise ModelError(f"moment at s/L={fraction}: moments act at bar ends (0 or 1)")
        if not math.isfinite(float(moment)):
            raise ModelError(f"moment={moment!r}: must be a finite number (N m)")
        self._moments.append((self._check_bar(bar), float(fraction), float(moment)))
        self._compiled = False

    def add_thermal_strain(self, alpha, mean=0.0, gradient=0.0, transverse=False):
        """Thermal strain alpha dT, dT = mean + y gradient, in the energy (ancf_ufl.thermal).

        Returns the :class:`ancf_ufl.thermal.ThermalStrain`; call before compile().
        """
        from .thermal import ThermalStrain

        self.thermal_strain = ThermalStrain(self, alpha, mean, gradient, transverse)
        self._compiled = False
        return self.thermal_strain

    def set_time(self, t: float):
        """Time-dependent data at time t: prescribed motions and thermal fields."""
        self.update_drives(t)
        th = getattr(self, "thermal_strain", None)
        if th is not None and hasattr(th, "update"):
            th.update(t)

    # -- forms --------------------------------------------------------------
    def strain_energy_form(self, q=None):
        q = self.q if q is None else q
        rc, ry = ufl.split(q)
        W = strain_energy_density(rc, ry, self.t, self.section_rule, self.constants,
                                  getattr(self, "thermal_strain", None))
        return W * ufl.dx(metadata={"quadrature_degree": self.quadrature_degree})

    def mass_form(self):
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        uc, uy = ufl.split(u)
        vc, vy = ufl.split(v)
        return mass_density(uc, uy, vc, vy, self.material.rho, self.section_rule) * \
            ufl.dx(metadata={"quadrature_degree": 6})

    def gravity_potential_form(self):
        """-rho int (A0 g.r_c + A1 g.r_y) ds: the potential of gravity (UFL), or None."""
        if not any(self.gravity):
            return None
        rc, ry = ufl.split(self.q)
        ys, ws = self.section_rule
        A0, A1 = float(sum(ws)), float(sum(w * y for y, w in zip(ys, ws, strict=False)))
        g = ufl.as_vector(self.gravity)
        return -self.material.rho * (A0 * ufl.dot(g, rc) + A1 * ufl.dot(g, ry)) * \
            ufl.dx(metadata={"quadrature_degree": 4})

    def _external_potential(self, load_factor):
        """-(work of gravity, line loads and moments) as a UFL form, or None if there is none.

        Only the loads the model has are in the form: a scene assembles only
        the physics it needs.
        """
        rc, ry = ufl.split(self.q)
        terms = []
        if any(self.gravity):
            terms.append(self.gravity_potential_form())
        if self._line_loads:
            cells = np.arange(len(self.cell_bar), dtype=np.int32)
            ct = dolfinx.mesh.meshtags(self.mesh, self.mesh.topology.dim, cells,
                                       (self.cell_bar + 1).astype(np.int32))
            dxb = ufl.Measure("dx", domain=self.mesh, subdomain_data=ct,
                              metadata={"quadrature_degree": 4})
            self.line_load_values = fem.Constant(self.mesh,
                                                 np.array([f for _, f in self._line_loads]))
            for k, (bar, _) in enumerate(self._line_loads):
                qk = ufl.as_vector([self.line_load_values[k, 0], self.line_load_values[k, 1]])
                terms.append(-load_factor * ufl.dot(qk, rc) * dxb(bar + 1))
        if self._moments:
            tdim = self.mesh.topology.dim
            facets, tags, values = [], [], []
            for m, (bar, fr, M) in enumerate(self._moments):
                c, ent = self.node_entity(bar, fr)
                if c is not None:
                    v = self.mesh.topology.connectivity(tdim, 0).links(c)[0 if ent == "v0" else 1]
                    facets.append(v)
                    tags.append(m + 1)
                values.append(M)
            facets = np.asarray(facets, dtype=np.int32)
            order = np.argsort(facets)
            mt = dolfinx.mesh.meshtags(self.mesh, 0, facets[order],
                                       np.asarray(tags, dtype=np.int32)[order])
            ds = ufl.Measure("ds", domain=self.mesh, subdomain_data=mt)
            self.moment_values = fem.Constant(self.mesh, np.array(values))
            for m in range(len(self._moments)):
                theta = ufl.atan2(-ry[0], ry[1])
                terms.append(-self.moment_values[m] * load_factor * theta * ds(m + 1))
        if not terms:
            return None
        return sum(terms[1:], terms[0])

    def _resolve_supports(self):
        """Node-level fixes and drives, spread over joints (a fixed pin is fixed for every
        bar in it), as {(bar, s/L, kind, comp): value | None | callable}."""
        spec = dict(self._fixed_nodes)
        spec.update(self._prescribed)
        self._joint_coupled = {}
        for j, nodes in enumerate(self._joints):
            for comp in (0, 1):
                vals = [spec[(b, f, "r", comp)] for b, f in nodes if (b, f, "r", comp) in spec]
                if vals:
                    for b, f in nodes:
                        spec[(b, f, "r", comp)] = vals[0]
                self._joint_coupled[(j, comp)] = not vals
        return spec

    def compile(self):
        """Build and JIT-compile residual, tangent and mass forms, the supports and the
        pin-joint constraint (once)."""
        if self._compiled:
            return
        self.load_factor = fem.Constant(self.mesh, 1.0)
        self._gap_index = None  # joint_gap's index, built on first use
        self._dynamic = None  # dynamic_forms(), built from these forms on first use
        dq = ufl.TestFunction(self.V)
        du = ufl.TrialFunction(self.V)
        Pi = self.strain_energy_form()
        ext = self._external_potential(self.load_factor)
        if ext is not None:
            Pi = Pi + ext
        R = ufl.derivative(Pi, self.q, dq)
        self.residual_ufl = R
        self.residual = fem.form(R)
        self.tangent = fem.form(ufl.derivative(R, self.q, du))
        self.energy = fem.form(self.strain_energy_form())
        Vg = self.gravity_potential_form()
        self.gravity_energy = None if Vg is None else fem.form(Vg)
        # rho = 0 is a massless model (statics): there is no mass form to build
        self.mass = fem.form(self.mass_form()) if self.material.rho > 0 else None
        # supports and drives -> Dirichlet DOFs
        spec = self._resolve_supports()
        self.bc_values = fem.Function(self.V)
        self.bc_values.x.array[:] = self.q0.x.array
        fixed, self._drives = {}, []
        for (b, f, kind, comp), v in spec.items():
            d = self.dofs(b, f, kind)
            if not len(d):
                continue
            if callable(v):
                self._drives.append((int(d[comp]), v))
                fixed[int(d[comp])] = float(v(0.0))
            else:
                fixed[int(d[comp])] = self.q0.x.array[d[comp]] if v is None else v
        dofs = np.array(sorted(fixed), dtype=np.int32)
        self.bc_values.x.array[dofs] = [fixed[int(d)] for d in dofs]
        self.fixed_dofs = dofs
        self.bcs = [fem.dirichletbc(self.bc_values, dofs)] if len(dofs) else []
        # pin joints -> multipoint constraint
        self.mpc, self.n_slaves = None, 0
        if self._joints or self.classical_bars:
            from .constraints import build_constraint

            self.mpc, self.n_slaves = build_constraint(
                self, self._joints, lambda j, comp: self._joint_coupled[(j, comp)])
            W = self.mpc.function_space
            for c in range(len(self.cell_bar)):  # same local numbering, extra ghosts appended
                assert np.array_equal(W.dofmap.cell_dofs(c), self.V.dofmap.cell_dofs(c))
            self._qw = fem.Function(W)
            import dolfinx_mpc.cpp

            self._mpc_assemble = dolfinx_mpc.cpp.mpc.assemble_vector
        self.W = self.V if self.mpc is None else self.mpc.function_space
        self.n_owned = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        self._n_local = len(self.q.x.array)  # owned + V's ghosts
        self.point_forces = self._point_force_vector()
        self._compiled = True

    # -- sizes ---------------------------------------------------------------
    @property
    def num_dofs(self) -> int:
        """Global number of nodal coordinates (before constraints)."""
        return self.V.dofmap.index_map.size_global * self.V.dofmap.index_map_bs

    @property
    def num_dofs_reduced(self) -> int:
        """Coordinates left after eliminating the pin-joint slaves (Eq. 36); supports not
        removed (the paper's count)."""
        self.compile()
        return self.num_dofs - self.n_slaves

    # -- vectors, matrices, state -------------------------------------------
    def create_vector(self) -> PETSc.Vec:
        """A vector in the layout of the (constrained) unknowns."""
        self.compile()
        return self._new_vector()

    def _new_vector(self) -> PETSc.Vec:
        import dolfinx.la.petsc

        return dolfinx.la.petsc.create_vector([(self.W.dofmap.index_map,
                                                self.W.dofmap.index_map_bs)])

    def create_matrix(self, form=None) -> PETSc.Mat:
        self.compile()
        form = self.tangent if form is None else form
        if self.mpc is None:
            return fem_petsc.create_matrix(form)
        import dolfinx_mpc

        A = dolfinx_mpc.assemble_matrix(form, self.mpc, bcs=self.bcs)  # creates the pattern
        A.zeroEntries()
        return A

    def assemble_matrix(self, form, A=None, diag=1.0, bcs=None) -> PETSc.Mat:
        """Condensed (C^T a C) matrix with ``diag`` on Dirichlet and slave rows.

        ``bcs`` (default: the model's supports and drives) are the Dirichlet DOFs whose
        rows and columns are zeroed; ``bcs=[]`` keeps them (slave rows still ``diag``).
        """
        self.compile()
        bcs = self.bcs if bcs is None else bcs
        if self.mpc is None:
            if A is None:
                A = fem_petsc.assemble_matrix(form, bcs, diag=diag)
            else:
                fem_petsc.assemble_matrix(A, form, bcs, diag=diag)
        else:
            import dolfinx_mpc

            A = dolfinx_mpc.assemble_matrix(form, self.mpc, bcs=bcs, diagval=diag, A=A)
        A.assemble()
        return A

    def enforce(self, x: PETSc.Vec, t: float | None = None, values=True):
        """Make x satisfy the constraints: with ``values``, Dirichlet DOFs at their values
        (drives evaluated at t if given); then slaves from masters and from x's own
        Dirichlet entries (affine rows), so that rates (``values=False``: velocities,
        accelerations) get the drives' share too."""
        if t is not None:
            self.update_drives(t)
        if values and self.bcs:
            fem_petsc.set_bc(x, self.bcs)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        if self.mpc is not None:  # masters (possibly ghosts) are current: slaves from them
            with x.localForm() as xl:
                self._backsubstitute(xl.array)
        # x changed through its local form, and on the ranks with supports only: PETSc does
        # not see that, and without this a cached norm would stay valid on the other ranks,
        # so that only some ranks join the next norm's reduction (a hang on 2 ranks)
        x.stateIncrease()

    def update_drives(self, t: float):
        """Dirichlet values of prescribed motions at time t."""
        for d, g in self._drives:
            self.bc_values.x.array[d] = float(g(t))

    @property
    def has_drives(self) -> bool:
        """Whether any rank has a prescribed motion (the same answer on every rank)."""
        self.compile()
        n = len(self._drives)
        return bool(n if self.comm.size == 1 else self.comm.allreduce(n, op=MPI.SUM))

    def drive_rates(self, t: float, h: float):
        """(local DOF, velocity, acceleration) of each prescribed motion at t, by
        one-sided second-order differences of the positions with step h (drives are
        given as positions only; used for the initial state of the time integrator)."""
        out = []
        for d, g in self._drives:
            g0, g1, g2, g3 = (float(g(t + k * h)) for k in range(4))
            out.append((d, (-3 * g0 + 4 * g1 - g2) / (2 * h),
                        (2 * g0 - 5 * g1 + 4 * g2 - g3) / (h * h)))
        return out

    def set_state(self, x: PETSc.Vec):
        """q <- x, slaves back-substituted from their masters (ghosts updated)."""
        self.to_function(x, self.q)

    def to_function(self, x: PETSc.Vec, f):
        """Function f (on V) <- the reduced vector x: slaves from their masters and from
        x's fixed entries, ghosts current (one exchange)."""
        x.copy(self._reduced_of(f))
        self._complete(f)

    def _reduced_of(self, f):
        """The PETSc vector (layout of the reduced unknowns) whose owned entries
        :meth:`_complete` turns into the function f: f's own, or W's work function's."""
        return f.x.petsc_vec if self.mpc is None else self._qw.x.petsc_vec

    def _complete(self, f):
        """f <- :meth:`_reduced_of` (f) once its owned entries are written: ghosts (the one
        exchange), and with an MPC the slaves from the masters."""
        if self.mpc is None:
            f.x.scatter_forward()
            return
        qw = self._qw
        qw.x.scatter_forward()  # the one exchange: ghost masters
        self._backsubstitute(qw.x.array)
        f.x.array[:] = qw.x.array[:self._n_local]  # W's ghosts begin with V's

    def _backsubstitute(self, array):
        """Slaves (owned and ghost) of a local array in W's layout whose masters, ghosts
        included, are current: from the masters and, for affine rows, from the array's
        fixed DOFs. No exchange is needed after it: the constraint has the rows of the
        ghost slaves too, with their masters among W's ghosts (the dolfinx_mpc wrapper
        would scatter again; its C++ call overwrites the slaves)."""
        self.mpc._cpp_object.backsubstitution(array)
        if self._affine.active:
            self._affine.apply(array)

    def get_state(self, x: PETSc.Vec):
        """x <- q (owned entries; ghosts updated)."""
        with x.localForm() as xl:
            xl.array[:self.n_owned] = self.q.x.array[:self.n_owned]
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.stateIncrease()  # written through the local form: no cached norm may survive

    def assemble_residual(self, x: PETSc.Vec, b: PETSc.Vec, form=None):
        """b = C^T (f_int(x) - lambda f_ext) at the current load factor; Dirichlet rows zero.
        ``form``: another residual form of q (default the static one), e.g. the dynamic
        one of :meth:`dynamic_forms`."""
        self.set_state(x)
        self._assemble_at_q(b, self.residual if form is None else form)
        fem_petsc.set_bc(b, self.bcs, alpha=0.0)

    def assemble_stage_residual(self, a: float, x: PETSc.Vec, c: float, y: PETSc.Vec,
                                b: PETSc.Vec, form):
        """b = C^T (f(q) - lambda f_ext) at q = a x + c y (the stage of a time integrator)
        for the residual form ``form``, with the rows of Dirichlet DOFs as assembled: the
        caller overwrites them (GeneralizedAlpha: x - g). The same numbers as
        :meth:`assemble_residual` of a x + c y, without the stage vector and its copy
        (the combination is written straight into the vector behind the forms'
        function): it runs 3 to 4 times per time step, and each small call between the
        heavy C work costs microseconds to tens of them. One exchange each way."""
        v = self._reduced_of(self.q)
        v.axpby(a, 0.0, x)  # owned entries (beta = 0: x only, whatever v held)
        v.axpy(c, y)
        self._complete(self.q)
        self._assemble_at_q(b, form)

    def _assemble_at_q(self, b: PETSc.Vec, form):
        """b = C^T (f(q) - lambda f_ext) at the current q (complete), ghost contributions
        added to their owners; b zeroed once (dolfinx_mpc's Python wrapper would zero
        it again: its C++ call is used)."""
        with b.localForm() as bl:
            bl.set(0.0)
            if self.mpc is None:
                fem.assemble_vector(bl.array_w, form)
            else:
                self._mpc_assemble(bl.array_w, form._cpp_object, self.mpc._cpp_object)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        b.axpy(-float(self.load_factor.value), self.point_forces)

    def assemble_tangent(self, x: PETSc.Vec, A: PETSc.Mat, form=None):
        """A = C^T K(x) C, identity on the rows and columns of constrained DOFs (``form``:
        another tangent of q with the pattern of the static one)."""
        self.set_state(x)
        A.zeroEntries()
        self.assemble_matrix(self.tangent if form is None else form, A)

    def dynamic_forms(self):
        """The equations of motion's residual and tangent with the inertia inside (Eq. 32):

            R_dyn(q) = f_int(q) - f_ext + M (c q + g),   K_dyn = K(q) + c M,

        with ``c`` a Constant and ``g`` a Function on V that the time integrator sets per
        step (generalized alpha: the stage acceleration is c q_alpha + g). Assembled in
        one pass with the internal forces, the inertia needs no mass-matrix product, no
        extra exchange, and a prescribed motion's acceleration (g at its DOFs, and
        through the affine rows at the slaves that depend on it) acts on the free DOFs.
        Built and compiled once, on first use; returns (c, g, residual, tangent)."""
        self.compile()
        if self._dynamic is None:
            c, g = fem.Constant(self.mesh, 0.0), fem.Function(self.V)
            dq, du = ufl.TestFunction(self.V), ufl.TrialFunction(self.V)
            rc, ry = ufl.split(self.q)
            gc, gy = ufl.split(g)
            vc, vy = ufl.split(dq)
            inertia = mass_density(c * rc + gc, c * ry + gy, vc, vy, self.material.rho,
                                   self.section_rule) * ufl.dx(metadata={"quadrature_degree": 6})
            R = self.residual_ufl + inertia
            self._dynamic = (c, g, fem.form(R), fem.form(ufl.derivative(R, self.q, du)))
        return self._dynamic

    def _point_force_vector(self) -> PETSc.Vec:
        """Nodal forces; a force on a joined node acts on the joint's master node (C^T f)."""
        master = {n: js[0] for js in self._joints for n in js}
        f = self._new_vector()
        with f.localForm() as fl:
            fl.set(0.0)
            for bar, fr, val in self._forces:
                node = master.get((bar, fr), (bar, fr))
                d = self.dofs(*node, "r")
                for c in range(len(d)):
                    if d[c] < self.n_owned:
                        fl.array[d[c]] += val[c]
        return f

    # -- evaluation -------------------------------------------------------------
    def strain_energy(self, q=None) -> float:
        self.compile()
        if q is not None:
            self.q.x.array[:] = q.x.array
        return self.comm.allreduce(fem.assemble_scalar(self.energy), op=MPI.SUM)

    def mass_matrix(self) -> PETSc.Mat:
        """The unconstrained consistent mass matrix (Eq. 25), constant."""
        self.compile()
        M = fem_petsc.assemble_matrix(self.mass)
        M.assemble()
        return M

    def thickness(self, bar, fraction, f=None) -> float:
        """Section thickness h |r_y| at a node (Eq. 41-43)."""
        return self.section.height * float(np.linalg.norm(self.value(bar, fraction, "r_y", f)))

    def sample(self, n_per_element: int = 8, f=None):
        """Centre line and slope at points along every bar, on rank 0: list of (s, r_c, r_y).

        Evaluated with the element's basis (dolfinx Function.eval), so the
        curves show the real cubic shape, not straight segments.
        """
        f = self.q if f is None else f
        subs = [f.sub(0).collapse(), f.sub(1).collapse()]  # eval needs a non-mixed space
        out = []
        from dolfinx import geometry

        tree = geometry.bb_tree(self.mesh, self.mesh.topology.dim)
        for b, bar in enumerate(self.bars):
            s = np.linspace(0.0, 1.0, n_per_element * bar.elements + 1)
            pts = np.array([bar.point(si) for si in s])
            # evaluate on the cells of this bar only (coincident bars elsewhere)
            p3 = np.zeros((len(pts), 3))
            p3[:, :2] = pts
            cand = geometry.compute_collisions_points(tree, p3)
            cells = np.full(len(pts), -1, dtype=np.int32)
            for i in range(len(pts)):
                for c in cand.links(i):
                    if self.cell_bar[c] == b:
                        cells[i] = c
                        break
            have = cells >= 0
            vals = np.full((len(pts), 4), np.nan)
            if np.any(have):
                vals[have, :2] = subs[0].eval(p3[have], cells[have])
                vals[have, 2:] = subs[1].eval(p3[have], cells[have])
            vals = np.where(np.isnan(vals), -np.inf, vals)
            # Allreduce on the buffer (the pickling allreduce cannot MAX arrays)
            if self.comm.size > 1:
                red = np.empty_like(vals)
                self.comm.Allreduce(vals, red, op=MPI.MAX)
                vals = red
            out.append((s * bar.length, vals[:, :2], vals[:, 2:]))
        return out


def _coordinate_element():
    import basix.ufl

    return basix.ufl.element("Lagrange", "interval", 1, shape=(2,))
