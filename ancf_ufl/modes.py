"""Natural frequencies and mode shapes of the constrained, pre-stressed structure (SLEPc).

Linearised about a state q* (the reference shape, a static equilibrium, a state of a
dynamic run), the free vibrations of the equations of motion (Eq. 32, M constant, Eq. 25)
solve the generalized eigenproblem of the condensed system (Eq. 36),

    C^T K_T(q*) C phi = omega^2 C^T M C phi,

with K_T the consistent tangent of the residual at q* (``Forms.tangent``: the geometric
stiffness of the state's stresses is in it, so a bar under tension stiffens). Pins,
supports, prescribed motions and classical bars act through the model's
:class:`~ancf_ufl.constraints.ConstrainedSystem`: dolfinx_mpc removes the slaves of the pin
joints, and the Dirichlet DOFs stay in the layout.

**Constrained rows.** K_T is assembled with 1 on the diagonal of the Dirichlet and slave
rows (their rows and columns otherwise zero), M with 0 there. Each such row is then an
eigenpair with omega^2 = infinity, and shift-and-invert maps infinity to
1/(omega^2 - sigma) = 0, the end of the spectrum a Krylov method converges to last: the
constrained rows give no spurious finite eigenvalue, and the reduced layout is used as it
is (no extraction of a sub-matrix, no index sets; the same code on any number of ranks).
M is positive semi-definite and K_T symmetric, so the problem is SLEPc's GHEP (B-inner
product, purification of the eigenvectors on).

**Zero frequencies.** The shift sigma defaults to -1 (rad/s)^2: K_T - sigma M = K_T + M is
nonsingular also for a mechanism or a free body (K_T singular), and the eigenvalues
nearest to it are the zero ones, then the elastic ones in ascending order. An eigenvalue
|omega^2| <= zero_tol * max |omega^2| of those computed is a rigid-body or mechanism mode
and is reported as frequency 0 (:attr:`Modes.n_zero` counts them: the mechanism's degrees
of freedom).

Options (prefix ``ancf_modes_``, every SLEPc EPS/ST option): ``-ancf_modes_eps_nev N``
(default 10), ``-ancf_modes_eps_target SIGMA`` (default -1), ``-ancf_modes_st_type
sinvert`` (the default), ``-ancf_modes_eps_tol`` (default 1e-12), ``-ancf_modes_zero_tol``
(default 1e-8), the factorisation ``-ancf_modes_st_pc_factor_mat_solver_type`` (default
MUMPS on more than one rank, PETSc's LU on one).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from .solvers.static import real_option, set_default_options

PREFIX = "ancf_modes_"
DEFAULTS = {"eps_type": "krylovschur", "eps_tol": 1e-12, "eps_max_it": 1000,
            "st_type": "sinvert", "st_ksp_type": "preonly", "st_pc_type": "lu"}
#: the default shift sigma (rad/s)^2: below zero, so that K_T - sigma M is nonsingular
SHIFT = -1.0
NEV_RANGE = (1, 1000)


class ModesError(ValueError):
    """Bad input of a modal analysis: the message names it, its allowed range and a fix."""


@dataclass
class Modes:
    """The result of :func:`modes`.

    Attributes
    ----------
    omega2 : numpy.ndarray
        The eigenvalues omega^2 (rad/s)^2, ascending (zero modes as computed, ~0).
    frequencies_hz : numpy.ndarray
        sqrt(omega^2) / (2 pi); 0 for the zero modes.
    n_zero : int
        Rigid-body and mechanism modes among them.
    vectors : list of PETSc.Vec
        The eigenvectors in the reduced layout, M-orthonormal (phi^T M phi = 1); their
        slaves are not set (:meth:`shape` completes them).
    """

    omega2: np.ndarray
    frequencies_hz: np.ndarray
    n_zero: int
    vectors: list = field(repr=False)
    system: object = field(repr=False, default=None)

    def shape(self, i: int, into):
        """Mode i completed (slaves from their masters) into a Function on V: the
        increments of the nodal coordinates (r, r_x, r_y) of the mode, M-normalised."""
        self.system.complete(self.vectors[i], into=into)
        return into


class ModalSolver:
    """K_T(q*) phi = omega^2 M phi of a compiled model, solved with SLEPc.

    Parameters
    ----------
    model : ancf_ufl.model.BeamModel
        Compiled here if it is not. M is assembled once; K_T at every :meth:`solve`.
    nev : int, optional
        Eigenpairs wanted (``-ancf_modes_eps_nev`` overrides; default 10).
    prefix : str
        Options prefix of the EPS (and its ST, KSP and PC).
    """

    def __init__(self, model, nev: int | None = None, prefix: str = PREFIX):
        from slepc4py import SLEPc

        self.model = model
        self.forms, self.system = model.forms, model.system
        self.comm = model.comm
        self.prefix = prefix
        n_free = self.system.num_dofs_reduced - _global_count(self.comm,
                                                              self.system.fixed_dofs,
                                                              self.system.n_owned)
        opts = PETSc.Options()
        key = prefix + "eps_nev"
        if opts.hasName(key):
            raw = opts.getString(key, "")
            try:
                nev = int(raw)
            except ValueError:
                raise ModesError(f"-{key} {raw!r}: needs a whole number in "
                                 f"[1, {min(NEV_RANGE[1], n_free)}], e.g. 10") from None
        nev = 10 if nev is None else nev
        hi = min(NEV_RANGE[1], n_free)
        if isinstance(nev, bool) or not isinstance(nev, (int, np.integer)) or not 1 <= nev <= hi:
            raise ModesError(f"nev = {nev!r} (-{key}): allowed 1..{hi} (this model has {n_free} "
                             "free coordinates after constraints); ask for fewer modes")
        self.nev = int(nev)
        self.zero_tol = real_option(prefix + "zero_tol", 1e-8, (0.0, 1.0, True))
        defaults = dict(DEFAULTS)
        if self.comm.size > 1:
            defaults["st_pc_factor_mat_solver_type"] = "mumps"
        set_default_options(prefix, defaults)
        self.K = self.system.create_matrix(self.forms.tangent)
        self.M = self.system.assemble_matrix(self.forms.mass, diag=0.0)
        self.x = self.system.create_vector()
        eps = SLEPc.EPS().create(self.comm)
        eps.setOptionsPrefix(prefix)
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
        eps.setDimensions(self.nev)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setTarget(SHIFT)
        try:
            eps.setFromOptions()
        except (PETSc.Error, SystemError) as e:
            err = e if isinstance(e, PETSc.Error) else e.__cause__
            detail = str(err).strip().splitlines()[-1] if err is not None else str(e)
            detail = re.sub(r"^\[\d+\]\s*", "", detail)
            raise ModesError(f"SLEPc options under -{prefix}: {detail}; check the "
                             f"-{prefix}eps_* and -{prefix}st_* options (e.g. "
                             f"-{prefix}st_type sinvert)") from None
        self.eps = eps

    def solve(self, state=None) -> Modes:
        """The first ``nev`` modes about a state.

        Parameters
        ----------
        state : dolfinx.fem.Function or PETSc.Vec, optional
            A Function on V, or a reduced vector (:meth:`ConstrainedSystem.create_vector`);
            default the model's current ``q`` (the reference shape of a fresh model, the
            equilibrium after :class:`~ancf_ufl.solvers.static.StaticSolver`). The forms'
            load factor is used as it is.
        """
        sys_ = self.system
        if state is None:
            state = self.model.q
        if isinstance(state, PETSc.Vec):
            state.copy(self.x)
        else:
            sys_.reduce(state, self.x)
        self.K.zeroEntries()
        sys_.assemble_tangent(self.x, self.K, self.forms.tangent)
        eps = self.eps
        eps.setOperators(self.K, self.M)
        eps.solve()
        n = eps.getConverged()
        if n < self.nev:
            raise RuntimeError(f"SLEPc converged {n} of {self.nev} eigenpairs (reason "
                               f"{eps.getConvergedReason()}); raise -{self.prefix}eps_max_it "
                               f"or -{self.prefix}eps_ncv")
        lam, vecs = [], []
        for i in range(n):
            v = sys_.create_vector()
            lam.append(eps.getEigenpair(i, v).real)
            vecs.append(v)
        order = np.argsort(lam)[:self.nev]
        lam = np.array(lam)[order]
        vecs = [vecs[i] for i in order]
        scale = float(np.abs(lam).max()) if len(lam) else 1.0
        zero = np.abs(lam) <= self.zero_tol * scale
        f = np.where(zero, 0.0, np.sqrt(np.abs(lam)) / (2 * math.pi))
        return Modes(lam, f, int(zero.sum()), vecs, sys_)


def modes(model, nev=None, state=None, prefix=PREFIX) -> Modes:
    """The first ``nev`` natural frequencies and modes of ``model`` about ``state``
    (:class:`ModalSolver`; one solve)."""
    return ModalSolver(model, nev, prefix).solve(state)


def _global_count(comm, local_dofs, n_owned) -> int:
    """How many of a rank's local DOF indices are owned, summed over the ranks."""
    from mpi4py import MPI

    k = int(np.count_nonzero(np.asarray(local_dofs) < n_owned))
    return k if comm.size == 1 else comm.allreduce(k, op=MPI.SUM)


