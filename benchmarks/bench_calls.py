"""Python work per time step, counted: the function calls (cProfile) of a 2000-step 3-SLE
deployment (1 element per bar, dt = 1e-3, full Newton), after a warm-up run. The count is
deterministic for a given code, unlike the times of a shared machine, so two commits'
Python overheads compare exactly. Prints the count, the run's wall time and the functions
with the most own time.

Run (in the checkout to measure):  scripts/inenv python3 benchmarks/bench_calls.py
"""

import cProfile
import io
import pstats
import time


def main():
    from ancf_ufl.structures import ScissorArray, deploy

    def array():
        a = ScissorArray(n=3, elements_per_bar=1)
        a.drive_force(-0.1)
        return a

    deploy(array(), dt=1e-3, t_end=0.05)  # JIT, factorisation
    a = array()
    pr = cProfile.Profile()
    pr.enable()
    t0 = time.perf_counter()
    deploy(a, dt=1e-3, t_end=2.0)
    wall = time.perf_counter() - t0
    pr.disable()
    st = pstats.Stats(pr)
    print(f"2000 steps: {st.total_calls} Python function calls, {wall:.3f} s under cProfile")
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(8)
    print(s.getvalue().split("\n\n", 1)[-1].rstrip())


if __name__ == "__main__":
    main()
