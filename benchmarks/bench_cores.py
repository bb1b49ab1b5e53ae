"""Are the two cores of this machine alike? The same fixed work (a pure-Python loop and
a 300 x 300 matrix product, the two kinds of work of a time step) pinned to each CPU in
turn, in alternating rounds; ms per repetition, the fastest and the median of each round.

A 2-rank run waits at every exchange for the slower core, so a core that is slower, or
more often taken by the host, caps the speed-up below what the work allows
(docs/performance.md, the 2-rank speed-up target).

Run:  scripts/inenv python3 benchmarks/bench_cores.py [--rounds 3]
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, table  # noqa: E402


def work(a):
    s = 0.0
    for i in range(200_000):
        s += i * 0.5
    return s + float(np.dot(a, a)[0, 0])


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args(argv)
    cpus = sorted(os.sched_getaffinity(0))
    a = np.random.default_rng(0).random((300, 300))
    rows, out = [], {str(c): [] for c in cpus}
    try:
        for r in range(args.rounds):
            for c in cpus:
                os.sched_setaffinity(0, {c})
                t = []
                for _ in range(args.reps):
                    t0 = time.perf_counter()
                    work(a)
                    t.append(1e3 * (time.perf_counter() - t0))
                out[str(c)].append({"min": min(t), "median": float(np.median(t))})
                rows.append([r + 1, c, min(t), float(np.median(t))])
    finally:
        os.sched_setaffinity(0, set(cpus))
    table(f"The same work pinned to each CPU ({args.reps} repetitions per round)",
          ["round", "CPU", "ms min", "ms median"], rows, ["12d", "12d", "12.2f", "12.2f"])
    save("cores", out)


if __name__ == "__main__":
    main()
