"""Drives: prescribed motions as functions of time, for ``BeamModel.prescribe``.

A drive returns the position and its first two time derivatives, (y, y', y''), so that
the same function drives the flexible model (positions) and the rigid reference
(:func:`ancf_ufl.rigid.prescribed_kinematics`, which needs the rates).
"""

from __future__ import annotations


def smooth_step(t: float, T: float):
    """Quintic rest-to-rest profile S(t/T) in [0, 1] and its first two time derivatives.

    Parameters
    ----------
    t : float
        Time, s; S = 0 before 0 and 1 after T.
    T : float
        Duration of the step, s (> 0).

    Returns
    -------
    (S, dS/dt, d2S/dt2) : tuple of float
    """
    tau = min(max(t / T, 0.0), 1.0)
    S = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    inside = 0.0 < t / T < 1.0
    dS = (30 * tau**2 * (1 - tau) ** 2) / T if inside else 0.0
    ddS = (60 * tau * (1 - tau) * (1 - 2 * tau)) / T**2 if inside else 0.0
    return S, dS, ddS


def slider_ramp(y0: float, y1: float, T: float):
    """A slider moved from y0 to y1 in the time T along :func:`smooth_step`.

    Parameters
    ----------
    y0, y1 : float
        Start and end coordinate, m.
    T : float
        Duration, s.

    Returns
    -------
    callable
        t -> (y, y', y'') in m, m/s, m/s^2.
    """

    def y(t):
        S, dS, ddS = smooth_step(t, T)
        return y0 + (y1 - y0) * S, (y1 - y0) * dS, (y1 - y0) * ddS

    return y