# -- classification of mode shapes ------------------------------------------------------
def displacement_split(model, phi_function):
    """(transverse, axial, section) shares of a mode's kinetic energy density, summed over
    the bars: the centre-line increment across and along each bar's reference axis, and
    the section vector's increment (rotation and thickness stretch), from
    :meth:`Space.sample` of the mode (collective). Used to tell bending, axial and
    section modes apart by their shape."""
    rho_tr = rho_ax = rho_sec = 0.0
    for (_, rc, ry), bar in zip(model.space.sample(8, phi_function), model.framework.bars,
                                strict=True):
        t = np.subtract(bar.p1, bar.p0) / bar.length
        n = np.array([-t[1], t[0]])
        rho_ax += float(np.sum((rc @ t) ** 2))
        rho_tr += float(np.sum((rc @ n) ** 2))
        rho_sec += float(np.sum(ry ** 2)) * model.section.height ** 2 / 12.0
    tot = rho_tr + rho_ax + rho_sec
    return rho_tr / tot, rho_ax / tot, rho_sec / tot


# -- rigid states of a scissor array ----------------------------------------------------
def scissor_joint_positions(n: int, length: float, theta: float) -> dict:
    """{point name: (x, y)} of the joints a_i, b_i of an n-SLE array at deploy angle theta
    (rad), as in :class:`ancf_ufl.structures.ScissorArray` (b1 at the origin, a1 above)."""
    c, s = math.cos(theta), math.sin(theta)
    out = {}
    for i in range(1, n + 2):
        out[f"a{i}"] = ((i - 1) * length * c, length * s)
        out[f"b{i}"] = ((i - 1) * length * c, 0.0)
    return out


