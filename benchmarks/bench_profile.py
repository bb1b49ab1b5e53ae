"""Where the time of a step goes: the 3-SLE and 100-SLE arrays (2 elements per bar).

cProfile over a short force-driven deployment; the time in the Python callbacks of the
Newton solves (set_state = copy + MPC back-substitution, residual and Jacobian assembly
with the MPC condensation) is split from the rest of the SNES solve (the LU
factorisation and solves, in C). Writes benchmarks/results/profile.json.

Run:  scripts/inenv python3 benchmarks/bench_profile.py [--steps 200]
"""

import argparse
import cProfile
import pstats
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, table  # noqa: E402

PARTS = {
    "set_state (copy, MPC back-substitution)": ("model.py", "set_state"),
    "residual assembly (C^T f)": ("model.py", "assemble_residual"),
    "Jacobian assembly (C^T K C)": ("model.py", "assemble_tangent"),
    "SNES solve, all": ("dynamic.py", "step"),
}


def profile(n, steps):
    from petsc4py import PETSc

    from ancf_ufl.structures import ScissorArray, deploy

    PETSc.Options()["ancf_dyn_snes_lag_jacobian"] = 1  # full Newton: every part every step
    arr = ScissorArray(n=n, elements_per_bar=2)
    arr.drive_force(-0.1)
    pr = cProfile.Profile()
    pr.enable()
    res = deploy(arr, dt=1e-3, t_end=steps * 1e-3, output_times=[], points=(f"a{n + 1}",))
    pr.disable()
    st = pstats.Stats(pr)
    cum = {}
    for (fname, _, func), (_, _, _, ct, _) in st.stats.items():
        for label, (f, fn) in PARTS.items():
            if fname.endswith(f) and func == fn:
                cum[label] = cum.get(label, 0.0) + ct
    step = cum.get("SNES solve, all", 0.0)
    callbacks = sum(cum.get(k, 0.0) for k in list(PARTS)[1:3])
    per = {k: 1e3 * v / res["steps"] for k, v in cum.items()}
    per["of which: LU and the rest of SNES (C)"] = 1e3 * max(step - callbacks, 0.0) / res["steps"]
    del PETSc.Options()["ancf_dyn_snes_lag_jacobian"]
    return per, res


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=200)
    args = p.parse_args(argv)
    out = {}
    for n in (3, 100):
        per, res = profile(n, args.steps)
        out[n] = per
        table(f"{n}-SLE array, 2 elements per bar: ms per step under cProfile "
              f"({res['newton_iterations'] / res['steps']:.2f} Newton iterations per step)",
              ["part", "ms/step"], [[k, v] for k, v in per.items()], ["42s", "12.3f"])
    save("profile", out)


if __name__ == "__main__":
    main()
