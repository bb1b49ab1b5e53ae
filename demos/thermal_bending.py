"""Thermally induced vibration of a boom (thermal coupling, after Boley's thermal shock).

One of the scissor tubes (1 m, 10 x 10 x 0.4 mm, Table 4 steel, alpha =
1.2e-5 1/K) is a cantilever. At t = 0 the sun heats one face: a
through-thickness gradient g(t) = g0 (1 - exp(-t / tau)) builds up with the
section's thermal time constant tau. Its thermal strain alpha g y (the
extension point ancf_ufl.thermal) bends the bar towards the cold side, to
the static curvature kappa = alpha g0, tip deflection -(1 - cos kappa L)/kappa.

If the heating is fast compared with the first bending period T1 (Boley's
parameter B = tau / T1 small), the bar overshoots and vibrates about the new
shape: the dynamic amplification goes to 2 for a step. A slow heating follows
the static shape. A rigid bar (the rigid-body model of the deployment
analysis) has no thermal response at all: the motion is all flexibility.
Printed: amplification max|tip y| / static per tau, against the
single-mode estimate 1 + 1/sqrt(1 + (omega1 tau)^2) (first mode only; the
higher modes add a little). rho_inf = 0.9: the shock also excites the axial and
section modes (periods of microseconds); without numerical damping (rho_inf = 1)
the nonlinear step run diverges after about 5 periods, so they are damped; the
first mode, at omega h = 0.06, keeps its amplitude.

Run:  scripts/inenv python3 demos/thermal_bending.py [--elements 4] [--g0 1000]
          [--taus 0,1,10] (in units of T1; 0 = a step) [--periods 5] (plus 5 tau) [--rho-inf 0.9]
          [--json out.json] [--figure f.png]
"""

import argparse
import math
import time

import numpy as np

from ancf_ufl import TABLE4, Bar, BeamModel
from ancf_ufl.io import write_json
from ancf_ufl.solvers import dynamic_run
from ancf_ufl.structures import PAPER_SECTION

ALPHA = 1.2e-5  # 1/K, steel
L = 1.0


def first_period(section=PAPER_SECTION, material=TABLE4):
    """Euler-Bernoulli first period of the cantilever.

    T1 = 2 pi / (1.8751^2 sqrt(EI/(rho A L^4))).
    """
    w = 1.8751041**2 * math.sqrt(material.E * section.I / (material.rho * section.area * L**4))
    return 2 * math.pi / w


def response(tau, g0=1000.0, elements=4, periods=5.0, steps_per_period=100, rho_inf=0.9):
    """Tip history (t, x, y) of the cantilever under g(t) = g0 (1 - exp(-t/tau))."""
    T1 = first_period()
    dt = T1 / steps_per_period
    m = BeamModel([Bar((0.0, 0.0), (L, 0.0), elements)], "nonlocking", TABLE4, PAPER_SECTION)
    m.clamp(0, 0.0)
    if tau > 0:
        m.add_thermal_strain(ALPHA, gradient=lambda t: g0 * (1.0 - math.exp(-t / tau)))
    else:
        # the step: the full gradient from the first step on (g(0) = 0, so the bar starts
        # at rest with a0 = 0 and does not feel an infinite initial acceleration)
        m.add_thermal_strain(ALPHA, gradient=lambda t: g0 * min(t / dt, 1.0))
    ga = dynamic_run(m, dt, rho_inf)
    hist = []
    ga.run(periods * T1, lambda t, q, v, a: hist.append((t, *m.value(0, 1.0, "r", q))))
    return np.array(hist), ga


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--elements", type=int, default=4)
    p.add_argument("--g0", type=float, default=1000.0, help="final gradient (K/m)")
    p.add_argument("--taus", default="0,1,10", help="heating time constants, in units of T1")
    p.add_argument("--periods", type=float, default=5.0)
    p.add_argument("--rho-inf", type=float, default=0.9,
                   help="0.9 (default) damps the axial and section modes the shock excites; "
                   "1 has no numerical damping and diverged here after about 5 periods")
    p.add_argument("--json")
    p.add_argument("--figure")
    args, petsc_args = p.parse_known_args(argv)
    from petsc4py import PETSc

    PETSc.Options().insertString(" ".join(petsc_args))
    t0 = time.perf_counter()
    T1 = first_period()
    k = ALPHA * args.g0
    static = -(1 - math.cos(k * L)) / k
    print(f"Boom: 1 m tube cantilever, {args.elements} non-locking elements, T1 = {T1:.5f} s, "
          f"g0 = {args.g0} K/m, static tip deflection {static:.6e} m")
    print(f"{'tau/T1':>7s} {'max |tip y| (m)':>16s} {'amplification':>14s} "
          f"{'1-mode estimate':>16s} {'rigid bar':>10s}")
    out = {"T1": T1, "static_tip_y": static, "cases": []}
    curves = []
    for tau_rel in (float(x) for x in args.taus.split(",")):
        tau = tau_rel * T1
        h, ga = response(tau, args.g0, args.elements, args.periods + 5 * tau_rel,
                         rho_inf=args.rho_inf)
        amp = float(np.abs(h[:, 2]).max() / abs(static))
        est = 1 + 1 / math.sqrt(1 + (2 * math.pi * tau_rel) ** 2)
        print(f"{tau_rel:7.2f} {np.abs(h[:, 2]).max():16.6e} {amp:14.4f} {est:16.4f} {0.0:10.1f}")
        every = max(1, len(h) // 200)
        out["cases"].append({
            "tau_over_T1": tau_rel, "amplification": amp, "single_mode_estimate": est,
            "tip": [{"t": float(r[0]), "x": float(r[1]), "y": float(r[2])} for r in h[::every]],
            "tip_rigid": [{"t": float(r[0]), "x": L, "y": 0.0} for r in h[::every]],
            "steps": ga.steps, "wall_time_solve": ga.wall_time_solve})
        curves.append((tau_rel, h))
    out["wall_time_total"] = time.perf_counter() - t0
    if args.figure:
        from ancf_ufl.plots import pyplot, save

        fig, ax = pyplot().subplots(figsize=(7, 4))
        for tau_rel, h in curves:
            ax.plot(h[:, 0] / T1, h[:, 2], lw=0.8, label=f"flexible, tau = {tau_rel:g} T1")
        ax.axhline(static, ls=":", c="k", label="static thermal curvature")
        ax.axhline(0.0, ls="--", c="gray", label="rigid bar")
        ax.set(xlabel="t / T1", ylabel="tip deflection (m)", title="Thermally induced vibration")
        ax.legend(fontsize=8)
        save(fig, args.figure)
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
