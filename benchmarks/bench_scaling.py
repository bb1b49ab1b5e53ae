"""Cost growth with the array size, and MPI: arrays of n SLEs, 2 elements per bar.

For n in (3, 10, 30, 100, 300): set-up time, time per step of the time loop, Newton
iterations per step, peak memory (this process); a short force-driven deployment of
--steps steps with dt = 1e-3, the fastest of 3 runs (in rounds over the sizes). Then the
100- and 300-SLE cases under mpirun -n 1 and -n 2 (through the ancf-ufl command; 2 ranks
with the default substructuring LU and with MUMPS), each --reps times, with the speed-up
of the fastest runs and the largest position difference; and the ceiling: two
independent serial runs of the n/2 array at the same time (what 2 ranks would take if
splitting cost nothing, on this machine), and what synchronising the two ranks costs on
this machine by itself (a fixed work in grains of 30 us to 1 ms, with and without an
Allreduce after each grain).
Also the time before the first step of `ancf-ufl run` on the 3-SLE scene with a warm
FFCx cache (median of the runs) and with an empty one.
Writes benchmarks/results/scaling.json.

Run:  scripts/inenv python3 benchmarks/bench_scaling.py [--steps 200] [--sizes 3,10,30,100,300]
      [--mpi-sizes 100,300] [--reps 5]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _common import mpirun_json, peak_rss_mb, round_robin, run_env, save, table  # noqa: E402


def one_run(n, steps, lag):
    """One run of the n-SLE array: full Newton (lag False) or modified Newton (the
    default); (ms per step, set-up s, deploy's result)."""
    from petsc4py import PETSc

    from ancf_ufl.structures import ScissorArray, deploy

    opts = PETSc.Options()
    if not lag:  # full Newton; modified Newton is the default
        opts["ancf_dyn_snes_lag_jacobian"] = 1
    t0 = time.perf_counter()
    arr = ScissorArray(n=n, elements_per_bar=2)
    arr.drive_force(-0.1)
    setup = time.perf_counter() - t0
    res = deploy(arr, dt=1e-3, t_end=steps * 1e-3, output_times=[], points=(f"a{n + 1}",))
    if not lag:
        del opts["ancf_dyn_snes_lag_jacobian"]
    return 1e3 * res["wall_time_solve"] / res["steps"], setup, res


def sizes_in_rounds(sizes, steps, reps=3):
    """Each size with full and with modified Newton, ``reps`` times, in rounds over all
    sizes (_common.round_robin; the fastest run of each counts). The peak memory is
    the one after each size's runs of the first round (the sizes grow within a round,
    and the peak of a process only grows)."""
    settings = [(n, lag) for n in sizes for lag in (False, True)]
    every = dict(zip(settings, round_robin(
        settings, reps, lambda s: (*one_run(s[0], steps, s[1]), peak_rss_mb())), strict=False))
    rows = []
    for n in sizes:
        ms, setup, res, _ = min(every[(n, False)], key=lambda r: r[0])
        rows.append({"n": n, "ms_per_step_lag": min(r[0] for r in every[(n, True)]),
                     "dofs": res["dofs"], "setup_s": setup, "ms_per_step": ms,
                     "ms_per_step_total": 1e3 * res["wall_time_total"] / res["steps"],
                     "newton_per_step": res["newton_iterations"] / res["steps"],
                     "peak_mb": every[(n, True)][0][3]})
    return rows


def scene(n, t_end):
    text = (ROOT / "demos" / "scenes" / "fig16_scissor_array.toml").read_text()
    text = text.replace("n = 3", f"n = {n}").replace("t_end = 15.0", f"t_end = {t_end}")
    text = text.replace("elements_per_bar = 1", "elements_per_bar = 2")
    text = text.replace('points = ["a2", "a3", "a4"]', f'points = ["a{n + 1}"]\nvtx = false')
    f = Path(tempfile.mkdtemp()) / f"scissor{n}.toml"
    f.write_text(text)
    return f


def run_cmd(scene_file, out, extra=()):
    return [sys.executable, "-m", "ancf_ufl", "run", str(scene_file), "-o", str(out), "-q", *extra]


def ancf_run(ranks, scene_file, out, extra=(), cache=None):
    # the FFCx/dolfinx JIT cache lives in $XDG_CACHE_HOME/fenics
    env = run_env() if cache is None else run_env(XDG_CACHE_HOME=str(cache))
    cmd = run_cmd(scene_file, out, extra)
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(p.stderr)
    return json.loads((out / "summary.json").read_text()), wall


def ancf_run_pair(scene_file, out, extra=()):
    """Two independent serial runs of one scene at the same time (one per core): the
    speed of a rank's share of the work with no coupling, on this machine. Returns the
    slower run's ms per step."""
    env = run_env()
    procs = [subprocess.Popen(run_cmd(scene_file, out / str(i), extra), env=env, cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    ms = []
    for i, p in enumerate(procs):
        _, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(err)
        s = json.loads((out / str(i) / "summary.json").read_text())
        ms.append(1e3 * s["wall_time_solve"] / s["steps"])
    return max(ms)


GRAINS_US = (30, 100, 300, 1000)


def sync_grains(reps=6, seconds=0.5):
    """Run under mpirun -n 2: the same fixed work per rank, in grains of GRAINS_US, once
    with an MPI_Allreduce of one number after each grain and once without. The ratio of
    the times (the slower rank each) is what synchronising at that grain costs on this
    machine by itself: the ranks' speeds vary from moment to moment, and at every exchange
    the faster one waits. No model, no solver: an upper bound for any synchronised code."""
    from mpi4py import MPI

    c = MPI.COMM_WORLD
    x = np.random.default_rng(0).random(5000)
    one, red = np.zeros(1), np.zeros(1)

    def grain(k):
        for _ in range(k):
            x.sum()
    t0 = time.perf_counter()
    grain(2000)
    per = c.allreduce((time.perf_counter() - t0) / 2000, op=MPI.MIN)
    out = []
    for g in GRAINS_US:
        k = max(1, int(g * 1e-6 / per))
        n = max(10, int(seconds / (k * per)))
        ratios = []
        for _ in range(reps):
            t = {}
            for mode in ("sync", "free"):
                c.Barrier()
                t0 = time.perf_counter()
                for _ in range(n):
                    grain(k)
                    if mode == "sync":
                        c.Allreduce(one, red)
                t[mode] = c.allreduce(time.perf_counter() - t0, op=MPI.MAX)
            ratios.append(t["sync"] / t["free"])
        out.append({"grain_us": g, "ratio_median": float(np.median(ratios)), "ratios": ratios})
    if c.rank == 0:
        print("SYNC " + json.dumps(out))


def sync_penalty():
    return mpirun_json(2, __file__, ["--sync"], "SYNC")


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--sync", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--sizes", default="3,10,30,100,300")
    p.add_argument("--mpi-sizes", default="100,300")
    p.add_argument("--reps", type=int, default=7)
    args = p.parse_args(argv)
    if args.sync:
        return sync_grains()
    rows = sizes_in_rounds([int(n) for n in args.sizes.split(",")], args.steps)
    table(f"Arrays of n SLEs, 2 elements per bar, {args.steps} steps of dt = 1e-3 (fastest of "
          "3, in rounds over the sizes)",
          ["n", "DOFs", "setup s", "ms/step", "ms/step all", "Newton/step", "ms/step lag",
           "peak MB"],
          [[r["n"], r["dofs"], r["setup_s"], r["ms_per_step"], r["ms_per_step_total"],
            r["newton_per_step"], r["ms_per_step_lag"], r["peak_mb"]] for r in rows],
          ["12d", "12d", "12.2f", "12.3f", "12.3f", "12.2f", "12.3f", "12.0f"])
    ns = np.array([r["n"] for r in rows], float)
    ms = np.array([r["ms_per_step"] for r in rows])
    def exponent(n_min):  # of t ~ n^e, fitted over the sizes n >= n_min
        sel = ns >= n_min
        return float(np.polyfit(np.log(ns[sel]), np.log(ms[sel]), 1)[0]) if sel.sum() > 1 \
            else float("nan")
    # the time per step is a + b n: a fixed part per step (Python, the callbacks' calls)
    # flattens the small sizes, so the growth is read where b n dominates too (n >= 30)
    slope, slope30 = exponent(10), exponent(30)
    print(f"growth exponent of the time per step: {slope:.2f} for n >= 10, {slope30:.2f} for "
          "n >= 30 (1 = linear)\n")
    out = {"sizes": rows, "growth_exponent": slope, "growth_exponent_30": slope30}
    # MPI: 1 and 2 ranks with the default solver (the substructuring LU on 2 ranks) and
    # 2 ranks with MUMPS (for comparison); each run --reps times, alternating, since
    # the time of a run varies by up to 2x on these shared machines: the minimum counts.
    tmp = Path(tempfile.mkdtemp())
    mumps = ("-ancf_dyn_pc_type", "lu", "-ancf_dyn_pc_factor_mat_solver_type", "mumps")
    configs = {"1": (1, ()), "2": (2, ()), "2 (MUMPS)": (2, mumps)}
    out["mpi_sizes"] = []
    for n in [int(v) for v in args.mpi_sizes.split(",")]:
        sc = scene(n, args.steps * 1e-3)
        # the ceiling's runs are 5x longer, so that the two loops surely overlap (their
        # start-ups differ by a tenth of a second); the reference is n SLEs alone, as long
        long_steps = 5 * args.steps
        half, whole = scene(n // 2, long_steps * 1e-3), scene(n, long_steps * 1e-3)
        alone = []
        times = {k: [] for k in configs}
        finals, walls = {}, {k: [] for k in configs}
        pair = []  # the ceiling: two independent n/2 arrays at once, one per core
        for rep in range(args.reps):
            for key, (ranks, extra) in configs.items():
                s, wall = ancf_run(ranks, sc, tmp / f"n{n}-{rep}-{ranks}{len(extra)}",
                                   ("-ancf_dyn_snes_atol", "1e-12", *extra))
                times[key].append(1e3 * s["wall_time_solve"] / s["steps"])
                walls[key].append(wall)
                finals[key] = s["final"]
            pair.append(ancf_run_pair(half, tmp / f"pair{n}-{rep}",
                                      ("-ancf_dyn_snes_atol", "1e-12")))
            s, _ = ancf_run(1, whole, tmp / f"alone{n}-{rep}", ("-ancf_dyn_snes_atol", "1e-12"))
            alone.append(1e3 * s["wall_time_solve"] / s["steps"])
        keys = [k for k in finals["1"] if k.endswith(("_x", "_y"))]
        diff = max(abs(finals["1"][k] - finals["2"][k]) for k in keys)
        res = {"n": n, "reps": args.reps, "max_position_diff": diff, "runs": {
            k: {"ms_per_step_min": min(v), "ms_per_step_median": float(np.median(v)),
                "ms_per_step_all": v, "wall_process_min": min(walls[k])}
            for k, v in times.items()}}
        res["speedup"] = res["runs"]["1"]["ms_per_step_min"] / res["runs"]["2"]["ms_per_step_min"]
        res["speedup_mumps"] = (res["runs"]["1"]["ms_per_step_min"]
                                / res["runs"]["2 (MUMPS)"]["ms_per_step_min"])
        res["pair_half_ms_per_step_min"] = min(pair)
        res["pair_half_ms_per_step_all"] = pair
        res["ceiling_steps"] = long_steps
        res["alone_ms_per_step_min"] = min(alone)
        res["speedup_ceiling"] = min(alone) / min(pair)
        table(f"{n}-SLE array under MPI ({args.steps} steps, {args.reps} runs each)",
              ["ranks", "ms/step min", "ms/step med", "process s"],
              [[k, r["ms_per_step_min"], r["ms_per_step_median"], r["wall_process_min"]]
               for k, r in res["runs"].items()], ["12s", "12.3f", "12.3f", "12.2f"])
        print(f"speed-up on 2 ranks {res['speedup']:.2f} (MUMPS: {res['speedup_mumps']:.2f}); "
              f"largest position difference {diff:.2e} m")
        print(f"ceiling ({long_steps} steps): two independent {n // 2}-SLE runs at once, "
              f"{min(pair):.3f} ms/step (slower of the two, fastest of {args.reps}), {n} SLEs "
              f"alone {min(alone):.3f}: speed-up {res['speedup_ceiling']:.2f} if 2 ranks cost "
              "no more than their halves\n")
        out["mpi_sizes"].append(res)
    out["mpi"] = out["mpi_sizes"][0]
    # what synchronising costs on this machine by itself (no model): see sync_grains
    sp = sync_penalty()
    table("2 ranks, the same work with an Allreduce after each grain / without (median of 6)",
          ["grain (us)", "time ratio"], [[r["grain_us"], r["ratio_median"]] for r in sp],
          ["12d", "12.2f"])
    out["sync_penalty"] = sp
    # warm start: the 3-SLE scene for one step; the first run fills an empty cache (cold)
    one = scene(3, 1e-3)
    cold_cache = tmp / "cold-cache"
    runs = [ancf_run(1, one, tmp / f"w{i}", cache=cold_cache) for i in range(1 + args.reps + 2)]
    first = [s["time_to_first_step"] for s, _ in runs]
    warm = first[1:]
    print(f"ancf-ufl run of the 3-SLE scene: {np.median(warm):.2f} s (median of {len(warm)}; "
          f"min {min(warm):.2f} s) from loading ancf_ufl to the first step with a warm FFCx "
          f"cache, {first[0]:.2f} s with a cold (empty) one: {first[0] - np.median(warm):.2f} s "
          f"of form compilation; the whole process for one step took "
          f"{np.median([w for _, w in runs[1:]]):.2f} s warm\n")
    out["time_to_first_step_warm"] = float(np.median(warm))
    out["time_to_first_step_warm_all"] = warm
    out["time_to_first_step_cold"] = first[0]
    out["process_wall_one_step"] = float(np.median([w for _, w in runs[1:]]))
    save("scaling", out)


if __name__ == "__main__":
    main()
