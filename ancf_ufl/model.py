"""A planar ANCF beam model: bars, one element type, material, section, loads.

This is the Python API that scene files map to (see docs/api.md)::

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
    d_ds,
    frame,
    mass_density,
    strain_energy_density,
)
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
    ):
        if not bars:
            raise ModelError("bars: a model needs at least one bar")
        self.bars = [b if isinstance(b, Bar) else Bar(*b) for b in bars]
        self.element: BeamElement = element_by_name(element)
        if material is None or section is None:
            raise ModelError("material and section are required, e.g. Material(E=2e8, nu=0, "
                             "rho=7750) and RectangularSection(b=0.02, h=0.02)")
        self.material = material
        self.section = section
        self.poisson = poisson
        self.constants = constitutive_constants(material, poisson)
        qd = self.element.default_quadrature_degree() if quadrature_degree is None else quadrature_degree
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

        pts, cells, owner = bar_mesh_arrays(self.bars)
        if comm.rank != 0:
            pts, cells = np.zeros((0, 2)), np.zeros((0, 2), dtype=np.int64)
        coord_el = ufl.Mesh(_coordinate_element())
        self.mesh = dolfinx.mesh.create_mesh(comm, cells, coord_el, pts)
        tdim = self.mesh.topology.dim
        self.mesh.topology.create_connectivity(tdim, 0)
        self.mesh.topology.create_connectivity(0, tdim)
        orig = np.asarray(self.mesh.topology.original_cell_index, dtype=np.int64)
        self._orig = orig
        self._local_of_orig = {int(o): c for c, o in enumerate(orig)}
        self._bar_first_cell = np.cumsum([0] + [b.elements for b in self.bars])
        self.cell_bar = owner[orig] if len(owner) else owner  # bar of each local cell
        self.V = fem.functionspace(self.mesh, self.element.ufl_element())
        self.q = fem.Function(self.V, name="q")
        self.q0 = fem.Function(self.V, name="q0")
        self.t, self.n = frame(self.mesh)
        self._fixed: dict[int, float] = {}
        self._forces: list[tuple[np.ndarray, np.ndarray]] = []
        self._moments: list[tuple[int, float, float]] = []
        self._compiled = False
        self._reference_configuration()

    # -- nodes and DOFs ---------------------------------------------------
    def _check_bar(self, bar):
        if isinstance(bar, bool) or not isinstance(bar, (int, np.integer)) or \
                not 0 <= bar < len(self.bars):
            raise ModelError(f"bar={bar!r}: allowed 0..{len(self.bars) - 1}")
        return int(bar)

    def node_entity(self, bar: int, fraction: float):
        """(original cell index, local entity name) of the node at s/L = fraction."""
        bar = self._check_bar(bar)
        nel = self.bars[bar].elements
        fr = self.element.node_fractions(nel)
        m = int(np.argmin(np.abs(fr - fraction)))
        if abs(fr[m] - fraction) > 1e-9:
            raise ModelError(
                f"node at s/L={fraction} of bar {bar}: not a node of a {self.element.name} bar of "
                f"{nel} elements (nodes at s/L = {', '.join(f'{f:g}' for f in fr)}); choose the "
                "element count so that joints fall on nodes"
            )
        per = 2 if self.element.name == "nonlocking" else 1
        e, rem = divmod(m, per)
        first = int(self._bar_first_cell[bar])
        if rem == 1:
            return first + e, "interior"
        if e == nel:
            return first + nel - 1, "v1"
        return first + e, "v0"

    def dofs(self, bar: int, fraction: float, kind: str = "r") -> np.ndarray:
        """Local indices (x, y components) of a nodal coordinate; empty off this rank.

        kind: "r" (position), "r_x" (reference derivative DOF, l_e * dr/ds) or "r_y".
        """
        if kind not in KINDS:
            raise ModelError(f"DOF kind {kind!r}: allowed {list(KINDS)}")
        cell_o, ent = self.node_entity(bar, fraction)
        c = self._local_of_orig.get(cell_o)
        if c is None:
            return np.zeros(0, dtype=np.int32)
        lay = self.element.layout()
        sub, table = {"r": (0, lay.centre_value), "r_x": (0, lay.centre_derivative),
                      "r_y": (1, lay.slope_value)}[kind]
        local = table[ent]
        if not local:
            raise ModelError(
                f"{kind} is not a nodal coordinate of the {self.element.name} element at "
                f"s/L={fraction} (paper {self.element.equations})"
            )
        cd = self.V.sub(sub).dofmap.cell_dofs(c)
        d = local[0]
        return np.array([cd[2 * d], cd[2 * d + 1]], dtype=np.int32)

    def _owned(self, dofs):
        n = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        return dofs[dofs < n]

    def value(self, bar, fraction, kind="r", f=None) -> np.ndarray:
        """The (x, y) value of a nodal coordinate of Function f (default q), on every rank."""
        f = self.q if f is None else f
        d = self._owned(self.dofs(bar, fraction, kind))
        out = np.zeros(2)
        if len(d) == 2:
            out[:] = f.x.array[d]
        return self.comm.allreduce(out, op=MPI.SUM)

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
        for k in kinds:
            d = self.dofs(bar, fraction, k)
            for c in components:
                if len(d):
                    v = self.q0.x.array[d[c]] if value is None else float(value[c])
                    self._fixed[int(d[c])] = float(v)
        self._compiled = False

    def clamp(self, bar, fraction):
        """Clamped end: r and r_y fixed (paper Eq. 39-40 assume this)."""
        self.fix(bar, fraction, kinds=("r", "r_y"))

    def pin(self, bar, fraction):
        """Pinned to the ground: position fixed, slopes free."""
        self.fix(bar, fraction, kinds=("r",))

    def add_force(self, bar, fraction, force):
        """A point force (N) at a node; it scales with the load factor."""
        f = np.asarray(force, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"force={force!r}: must be 2 finite numbers (Fx, Fy) in N")
        self._forces.append((self.dofs(bar, fraction, "r"), f))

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

    def _external_potential(self, load_factor):
        """-(work of gravity and moments) as a UFL form, or None if there is none."""
        rc, ry = ufl.split(self.q)
        terms = []
        if any(self.gravity):
            ys, ws = self.section_rule
            A0, A1 = float(sum(ws)), float(sum(w * y for y, w in zip(ys, ws)))
            self.g = fem.Constant(self.mesh, np.array(self.gravity))
            terms.append(-self.material.rho * (A0 * ufl.dot(self.g, rc) + A1 * ufl.dot(self.g, ry))
                         * ufl.dx(metadata={"quadrature_degree": 4}))
        if self._moments:
            tdim = self.mesh.topology.dim
            facets, tags, values = [], [], []
            for m, (bar, fr, M) in enumerate(self._moments):
                cell_o, ent = self.node_entity(bar, fr)
                c = self._local_of_orig.get(cell_o)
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

    def compile(self):
        """Build and JIT-compile residual, tangent and mass forms (once)."""
        if self._compiled:
            return
        self.load_factor = fem.Constant(self.mesh, 1.0)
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
        self.mass = fem.form(self.mass_form())
        self.bc_values = fem.Function(self.V)
        self.bc_values.x.array[:] = self.q0.x.array
        dofs = np.array(sorted(self._fixed), dtype=np.int32)
        self.bc_values.x.array[dofs] = [self._fixed[int(d)] for d in dofs]
        self.fixed_dofs = dofs
        self.bcs = [fem.dirichletbc(self.bc_values, dofs)] if len(dofs) else []
        self.point_forces = self._point_force_vector()
        self._compiled = True

    def set_state(self, x: PETSc.Vec):
        """q <- x (with ghost update)."""
        x.copy(self.q.x.petsc_vec)
        self.q.x.scatter_forward()

    def assemble_residual(self, x: PETSc.Vec, b: PETSc.Vec):
        """b = f_int(x) - lambda f_ext at the current load factor; constrained rows zero."""
        self.set_state(x)
        with b.localForm() as bl:
            bl.set(0.0)
        fem_petsc.assemble_vector(b, self.residual)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        b.axpy(-float(self.load_factor.value), self.point_forces)
        fem_petsc.set_bc(b, self.bcs, alpha=0.0)

    def assemble_tangent(self, x: PETSc.Vec, A: PETSc.Mat):
        """A = K(x), identity on the rows and columns of constrained DOFs."""
        self.set_state(x)
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, self.tangent, self.bcs)
        A.assemble()

    def _point_force_vector(self) -> PETSc.Vec:
        f = fem_petsc.create_vector(self.V)
        f.set(0.0)
        arr = f.getArray()
        n_owned = len(arr)
        for dofs, val in self._forces:
            for c in range(len(dofs)):
                if dofs[c] < n_owned:
                    arr[dofs[c]] += val[c]
        f.setArray(arr)
        return f

    # -- evaluation -------------------------------------------------------------
    def strain_energy(self, q=None) -> float:
        self.compile()
        if q is not None:
            self.q.x.array[:] = q.x.array
        return self.comm.allreduce(fem.assemble_scalar(self.energy), op=MPI.SUM)

    def mass_matrix(self) -> PETSc.Mat:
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
            vals = self.comm.allreduce(vals, op=MPI.MAX)
            out.append((s * bar.length, vals[:, :2], vals[:, 2:]))
        return out


def _coordinate_element():
    import basix.ufl

    return basix.ufl.element("Lagrange", "interval", 1, shape=(2,))
