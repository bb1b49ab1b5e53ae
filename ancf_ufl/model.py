"""What is modelled: material, section, supports, loads, joints and thermal strain.

This is the Python API that scene files map to (docs/scenes.md; the theory in docs/theory.md)::

    model = BeamModel([Bar((0, 0), (1, 0), elements=4)], element="nonlocking",
                      material=Material(E=2e8, nu=0, rho=7750),
                      section=RectangularSection(b=0.02, h=0.02))
    model.clamp(0, 0.0)                 # r and r_y fixed at s = 0 of bar 0
    model.add_force(0, 1.0, (0, -1.0))  # point force at the tip
    StaticSolver(model).solve()

Nodes are addressed as (bar index, s/L). A :class:`BeamModel` composes the stages of the
pipeline (docs/theory.md): its :class:`~ancf_ufl.framework.Framework` (bars, mesh, node
lookup), its :class:`~ancf_ufl.space.Space` (``V``, ``q``, ``q0``, DOF tables, point
values), and, once :meth:`BeamModel.compile` has run, its
:class:`~ancf_ufl.forms.Forms` and :class:`~ancf_ufl.constraints.ConstrainedSystem`. The
attributes of those parts that users and solvers read are reachable on the model itself
(:data:`DELEGATED`); the parts carry the work.
"""

from __future__ import annotations

import math

import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from .constraints import ConstrainedSystem
from .energy import Material, constitutive_constants
from .errors import ModelError
from .forms import Forms
from .framework import BarElements, Framework
from .sections import Section
from .space import DOF_KINDS, Space
from .thermal import ThermalStrain

__all__ = ["DELEGATED", "BeamModel", "ModelError"]

_FRAMEWORK = ("bars", "bar_element", "element", "classical_bars", "mesh", "cell_bar", "cell_s",
              "check_node", "node_entity")
_SPACE = ("V", "q", "q0", "t", "n", "n_owned", "num_dofs", "dofs", "value", "values",
          "project", "sample")
_FORMS = ("load_factor", "residual_ufl", "residual", "tangent", "energy", "gravity_energy",
          "mass", "line_load_values", "moment_values")
_SYSTEM = ("bcs", "bc_values", "fixed_dofs", "mpc", "W", "n_slaves", "num_dofs_reduced",
           "point_forces", "create_vector", "assemble_matrix", "update_drives", "drive_rates",
           "has_drives")
#: {model attribute: (part, the part's attribute)}; "forms" and "system" compile the model
DELEGATED = {
    **{k: ("framework", k) for k in _FRAMEWORK}, "_check_bar": ("framework", "check_bar"),
    **{k: ("space", k) for k in _SPACE}, "_owned": ("space", "owned"),
    **{k: ("forms", k) for k in _FORMS}, "dynamic_forms": ("forms", "dynamic"),
    **{k: ("system", k) for k in _SYSTEM}, "_affine": ("system", "_affine"),
    "_drives": ("system", "_drives"),
}


