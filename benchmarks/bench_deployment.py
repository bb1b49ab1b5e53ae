"""Speed against accuracy for the 3-SLE deployment (paper §7.1) and the pendulum (§6.2).

Pendulum knobs: elements (1-8), dt, rho_inf, element type, modified Newton (the Table 1
bar has nu = 0, so the Poisson treatment does not change it).

Error: the largest distance of a4 (pendulum: the tip) from a converged reference over
the output times (every 0.1 s, up to t_end); cost: wall time of the time loop (SNES
solves) and of the whole run. Knobs: elements per bar, dt, rho_inf, element type,
Poisson treatment, modified Newton (Jacobian lagging), and the rigid model; each setting
is run --reps times, in rounds over all settings, and the fastest run counts (timings
vary up to 2x here). Prints a table per structure, the settings on the error-cost front,
and writes benchmarks/results/deployment.json and benchmarks/results/front.png.

Run:  scripts/inenv python3 benchmarks/bench_deployment.py [--t-end 11.0] [--quick] [--reps 3]
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from petsc4py import PETSc

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import OUT, round_robin, save, table  # noqa: E402

from ancf_ufl.rigid import RigidScissorArray  # noqa: E402
from ancf_ufl.structures import ScissorArray, deploy  # noqa: E402


def set_lag(on):
    """Modified Newton (the default, lag 20) or full Newton (lag 1) for the next run."""
    opts = PETSc.Options()
    for k in ("ancf_dyn_snes_lag_jacobian", "ancf_dyn_snes_lag_jacobian_persists"):
        if opts.hasName(k):
            del opts[k]
    if not on:
        opts["ancf_dyn_snes_lag_jacobian"] = 1


def scissor_run(nel=1, dt=1e-3, rho_inf=0.9, element="nonlocking", poisson="zero", lag=False,
                t_end=11.0, times=None, adapt=None):
    set_lag(lag)
    opts = PETSc.Options()
    if adapt:  # adaptive steps from dt on (full Newton: the shift changes with dt)
        opts["ancf_dyn_adapt_tol"] = adapt
    t0 = time.perf_counter()
    arr = ScissorArray(n=3, elements_per_bar=nel, element=element, poisson=poisson)
    arr.drive_force(-0.1)
    res = deploy(arr, dt=dt, rho_inf=rho_inf, t_end=t_end, output_times=times, points=("a4",))
    set_lag(True)
    if adapt:
        del opts["ancf_dyn_adapt_tol"]
    h = np.array(res["points"]["a4"])[:, 1:3]
    return (h, res["wall_time_solve"], time.perf_counter() - t0, res["steps"],
            res["newton_iterations"])


def pendulum_run(nel=4, dt=1e-3, rho_inf=0.9, element="nonlocking", lag=False, t_end=2.0,
                 times=None):
    """The flexible pendulum of §6.2 (Table 1 bar, pinned, released horizontally under
    gravity); tip positions at ``times``."""
    from ancf_ufl import TABLE1, Bar, BeamModel, RectangularSection
    from ancf_ufl.solvers import dynamic_run

    set_lag(lag)
    t0 = time.perf_counter()
    model = BeamModel([Bar((0.0, 0.0), (1.0, 0.0), nel)], element, TABLE1,
                      RectangularSection(b=0.02, h=0.02), gravity=(0.0, -9.81))
    model.pin(0, 0.0)
    ga = dynamic_run(model, dt, rho_inf, start=model.q0)
    tip = []

    def observe(t, q, v, a):
        model.set_state(q)
        tip.append(model.value(0, 1.0))

    ga.run(t_end, observe, output_times=list(times))
    set_lag(True)
    return (np.array(tip), ga.wall_time_solve, time.perf_counter() - t0, ga.steps,
            ga.newton_iterations)


def front_of(data):
    """Indices on the error-cost front (by total wall time), fastest first."""
    front, best = [], math.inf
    for i in sorted(range(len(data)), key=lambda i: data[i]["wall_time_total"]):
        if data[i]["error"] < best:
            best = data[i]["error"]
            front.append(i)
    return front


def pendulum_sweep(reps):
    t_end = 2.0
    times = np.round(np.arange(0.0, t_end + 1e-9, 0.05), 10)
    print(f"Pendulum reference: 16 non-locking elements, dt = 2.5e-4, rho_inf = 1, to {t_end} s")
    ref, *_ = pendulum_run(nel=16, dt=2.5e-4, rho_inf=1.0, t_end=t_end, times=times)
    settings = [dict(nel=1), dict(nel=2), dict(nel=4), dict(nel=8),
                dict(nel=16), dict(nel=4, dt=2e-3), dict(nel=4, dt=5e-4), dict(nel=4, dt=5e-3),
                dict(nel=8, dt=5e-3),
                dict(nel=4, rho_inf=0.5), dict(nel=4, rho_inf=1.0),
                dict(nel=4, element="classical"), dict(nel=8, element="classical"),
                dict(nel=4, lag=True), dict(nel=8, lag=True)]
    rows, data = [], []
    every = round_robin(settings, reps, lambda st: pendulum_run(t_end=t_end, times=times, **st))
    for st, runs in zip(settings, every, strict=False):
        tip, _, _, steps, newton = runs[0]
        err = float(np.linalg.norm(tip - ref, axis=1).max())
        kw = {"nel": 4, "dt": 1e-3, "rho_inf": 0.9, "element": "nonlocking", "lag": False, **st}
        solve, total = min(r[1] for r in runs), min(r[2] for r in runs)
        rows.append([kw["nel"], kw["dt"], kw["rho_inf"], kw["element"],
                     "yes" if kw["lag"] else "no", err, solve, total, newton / steps])
        data.append({**kw, "error": err, "wall_time_solve": solve, "wall_time_total": total,
                     "steps": steps, "newton_per_step": newton / steps})
    table(f"Pendulum to t = {t_end} s: error of the tip vs the reference (m), wall times (s)",
          ["elements", "dt", "rho_inf", "element", "lag J", "error", "loop s", "total s",
           "Newton/step"],
          rows, ["12", "12g", "12g", "12s", "12s", "12.2e", "12.2f", "12.2f", "12.2f"])
    front = front_of(data)
    print("pendulum settings on the error-cost front (fastest first):")
    for i in front:
        d = data[i]
        print(f"  {d['element']:10s} {d['nel']} elements, dt {d['dt']}, rho_inf {d['rho_inf']}, "
              f"lag {d['lag']}: error {d['error']:.2e} m, {d['wall_time_total']:.2f} s")
    print()
    return {"t_end": t_end, "runs": data, "front": front}


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--t-end", type=float, default=11.0)
    p.add_argument("--quick", action="store_true", help="fewer settings (for a smoke test)")
    p.add_argument("--reps", type=int, default=3,
                   help="runs of each setting; the fastest counts (shared machines vary 2x)")
    args = p.parse_args(argv)
    t_end = args.t_end
    times = np.round(np.arange(0.0, t_end + 1e-9, 0.1), 10)
    print(f"Reference: 4 non-locking elements per bar, dt = 2.5e-4, rho_inf = 0.9, to {t_end} s")
    ref, *_ = scissor_run(nel=4, dt=2.5e-4, t_end=t_end, times=times)
    settings = [
        dict(nel=1), dict(nel=2), dict(nel=4),
        dict(nel=1, dt=2e-3), dict(nel=1, dt=5e-4), dict(nel=2, dt=2e-3),
        dict(nel=1, rho_inf=0.5), dict(nel=1, rho_inf=1.0),
        dict(nel=2, element="classical"), dict(nel=1, poisson="continuum"),
        dict(nel=1, lag=True), dict(nel=2, lag=True),
        dict(nel=1, adapt=1e-5), dict(nel=1, adapt=1e-6), dict(nel=2, adapt=1e-6),
    ]
    if args.quick:
        settings = settings[:2]
    rows, data = [], []
    every = round_robin(settings, args.reps, lambda s: scissor_run(t_end=t_end, times=times, **s))
    for s, runs in zip(settings, every, strict=False):
        h, _, _, steps, newton = runs[0]  # the same numbers each time; the time varies
        solve = min(r[1] for r in runs)
        total = min(r[2] for r in runs)
        err = float(np.linalg.norm(h - ref, axis=1).max())
        kw = {"nel": 1, "dt": 1e-3, "rho_inf": 0.9, "element": "nonlocking", "poisson": "zero",
              "lag": False, "adapt": None, **s}
        rows.append([kw["nel"], kw["dt"] if not kw["adapt"] else f"adapt {kw['adapt']:g}",
                     kw["rho_inf"], kw["element"], kw["poisson"],
                     "yes" if kw["lag"] else "no", err, solve, total, newton / steps])
        data.append({**kw, "error": err, "wall_time_solve": solve, "wall_time_total": total,
                     "steps": steps, "newton_per_step": newton / steps})
    # the rigid model: the cost of an ODE, the error of ignoring flexibility
    t0 = time.perf_counter()
    arr = ScissorArray(n=3)
    rig = RigidScissorArray.like(arr, force_y=-0.1).solve(arr.theta0, t_end)
    hr = np.array([rig.joint("a4", t)[0] for t in times])
    rt = time.perf_counter() - t0
    err = float(np.linalg.norm(hr - ref, axis=1).max())
    rows.append(["-", "-", "-", "rigid", "-", "-", err, rt, rt, 0.0])
    data.append({"element": "rigid", "error": err, "wall_time_solve": rt, "wall_time_total": rt})
    table(f"3-SLE deployment to t = {t_end} s: error of a4 vs the reference (m), wall times (s)",
          ["el/bar", "dt", "rho_inf", "element", "poisson", "lag J", "error", "loop s", "total s",
           "Newton/step"],
          rows, ["12", "12g", "12g", "12s", "12s", "12s", "12.2e", "12.2f", "12.2f", "12.2f"])
    front = front_of(data)
    print("on the error-cost front (fastest first):")
    for i in front:
        d = data[i]
        dt_ = f"adaptive, tol {d['adapt']:g} m" if d.get("adapt") else f"dt {d.get('dt', '-')}"
        print(f"  {d['element']:10s} el/bar {d.get('nel', '-')}, {dt_}, "
              f"rho_inf {d.get('rho_inf', '-')}, lag {d.get('lag', '-')}: "
              f"error {d['error']:.2e} m, {d['wall_time_total']:.2f} s")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        for i, d in enumerate(data):
            ax.loglog(d["wall_time_total"], max(d["error"], 1e-12), "o" if i in front else "x")
            ax.annotate(f"{d['element'][:4]} {d.get('nel', '')} "
                        f"{('ad' + format(d['adapt'], 'g')) if d.get('adapt') else d.get('dt', '')}"
                        f"{' lag' if d.get('lag') else ''}", (d["wall_time_total"], d["error"]),
                        fontsize=7)
        ax.set(xlabel="wall time (s)", ylabel="max error of a4 (m)",
               title="3-SLE deployment: error vs cost (o: on the front)")
        OUT.mkdir(exist_ok=True)
        fig.tight_layout()
        fig.savefig(OUT / "front.png", dpi=110)
        print(f"figure: {OUT / 'front.png'}")
    except ImportError:
        pass
    pend = pendulum_sweep(args.reps) if not args.quick else None
    save("deployment", {"t_end": t_end, "runs": data, "front": front, "pendulum": pend})


if __name__ == "__main__":
    main()
