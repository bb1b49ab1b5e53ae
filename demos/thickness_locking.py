"""Thickness locking: a simply supported beam bent by end moments (paper Table 3).

The Table 1 beam (L = 1 m, h = b = 0.02 m, E = 2e8 Pa, nu = 0), one element,
simply supported (left end pinned, right end on a roller), bent into an arc
by end moments M = 2 N m (clockwise and counter-clockwise).

The classical element interpolates the section vector r_y linearly between
its ends (Eq. 21): when the end sections rotate by -theta and +theta, the
mid-section vector is their average, of length cos(theta), and the section
thickness shrinks to h cos(theta) = h sqrt(1 - (M L/(2EI))^2) (Eq. 42) with
sin(theta) = M L/(2EI). The non-locking element carries r_y at the midpoint
as its own DOF and keeps the thickness h (Eq. 43).

Two experiments:

1. Rotation-controlled (the paper's setting): the end sections are given
   the rotation of the exact pure-bending solution, sin(theta) = M L/(2EI),
   and the beam finds its equilibrium; the thickness at mid-span is read off
   the element's own interpolation of r_y (not a DOF).
2. Moment-controlled: the end moments are applied as loads (work conjugate
   to the section rotation). The locked classical element then hardly bends:
   its end rotation stays far below M L/(2EI), the non-locking one's does not.

Run:  scripts/inenv python3 demos/thickness_locking.py [--json out.json] [--figure out.png]
"""

import argparse
import math
import time

import numpy as np

from ancf_ufl import TABLE1, Bar, BeamModel, RectangularSection, StaticSolver
from ancf_ufl import analytic as an
from ancf_ufl.io import write_json

L, H, M = 1.0, 0.02, 2.0
SEC = RectangularSection(b=0.02, h=H)
EI = TABLE1.E * SEC.I


def simply_supported(element):
    m = BeamModel([Bar((0.0, 0.0), (L, 0.0), 1)], element, TABLE1, SEC)
    m.fix(0, 0.0, ("r",))  # pin
    m.fix(0, 1.0, ("r",), components=(1,))  # roller
    return m


def mid_thickness(m):
    """h |r_y(L/2)| from the element's interpolation of r_y."""
    s, rc, ry = m.sample(2)[0]
    return H * float(np.linalg.norm(ry[len(s) // 2])), rc


def rotation_controlled(element):
    st = M * L / (2 * EI)  # sin(theta) of the exact pure-bending solution
    ct = math.sqrt(1 - st**2)
    m = simply_supported(element)
    # sagging under these moments: the left section turns clockwise, the right anticlockwise
    m.fix(0, 0.0, ("r_y",), value=(st, ct))
    m.fix(0, 1.0, ("r_y",), value=(-st, ct))
    s = StaticSolver(m, initial_increment=0.25)
    s.solve()
    th, rc = mid_thickness(m)
    return m, th, rc


def moment_controlled(element):
    m = simply_supported(element)
    m.add_moment(0, 0.0, -M)
    m.add_moment(0, 1.0, M)
    s = StaticSolver(m, initial_increment=0.25)
    s.solve()
    th, rc = mid_thickness(m)
    ry = m.value(0, 1.0, "r_y")
    return m, th, rc, math.atan2(-ry[0], ry[1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json")
    p.add_argument("--figure")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    out = {"M": M, "h": H, "sin_theta": M * L / (2 * EI)}
    formula = an.mid_thickness_classical(H, M, L, TABLE1.E, SEC.I)
    print(f"Table 3: thickness of the middle section, M = {M} N m, one element")
    print(f"{'':34s} {'this code':>10s} {'closed form':>11s} {'paper':>8s} {'error':>7s}")
    print(f"{'Analytic (Eq. 41)':34s} {'':>10s} {H:11.5f} {0.02:8.4f}")
    curves = {}
    for el, key, cf, paper in (("classical", "mid_thickness_classical", formula, 0.0185),
                               ("nonlocking", "mid_thickness_nonlocking", H, 0.02)):
        _, th, rc = rotation_controlled(el)
        out[key] = th
        curves[el] = rc
        print(f"{el + ', Eq. 42' if el == 'classical' else el + ', Eq. 43':34s} {th:10.5f} "
              f"{cf:11.5f} {paper:8.4f} {abs(th - H) / H * 100:6.2f}%")
    print("\nMoment-controlled (end moments as loads)")
    print(f"{'element':12s} {'end rotation':>12s} {'ML/(2EI)':>9s} {'mid thickness':>13s}")
    for el in ("classical", "nonlocking"):
        _, th, rc, rot = moment_controlled(el)
        out[f"moment_controlled_{el}"] = {"end_rotation": rot, "mid_thickness": th}
        curves[el + " (moment)"] = rc
        print(f"{el:12s} {rot:12.5f} {M * L / (2 * EI):9.5f} {th:13.5f}")
    out["wall_time_total"] = time.perf_counter() - t0
    if args.figure:
        from ancf_ufl.plots import pyplot, save

        plt = pyplot()

        fig, ax = plt.subplots(figsize=(7, 3.5))
        R = EI / M
        a = np.linspace(-L / (2 * R), L / (2 * R), 60)
        ax.plot(L / 2 + R * np.sin(a), -R * (np.cos(a) - np.cos(L / (2 * R))), "k-",
                label="exact arc, kappa = M/EI")
        for (name, rc), style in zip(curves.items(), ("r--", "b:", "m-.", "c-"), strict=False):
            ax.plot(rc[:, 0], rc[:, 1], style, lw=2, label=name)
        ax.set(xlabel="X (m)", ylabel="Y (m)", title="Table 3: simply supported beam, end moments")
        ax.legend(fontsize=8)
        save(fig, args.figure, dpi=120)
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
