"""Natural frequencies along the deployment of the paper's 3-SLE array, and the one the
force-driven deployment excites (paper §7.1, Fig. 16-18).

The array of demos/scissor_deployment.py (Table 4 tubes, 1 m bars, no gravity) with its
slider locked is linearised about its stress-free rigid configuration at each deploy angle
from 80 to 5 degrees (ancf_ufl/modes.py: K_T phi = omega^2 M phi on the condensed system,
SLEPc shift-and-invert). Then the force-driven deployment (F = -0.1 N at a1) runs, and
the flexible-minus-rigid X acceleration of a4 (the vibration around the rigid curve of
Fig. 17) is cut into windows; the dominant frequency of each window (Hann window, FFT) is
drawn over the frequency curves at the window's mean angle, so the figure shows which mode
the deployment excites. The elastic modes of the array with its slider free (the
mechanism's zero frequency left out) are drawn too: the force-driven deployment has the
slider free, so those are the modes its vibration can follow.

Run:  scripts/inenv python3 demos/deployment_modes.py [--elements-per-bar 1] [--nev 6]
          [--step 5] [--window 2.0] [--json out.json] [--figure out.png]
          [PETSc options, e.g. -ancf_modes_eps_tol 1e-10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ancf_ufl.io import write_json


def path_modes(elements_per_bar=1, nev=6, step=5.0, theta0=80.0, theta_end=5.0, locked=True):
    """[(theta_deg, frequencies_hz)] of the array from theta0 down to theta_end, its slider
    locked, or free (then the mechanism's zero is left out: the elastic ones only)."""
    from ancf_ufl.modes_path import lock_drive, path_frequencies
    from ancf_ufl.structures import ScissorArray

    array = ScissorArray(n=3, theta0=theta0, elements_per_bar=elements_per_bar)
    if locked:
        lock_drive(array)
    k = int(round((theta0 - theta_end) / step))
    angles = [theta0 - i * step for i in range(k + 1)]
    path, _ = path_frequencies(array, angles, nev=nev if locked else nev + 1)
    return [(th, [float(f) for f in r.frequencies_hz[r.n_zero:][:nev]]) for th, r in path]


def excited_frequencies(res, point="a4", window=2.0, fmin=0.5):
    """(t_mid, theta_mid_deg, dominant frequency) of the flexible-minus-rigid X acceleration
    of ``point`` in windows of ``window`` seconds overlapping by half (Hann, 16x zero
    padding, a parabola through the log-magnitude peak above fmin)."""
    f = np.array(res["points"][point])
    r = np.array(res["rigid"][point])
    t, d = f[:, 0], f[:, 5] - r[:, 5]
    th = np.degrees(np.array(res["theta"]))
    dt = t[1] - t[0]
    n = int(round(window / dt))
    out = []
    for i0 in range(0, len(t) - n + 1, n // 2):
        y = d[i0:i0 + n] - d[i0:i0 + n].mean()
        nf = 16 * n
        F = np.log(np.abs(np.fft.rfft(y * np.hanning(n), nf)) + 1e-300)
        fr = np.fft.rfftfreq(nf, dt)
        k = int(np.argmax(np.where(fr > fmin, F, -np.inf)))
        dk = 0.5 * (F[k - 1] - F[k + 1]) / (F[k - 1] - 2 * F[k] + F[k + 1])
        out.append((float(t[i0:i0 + n].mean()), float(th[i0:i0 + n].mean()),
                    float((k + dk) * fr[1])))
    return out


def figure(path, free, excited, out):
    from ancf_ufl.plots import pyplot, save

    fig, ax = pyplot().subplots(figsize=(8, 7))
    th = np.array([p[0] for p in path])
    F = np.array([p[1] for p in path])
    G = np.array([p[1] for p in free])
    for i in range(F.shape[1]):
        ax.plot(th, F[:, i], ".-", color=f"C{i}", lw=1.2, label=f"mode {i + 1}, slider locked")
        ax.plot(th, G[:, i], "--", color=f"C{i}", lw=1.0,
                label=f"elastic mode {i + 1}, slider free")
    ex = np.array(excited)
    ax.plot(ex[:, 1], ex[:, 2], "kx", ms=6,
            label="dominant frequency of a4's $a_x$ (flexible - rigid), force drive")
    ax.set(xlabel="deploy angle theta (deg)", ylabel="frequency (Hz)",
           title="3-SLE array: natural frequencies along the deployment")
    ax.invert_xaxis()
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    save(fig, out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--elements-per-bar", type=int, default=1)
    p.add_argument("--nev", type=int, default=6)
    p.add_argument("--step", type=float, default=5.0, help="angle step (deg)")
    p.add_argument("--window", type=float, default=2.0, help="FFT window (s)")
    p.add_argument("--json")
    p.add_argument("--figure")
    args, petsc_args = p.parse_known_args(argv)
    from petsc4py import PETSc

    PETSc.Options().insertString(" ".join(petsc_args))
    from scissor_deployment import run  # demos/scissor_deployment.py, beside this script

    t0 = time.perf_counter()
    path = path_modes(args.elements_per_bar, args.nev, args.step)
    free = path_modes(args.elements_per_bar, args.nev, args.step, locked=False)
    t_modes = time.perf_counter() - t0
    res = run(elements_per_bar=args.elements_per_bar, theta_final_deg=5.0)
    excited = excited_frequencies(res, window=args.window)
    print(f"3-SLE array, {args.elements_per_bar} element(s) per bar, slider locked: "
          f"first {args.nev} frequencies (Hz), {len(path)} angles in {t_modes:.2f} s")
    print(f"{'theta':>6s} " + " ".join(f"{'f' + str(i + 1):>8s}" for i in range(args.nev))
          + "   | slider free, elastic: " + " ".join(f"{'g' + str(i + 1):>7s}"
                                                   for i in range(args.nev)))
    for (th, fs), (_, gs) in zip(path, free, strict=True):
        print(f"{th:6.1f} " + " ".join(f"{f:8.3f}" for f in fs) + "   |                       "
              + " ".join(f"{g:7.3f}" for g in gs))
    print("force-driven deployment: dominant frequency of a4's a_x (flexible - rigid)")
    print(f"{'t (s)':>6s} {'theta':>6s} {'f (Hz)':>8s} {'nearest locked':>15s} "
          f"{'nearest free':>15s}")
    for t, th, f in excited:
        near = []
        for p in (path, free):
            fs = np.array([np.interp(-th, [-x[0] for x in p], [x[1][i] for x in p])
                           for i in range(args.nev)])
            i = int(np.argmin(np.abs(fs - f)))
            near.append(f"{i + 1} ({fs[i]:.3f})")
        print(f"{t:6.2f} {th:6.1f} {f:8.3f} {near[0]:>15s} {near[1]:>15s}")
    if args.figure:
        figure(path, free, excited, args.figure)
    if args.json:
        write_json(args.json, {
            "path": [{"theta_deg": th, "frequencies_hz": fs} for th, fs in path],
            "locked_80deg_hz": path[0][1],
            "free_slider_path": [{"theta_deg": th, "frequencies_hz": fs} for th, fs in free],
            "elements_per_bar": args.elements_per_bar,
            "excited": [{"t": t, "theta_deg": th, "frequency_hz": f} for t, th, f in excited],
            "t_theta_final": res["t_theta_final"],
        })
    return path


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