class BeamModel:
    """Bars of planar ANCF beam elements in one mixed function space.

    Parameters
    ----------
    bars : sequence of Bar
        At least one; each bar keeps its own vertices (joints are constraints).
    element : str
        Default element of the bars: "nonlocking" (the paper's) or "classical".
    material : Material
    section : Section
    poisson : str
        "zero" | "continuum" | "plane_stress" | "decoupled"
        (:func:`ancf_ufl.energy.constitutive_constants`).
    quadrature_degree : int, optional
        1..30 (default: the element's exact degree).
    section_points : int
        Gauss points through the section height.
    gravity : (float, float)
        m/s^2.
    comm : MPI communicator
    mesh, cell_bar : optional
        A mesh of the bars and the bar of each local cell (e.g. from gmsh); default: the
        bars are meshed here (:meth:`Framework.from_bars`).
    framework : Framework, optional
        A framework made already (then ``bars``, ``element``, ``mesh`` and ``cell_bar``
        are taken from it).
    """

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
        framework: Framework | None = None,
    ):
        elements = None if framework is not None else BarElements.of(bars, element)
        space_element = framework.element if elements is None else elements.space
        if material is None or section is None:
            raise ModelError("material and section are required, e.g. Material(E=2e8, nu=0, "
                             "rho=7750) and RectangularSection(b=0.02, h=0.02)")
        self.material = material
        self.section = section
        self.poisson = poisson
        self.constants = constitutive_constants(material, poisson)
        qd = (space_element.default_quadrature_degree() if quadrature_degree is None
              else quadrature_degree)
        if isinstance(qd, bool) or not isinstance(qd, int) or not 1 <= qd <= 30:
            raise ModelError(f"quadrature_degree={quadrature_degree!r}: allowed 1..30 "
                             f"(default {space_element.default_quadrature_degree()}, exact)")
        self.quadrature_degree = qd
        self.section_rule = section.quadrature(section_points)
        g = tuple(float(c) for c in gravity)
        if len(g) != 2 or not all(math.isfinite(c) for c in g):
            raise ModelError(f"gravity={gravity!r}: must be 2 finite numbers (gx, gy) in m/s^2")
        self.gravity = g
        if framework is None:
            framework = (Framework.from_bars(elements, comm=comm) if mesh is None
                         else Framework(elements, mesh, cell_bar, comm=comm))
        self.framework = framework
        self.comm = framework.comm
        self.space = Space(framework)
        self.thermal_strain: ThermalStrain | None = None
        self._fixed_nodes: dict[tuple, float | None] = {}
        self._prescribed: dict[tuple, object] = {}
        self._joints: list[list[tuple]] = []
        self._joint_names: list[str] = []
        self._forces: list[tuple[int, float, np.ndarray]] = []
        self._moments: list[tuple[int, float, float]] = []
        self._line_loads: list[tuple[int, np.ndarray]] = []
        self._forms: Forms | None = None
        self._system: ConstrainedSystem | None = None

    def __getattr__(self, name):
        """The attributes of the model's parts listed in :data:`DELEGATED`."""
        try:
            part, attr = DELEGATED[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute "
                                 f"{name!r}") from None
        return getattr(getattr(self, part), attr)

    # -- supports and loads --------------------------------------------------
    def fix(self, bar, fraction, kinds=("r",), components=(0, 1), value=None):
        """Fix nodal coordinates (Dirichlet): at their reference values, or at ``value``.

        ``value`` (x, y) prescribes the coordinate, for one kind only: e.g. a
        rotated section vector r_y at a beam end (displacement-controlled
        bending, paper Table 3).
        """
        if value is not None and len(kinds) != 1:
            raise ModelError("fix(..., value=...) prescribes one kind of coordinate at a time")
        self.framework.check_node(bar, fraction)
        for k in kinds:
            if k not in DOF_KINDS:
                raise ModelError(f"DOF kind {k!r}: allowed {list(DOF_KINDS)}")
            self.space.dofs(bar, fraction, k)  # the kind must exist at that node
            for c in components:
                if c not in (0, 1):
                    raise ModelError(f"component={c!r}: allowed 0 (x) or 1 (y)")
                v = None if value is None else float(value[c])
                self._fixed_nodes[(int(bar), float(fraction), k, int(c))] = v
        self._forms = self._system = None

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
        self.framework.check_node(bar, fraction)
        self._prescribed[(int(bar), float(fraction), "r", int(component))] = position
        self._forms = self._system = None

    def join(self, nodes, name=""):
        """A pin joint: the positions r of the given (bar, s/L) nodes are equal; slopes free.

        The nodes must coincide in the reference configuration and belong to
        different bars; a node can be in one joint only.
        """
        nodes = [(self.framework.check_bar(b), float(f)) for b, f in nodes]
        label = name or f"joint {len(self._joints)}"
        if len(nodes) < 2:
            raise ModelError(f"{label}: a pin joint needs at least two bar nodes, got {len(nodes)}")
        for b, f in nodes:
            self.framework.check_node(b, f)
        if len({b for b, _ in nodes}) != len(nodes):
            raise ModelError(f"{label}: each bar may enter a joint once; got bars "
                             f"{[b for b, _ in nodes]}")
        p = [self.framework.bars[b].point(f) for b, f in nodes]
        scale = max(bar.length for bar in self.framework.bars)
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
        self._forms = self._system = None

    def add_force(self, bar, fraction, force):
        """A point force (N) at a node; it scales with the load factor."""
        f = np.asarray(force, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"force={force!r}: must be 2 finite numbers (Fx, Fy) in N")
        self.framework.check_node(bar, fraction)
        self._forces.append((int(bar), float(fraction), f))
        self._forms = self._system = None

    def add_line_load(self, bar, load):
        """A distributed load (N/m) along the whole of a bar, in global (x, y); scales with
        the load factor. Its work is the integral of q . r_c over the bar."""
        f = np.asarray(load, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"line load={load!r}: must be 2 finite numbers (qx, qy) in N/m")
        self._line_loads.append((self.framework.check_bar(bar), f))
        self._forms = self._system = None

    def add_moment(self, bar, fraction, moment):
        """A point moment (N m, counter-clockwise) at a bar end (s/L = 0 or 1).

        Its potential is -M theta(r_y) with theta = atan2(-r_y1, r_y2), the
        section's rotation: the generalised force is M (-r_y2, r_y1)/|r_y|^2.
        """
        if fraction not in (0, 0.0, 1, 1.0):
            raise ModelError(f"moment at s/L={fraction}: moments act at bar ends (0 or 1)")
        if not math.isfinite(float(moment)):
            raise ModelError(f"moment={moment!r}: must be a finite number (N m)")
        self._moments.append((self.framework.check_bar(bar), float(fraction), float(moment)))
        self._forms = self._system = None

    def add_thermal_strain(self, alpha, mean=0.0, gradient=0.0, transverse=False):
        """Thermal strain alpha dT, dT = mean + y gradient, in the energy (ancf_ufl.thermal).

        Returns the :class:`ancf_ufl.thermal.ThermalStrain`; call before compile().
        """
        self.thermal_strain = ThermalStrain(self.space.mesh, alpha, mean, gradient, transverse)
        self._forms = self._system = None
        return self.thermal_strain


    def set_time(self, t: float):
        """Time-dependent data at time t: prescribed motions and thermal fields (the
        prescribed motions once the model is compiled)."""
        if self._system is not None:
            self._system.update_drives(t)
        if self.thermal_strain is not None:
            self.thermal_strain.update(t)

    # -- compiled parts ---------------------------------------------------------------
    def compile(self):
        """Build and JIT-compile the forms (:class:`~ancf_ufl.forms.Forms`) and the
        constrained system (supports, drives, pin-joint constraint), once; again after the
        model changed."""
        if self._system is not None:
            return
        self._gap_index = None  # joint_gap's index, built on first use
        forms = Forms(self)
        supports, coupled = _resolve_supports(self._fixed_nodes, self._prescribed, self._joints)
        system = ConstrainedSystem(self.space, supports, self._joints,
                                   lambda j, comp: coupled[(j, comp)], forms.load_factor)
        _write_point_forces(self, system)
        self._forms, self._system = forms, system

    @property
    def forms(self) -> Forms:
        """The compiled forms (compiles the model on first use)."""
        self.compile()
        return self._forms

    @property
    def system(self) -> ConstrainedSystem:
        """The constrained system (compiles the model on first use)."""
        self.compile()
        return self._system

    # -- state ------------------------------------------------------------------------
    def get_state(self, x: PETSc.Vec):
        """x <- q (owned entries; ghosts updated): :meth:`ConstrainedSystem.reduce`."""
        self.system.reduce(self.space.q, x)

    def set_state(self, x: PETSc.Vec):
        """q <- x completed (slaves from their masters, ghosts current):
        :meth:`ConstrainedSystem.complete`."""
        self.system.complete(x, into=self.space.q)

    # -- static assembly ----------------------------------------------------------------
    def create_matrix(self, form=None) -> PETSc.Mat:
        """A zero matrix with the pattern of ``form`` (default the static tangent)."""
        return self.system.create_matrix(self.forms.tangent if form is None else form)

    def assemble_residual(self, x: PETSc.Vec, b: PETSc.Vec, form=None):
        """b = C^T (f_int(x) - lambda f_ext) at the current load factor; Dirichlet rows zero.
        ``form``: another residual form of q (default the static one), e.g. the dynamic
        one of :meth:`dynamic_forms`."""
        self.system.assemble_residual(x, b, self.forms.residual if form is None else form)

    def assemble_tangent(self, x: PETSc.Vec, A: PETSc.Mat, form=None):
        """A = C^T K(x) C, identity on the rows and columns of constrained DOFs (``form``:
        another tangent of q with the pattern of the static one)."""
        self.system.assemble_tangent(x, A, self.forms.tangent if form is None else form)

    # -- evaluation -------------------------------------------------------------------
    def joint_gap(self, f=None) -> float:
        """Largest distance between the nodes of one pin joint in f (0 up to round-off).

        Parameters
        ----------
        f : dolfinx.fem.Function or PETSc.Vec, optional
            As for :meth:`Space.values` (default q).

        One reduction for all joints (the owned positions of every joint node, indexed
        once), on every rank.
        """
        self.compile()
        if self._gap_index is None:
            nodes, first = [], []
            for js in self._joints:
                first += [len(nodes)] * len(js)
                nodes += list(js)
            self._gap_index = (len(nodes), self.space.node_index(nodes, "r"), np.array(first))
        n, index, first = self._gap_index
        if n == 0:
            return 0.0
        p = self.space.gather(n, index, f)
        return float(np.linalg.norm(p - p[first], axis=1).max())

    def thickness(self, bar, fraction, f=None) -> float:
        """Section thickness h |r_y| at a node (Eq. 41-43)."""
        return self.section.height * float(np.linalg.norm(self.space.value(bar, fraction,
                                                                           "r_y", f)))

    def strain_energy(self, q=None) -> float:
        """The strain energy of q (a Function on V, copied into the model's q; default q)."""
        forms = self.forms
        if q is not None:
            self.space.q.x.array[:] = q.x.array
        return self.comm.allreduce(fem.assemble_scalar(forms.energy), op=MPI.SUM)

    def mass_matrix(self) -> PETSc.Mat:
        """The unconstrained consistent mass matrix (Eq. 25), constant."""
        M = fem_petsc.assemble_matrix(self.forms.mass)
        M.assemble()
        return M


def _resolve_supports(fixed_nodes, prescribed, joints):
    """Node-level fixes and drives, spread over joints (a fixed pin is fixed for every bar
    in it): ({(bar, s/L, kind, comp): value | None | callable}, {(joint, comp): coupled})."""
    spec = dict(fixed_nodes)
    spec.update(prescribed)
    coupled = {}
    for j, nodes in enumerate(joints):
        for comp in (0, 1):
            vals = [spec[(b, f, "r", comp)] for b, f in nodes if (b, f, "r", comp) in spec]
            if vals:
                for b, f in nodes:
                    spec[(b, f, "r", comp)] = vals[0]
            coupled[(j, comp)] = not vals
    return spec, coupled


def _write_point_forces(model, system):
    """Nodal forces into ``system.point_forces``; a force on a joined node acts on the
    joint's master node (C^T f)."""
    master = {n: js[0] for js in model._joints for n in js}
    with system.point_forces.localForm() as fl:
        fl.set(0.0)
        for bar, fr, val in model._forces:
            node = master.get((bar, fr), (bar, fr))
            d = model.space.dofs(*node, "r")
            for c in range(len(d)):
                if d[c] < model.space.n_owned:
                    fl.array[d[c]] += val[c]