def rigid_state(model, ends, into):
    """The state in which every bar is moved rigidly so that its ends go to ``ends``.

    Parameters
    ----------
    model : BeamModel
    ends : sequence of ((x0, y0), (x1, y1))
        The new end points of each bar (the same length as in the reference).
    into : dolfinx.fem.Function
        On V; receives r_c = R_b X + d_b, r_y = R_b n per bar b (R_b the rotation taking
        the bar's reference direction to its new one), by :meth:`Space.project` with
        cell-wise constant R_b and d_b (exact: rigid motions lie in the element's space).

    A rigid motion leaves the Green-Lagrange strain zero (Eq. 26), so the state is
    stress-free and its tangent is that of a model meshed in the new configuration.
    """
    import dolfinx.fem as fem
    import ufl

    fw = model.framework
    phi, d = [], []
    for bar, (p0, p1) in zip(fw.bars, ends, strict=True):
        a_ref = math.atan2(bar.p1[1] - bar.p0[1], bar.p1[0] - bar.p0[0])
        a_new = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
        dphi = a_new - a_ref
        c, s = math.cos(dphi), math.sin(dphi)
        R = np.array([[c, -s], [s, c]])
        phi.append((c, s))
        d.append(np.asarray(p0, dtype=float) - R @ np.asarray(bar.p0, dtype=float))
    phi, d = np.array(phi), np.array(d)
    mesh = model.space.mesh
    DG = fem.functionspace(mesh, ("DG", 0, (4,)))
    w = fem.Function(DG)
    cells = DG.dofmap.list[:, 0]
    nc = len(fw.cell_bar)
    vals = np.hstack([phi, d])[fw.cell_bar]
    w.x.array.reshape(-1, 4)[cells[:nc]] = vals
    w.x.scatter_forward()
    R = ufl.as_matrix([[w[0], -w[1]], [w[1], w[0]]])
    X = ufl.SpatialCoordinate(mesh)
    return model.space.project(R * X + ufl.as_vector([w[2], w[3]]), R * model.space.n, into)


