"""The ``ancf-ufl`` command (also ``python3 -m ancf_ufl``).

    ancf-ufl run SCENE.toml [-o DIR] [-q] [--debug] [--checkpoint-every N]
                 [--restart DIR/checkpoint.npz] [PETSc options ...]
    ancf-ufl plot DIR [-o FIGDIR]
    ancf-ufl info
    ancf-ufl run SCENE.toml -help        (the PETSc options this package reads)

Runs unchanged under ``mpirun -n N``. PETSc options come, lowest priority first, from the
scene's ``[petsc]`` table, the ``PETSC_OPTIONS`` environment variable and the command
line. Exit codes: 0 done, 2 bad input (one line naming the input; ``--debug`` shows the
traceback), 3 the solver failed (the results so far are kept, marked incomplete).
"""

from __future__ import annotations

import argparse
import re
import sys
import time

OUR_OPTIONS = """PETSc options read by ancf_ufl (defaults in brackets):
  static solver, prefix ancf_static_:
    -ancf_static_snes_* -ancf_static_ksp_* -ancf_static_pc_*
        [newtonls, basic line search, rtol 1e-10, atol 1e-9, stol 1e-12, max_it 30, LU]
  dynamics (generalized-alpha), prefix ancf_dyn_:
    -ancf_dyn_dt DT            time step (s) [scene solver.dt]
    -ancf_dyn_t_end T          end time (s) [scene solver.t_end]
    -ancf_dyn_rho_inf R        spectral radius at infinity in [0, 1] [scene solver.rho_inf]
    -ancf_dyn_adapt_tol TOL    adaptive steps: allowed local error per step (m) [off]
    -ancf_dyn_dt_min, -ancf_dyn_dt_max   bounds of adaptive steps [dt/1e4, 100 dt]
    -ancf_dyn_snes_* -ancf_dyn_ksp_* -ancf_dyn_pc_*
        [newtonls, basic, rtol 1e-9, atol 1e-7, stol 1e-12, max_it 25, LU; on more
        than one rank the substructuring LU (ancf_ufl/solvers/substructure.py)]
    -ancf_dyn_snes_lag_jacobian N   [20 at fixed steps: modified Newton, the Jacobian
        kept across steps, a failed step retried with full Newton; 1: full Newton]
    e.g. -ancf_dyn_snes_monitor
"""


class Progress:
    """Simulated time, steps/s and ETA on rank 0: a bar on a terminal, lines otherwise."""

    def __init__(self, t_end, comm, quiet=False, stream=None):
        import os

        self.on = comm.rank == 0 and not quiet
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        # seconds between updates (ANCF_UFL_PROGRESS_EVERY overrides: 0.2 on a terminal, 5)
        self.every = float(os.environ.get("ANCF_UFL_PROGRESS_EVERY", 0.2 if self.tty else 5.0))
        self.t_end, self.t0, self.last, self.steps0 = t_end, time.perf_counter(), 0.0, None

    def __call__(self, t, steps):
        if not self.on:
            return
        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        if self.steps0 is None:
            self.steps0, self.t_start, self.w0 = steps, t, now
            return
        rate = (steps - self.steps0) / max(now - self.w0, 1e-9)
        frac = min(1.0, t / self.t_end) if self.t_end > 0 else 1.0
        eta = (self.t_end - t) / max((t - self.t_start) / max(now - self.w0, 1e-9), 1e-12)
        msg = f"t = {t:.4g} / {self.t_end:g} s, {steps} steps, {rate:.0f} steps/s, ETA {eta:.0f} s"
        if self.tty:
            bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
            self.stream.write(f"\r[{bar}] {msg}   ")
        else:
            self.stream.write(msg + "\n")
        self.stream.flush()

    def done(self):
        if self.on and self.tty and self.steps0 is not None:
            self.stream.write("\n")


def _petsc(scene_petsc, cli_args):
    """Scene [petsc] < PETSC_OPTIONS (already in the database) < command line."""
    from petsc4py import PETSc

    opts = PETSc.Options()
    for k, v in scene_petsc.items():
        k = k.lstrip("-")
        if not opts.hasName(k):
            opts[k] = v
    if cli_args and not cli_args[0].startswith("-"):
        from .scene import SceneError

        raise SceneError(f"unexpected argument {cli_args[0]!r}: one scene per run; PETSc "
                         "options start with '-', e.g. -ancf_dyn_snes_monitor")
    opts.insertString(" ".join(cli_args))
    if opts.hasName("log_view"):  # PETSc started before these options: start its log now
        PETSc.Log.begin()


