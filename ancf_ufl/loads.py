"""What a model is given: supports, prescribed motions, pin joints, loads, thermal strain.

:class:`SupportsAndLoads` records them, checked against the framework (nodes are
(bar index, s/L) pairs, the same on every rank), for :meth:`BeamModel.compile
<ancf_ufl.model.BeamModel.compile>` to turn into forms and a constrained system. Any
change makes the model compile again on its next use.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ModelError
from .space import DOF_KINDS
from .thermal import ThermalStrain


class SupportsAndLoads:
    """The supports, drives, joints and loads of a model (a base of BeamModel).

    Subclasses provide ``framework`` (:class:`~ancf_ufl.framework.Framework`) and
    ``space`` (:class:`~ancf_ufl.space.Space`) and call ``__init__`` before use.

    Attributes
    ----------
    thermal_strain : ThermalStrain or None
        Set by :meth:`add_thermal_strain`.
    """

    def __init__(self):
        self.thermal_strain: ThermalStrain | None = None
        self._fixed_nodes: dict[tuple, float | None] = {}
        self._prescribed: dict[tuple, object] = {}
        self._joints: list[list[tuple]] = []
        self._joint_names: list[str] = []
        self._joint_kinds: list[str] = []
        self._forces: list[tuple[int, float, np.ndarray]] = []
        self._moments: list[tuple[int, float, float]] = []
        self._line_loads: list[tuple[int, np.ndarray]] = []
        self._forms = self._system = None

    def fix(self, bar: int, fraction: float, kinds=("r",), components=(0, 1), value=None):
        """Fix nodal coordinates (Dirichlet): at their reference values, or at ``value``.

        Parameters
        ----------
        bar, fraction : int, float
            The node: bar index and s/L, a node of that bar.
        kinds : sequence of str
            Which coordinates, of ``DOF_KINDS`` ("r", "r_x", "r_y"); each must be a nodal
            coordinate at that node.
        components : sequence of int
            0 (x) and/or 1 (y).
        value : (float, float), optional
            Prescribes the coordinate, for one kind only: e.g. a rotated section vector
            r_y at a beam end (displacement-controlled bending, paper Table 3).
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

    def clamp(self, bar: int, fraction: float):
        """Clamped end: r and r_y fixed at the node (paper Eq. 39-40 assume this)."""
        self.fix(bar, fraction, kinds=("r", "r_y"))

    def pin(self, bar: int, fraction: float):
        """Pinned to the ground: the node's position fixed, its slopes free."""
        self.fix(bar, fraction, kinds=("r",))

    def slider(self, bar: int, fraction: float, direction: str):
        """A slider: the node moves along the global axis ``direction`` ("x" or "y") only."""
        if direction not in ("x", "y"):
            raise ModelError(f"slider direction={direction!r}: allowed 'x' or 'y'")
        self.fix(bar, fraction, kinds=("r",), components=(1 if direction == "x" else 0,))

    def prescribe(self, bar: int, fraction: float, component: int, position):
        """Prescribed motion: coordinate ``component`` of r at a node equals position(t).

        Parameters
        ----------
        bar, fraction : int, float
            The node.
        component : int
            0 (x) or 1 (y).
        position : callable
            t -> the absolute coordinate (m); a drive such as the experiment's motor and
            ball screw (paper §7.2, :mod:`ancf_ufl.drives`).
        """
        if not callable(position):
            raise ModelError("prescribe(..., position): must be a callable t -> coordinate (m)")
        if component not in (0, 1):
            raise ModelError(f"component={component!r}: allowed 0 (x) or 1 (y)")
        self.framework.check_node(bar, fraction)
        self._prescribed[(int(bar), float(fraction), "r", int(component))] = position
        self._forms = self._system = None

    def join(self, nodes, name: str = "", kind: str = "pin"):
        """A joint: the positions r of the given nodes are equal; a pin leaves the slopes
        free, a weld keeps the angles between the bars.

        Parameters
        ----------
        nodes : sequence of (int, float)
            Two or more (bar, s/L) nodes of different bars that coincide in the reference
            configuration; the first is the master of the constraint. A node can be in
            one joint only.
        name : str
            Used in messages (default "joint k").
        kind : str
            "pin" or "weld": the section vectors r_y (and r_x where every node has it as
            a nodal coordinate) of the other nodes are those of the first node turned by
            the fixed rotation between the bars' reference axes (r_x scaled by the ratio
            of the element lengths): :func:`ancf_ufl.constraint_rows.weld_rows`.
        """
        if kind not in ("pin", "weld"):
            raise ModelError(f"joint kind={kind!r}: allowed 'pin' or 'weld'")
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
        self._joint_kinds.append(kind)
        self._forms = self._system = None

    def add_force(self, bar: int, fraction: float, force):
        """A point force (Fx, Fy) in N at a node; it scales with the load factor. On a
        joined node it acts on the joint (its master node)."""
        f = np.asarray(force, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"force={force!r}: must be 2 finite numbers (Fx, Fy) in N")
        self.framework.check_node(bar, fraction)
        self._forces.append((int(bar), float(fraction), f))
        self._forms = self._system = None

    def add_line_load(self, bar: int, load):
        """A distributed load (qx, qy) in N/m along the whole of a bar, in global axes;
        scales with the load factor. Its work is the integral of q . r_c over the bar."""
        f = np.asarray(load, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ModelError(f"line load={load!r}: must be 2 finite numbers (qx, qy) in N/m")
        self._line_loads.append((self.framework.check_bar(bar), f))
        self._forms = self._system = None

    def add_moment(self, bar: int, fraction: float, moment: float):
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
        """Thermal strain alpha dT, dT = mean + y gradient, in the energy.

        Parameters
        ----------
        alpha : float
            Expansion coefficient, 1/K, in [0, 1e-2].
        mean, gradient : float, callable, UFL expression or Function
            dT at the axis (K) and its through-thickness gradient (K/m)
            (:mod:`ancf_ufl.thermal`).
        transverse : bool
            Whether the section expands too (E22).

        Returns
        -------
        ThermalStrain
        """
        self.thermal_strain = ThermalStrain(self.space.mesh, alpha, mean, gradient, transverse)
        self._forms = self._system = None
        return self.thermal_strain
