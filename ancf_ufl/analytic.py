"""Independent references: the paper's closed forms and classical solutions.

Nothing here uses the finite element code; tests and demos compare against it.
"""

from __future__ import annotations

import math


def tip_deflection_euler(F, L, E, I):
    """Eq. 38: F L^3 / (3 E I)."""
    return F * L**3 / (3 * E * I)


def tip_deflection_classical_1el(F, L, E, I, h):
    """Eq. 39: one classical element, F L (27 L^2 + 16 h^2) / (108 E I)."""
    return F * L * (27 * L**2 + 16 * h**2) / (108 * E * I)


def tip_deflection_nonlocking_1el(F, L, E, I, h):
    """Eq. 40: one non-locking element, 2 F L (2 L^2 + h^2) / (12 E I)."""
    return 2 * F * L * (2 * L**2 + h**2) / (12 * E * I)


def tip_deflection_timoshenko(F, L, E, I, G, A, k=1.0):
    """Cantilever tip load, Timoshenko: F L^3/(3EI) + F L/(k G A)."""
    return F * L**3 / (3 * E * I) + F * L / (k * G * A)


def mid_thickness_classical(h, M, L, E, I):
    """Eq. 42: h sqrt(1 - (M L / (2 E I))^2), the classical element's mid-section."""
    return h * math.sqrt(1.0 - (M * L / (2 * E * I)) ** 2)


def elastica_cantilever(k: float):
    """Inextensible elastica of a cantilever under a fixed vertical tip load.

    k = P L^2 / (E I). Solves theta'' = -k cos(theta) on [0, 1] (s/L) with
    theta(0) = 0, theta'(1) = 0 (no tip moment) by shooting on theta'(0)
    (scipy solve_ivp, rtol 1e-12, and brentq), integrating x and v along.
    Returns (v/L, (L - x)/L): tip deflection and shortening.
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def rhs(s, z):
        th, om, x, v = z
        return [om, -k * math.cos(th), math.cos(th), math.sin(th)]

    def end(kappa0):
        sol = solve_ivp(rhs, (0.0, 1.0), [0.0, kappa0, 0.0, 0.0], rtol=1e-12, atol=1e-14,
                        method="DOP853")
        return sol.y[:, -1]

    # theta'(0) = k int_0^1 cos(theta) ds lies in (0, k]
    kappa0 = brentq(lambda c: end(c)[1], 1e-12, k, xtol=1e-14)
    _, _, x, v = end(kappa0)
    return float(v), float(1.0 - x)


def rigid_pendulum_period(L, theta0):
    """Period of a uniform rigid bar pinned at one end, released from rest at theta0.

    theta measured from the downward vertical; theta0 = pi/2 for a horizontal
    release. T = 4 sqrt(2L/(3g)) K(sin(theta0/2)) with g = 9.81.
    """
    from scipy.special import ellipk

    g = 9.81
    return 4.0 * math.sqrt(2 * L / (3 * g)) * ellipk(math.sin(theta0 / 2) ** 2)
