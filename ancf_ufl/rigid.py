"""Rigid-body reference of the scissor linear array (paper §7.1, Fig. 17 "rigid").

An independent model: every bar is a rigid body, the array has one degree
of freedom, the deploy angle theta (angle of every bar with the X axis), and
Lagrange's equation of the second kind gives

    M(theta) theta'' + 1/2 M'(theta) theta'^2 = Q(theta),

with, for n SLEs of 2 bars of length L, mass m = rho A L and centroidal
inertia J = rho L (A L^2/12 + I) (the bar's section extent included, as
in the ANCF mass matrix Eq. 25):

    bar centres of SLE i (i = 1..n):  ((i - 1/2) L cos, L sin / 2)
    M(theta) = 2 sum_i [ m L^2 ((i - 1/2)^2 sin^2 + cos^2 / 4) + J ]

and the generalised force of the driving force F_y at a1 = (0, L sin)
plus gravity (g_x, g_y) on the bar centres:

    Q = F_y L cos + 2 m sum_i [ -g_x (i - 1/2) L sin + g_y L cos / 2 ].

It is integrated by scipy's DOP853 (8th order, tolerances 1e-11), with a
terminal event at the final angle. Joint positions: a_i = ((i-1) L cos,
L sin), b_i = ((i-1) L cos, 0); velocities and accelerations follow by the
chain rule. For a prescribed slider motion y_a1(t) the model is pure
kinematics: theta = asin(y_a1 / L).
"""

from __future__ import annotations

import math

import numpy as np


class RigidScissorArray:
    """One-DOF rigid model of n SLEs; b1 at the origin, a1 sliding on the Y axis.

    Parameters
    ----------
    n : int
        Number of SLEs.
    length : float
        Bar length L (m).
    mass_per_length : float
        rho A (kg/m) of each bar.
    rotary_inertia_per_length : float
        rho I (kg m) of the section, added to each bar's m L^2/12.
    force_y : float
        The driving force along Y at a1 (N).
    gravity : (float, float)
        m/s^2.
    """

    def __init__(self, n, length, mass_per_length, rotary_inertia_per_length=0.0,
                 force_y=0.0, gravity=(0.0, 0.0)):
        self.n = int(n)
        self.L = float(length)
        self.m = float(mass_per_length) * self.L
        self.J = self.m * self.L**2 / 12 + float(rotary_inertia_per_length) * self.L
        self.Fy = float(force_y)
        self.g = tuple(float(c) for c in gravity)
        i = np.arange(1, self.n + 1) - 0.5
        self._s2 = float(np.sum(i**2))  # sum (i - 1/2)^2
        self._s1 = float(np.sum(i))  # sum (i - 1/2)

    @classmethod
    def like(cls, array, force_y=0.0):
        """The rigid counterpart of a :class:`ancf_ufl.structures.ScissorArray`."""
        sec, mat = array.section, array.material
        return cls(array.n, array.length, mat.rho * sec.area, mat.rho * sec.I,
                   force_y=force_y, gravity=array.gravity)

    # -- Lagrange's equation --------------------------------------------------
    def mass(self, th):
        s, c = math.sin(th), math.cos(th)
        m, L, n = self.m, self.L, self.n
        return 2 * (m * L**2 * (self._s2 * s * s + n * c * c / 4) + n * self.J)

    def dmass(self, th):
        s, c = math.sin(th), math.cos(th)
        return 2 * self.m * self.L**2 * (2 * s * c) * (self._s2 - self.n / 4)

    def force(self, th):
        s, c = math.sin(th), math.cos(th)
        gx, gy = self.g
        return self.Fy * self.L * c + 2 * self.m * (-gx * self._s1 * self.L * s
                                                    + gy * self.n * self.L * c / 2)

    def acceleration(self, th, w):
        return (self.force(th) - 0.5 * self.dmass(th) * w * w) / self.mass(th)

    def kinetic_energy(self, th, w):
        return 0.5 * self.mass(th) * w * w

    def work(self, th, th0):
        """Work of the driving force and gravity from th0 to th (for energy checks)."""
        gx, gy = self.g
        L = self.L
        W = self.Fy * L * (math.sin(th) - math.sin(th0))
        W += 2 * self.m * (gx * self._s1 * L * (math.cos(th) - math.cos(th0))
                           + gy * self.n * L / 2 * (math.sin(th) - math.sin(th0)))
        return W

    def solve(self, theta0, t_end, theta_final=None, rtol=1e-11, atol=1e-13):
        """Integrate from rest at theta0 (rad) to t_end or to theta_final (terminal event).

        Returns a :class:`RigidSolution` with dense output.
        """
        from scipy.integrate import solve_ivp

        def rhs(t, y):
            return [y[1], self.acceleration(y[0], y[1])]

        events = None
        if theta_final is not None:
            def hit(t, y):
                return y[0] - theta_final
            hit.terminal = True
            hit.direction = -1 if theta_final < theta0 else 1
            events = [hit]
        sol = solve_ivp(rhs, (0.0, t_end), [theta0, 0.0], method="DOP853", rtol=rtol, atol=atol,
                        dense_output=True, events=events)
        if not sol.success:
            raise RuntimeError(f"rigid model integration failed: {sol.message}")
        t_stop = float(sol.t[-1])
        return RigidSolution(self, sol.sol, t_stop)

    def time_to_angle(self, theta0, theta, t_max=1e4):
        """Time at which the deploy angle first reaches ``theta`` (rad) from rest at theta0."""
        return self.solve(theta0, t_max, theta_final=theta).t_end

    # -- joint kinematics ---------------------------------------------------------
    def joint(self, name, th, w, al):
        """Position, velocity, acceleration (each (x, y)) of joint a_i / b_i."""
        kind, i = name[0], int(name[1:])
        L = self.L
        s, c = math.sin(th), math.cos(th)
        k = (i - 1) * L
        x, vx, ax = k * c, -k * s * w, k * (-c * w * w - s * al)
        if kind == "b":
            return (x, 0.0), (vx, 0.0), (ax, 0.0)
        if kind == "a":
            return (x, L * s), (vx, L * c * w), (ax, L * (-s * w * w + c * al))
        raise ValueError(f"joint {name!r}: the rigid model knows "
                         f"a1..a{self.n + 1}, b1..b{self.n + 1}")


class RigidSolution:
    """Dense solution theta(t) of the rigid model."""

    def __init__(self, model, dense, t_end):
        self.model, self._dense, self.t_end = model, dense, t_end

    def state(self, t):
        th, w = self._dense(min(float(t), self.t_end))
        return float(th), float(w), float(self.model.acceleration(th, w))

    def joint(self, name, t):
        return self.model.joint(name, *self.state(t))


def prescribed_kinematics(rigid: RigidScissorArray, y_a1):
    """Rigid joint motion for a prescribed slider height y_a1(t) -> (y, y', y'')."""

    def state(t):
        y, dy, ddy = y_a1(t)
        L = rigid.L
        th = math.asin(max(-1.0, min(1.0, y / L)))
        c, s = math.cos(th), math.sin(th)
        w = dy / (L * c)
        al = (ddy / L + s * w * w) / c
        return th, w, al

    return state
