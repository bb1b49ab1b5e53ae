"""Cantilever under a tip force: shear locking (paper Table 2, Fig. 12) and the elastica.

The paper's Table 1 beam (L = 1 m, h = b = 0.02 m, E = 2e8 Pa, nu = 0,
rho = 7750 kg/m^3) is clamped at s = 0 (r and r_y fixed) and loaded by a
vertical tip force.

1. Linear limit, F = 1 N, one element (Table 2). The non-locking element's
   cubic centre line and quadratic section slope contain the exact
   Timoshenko solution, so it returns Eq. 40, F L^3/(3EI) + F L/(G A) with
   the element's shear modulus G = E/2 (nu = 0) and no shear factor. The
   classical element's linear slope field forces a constant curvature
   (section 2.2): it locks and returns Eq. 39, about 25 % too stiff.
2. Refinement: both converge to the same Timoshenko value; the classical
   element at second order.
3. Large deflection: tip loads k = P L^2/(EI) in {1, 2, 5, 10} against the
   inextensible elastica (computed here by shooting, ancf_ufl.analytic).

Run:  scripts/inenv python3 demos/cantilever.py [--json out.json] [--figure out.png]
"""

import argparse
import time

import numpy as np

from ancf_ufl import TABLE1, Bar, BeamModel, RectangularSection, StaticSolver
from ancf_ufl import analytic as an
from ancf_ufl.io import write_json

L, H = 1.0, 0.02
SEC = RectangularSection(b=0.02, h=H)
EI = TABLE1.E * SEC.I
G = TABLE1.E / 2  # the element's shear modulus with nu = 0
PAPER_TABLE2 = {"analytic": 0.124999998, "classical": 0.093771050, "nonlocking": 0.125023472}


def cantilever(element, elements, force, linear):
    """Solve the clamped cantilever; return (model, solver)."""
    model = BeamModel([Bar((0.0, 0.0), (L, 0.0), elements)], element, TABLE1, SEC)
    model.clamp(0, 0.0)
    model.add_force(0, 1.0, (0.0, -force))
    solver = StaticSolver(model, linear=linear, initial_increment=0.2)
    solver.solve()
    return model, solver


def tip(model):
    r = model.value(0, 1.0)
    return -r[1], L - r[0]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", help="write the results to this JSON file")
    p.add_argument("--figure", help="save Fig. 12-like deformed shapes to this PNG")
    p.add_argument("--elastica-elements", type=int, default=8,
                   help="elements for the large-deflection table (default 8)")
    p.add_argument("--refine", type=int, default=16, help="finest mesh of the convergence table")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    out = {}

    # 1. Table 2
    F = 1.0
    ref = {
        "Euler-Bernoulli, Eq. 38": an.tip_deflection_euler(F, L, TABLE1.E, SEC.I),
        "classical 1 el., Eq. 39": an.tip_deflection_classical_1el(F, L, TABLE1.E, SEC.I, H),
        "non-locking 1 el., Eq. 40": an.tip_deflection_nonlocking_1el(F, L, TABLE1.E, SEC.I, H),
    }
    shapes = {}
    for el in ("classical", "nonlocking"):
        m, _ = cantilever(el, 1, F, linear=True)
        out[f"tip_deflection_{el}_1el"] = tip(m)[0]
        shapes[el] = m.sample(16)[0]
    ana = ref["Euler-Bernoulli, Eq. 38"]
    print("Table 2: tip deflection of the cantilever, F = 1 N, one element, linear")
    print(f"{'':32s} {'this code':>12s} {'closed form':>12s} {'paper':>12s} {'error':>7s}")
    print(f"{'Analytic (Euler-Bernoulli)':32s} {'':>12s} {ana:12.9f} "
          f"{PAPER_TABLE2['analytic']:12.9f}")
    for el, key in (("classical", "classical 1 el., Eq. 39"),
                    ("nonlocking", "non-locking 1 el., Eq. 40")):
        v = out[f"tip_deflection_{el}_1el"]
        print(f"{key:32s} {v:12.9f} {ref[key]:12.9f} {PAPER_TABLE2[el]:12.9f} "
              f"{abs(v - ana) / ana * 100:6.2f}%")

    # 2. Convergence to Timoshenko (k = 1, G = E/2)
    timo = an.tip_deflection_timoshenko(F, L, TABLE1.E, SEC.I, G, SEC.area)
    print(f"\nRefinement (linear), Timoshenko reference {timo:.9f} m (G = E/2, k = 1)")
    print(f"{'elements':>8s} {'classical':>12s} {'rel. error':>10s} "
          f"{'non-locking':>12s} {'rel. error':>10s}")
    conv = []
    n = 1
    while n <= args.refine:
        row = {"elements": n}
        for el in ("classical", "nonlocking"):
            m, _ = cantilever(el, n, F, linear=True)
            row[el] = tip(m)[0]
        conv.append(row)
        print(f"{n:8d} {row['classical']:12.9f} {abs(row['classical'] - timo) / timo:10.2e} "
              f"{row['nonlocking']:12.9f} {abs(row['nonlocking'] - timo) / timo:10.2e}")
        n *= 2
    out["convergence"] = conv
    out["timoshenko"] = timo

    # 3. Large deflection vs the elastica
    ne = args.elastica_elements
    print(f"\nLarge deflection, {ne} non-locking elements, against the elastica")
    print(f"{'k=PL^2/EI':>9s} {'v/L':>9s} {'elastica':>9s} {'(L-x)/L':>9s} {'elastica':>9s} "
          f"{'steps':>5s}")
    ela = []
    big_shapes = []
    for k in (1, 2, 5, 10):
        m, s = cantilever("nonlocking", ne, k * EI / L**2, linear=False)
        v, u = tip(m)
        ve, ue = an.elastica_cantilever(k)
        ela.append({"k": k, "elements": ne, "v_over_L": v / L, "shortening_over_L": u / L,
                    "elastica_v_over_L": ve, "elastica_shortening_over_L": ue,
                    "load_steps": len(s.iterations), "newton_iterations": int(sum(s.iterations))})
        big_shapes.append((k, m.sample(8)[0]))
        print(f"{k:9d} {v / L:9.5f} {ve:9.5f} {u / L:9.5f} {ue:9.5f} {len(s.iterations):5d}")
    out["elastica"] = ela
    out["wall_time_total"] = time.perf_counter() - t0

    if args.figure:
        from ancf_ufl.plots import pyplot, save

        plt = pyplot()

        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        x = np.linspace(0, L, 50)
        ax[0].plot(x, -F * x**2 * (3 * L - x) / (6 * EI), "k-", label="analytic (Eq. 38)")
        for el, style in (("classical", "r--"), ("nonlocking", "b:")):
            s_, rc, _ = shapes[el]
            ax[0].plot(rc[:, 0], rc[:, 1], style, lw=2, label=f"{el}, 1 element")
        ax[0].set(xlabel="X (m)", ylabel="Y (m)", title="Fig. 12: cantilever, F = 1 N (linear)")
        ax[0].legend()
        for k, (_s, rc, _) in big_shapes:
            ax[1].plot(rc[:, 0], rc[:, 1], label=f"k = {k}")
        ax[1].set(xlabel="X (m)", ylabel="Y (m)", aspect="equal",
                  title=f"large deflection, {ne} non-locking elements")
        ax[1].legend()
        save(fig, args.figure, dpi=120)
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _common import run_main  # demos/_common.py, beside this script

    run_main(main)
