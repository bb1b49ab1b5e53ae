"""Planar ANCF beam elements as Basix/UFL elements on interval meshes in 2D.

Both elements describe a point of the bar by its centre line and its
transverse slope (the cross-section vector)::

    r(s, y) = r_c(s) + y r_y(s)

with s the arc length of the straight reference axis and y the transverse
coordinate. The two fields are the two sub-spaces of one mixed space.

``NonLockingBeam`` (paper section 3, Eq. 22-24)
    Nodes i (s=0), j (s=l/2), k (s=l). DOFs r, r_y at i and k; r, r_x, r_y
    at j: 14 per element. r_c is cubic with point values at i, k, j and the
    reference derivative d/dxi at j (the interior DOF equals l * r_x); r_y is
    quadratic (vector P2). This reproduces the shape functions s1..s7 of
    Eq. 24, including the extra eta*xi^2 term that removes thickness and
    shear locking. All inter-element coupling is C0: any mesh works.

``ClassicalBeam`` (Omar & Shabana 2001, paper Eq. 1-2)
    Nodes i, j at the ends with r, r_x, r_y: 12 DOFs per element. r_c is the
    cubic Hermite interpolant (Basix ``Hermite``), r_y linear (vector P1).
    The locking baseline.

A note on the Hermite derivative DOFs. Basix defines them as d/dxi on the
reference interval, DOLFINx maps them with the identity: the DOF shared by
two cells equals l_e * dr/ds for both only when both cells have the same
length l_e and orientation. The bar builder in :mod:`ancf_ufl.bars` meshes
every bar uniformly with cells ordered along the bar, and bars never share
vertices, so this holds for every mesh this package makes (checked by
``tests/test_elements.py``: cell lengths and tangents per bar, and the
convergence of the classical element under refinement).
"""

from __future__ import annotations

from dataclasses import dataclass

import basix
import basix.ufl
import numpy as np


@dataclass(frozen=True)
class DofLayout:
    """Where the nodal coordinates of a node kind sit in the scalar element.

    ``centre[e]`` maps a local entity ("v0", "v1", "interior") to the scalar
    local DOF indices of the centre-line element: values, then reference
    derivatives. ``slope[e]`` likewise for the r_y element (values only).
    """

    centre_value: dict
    centre_derivative: dict
    slope_value: dict


def _nonlocking_centreline() -> basix.ufl._ElementBase:
    """Cubic with DOFs: r(0), r(1), r(1/2), dr/dxi(1/2) (Eq. 24: s1, s6, s3, s4/l)."""
    cell = basix.CellType.interval
    # span of P3 in the orthonormal Legendre basis: identity coefficients
    wcoeffs = np.eye(4)
    x = [
        [np.array([[0.0]]), np.array([[1.0]])],
        [np.array([[0.5]])],
        [],
        [],
    ]
    M = [
        [np.ones((1, 1, 1, 2)) * np.array([1.0, 0.0]),
         np.ones((1, 1, 1, 2)) * np.array([1.0, 0.0])],
        [np.array([[[[1.0, 0.0]]], [[[0.0, 1.0]]]])],
        [],
        [],
    ]
    return basix.ufl.custom_element(
        cell,
        [],
        wcoeffs,
        x,
        M,
        1,
        basix.MapType.identity,
        basix.SobolevSpace.H1,
        False,
        3,
        3,
        basix.PolysetType.standard,
    )


class BeamElement:
    """Common interface of the planar ANCF elements."""

    name: str
    #: DOFs per element, for the paper's counts (14 non-locking, 12 classical)
    dofs_per_element: int
    #: nodes per element as fractions of the element length, and what they carry
    nodes: tuple
    #: the paper's equation numbers
    equations: str

    def ufl_element(self):
        raise NotImplementedError

    def layout(self) -> DofLayout:
        raise NotImplementedError

    def node_fractions(self, nel: int) -> np.ndarray:
        """Positions s/L of the nodes of a bar of nel elements."""
        raise NotImplementedError

    def default_quadrature_degree(self) -> int:
        """Degree exact for the St. Venant-Kirchhoff energy of the element (along s)."""
        return 8


class NonLockingBeam(BeamElement):
    """The paper's 3-node non-locking planar beam element (Eq. 22-24)."""

    name = "nonlocking"
    dofs_per_element = 14
    equations = "Eq. 22-24"

    def ufl_element(self):
        rc = basix.ufl.blocked_element(_nonlocking_centreline(), shape=(2,))
        ry = basix.ufl.element("Lagrange", "interval", 2, shape=(2,))
        return basix.ufl.mixed_element([rc, ry])

    def layout(self):
        return DofLayout(
            centre_value={"v0": [0], "v1": [1], "interior": [2]},
            centre_derivative={"v0": [], "v1": [], "interior": [3]},
            slope_value={"v0": [0], "v1": [1], "interior": [2]},
        )

    def node_fractions(self, nel):
        return np.linspace(0.0, 1.0, 2 * nel + 1)


class ClassicalBeam(BeamElement):
    """Omar-Shabana shear-deformable planar element (Eq. 1-2): the locking baseline."""

    name = "classical"
    dofs_per_element = 12
    equations = "Eq. 1-2"

    def ufl_element(self):
        herm = basix.ufl.element(basix.ElementFamily.Hermite, basix.CellType.interval, 3)
        rc = basix.ufl.blocked_element(herm, shape=(2,))
        ry = basix.ufl.element("Lagrange", "interval", 1, shape=(2,))
        return basix.ufl.mixed_element([rc, ry])

    def layout(self):
        return DofLayout(
            centre_value={"v0": [0], "v1": [2], "interior": []},
            centre_derivative={"v0": [1], "v1": [3], "interior": []},
            slope_value={"v0": [0], "v1": [1], "interior": []},
        )

    def node_fractions(self, nel):
        return np.linspace(0.0, 1.0, nel + 1)


ELEMENTS = {"nonlocking": NonLockingBeam, "classical": ClassicalBeam}


def element_by_name(name) -> BeamElement:
    if isinstance(name, BeamElement):
        return name
    try:
        return ELEMENTS[name]()
    except (KeyError, TypeError):
        raise ValueError(
            f"element={name!r}: allowed {sorted(ELEMENTS)}; 'nonlocking' is the paper's element"
        ) from None
