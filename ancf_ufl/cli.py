"""The ``ancf-ufl`` command (also ``python3 -m ancf_ufl``).

    ancf-ufl run SCENE.toml [-o DIR] [-q] [--debug] [--overwrite] [--checkpoint-every N]
                 [--restart CHECKPOINT] [PETSc options ...]
    ancf-ufl plot DIR [-o FIGDIR]
    ancf-ufl info
    ancf-ufl run SCENE.toml -help        (the PETSc options this package reads)

Runs unchanged under ``mpirun -n N``. Our flags are ``-o``, ``-q``, ``-h`` and the
``--long`` ones, never abbreviated; an unknown ``--flag`` is refused with the closest
valid name. Every other token that starts with ``-`` is a PETSc option (with its value),
passed through untouched; PETSc options come, lowest priority first, from the scene's
``[petsc]`` table, the ``PETSC_OPTIONS`` environment variable and the command line. An
``-ancf_*`` option that no solver of the scene reads is refused before the first step.

Exit codes: 0 done; 2 bad input (one line naming the input, nothing written; ``--debug``
shows the traceback); 3 the solver failed or the results broke a check (non-finite
values, the energy balance): the results up to there are kept, marked ``diverged`` or
``incomplete``, with a checkpoint of the last good state; 130 / 143 interrupted (SIGINT /
SIGTERM): the work folder ``DIR.partial`` keeps a checkpoint of the last good step for
``--restart``. Under MPI an error on one rank ends every rank within seconds
(:class:`Collective`); the message is printed once.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import signal
import sys
import threading
import time
import traceback
import warnings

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
    -ancf_dyn_energy_tol TOL   allowed departure of the energy balance, as a fraction of
        the run's largest energy [scene solver.energy_tol, 0.05]
    -ancf_static_min_increment F   smallest load increment [scene solver.min_increment]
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


RUN_VALUED = ("-o", "--output", "--checkpoint-every", "--restart")
RUN_SWITCHES = ("-q", "--quiet", "--debug", "--overwrite", "-h", "--help")
#: PETSc option names under our prefixes that the solvers commonly read (for "did you mean")
COMMON_PETSC = ("snes_type", "snes_monitor", "snes_converged_reason", "snes_linesearch_type",
                "snes_rtol", "snes_atol", "snes_stol", "snes_max_it", "snes_lag_jacobian",
                "snes_view", "ksp_type", "ksp_monitor", "ksp_view", "pc_type",
                "pc_factor_mat_solver_type")
FAULT_PHASES = ("setup", "run", "write")


class ArgError(ValueError):
    """A bad command line: the message names the flag and a fix."""


def _is_number(tok):
    try:
        float(tok)
        return True
    except ValueError:
        return False


def split_args(tokens, valued, switches):
    """Our flags, PETSc options and positionals of a command line, in that order.

    Our flags are exactly the names in ``valued`` (which take the next token, or
    ``--name=value``) and ``switches``; an unknown ``--flag`` raises ArgError with the
    closest valid name. Any other token that starts with ``-`` and is not a number is a
    PETSc option; the token after it is its value unless it starts with ``-`` (and is not a
    number) or names a ``.toml`` file.
    """
    ours, petsc, pos = [], [], []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        name, eq, val = tok.partition("=") if tok.startswith("--") else (tok, "", "")
        if name in valued:
            if eq:
                ours += [name, val]
            elif i + 1 < len(tokens):
                ours += [name, tokens[i + 1]]
                i += 1
            else:
                raise ArgError(f"{name}: needs a value")
        elif tok in switches:
            ours.append(tok)
        elif tok.startswith("--"):
            known = [n for n in (*valued, *switches) if n.startswith("--")]
            m = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
            hint = f"did you mean {m[0]}?" if m else f"our flags: {', '.join(known)}"
            raise ArgError(f"unknown flag {name}: {hint} (PETSc options take one dash, "
                           "e.g. -ancf_dyn_snes_monitor)")
        elif tok.startswith("-") and len(tok) > 1 and not _is_number(tok):
            petsc.append(tok)
            nxt = tokens[i + 1] if i + 1 < len(tokens) else None
            if nxt is not None and (not nxt.startswith("-") or _is_number(nxt)) and \
                    not nxt.endswith(".toml"):
                petsc.append(nxt)
                i += 1
        else:
            pos.append(tok)
        i += 1
    return ours, petsc, pos


def _petsc(scene_petsc, cli_args):
    """Scene [petsc] < PETSC_OPTIONS (already in the database) < command line."""
    from petsc4py import PETSc

    opts = PETSc.Options()
    for k, v in scene_petsc.items():
        k = k.lstrip("-")
        if not opts.hasName(k):
            opts[k] = v
    opts.insertString(" ".join(cli_args))
    if opts.hasName("log_view"):  # PETSc started before these options: start its log now
        PETSc.Log.begin()


def check_ancf_options(comm):
    """Every ``-ancf_*`` option in the database must have been read by now (after the
    solvers' set-up); those of the factorisation (``*_mat_*``), read at the first
    factorisation, are left to PETSc's own end-of-run report. Raises ArgError naming the
    first unread one and the closest valid option."""
    from petsc4py import PETSc

    opts = PETSc.Options()
    ours = [k for k in opts.getAll() if k.startswith("ancf_")]
    used = {k for k in ours if opts.used(k)}
    unused = sorted(k for k in ours if k not in used and "_mat_" not in k)
    if not unused:
        return
    from .solvers.dynamic import REAL_OPTIONS

    valid = set(used)
    for pre in ("ancf_dyn_", "ancf_static_"):
        valid |= {pre + c for c in COMMON_PETSC}
    valid |= {"ancf_dyn_" + k for k in REAL_OPTIONS} | {"ancf_static_min_increment"}
    bad = unused[0]
    read = {k.split("_")[1] for k in used}
    pre = "_".join(bad.split("_")[:2])  # ancf_dyn | ancf_static | ...
    if pre.split("_")[-1] not in read and read:
        other = f"ancf_{sorted(read)[0]}"
        suffix = bad[len(pre):]
        raise ArgError(f"-{bad}: this scene's solver reads -{other}_* options, not -{pre}_*; "
                       f"did you mean -{other}{suffix}?")
    valid.discard(bad)
    m = difflib.get_close_matches(bad, sorted(valid), n=1, cutoff=0.6)
    hint = f"did you mean -{m[0]}?" if m else "ancf-ufl run SCENE -help lists ours"
    more = f" (and {len(unused) - 1} more)" if len(unused) > 1 else ""
    raise ArgError(f"-{bad}{more}: no solver of this scene reads it; {hint}")


class Collective:
    """Runs a phase of the command on every rank and ends all ranks together when it
    fails on any of them.

    ``run(fn)``: every rank calls ``fn``; then the ranks compare outcomes on a private
    duplicate of the communicator (so the comparison never pairs with a collective of the
    phase). All succeed: fn's value. Any rank failed: every rank raises :class:`Failed`
    with the first failing rank's exit code and message (printed once, by rank 0). A rank
    that failed while another is still inside the phase (waiting in a collective that will
    never complete) waits ``timeout`` seconds, then prints its message and aborts the job
    (MPI_Abort), so that no rank hangs.
    """

    def __init__(self, comm, debug=False, timeout=None):
        self.comm, self.debug = comm, debug
        self.timeout = float(os.environ.get("ANCF_UFL_ABORT_AFTER", 5.0)) if timeout is None \
            else timeout
        self.dup = comm.Dup() if comm.size > 1 else None

    def run(self, fn, *args):
        try:
            out, err = fn(*args), None
        except Exception as e:  # noqa: BLE001 (every failure is agreed on)
            out, err = None, e
        if self.dup is None:
            if err is not None:
                raise err
            return out
        info = None
        if err is not None:
            info = failure(err)
            if info[0] == 1 or self.debug:
                traceback.print_exception(err)
        timer = None
        if info is not None:
            timer = threading.Timer(self.timeout, self._abort, args=(info,))
            timer.daemon = True
            timer.start()
        everyone = self.dup.allgather(info)
        if timer is not None:
            timer.cancel()
        failed = [x for x in everyone if x is not None]
        if failed:
            code, msg = failed[0]
            if self.comm.rank == 0:
                print(msg, file=sys.stderr)
                sys.stderr.flush()
            raise Failed(code)
        return out

    def _abort(self, info):
        code, msg = info
        print(f"{msg} (rank {self.comm.rank}; ending all ranks)", file=sys.stderr)
        sys.stderr.flush()
        self.comm.Abort(code)


class Failed(Exception):
    """A phase failed on some rank; its message has been printed. ``code``: exit code."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


def failure(err):
    """(exit code, one-line message) of an exception: 2 for bad input, 1 for a bug."""
    msg = user_error(err)
    if msg is None:
        return 1, f"ancf-ufl: internal error: {type(err).__name__}: {err}"
    return 2, f"ancf-ufl: error: {msg}"


class Stop:
    """SIGINT / SIGTERM: the run ends after the current step with a checkpoint of the
    last good state; a second signal stops at once (KeyboardInterrupt). Under MPI the
    ranks agree on the request every ``every`` steps (one reduction on a private
    communicator), so that they all end at the same step."""

    def __init__(self, comm, every=10):
        self.comm, self.every = comm, every
        self.dup = comm.Dup() if comm.size > 1 else None
        self.signum = 0
        self.old = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            self.old[s] = signal.signal(s, self._handler)

    def _handler(self, signum, frame):
        if self.signum:
            raise KeyboardInterrupt
        self.signum = signum

    def requested(self, steps):
        if self.dup is None:
            return bool(self.signum)
        if steps % self.every:
            return False
        from mpi4py import MPI

        self.signum = self.dup.allreduce(self.signum, op=MPI.MAX)
        return bool(self.signum)

    def restore(self):
        for s, h in self.old.items():
            signal.signal(s, h)


def _fault(phase, comm):
    """Test hook: ANCF_UFL_FAULT=PHASE@RANK raises an internal error on that rank there."""
    spec = os.environ.get("ANCF_UFL_FAULT", "")
    if spec and spec == f"{phase}@{comm.rank}":
        raise RuntimeError(f"fault injected in phase {phase} (ANCF_UFL_FAULT)")


def _validate(args, petsc_args):
    """Scene, options and the output folder, checked before anything is built."""
    from .scene import SceneError, load_scene
    from .solvers.dynamic import time_setting

    if args.checkpoint_every < 0:
        raise ArgError(f"--checkpoint-every {args.checkpoint_every}: must be >= 0 (0: off)")
    scene = load_scene(args.scene)
    _petsc(scene.petsc, petsc_args)
    sol = scene["solver"]
    for key in ("dt", "t_end", "rho_inf"):  # the PETSc options over the scene's values
        sol[key] = time_setting(key, None, sol[key])
    if sol["type"] == "dynamic" and not sol["dt"] <= sol["t_end"]:
        raise SceneError(f"dt = {sol['dt']:g} > t_end = {sol['t_end']:g}: need dt <= t_end; "
                         "lower solver.dt (or -ancf_dyn_dt)")
    if args.restart is not None and sol["type"] == "static":
        raise ArgError(f"--restart {args.restart}: a static scene has no checkpoints; run it "
                       "again without --restart")
    return scene


def cmd_run(args, petsc_args):
    from mpi4py import MPI

    from . import outdir as od
    from .results import Results
    from .simulation import Simulation

    # overflow and invalid-value warnings of NumPy: a non-finite result is caught by the
    # run's checks and reported as diverged, in one line
    warnings.simplefilter("ignore", RuntimeWarning)
    comm = MPI.COMM_WORLD
    phase = Collective(comm, debug=args.debug)
    stop = Stop(comm)
    target = None
    try:
        scene = phase.run(_validate, args, petsc_args)
        out = args.output or f"results/{scene.path.stem}"
        target = phase.run(od.prepare, out, comm, args.overwrite, args.restart)

        def build():
            _fault("setup", comm)
            sim = Simulation(scene, comm)
            return sim, Results(target, sim.model, sim.columns(), scene.text, comm,
                                vtx=scene["output"]["vtx"])

        sim, results = phase.run(build)

        def after_setup():
            _fault("run", comm)
            check_ancf_options(comm)

        def solve():
            progress = Progress(scene["solver"]["t_end"], comm, args.quiet)
            summary = sim.run(results, progress, args.checkpoint_every, args.restart,
                              stop=stop, after_setup=after_setup)
            progress.done()
            summary["scene"] = str(scene.path)
            if summary["status"] == "interrupted":
                summary["signal"] = int(stop.signum)
            return summary

        summary = phase.run(solve)

        def write():
            _fault("write", comm)
            if summary["status"] == "interrupted":
                results.keep_partial(summary)
            else:
                results.finish(summary)

        phase.run(write)
    except BaseException as e:
        if target is not None:
            _leave(target, comm)
        if isinstance(e, KeyboardInterrupt):
            if comm.rank == 0:
                print("ancf-ufl: interrupted during the set-up or a step; nothing to resume"
                      if target is None else f"ancf-ufl: interrupted; {target.partial} is "
                      "kept as it was", file=sys.stderr)
            return 130
        raise
    finally:
        stop.restore()
    return _report(args, scene, summary, target, comm)


def _leave(target, comm):
    """After a failure: a work folder with nothing to resume goes, else it stays."""
    from . import outdir as od

    if comm.rank == 0:
        try:
            od.discard(target)
        except OSError:
            pass


def _report(args, scene, summary, target, comm):
    """The run's lines on rank 0; returns the exit code (the same on every rank)."""
    status = summary["status"]
    code = {"complete": 0, "interrupted": 128 + _signum(summary)}.get(status, 3)
    if comm.rank == 0:
        _print_report(args, scene, summary, target)
    return code


def _print_report(args, scene, summary, target):
    status = summary["status"]
    if not args.quiet and status != "interrupted":
        f = summary["final"]
        pts = ", ".join(f"{p} ({f[p + '_x']:.6g}, {f[p + '_y']:.6g})" for p in summary["points"])
        print(f"{scene.kind}: {status} ({summary['stopped'][:120]}); {summary['dofs']} DOFs "
              f"({summary['dofs_reduced']} after constraints), {summary['steps']} steps, "
              f"{summary['newton_iterations']} Newton iterations, "
              f"{summary['wall_time_total']:.2f} s; final {pts}")
        print(f"results: {target.final}")
    if status == "complete":
        return
    if status == "interrupted":
        ck = target.partial / "checkpoint.npz"
        at = summary.get("checkpoint_t")
        where = f"checkpoint at t = {at:.6g} s" if at is not None else "no checkpoint yet"
        print(f"ancf-ufl: interrupted at t = {summary['t_reached']:.6g} s ({where}); continue "
              f"with: ancf-ufl run {scene.path} -o {target.final} --restart {ck}",
              file=sys.stderr)
        return
    if scene["solver"]["type"] == "static":
        why = _short(summary["stopped"].removeprefix("diverged: "), 180)
        print(f"ancf-ufl: the static solve is {status}: {why}; results in {target.final}",
              file=sys.stderr)
        return
    at = summary.get("checkpoint_t")
    why = _short(summary["stopped"].removeprefix("diverged: "), 100)
    fix = (f"restart from t = {at:.4g} s: --restart {target.final / 'checkpoint.npz'} with a "
           "smaller solver.dt" if at is not None else "try a smaller solver.dt")
    print(f"ancf-ufl: {status} at t = {summary.get('t_reached', 0):.4g} s ({why}); results in "
          f"{target.final}; {fix}", file=sys.stderr)


def _short(text, n=200):
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _signum(summary):
    return int(summary.get("signal", signal.SIGINT))


def cmd_plot(args):
    from .figures import plot_results

    plot_results(args.dir, args.output)  # prints each figure's path
    return 0


def cmd_info():
    from mpi4py import MPI

    from .info import report

    lines = report()
    if MPI.COMM_WORLD.rank == 0:
        print("\n".join(lines))
    return 0


def _parser():
    p = argparse.ArgumentParser(prog="ancf-ufl", description="planar ANCF beams on FEniCSx 0.11",
                                allow_abbrev=False)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="cmd")
    r = sub.add_parser("run", help="run a scene file", allow_abbrev=False)
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="results folder (default results/<scene name>)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    r.add_argument("--overwrite", action="store_true",
                   help="replace -o DIR even if it is not an ancf-ufl results folder")
    r.add_argument("--checkpoint-every", type=int, default=1000, metavar="N",
                   help="write checkpoint.npz every N steps (default 1000; 0: at the end only)")
    r.add_argument("--restart", metavar="CHECKPOINT", help="continue from a checkpoint.npz")
    pl = sub.add_parser("plot", help="figures from a results folder", allow_abbrev=False)
    pl.add_argument("dir")
    pl.add_argument("-o", "--output", help="figure folder (default: the results folder)")
    sub.add_parser("info", help="versions of the stack, solver packages, MPI, FFCx cache")
    return p


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "-help" in argv:
        print(OUR_OPTIONS)
        return 0
    debug = "--debug" in argv
    try:
        cmd_i = next((i for i, a in enumerate(argv) if a in ("run", "plot", "info")), None)
        if cmd_i is None:
            _parser().parse_args([a for a in argv if a in ("-h", "--help", "--debug")])
            _parser().print_help()  # (-h / --help exit 0 above)
            return 2
        head, rest = argv[:cmd_i + 1], argv[cmd_i + 1:]
        if argv[cmd_i] == "run":
            ours, petsc_args, pos = split_args(rest, RUN_VALUED, RUN_SWITCHES)
        else:
            valued = ("-o", "--output") if argv[cmd_i] == "plot" else ()
            ours, petsc_args, pos = split_args(rest, valued, ("-h", "--help", "--debug"))
            if petsc_args:
                raise ArgError(f"ancf-ufl {argv[cmd_i]}: unexpected option {petsc_args[0]} "
                               "(PETSc options belong to ancf-ufl run)")
        if argv[cmd_i] == "run" and len(pos) > 1:
            raise ArgError(f"unexpected argument {pos[1]!r}: one scene per run; PETSc "
                           "options start with '-', e.g. -ancf_dyn_snes_monitor")
        args = _parser().parse_args(head + ours + pos)
        args.debug = debug
    except ArgError as e:
        print(f"ancf-ufl: error: {e}", file=sys.stderr)
        return 2
    try:
        import ancf_ufl  # noqa: F401  (checks the stack)

        if args.cmd == "info":
            return cmd_info()
        if args.cmd == "plot":
            return cmd_plot(args)
        return cmd_run(args, petsc_args)
    except Failed as e:
        return e.code
    except Exception as err:
        code, msg = failure(err)
        if debug or code != 2:
            raise
        print(msg, file=sys.stderr)
        return 2


def user_error(err) -> str | None:
    """The one line for an error of the user's input (scene, files, values, PETSc
    options), or None for anything else (a bug: its traceback is shown). A PETSc error
    (e.g. ``-ancf_dyn_snes_type bogus``) is told by PETSc's own last message. Bad input
    ends the run, so PETSc's list of the options left unused is switched off."""
    try:
        from petsc4py import PETSc
    except ImportError:
        PETSc = None
    if isinstance(err, (ValueError, ImportError, FileNotFoundError)):
        msg = str(err)
    elif PETSc is not None and isinstance(err, PETSc.Error):
        lines = [re.sub(r"^\[\d+\]\s*", "", ln).strip() for ln in str(err).splitlines()]
        detail = lines[-1] if len(lines) > 1 else f"error code {err.ierr}"
        msg = (f"PETSc: {detail} (error code {err.ierr}); check the PETSc options given on "
               "the command line or in the scene's [petsc] table (ancf-ufl run SCENE -help "
               "lists ours)")
    else:
        return None
    if PETSc is not None:
        PETSc.Options()["options_left"] = "no"
    return msg


if __name__ == "__main__":
    sys.exit(main())