def scissor_rigid_state(array, theta: float, into):
    """The stress-free state of a :class:`~ancf_ufl.structures.ScissorArray` at deploy
    angle theta (rad): its bars a_i b_{i+1} and b_i a_{i+1} moved rigidly
    (:func:`rigid_state`)."""
    p = scissor_joint_positions(array.n, array.length, theta)
    ends = []
    for bar in array.model.framework.bars:
        start, end = _bar_ends(bar.name)
        ends.append((p[start], p[end]))
    return rigid_state(array.model, ends, into)


def _bar_ends(name):
    """("a1", "b2") of a bar named "a1b2"."""
    k = name.index("b", 1) if name[0] == "a" else name.index("a", 1)
    return name[:k], name[k:]


def lock_drive(array):
    """Fix the slider a1 of a scissor array along Y too (the drive locked: a pin)."""
    array.model.fix(*array.node("a1"), components=(1,))


def path_frequencies(array, thetas_deg, nev=None, solver=None, prefix=PREFIX):
    """The first ``nev`` modes of a scissor array at each deploy angle.

    The array (its drive locked with :func:`lock_drive`, or not) is compiled once; at each
    angle the state is the stress-free rigid configuration (:func:`scissor_rigid_state`)
    and K_T is assembled there (forms compiled once, M assembled once).

    Returns
    -------
    (list of (theta_deg, Modes), ModalSolver)
    """
    import dolfinx.fem as fem

    solver = ModalSolver(array.model, nev, prefix) if solver is None else solver
    state = fem.Function(array.model.space.V)
    out = []
    for th in thetas_deg:
        scissor_rigid_state(array, math.radians(th), state)
        out.append((float(th), solver.solve(state)))
    return out, solver


# -- the command: ancf-ufl modes SCENE.toml [--theta A:B:STEP] ----------------------------
MODES_VALUED = ("-o", "--output", "--theta")
MODES_SWITCHES = ("-q", "--quiet", "--debug", "--overwrite", "--free-drive", "-h", "--help")
THETA_RANGE = (0.0, 90.0)
MAX_ANGLES = 1000


