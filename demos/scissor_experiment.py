"""The paper's experiment (§7.2, Fig. 19-20): motor-driven deployment of 0.5 m bars in 50 s.

Three SLEs of 0.5 m bars (the §7.1 tubes and steel) are deployed by a motor
and ball screw that move the slider a1 along Y. The motor profile is not
given in the paper; here the slider height follows a smooth rest-to-rest
quintic profile, y_a1(t) = y0 + (y1 - y0) S(t / T), S = 10 s^3 - 15 s^4 + 6 s^5,
from theta0 = 80 degrees to theta_final = 10 degrees in T = 50 s. The
measured point P is the end joint a4 (the pull-wire sensor sits at the
structure's end point); its X displacement is Fig. 20's curve.

The prescribed motion is a time-dependent Dirichlet condition on a1's Y
coordinate; everything else is the §7.1 model (pins as dolfinx_mpc
constraints, generalized-alpha). The rigid reference is pure kinematics,
theta(t) = asin(y_a1(t) / L). The slow drive makes the flexible and the
rigid curves nearly equal: the printed difference is the elastic lag. The
experimental curve of Fig. 20 is not tabulated in the paper, so it is not
reproduced here (the paper reports a maximum simulation-experiment gap of
0.0502 m, 3.6 %, attributed to hinge friction, hinge weight and machining).

Run:  scripts/inenv python3 demos/scissor_experiment.py [--duration 50] [--dt 5e-3]
          [--elements-per-bar 1] [--theta-final 10] [--t-end T] [--json out.json]
          [--figure fig20.png] [PETSc options]
"""

import argparse
import math
import time

import numpy as np

from ancf_ufl.drives import slider_ramp
from ancf_ufl.io import write_json
from ancf_ufl.rigid import RigidScissorArray, prescribed_kinematics
from ancf_ufl.structures import ScissorArray, deploy


def run(duration=50.0, dt=5e-3, elements_per_bar=1, theta0=80.0, theta_final=10.0, length=0.5,
        t_end=None, rho_inf=0.9):
    t0 = time.perf_counter()
    array = ScissorArray(n=3, length=length, theta0=theta0, elements_per_bar=elements_per_bar)
    y0, y1 = length * math.sin(math.radians(theta0)), length * math.sin(math.radians(theta_final))
    y_a1 = slider_ramp(y0, y1, duration)
    array.drive_prescribed(y_a1)
    t_end = duration if t_end is None else t_end
    res = deploy(array, dt=dt, rho_inf=rho_inf, t_end=t_end, points=("a4",),
                 output_times=np.arange(0.0, t_end + 0.5 * dt, 0.1))
    rigid = RigidScissorArray.like(array)
    state = prescribed_kinematics(rigid, y_a1)
    res["rigid"] = {"a4": [[t, *np.concatenate(rigid.joint("a4", *state(t)))] for t in res["t"]]}
    res["wall_time_total"] = time.perf_counter() - t0
    return res


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=50.0, help="deployment time T (s)")
    p.add_argument("--dt", type=float, default=5e-3)
    p.add_argument("--elements-per-bar", type=int, default=1)
    p.add_argument("--theta-final", type=float, default=10.0, help="deg")
    p.add_argument("--t-end", type=float, default=None, help="stop early (s); default T")
    p.add_argument("--json")
    p.add_argument("--figure", help="Fig. 20: X displacement of P (PNG)")
    args, petsc_args = p.parse_known_args(argv)
    from petsc4py import PETSc

    PETSc.Options().insertString(" ".join(petsc_args))
    res = run(args.duration, args.dt, args.elements_per_bar, theta_final=args.theta_final,
              t_end=args.t_end)
    f, r = np.array(res["points"]["a4"]), np.array(res["rigid"]["a4"])
    dxf, dxr = f[:, 1] - f[0, 1], r[:, 1] - r[0, 1]
    print(f"Experiment scene: 3 SLEs, 0.5 m bars, slider driven in {args.duration} s, "
          f"dt = {args.dt}, {res['dofs_reduced']} coordinates after the pins")
    print(f"{'t (s)':>6s} {'P X disp flex':>14s} {'P X disp rigid':>15s}")
    for k in range(0, len(f), max(1, int(round(5.0 / 0.1)))):
        print(f"{f[k, 0]:6.1f} {dxf[k]:14.6f} {dxr[k]:15.6f}")
    gap = float(np.abs(dxf - dxr).max())
    print(f"final X displacement of P: {dxf[-1]:.5f} m (rigid {dxr[-1]:.5f} m); "
          f"max |flexible - rigid| {gap:.3e} m; hinge gap {max(res['hinge_gap']):.1e} m")
    print(f"{res['steps']} steps, time loop {res['wall_time_solve']:.2f} s, total "
          f"{res['wall_time_total']:.2f} s")
    keys = ("t", "x", "y", "vx", "vy", "ax", "ay")
    out = {
        "P": [dict(zip(keys, map(float, row), strict=False)) for row in f[::10]],
        "P_rigid": [dict(zip(keys, map(float, row), strict=False)) for row in r[::10]],
        "displacement_x_final": float(dxf[-1]), "displacement_x_final_rigid": float(dxr[-1]),
        "max_flexible_rigid_x": gap, "dofs": res["dofs"], "dofs_reduced": res["dofs_reduced"],
        "steps": res["steps"], "newton_iterations": res["newton_iterations"],
        "wall_time_solve": res["wall_time_solve"], "wall_time_total": res["wall_time_total"],
        "stopped": res["stopped"], "hinge_gap_max": max(res["hinge_gap"]),
    }
    if args.figure:
        from ancf_ufl.plots import pyplot, save

        fig, ax = pyplot().subplots(figsize=(7, 4))
        ax.plot(f[:, 0], dxf, label="flexible (ANCF)")
        ax.plot(r[:, 0], dxr, "--", label="rigid kinematics")
        ax.set(xlabel="t (s)", ylabel="X displacement of P (m)",
               title="Fig. 20: motor-driven deployment, 0.5 m bars")
        ax.legend()
        save(fig, args.figure, dpi=120)
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
