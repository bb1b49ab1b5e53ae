"""Cross-sections of planar beams and their through-thickness quadrature.

A planar ANCF beam is integrated over its cross-section in the transverse
coordinate y only: the section enters through its width function b(y) on
[-h/2, h/2]. Every integral of the element (mass, Eq. 25; strain energy,
Eq. 28) is a sum over y-points ``y_q`` with weights ``w_q`` (units m^2)::

    int_A f(y) dA  ~=  sum_q w_q f(y_q)

The strain energy density of the St. Venant-Kirchhoff law is a polynomial of
degree 4 in y (the Green-Lagrange strain is quadratic in y), the mass density
of degree 2. A section therefore provides an n-point Gauss rule for its own
weight b(y), exact for polynomials of degree 2n-1 (n=3 by default, degree 5).

A section is described by rectangular strips ``(y0, y1, width)``; add a
section by subclassing :class:`Section` and returning its strips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class Section:
    """Base class: a cross-section given as strips (y0, y1, width), y0 < y1."""

    #: total height h (extent in y), used for the thickness checks (Eq. 41-43)
    height: float

    def strips(self) -> list[tuple[float, float, float]]:
        raise NotImplementedError

    # -- moments ---------------------------------------------------------
    def moment(self, k: int) -> float:
        """int_A y^k dA."""
        return sum(w * (y1 ** (k + 1) - y0 ** (k + 1)) / (k + 1) for y0, y1, w in self.strips())

    @property
    def area(self) -> float:
        """A = int_A dA."""
        return self.moment(0)

    @property
    def second_moment(self) -> float:
        """I = int_A y^2 dA (about the centroid; sections are centred at y=0)."""
        return self.moment(2) - self.moment(1) ** 2 / self.moment(0)

    I = second_moment  # noqa: E741 - the paper's name

    def quadrature(self, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """n-point Gauss rule for the weight b(y): points y_q, weights w_q (m^2).

        Exact for polynomials in y of degree 2n-1. Built by the discretised
        Stieltjes procedure on a composite Gauss-Legendre rule that is exact
        for the section (each strip carries n+1 Legendre points), then the
        Golub-Welsch eigenvalue problem of the Jacobi matrix.
        """
        if not (isinstance(n, int) and 1 <= n <= 12):
            raise ValueError(f"section quadrature points n={n!r}: allowed 1..12 (default 3)")
        xg, wg = np.polynomial.legendre.leggauss(n + 1)
        ys, ws = [], []
        for y0, y1, w in self.strips():
            ys.append(0.5 * (y1 - y0) * xg + 0.5 * (y1 + y0))
            ws.append(0.5 * (y1 - y0) * wg * w)
        y = np.concatenate(ys)
        w = np.concatenate(ws)
        # Stieltjes: three-term recurrence of the orthogonal polynomials of w.
        alpha, beta = np.zeros(n), np.zeros(n)
        p_prev = np.zeros_like(y)
        p = np.ones_like(y)
        norm_prev = None
        for k in range(n):
            norm = np.sum(w * p * p)
            alpha[k] = np.sum(w * y * p * p) / norm
            beta[k] = norm if k == 0 else norm / norm_prev
            p_next = (y - alpha[k]) * p - (beta[k] * p_prev if k > 0 else 0.0)
            p_prev, p, norm_prev = p, p_next, norm
        jac = np.diag(alpha) + np.diag(np.sqrt(beta[1:]), 1) + np.diag(np.sqrt(beta[1:]), -1)
        nodes, vecs = np.linalg.eigh(jac)
        weights = beta[0] * vecs[0, :] ** 2
        return nodes, weights


def _positive(name: str, value, fix: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a number > 0 (m). {fix}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0 (m). {fix}")
    return v


@dataclass(frozen=True)
class RectangularSection(Section):
    """Solid rectangle, centred at y = 0.

    Parameters
    ----------
    b : float
        Width out of the plane (m), > 0.
    h : float
        Height in the plane, along the section coordinate y (m), > 0.
    """

    b: float
    h: float

    def __post_init__(self):
        object.__setattr__(self, "b", _positive("section.b", self.b, "e.g. b = 0.02"))
        object.__setattr__(self, "h", _positive("section.h", self.h, "e.g. h = 0.02"))

    @property
    def height(self) -> float:
        return self.h

    def strips(self):
        return [(-self.h / 2, self.h / 2, self.b)]


@dataclass(frozen=True)
class HollowSection(Section):
    """Thin-walled rectangular tube, centred at y = 0.

    The paper's scissor bars (section 7.1) are 10 x 10 mm tubes with a 0.4 mm
    wall: ``HollowSection(b=0.01, h=0.01, t=0.0004)``.

    Parameters
    ----------
    b, h : float
        Outer width (out of the plane) and outer height (along y), m, > 0.
    t : float
        Wall thickness (m), 0 < t < min(b, h)/2.
    """

    b: float
    h: float
    t: float

    def __post_init__(self):
        for name, ex in (("b", "0.01"), ("h", "0.01"), ("t", "0.0004")):
            object.__setattr__(
                self, name, _positive(f"section.{name}", getattr(self, name), f"e.g. {name} = {ex}")
            )
        if 2 * self.t >= min(self.b, self.h):
            raise ValueError(
                f"section.t = {self.t:g}: the wall of a hollow section must be thinner than "
                f"half of min(b, h) (t < {min(self.b, self.h) / 2:g}); for a solid bar use "
                "type = \"rectangle\" (RectangularSection in Python)"
            )

    @property
    def height(self) -> float:
        return self.h

    def strips(self):
        h2, t = self.h / 2, self.t
        return [
            (-h2, -h2 + t, self.b),  # bottom flange
            (-h2 + t, h2 - t, 2 * t),  # the two webs
            (h2 - t, h2, self.b),  # top flange
        ]