def cmd_run(args, extra):
    from mpi4py import MPI

    from .results import Results
    from .scene import load_scene
    from .simulation import Simulation

    comm = MPI.COMM_WORLD
    scene = load_scene(args.scene)
    _petsc(scene.petsc, extra)
    from petsc4py import PETSc

    opts = PETSc.Options()
    sol = scene["solver"]
    for key in ("dt", "t_end", "rho_inf"):
        if opts.hasName("ancf_dyn_" + key):
            sol[key] = opts.getReal("ancf_dyn_" + key)
    if sol["type"] == "dynamic" and not (0 < sol["dt"] <= sol["t_end"]) or \
            not 0 <= sol["rho_inf"] <= 1:
        from .scene import SceneError

        raise SceneError(f"dt = {sol['dt']:g}, t_end = {sol['t_end']:g}, rho_inf = "
                         f"{sol['rho_inf']:g}: need 0 < dt <= t_end and rho_inf in [0, 1]")
    sim = Simulation(scene, comm)
    outdir = args.output or f"results/{scene.path.stem}"
    results = Results(outdir, sim.model, sim.columns(), scene.text, comm,
                      vtx=scene["output"]["vtx"])
    try:
        progress = Progress(sol["t_end"], comm, args.quiet)
        summary = sim.run(results, progress, args.checkpoint_every, args.restart)
        progress.done()
    except BaseException as err:
        results.discard()
        if comm.size > 1 and not isinstance(err, SystemExit):
            # an error inside the run may be on one rank only: the others would wait in a
            # collective call for ever, so stop them all (after saying why, on this rank)
            import traceback

            msg = user_error(err)
            print(f"ancf-ufl: error on rank {comm.rank}: {err if msg is None else msg}",
                  file=sys.stderr)
            if getattr(args, "debug", False):
                traceback.print_exc()
            sys.stderr.flush()
            comm.Abort(1 if msg is None else 2)
        raise
    summary["scene"] = str(scene.path)
    results.finish(summary)
    if comm.rank == 0 and not args.quiet:
        f = summary["final"]
        pts = ", ".join(f"{p} ({f[p + '_x']:.6g}, {f[p + '_y']:.6g})" for p in summary["points"])
        print(f"{scene.kind}: {summary['status']} ({summary['stopped']}); {summary['dofs']} DOFs "
              f"({summary['dofs_reduced']} after constraints), {summary['steps']} steps, "
              f"{summary['newton_iterations']} Newton iterations, "
              f"{summary['wall_time_total']:.2f} s; final {pts}")
        print(f"results: {outdir}")
    if summary["status"] != "complete":
        if comm.rank == 0:
            print(f"ancf-ufl: the solver stopped at t = {summary.get('t_reached', 0):.6g} "
                  f"({summary['stopped']}). The results up to there are in {outdir} (marked "
                  "incomplete), with checkpoint.npz to --restart from; try a smaller "
                  "solver.dt, rho_inf < 1, or -ancf_dyn_snes_linesearch_type bt",
                  file=sys.stderr)
        return 3
    return 0


def cmd_plot(args):
    from .plots import plot_results

    plot_results(args.dir, args.output)  # prints each figure's path
    return 0


def cmd_info():
    import os

    import ancf_ufl
    import basix
    import dolfinx
    import petsc4py
    import ufl
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(f"ancf_ufl {ancf_ufl.__version__}")
        print(f"dolfinx {dolfinx.__version__}, basix {basix.__version__}, ufl {ufl.__version__}, "
              f"petsc4py {petsc4py.__version__}")
        print(f"MPI size {MPI.COMM_WORLD.size}")
        cache = os.path.join(os.getenv("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "fenics")
        print(f"FFCx cache {cache}")  # dolfinx.jit's default (XDG_CACHE_HOME moves it)
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "-help" in argv:
        print(OUR_OPTIONS)
        return 0
    p = argparse.ArgumentParser(prog="ancf-ufl", description="planar ANCF beams on FEniCSx 0.11")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="cmd")
    r = sub.add_parser("run", help="run a scene file")
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="results directory (default results/<scene name>)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    r.add_argument("--checkpoint-every", type=int, default=0, metavar="N",
                   help="write checkpoint.npz every N steps")
    r.add_argument("--restart", metavar="CHECKPOINT", help="continue from a checkpoint.npz")
    pl = sub.add_parser("plot", help="figures from a results directory")
    pl.add_argument("dir")
    pl.add_argument("-o", "--output", help="figure directory (default: the results directory)")
    sub.add_parser("info", help="versions of the stack, MPI size, FFCx cache")
    args, extra = p.parse_known_args(argv)
    debug = getattr(args, "debug", False)
    if args.cmd is None:
        p.print_help()
        return 2
    if args.cmd != "run" and extra:
        p.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        import ancf_ufl  # noqa: F401  (checks the stack)

        if args.cmd == "info":
            return cmd_info()
        if args.cmd == "plot":
            return cmd_plot(args)
        if args.checkpoint_every < 0:
            raise ValueError(f"--checkpoint-every {args.checkpoint_every}: must be >= 0 (0: off)")
        return cmd_run(args, extra)
    except Exception as err:
        msg = user_error(err)
        if debug or msg is None:
            raise
        print(f"ancf-ufl: error: {msg}", file=sys.stderr)
        return 2


def user_error(err) -> str | None:
    """The one line for an error of the user's input (scene, files, values, PETSc
    options), or None for anything else (a bug: its traceback is shown). A PETSc error
    (e.g. ``-ancf_dyn_snes_type bogus``) is told by PETSc's own last message; PETSc's
    list of the options left unused is then not printed as well."""
    if isinstance(err, (ValueError, ImportError, FileNotFoundError)):
        return str(err)
    try:
        from petsc4py import PETSc
    except ImportError:
        return None
    if not isinstance(err, PETSc.Error):
        return None
    lines = [re.sub(r"^\[\d+\]\s*", "", ln).strip() for ln in str(err).splitlines()]
    detail = lines[-1] if len(lines) > 1 else f"error code {err.ierr}"
    PETSc.Options()["options_left"] = "no"
    return (f"PETSc: {detail} (error code {err.ierr}); check the PETSc options given on "
            "the command line or in the scene's [petsc] table (ancf-ufl run SCENE -help "
            "lists ours)")


if __name__ == "__main__":
    sys.exit(main())