def parse_theta(text: str) -> list:
    """Deploy angles (degrees) of ``--theta``: ``A:B:STEP`` (A, A + STEP, ... up to and
    including B when it is hit), ``A,B,C`` or one angle; each in (0, 90), at most
    :data:`MAX_ANGLES`. Raises ModesError naming the input, the range and a fix."""
    fix = "e.g. --theta 80:5:-5 or --theta 80,45,10"
    try:
        if ":" in text:
            a, b, step = (float(p) for p in text.split(":"))
            if step == 0 or not all(map(math.isfinite, (a, b, step))) or (b - a) * step < 0:
                raise ModesError(f"--theta {text}: the step must be nonzero and lead from "
                                 f"{a:g} towards {b:g}; {fix}")
            k = int(math.floor((b - a) / step + 1e-9))
            if k + 1 > MAX_ANGLES:
                raise ModesError(f"--theta {text}: {k + 1} angles, allowed at most "
                                 f"{MAX_ANGLES}; take a larger step")
            angles = [a + i * step for i in range(k + 1)]
        else:
            angles = [float(p) for p in text.split(",")]
    except ValueError as e:
        if isinstance(e, ModesError):
            raise
        raise ModesError(f"--theta {text!r}: needs numbers (degrees); {fix}") from None
    lo, hi = THETA_RANGE
    bad = [x for x in angles if not (math.isfinite(x) and lo < x < hi)]
    if bad or not angles:
        raise ModesError(f"--theta {text}: angle {bad[0] if bad else text} outside the "
                         f"allowed ({lo:g}, {hi:g}) degrees; {fix}")
    return [round(x, 12) for x in angles]


def run_command(args, petsc_args, comm):
    """``ancf-ufl modes``: check everything, compute, write DIR (modes.json, modes.csv,
    modes.png, shapes.png, shapes.bp, summary.json) by the rules of
    :mod:`ancf_ufl.outdir`. Returns the exit code."""
    import time

    from . import outdir as od
    from .arguments import set_petsc_options
    from .scene import load_scene
    from .simulation import Simulation

    t0 = time.perf_counter()
    scene = load_scene(args.scene)
    set_petsc_options(scene.petsc, petsc_args)
    thetas = None
    if args.theta is not None:
        if scene.kind != "scissor_array":
            raise ModesError(f"--theta {args.theta}: only a scissor_array scene has a deploy "
                             f"angle (this scene is {scene.kind!r}); drop --theta")
        thetas = parse_theta(args.theta)
    sim = Simulation(scene, comm)
    array = sim.array
    if array is not None and not args.free_drive:
        lock_drive(array)
    solver = ModalSolver(sim.model)  # checks nev against the model before any output
    from .arguments import check_ancf_options

    check_ancf_options(comm)
    out = args.output or f"results/{scene.path.stem}_modes"
    target = od.prepare(out, comm, args.overwrite, None)
    if array is not None:
        angles = thetas if thetas is not None else [array.theta0_deg]
        path, _ = path_frequencies(array, angles, solver=solver)
        first_state = fem_state(sim.model)
        scissor_rigid_state(array, math.radians(angles[0]), first_state)
    else:
        first_state = sim.model.q
        path = [(None, solver.solve(first_state))]
    _write(target, scene, sim.model, path, first_state, comm,
           {"wall_time": time.perf_counter() - t0, "locked": array is not None and
            not args.free_drive})
    if comm.rank == 0:
        od.replace_final(target)
        if not args.quiet:
            for th, r in path:
                head = "" if th is None else f"theta = {th:g} deg: "
                print(f"{head}{', '.join(f'{f:.6g}' for f in r.frequencies_hz)} Hz"
                      f"{f' ({r.n_zero} zero)' if r.n_zero else ''}")
            print(f"results: {target.final}")
    comm.barrier()
    return 0


def fem_state(model):
    import dolfinx.fem as fem

    return fem.Function(model.space.V)


