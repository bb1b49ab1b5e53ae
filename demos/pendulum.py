"""Flexible pendulum (paper section 6.2, Fig. 13-15).

The Table 1 bar (L = 1 m, h = b = 0.02 m, E = 2e8 Pa, nu = 0, rho = 7750)
is pinned at one end (position fixed, slopes free) and released from rest
in the horizontal position under gravity g = 9.81 m/s^2 along -Y. The bar
is soft (first bending frequency about 2 Hz), so it bends visibly while it
swings; the classical element is stiffer (it locks) and bends less.

The equations of motion M a + f_int(q) = f_ext (Eq. 32) are integrated with
generalized-alpha (rho_inf chooses the numerical damping of high
frequencies, 1 = none); each step is a Newton solve with the consistent
tangent. The energy balance (kinetic + strain + gravity) is printed.

Run:  scripts/inenv python3 demos/pendulum.py [--element nonlocking|classical|both]
          [--elements N] [--dt DT] [--rho-inf R] [--t-end T] [--json out.json]
          [--figure fig14.png] [--shapes fig15.png] [PETSc options, e.g. -ancf_dyn_snes_monitor]
"""

import argparse
import time

import numpy as np

from ancf_ufl import TABLE1, Bar, BeamModel, RectangularSection
from ancf_ufl.io import write_json
from ancf_ufl.solvers import dynamic_run

SEC = RectangularSection(b=0.02, h=0.02)


def pendulum(element="nonlocking", elements=4, dt=1e-3, rho_inf=1.0, t_end=2.0, material=TABLE1,
             output_dt=0.25, shapes_at=()):
    t_start = time.perf_counter()
    model = BeamModel([Bar((0.0, 0.0), (1.0, 0.0), elements)], element, material, SEC,
                      gravity=(0.0, -9.81))
    model.pin(0, 0.0)
    ga = dynamic_run(model, dt, rho_inf, start=model.q0)
    problem = ga.p
    n_out = int(round(t_end / output_dt))
    times = [k * output_dt for k in range(n_out + 1)]
    shape_times = sorted(set(shapes_at))
    rec = {"tip": [], "energy": [], "shapes": [], "history": []}

    def observe(t, q, v, a):
        T, U, V = problem.energies(q, v)  # also sets model.q = q
        if any(abs(t - s) < 0.5 * dt for s in times):
            r = model.value(0, 1.0)
            rec["tip"].append({"t": round(t, 10), "x": float(r[0]), "y": float(r[1])})
        rec["energy"].append((t, T, U, V))
        rec["history"].append((t, *model.value(0, 1.0)))
        if any(abs(t - s) < 0.5 * dt for s in shape_times):
            rec["shapes"].append((t, model.sample(8)[0][1]))

    every = sorted(set(times) | set(shape_times) | set(np.arange(0, t_end + 1e-12, 0.01)))
    ga.run(t_end, observe, output_times=every)
    rec.update(element=element, elements=elements, dt=dt, rho_inf=rho_inf, steps=ga.steps,
               newton_iterations=ga.newton_iterations, wall_time_solve=ga.wall_time_solve,
               wall_time_total=time.perf_counter() - t_start)
    return rec


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--element", default="both", choices=["nonlocking", "classical", "both"])
    p.add_argument("--elements", type=int, default=4)
    p.add_argument("--dt", type=float, default=None,
                   help="default 1e-3, or the PETSc option -ancf_dyn_dt")
    p.add_argument("--rho-inf", type=float, default=None,
                   help="default 1.0, or the PETSc option -ancf_dyn_rho_inf")
    p.add_argument("--t-end", type=float, default=None,
                   help="default 2.0, or the PETSc option -ancf_dyn_t_end")
    p.add_argument("--json")
    p.add_argument("--figure", help="Fig. 14: tip X displacement vs time (PNG)")
    p.add_argument("--shapes", help="Fig. 15: deformed shapes at several times (PNG)")
    args, petsc_args = p.parse_known_args(argv)
    from petsc4py import PETSc

    PETSc.Options().insertString(" ".join(petsc_args))
    from ancf_ufl.solvers import time_setting

    args.dt = time_setting("dt", args.dt, 1e-3)
    args.rho_inf = time_setting("rho_inf", args.rho_inf, 1.0)
    args.t_end = time_setting("t_end", args.t_end, 2.0)
    t0 = time.perf_counter()
    els = ["nonlocking", "classical"] if args.element == "both" else [args.element]
    runs = {}
    for el in els:
        runs[el] = pendulum(el, args.elements, args.dt, args.rho_inf, args.t_end,
                            shapes_at=[0.25, 0.5, 0.75, 1.0] if args.shapes else ())
    print(f"Flexible pendulum, {args.elements} elements, dt = {args.dt}, rho_inf = {args.rho_inf}")
    print(f"{'t (s)':>6s} " + " ".join(f"{el + ' x':>14s} {el + ' y':>14s}" for el in els))
    for k in range(len(runs[els[0]]["tip"])):
        row = " ".join(f"{runs[el]['tip'][k]['x']:14.6f} {runs[el]['tip'][k]['y']:14.6f}"
                       for el in els)
        print(f"{runs[els[0]]['tip'][k]['t']:6.2f} {row}")
    for el in els:
        e = np.array(runs[el]["energy"])
        tot = e[:, 1] + e[:, 2] + e[:, 3]
        print(f"{el}: {runs[el]['steps']} steps, "
              f"{runs[el]['newton_iterations']} Newton iterations, "
              f"time loop {runs[el]['wall_time_solve']:.2f} s; energy drift "
              f"max|E - E0| = {np.abs(tot - tot[0]).max():.3e} J "
              f"(of {abs(e[:, 3]).max():.2f} J potential), max strain energy {e[:, 2].max():.3e} J")
    first = runs[els[0]]
    out = {k: first[k] for k in ("tip", "elements", "dt", "steps", "newton_iterations",
                                 "wall_time_solve", "element", "rho_inf")}
    out["runs"] = {el: {k: v for k, v in r.items() if k not in ("shapes", "energy", "history")}
                   for el, r in runs.items()}
    out["wall_time_total"] = time.perf_counter() - t0
    if args.figure or args.shapes:
        from ancf_ufl.plots import pyplot, save

        plt = pyplot()
    if args.figure:
        fig, ax = plt.subplots(figsize=(7, 4))
        for el, r in runs.items():
            h = np.array(r["history"])
            ax.plot(h[:, 0], h[:, 1] - 1.0, label=f"{el}, {r['elements']} elements")
        ax.set(xlabel="t (s)", ylabel="X displacement of the tip A (m)",
               title="Fig. 14: flexible pendulum")
        ax.legend(loc="best")
        save(fig, args.figure, dpi=120)
    if args.shapes:
        fig, ax = plt.subplots(figsize=(6, 5))
        for el, style in zip(runs, ("-", "--"), strict=False):
            for t, rc in runs[el]["shapes"]:
                ax.plot(rc[:, 0], rc[:, 1], style, label=f"{el}, t = {t:.2f} s")
        ax.set(xlabel="X (m)", ylabel="Y (m)", aspect="equal", title="Fig. 15: deformed shapes")
        ax.legend(fontsize=7)
        save(fig, args.shapes, dpi=120)
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