def _write(target, scene, model, path, state, comm, extra):
    """The files of a modes run into target.partial (collective for the VTX file)."""
    import json

    import dolfinx.fem as fem
    import dolfinx.io

    from . import outdir as od

    tmp = target.partial
    first = path[0][1]
    P3 = fem.functionspace(model.mesh, ("Lagrange", 3, (2,)))
    u, ry = fem.Function(P3, name="displacement"), fem.Function(P3, name="r_y")
    phi = fem.Function(model.space.V)
    w = dolfinx.io.VTXWriter(comm, str(tmp / "shapes.bp"), [u, ry], engine="BP4")
    samples = []
    for i in range(len(first.vectors)):
        first.shape(i, phi)
        u.interpolate(phi.sub(0))
        ry.interpolate(phi.sub(1))
        w.write(float(i))
        if i < 4:
            samples.append(model.space.sample(8, phi))
    w.close()
    base = model.space.sample(8, state)
    if comm.rank != 0:
        return
    rows = [{"theta_deg": th, "frequencies_hz": [float(f) for f in r.frequencies_hz],
             "n_zero": r.n_zero} for th, r in path]
    data = {"scene": str(scene.path), "kind": scene.kind, "nev": len(first.frequencies_hz),
            "dofs": model.num_dofs, "dofs_reduced": model.num_dofs_reduced, "path": rows,
            **extra}
    (tmp / "modes.json").write_text(json.dumps(data, indent=1))
    k = len(first.frequencies_hz)
    table = np.array([[np.nan if th is None else th, *r.frequencies_hz] for th, r in path])
    np.savetxt(tmp / "modes.csv", table, delimiter=",", comments="", fmt="%.10g",
               header=",".join(["theta_deg", *(f"f{i + 1}_hz" for i in range(k))]))
    _plot_path(path, tmp / "modes.png")
    _plot_shapes(base, samples, first, tmp / "shapes.png")
    (tmp / "scene.toml").write_text(scene.text)
    (tmp / "summary.json").write_text(json.dumps({"format": od.RESULTS_FORMAT,
                                                  "status": "complete", "command": "modes",
                                                  **extra}, indent=1))


def _plot_path(path, out):
    from .plots import pyplot, save

    fig, ax = pyplot().subplots(figsize=(7, 4.5))
    if path[0][0] is None or len(path) == 1:
        r = path[0][1]
        ax.plot(np.arange(1, len(r.frequencies_hz) + 1), r.frequencies_hz, "o")
        ax.set(xlabel="mode", ylabel="frequency (Hz)", title="natural frequencies")
    else:
        th = np.array([t for t, _ in path])
        F = np.array([r.frequencies_hz for _, r in path])
        for i in range(F.shape[1]):
            ax.plot(th, F[:, i], ".-", label=f"mode {i + 1}")
        ax.set(xlabel="deploy angle theta (deg)", ylabel="frequency (Hz)",
               title="natural frequencies along the deployment (drive locked)")
        ax.invert_xaxis()
        ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    save(fig, out)


def _plot_shapes(base, samples, modes_, out):
    from .plots import pyplot, save

    plt = pyplot()
    n = len(samples)
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.2 * n), squeeze=False)
    pts = np.vstack([rc for _, rc, _ in base])
    extent = float(np.ptp(pts, axis=0).max())
    for i, (ax, shape) in enumerate(zip(axes[:, 0], samples, strict=True)):
        amp = max(float(np.abs(rc).max()) for _, rc, _ in shape)
        scale = 0.1 * extent / amp if amp > 0 else 0.0
        for (_, r0, _), (_, dr, _) in zip(base, shape, strict=True):
            ax.plot(r0[:, 0], r0[:, 1], color="0.75", lw=1)
            ax.plot(r0[:, 0] + scale * dr[:, 0], r0[:, 1] + scale * dr[:, 1], "C0", lw=1.5)
        f = modes_.frequencies_hz[i]
        ax.set_title(f"mode {i + 1}: {f:.4g} Hz" + (" (zero: mechanism / rigid body)"
                                                  if i < modes_.n_zero else ""), fontsize=9)
        ax.set_aspect("equal")
        ax.axis("off")
    save(fig, out)
