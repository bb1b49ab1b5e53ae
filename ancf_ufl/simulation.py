"""A scene (ancf_ufl.scene) built into a model and run: static or dynamic, with outputs.

``Simulation(scene)`` builds only what the scene needs (the forms of its loads, the MPC
of its joints); ``run(results, progress)`` solves and streams rows to the results writer
(:mod:`ancf_ufl.results`). Dynamic runs checkpoint (q, v, a, t) every N steps and restart
from a checkpoint to reproduce the uninterrupted run.
"""

from __future__ import annotations

import math
import time

import numpy as np
from mpi4py import MPI

from .bars import Bar
from .energy import TABLE1, TABLE4, Material
from .model import BeamModel, ModelError
from .scene import Scene, SceneError
from .sections import HollowSection, RectangularSection


def _material(t):
    if t["preset"] is not None:
        return {"table1": TABLE1, "table4": TABLE4}[t["preset"]]
    return Material(E=t["E"], nu=t["nu"], rho=t["rho"])


def _section(t):
    if t["type"] == "hollow":
        return HollowSection(b=t["b"], h=t["h"], t=t["t"])
    return RectangularSection(b=t["b"], h=t["h"])


class Simulation:
    """The model of a scene, its named output points and its solver settings."""

    def __init__(self, scene: Scene, comm=MPI.COMM_WORLD):
        self.scene, self.comm = scene, comm
        mt = scene["model"]
        self.material, self.section = _material(scene["material"]), _section(scene["section"])
        kw = dict(element=mt["element"], material=self.material, section=self.section,
                  poisson=mt["poisson"], quadrature_degree=mt["quadrature_degree"],
                  section_points=mt["section_points"], gravity=tuple(mt["gravity"]), comm=comm)
        nel = mt["elements_per_bar"]
        geo = scene.tables.get("geometry", {})
        loads = scene.tables.get("loads", {})
        self.array = None
        kind = scene.kind
        if kind in ("cantilever", "simply_supported", "pendulum"):
            L = geo["length"]
            self.model = m = BeamModel([Bar((0.0, 0.0), (L, 0.0), nel)], **kw)
            names = {"cantilever": {"root": 0.0, "tip": 1.0},
                     "simply_supported": {"left": 0.0, "mid": 0.5, "right": 1.0},
                     "pendulum": {"pin": 0.0, "tip": 1.0}}[kind]
            self.nodes = {}
            for name, fr in names.items():
                try:
                    m.check_node(0, fr)
                    self.nodes[name] = (0, fr)
                except ModelError:
                    pass  # e.g. the midpoint of one classical element
            if kind == "cantilever":
                m.clamp(0, 0.0)
                m.add_force(0, 1.0, loads["tip_force"])
                if loads["line_load"] is not None:
                    m.add_line_load(0, loads["line_load"])
            elif kind == "simply_supported":
                m.pin(0, 0.0)
                m.fix(0, 1.0, ("r",), components=(1,))
                m.add_moment(0, 0.0, -loads["moment"])
                m.add_moment(0, 1.0, loads["moment"])
            else:
                m.pin(0, 0.0)
        elif kind == "scissor_array":
            from .rigid import smooth_step
            from .structures import ScissorArray

            kw.pop("element")
            self.array = a = ScissorArray(n=geo["n"], length=geo["length"], theta0=geo["theta0"],
                                          elements_per_bar=nel, element=mt["element"], **kw)
            self.model, self.nodes = a.model, {k: v[0] for k, v in a.nodes.items()}
            dr = scene["drive"]
            if dr["type"] == "force":
                a.drive_force(dr["force"])
            else:
                if dr["theta_end"] >= geo["theta0"]:
                    raise SceneError(f"drive.theta_end = {dr['theta_end']:g}: must be below "
                                     f"geometry.theta0 = {geo['theta0']:g}")
                y0 = geo["length"] * math.sin(math.radians(geo["theta0"]))
                y1 = geo["length"] * math.sin(math.radians(dr["theta_end"]))
                T = dr["duration"]

                def y_a1(t):
                    S, dS, ddS = smooth_step(t, T)
                    return y0 + (y1 - y0) * S, (y1 - y0) * dS, (y1 - y0) * ddS

                a.drive_prescribed(y_a1)
        elif kind == "framework":
            self._framework(scene, kw, nel)
        self.points = scene["output"]["points"] or self._default_points()
        for p in self.points:
            if p not in self.nodes:
                raise SceneError(f"output.points: {p!r} is not a point of this scene; allowed: "
                                 f"{', '.join(sorted(self.nodes))}")

    def _framework(self, scene, kw, nel):
        from pathlib import Path

        from .gmsh_io import FrameworkError, locate_points, model_from_gmsh

        f = Path(scene["geometry"]["file"])
        if not f.is_absolute() and scene.path is not None:
            f = scene.path.parent / f
        if not f.is_file():
            raise SceneError(f"geometry.file = {scene['geometry']['file']!r}: file {f} not found")
        try:
            bars, points, mesh, cell_bar = model_from_gmsh(self.comm, path=f)
        except FrameworkError as e:
            raise SceneError(f"geometry.file: {e}") from None
        self.model = m = BeamModel(bars, mesh=mesh, cell_bar=cell_bar, **kw)
        located = locate_points(bars, points, lambda k: m.bar_element[k].node_fractions(
            bars[k].elements))
        for name, nodes in located.items():
            if len(nodes) >= 2:
                m.join(nodes, name)
        self.nodes = {k: v[0] for k, v in located.items()}

        def node(entry, what):
            if entry["point"] not in self.nodes:
                raise SceneError(f"{what}.point = {entry['point']!r}: no such named point in "
                                 f"{f.name}; allowed: {', '.join(sorted(self.nodes))}")
            return self.nodes[entry["point"]]

        for e in scene["supports"]:
            b, fr = node(e, "supports")
            {"pin": lambda: m.pin(b, fr), "clamp": lambda: m.clamp(b, fr),
             "slider_x": lambda: m.slider(b, fr, "x"),
             "slider_y": lambda: m.slider(b, fr, "y")}[e["type"]]()
        for e in scene["forces"]:
            m.add_force(*node(e, "forces"), e["value"])
        if not scene["supports"]:
            raise SceneError("[[supports]]: a framework needs at least one support, e.g. "
                             "[[supports]] point = \"b1\" type = \"pin\"")
        # every bar must reach a support through joints (else it floats: a singular system)
        reach = {self.nodes[e["point"]][0] for e in scene["supports"]}
        reach |= {b for e in scene["supports"] for b, _ in located[e["point"]]}
        grew = True
        while grew:
            grew = False
            for nodes in located.values():
                bs = {b for b, _ in nodes}
                if len(bs) > 1 and bs & reach and not bs <= reach:
                    reach |= bs
                    grew = True
        loose = [bars[b].name or f"bar{b}" for b in range(len(bars)) if b not in reach]
        if loose:
            raise SceneError(f"{f.name}: bar(s) {', '.join(loose)} are not connected to any "
                             "support through joints; add a named point joining them to the "
                             "structure (see meshes/README.md) or a [[supports]] entry")

    def _default_points(self):
        if self.array is not None:
            return [f"a{i}" for i in range(2, self.array.n + 2)]
        return sorted(self.nodes)

    # -- running --------------------------------------------------------------------
    def columns(self):
        cols = ["t"]
        for p in self.points:
            cols += [f"{p}_{c}" for c in ("x", "y", "vx", "vy", "ax", "ay", "thickness")]
        if self.scene["output"]["energies"]:
            cols += ["kinetic", "strain", "gravity"]
        cols += ["hinge_gap"]
        if self.array is not None:
            cols += ["theta"]
        return cols

    def _row(self, t, q, v=None, a=None, energies=None):
        m = self.model
        row = [t]
        for p in self.points:
            b, fr = self.nodes[p]
            r = m.value(b, fr, "r", q)
            vel = m.value(b, fr, "r", v) if v is not None else (0.0, 0.0)
            acc = m.value(b, fr, "r", a) if a is not None else (0.0, 0.0)
            try:
                th = self.section.height * float(np.linalg.norm(m.value(b, fr, "r_y", q)))
            except ModelError:
                th = float("nan")  # r_y is no nodal coordinate there (classical midpoint)
            row += [*r, *vel, *acc, th]
        if self.scene["output"]["energies"]:
            row += list(energies) if energies is not None else [0.0, m.strain_energy(), 0.0]
        row.append(m.joint_gap(q))
        if self.array is not None:
            row.append(self.array.deploy_angle(q))
        return row

    def run(self, results, progress=None, checkpoint_every=0, restart=None):
        """Solve, streaming rows to ``results``; returns the summary dict."""
        t0 = time.perf_counter()
        sol = self.scene["solver"]
        if sol["type"] == "static":
            out = self._run_static(results, sol)
        else:
            out = self._run_dynamic(results, sol, progress, checkpoint_every, restart)
        out.update(dofs=self.model.num_dofs, dofs_reduced=self.model.num_dofs_reduced,
                   wall_time_total=time.perf_counter() - t0, kind=self.scene.kind,
                   points=self.points)
        return out

    def _run_static(self, results, sol):
        from .solvers import ConvergenceError, StaticSolver

        m = self.model
        solver = StaticSolver(m, linear=sol["linear"])
        results.vtx_write(0.0, m.q)
        status, reason = "complete", "load factor 1"
        t = time.perf_counter()
        try:
            solver.solve(on_step=lambda lam: results.row(self._row(lam, m.q)))
        except ConvergenceError as e:
            status, reason = "incomplete", str(e)
        if sol["linear"]:
            results.row(self._row(1.0, m.q))
        results.vtx_write(1.0, m.q)
        final = self._row(1.0, m.q)
        return {"status": status, "stopped": reason, "steps": len(solver.iterations),
                "newton_iterations": int(sum(solver.iterations)),
                "wall_time_solve": time.perf_counter() - t,
                "final": dict(zip(self.columns(), final))}

    def _run_dynamic(self, results, sol, progress, checkpoint_every, restart):
        from .solvers.dynamic import BeamProblem, GeneralizedAlpha, march

        m = self.model
        problem = BeamProblem(m)
        ga = GeneralizedAlpha(problem, dt=sol["dt"], rho_inf=sol["rho_inf"])
        q0 = m.create_vector()
        m.get_state(q0)
        ga.set_initial_state(q0)
        q0.destroy()
        if restart is not None:
            results.load_checkpoint(restart, ga)
        out = self.scene["output"]
        t_end = sol["t_end"]
        if restart is not None and ga.t >= t_end - 0.5 * ga.dt:
            raise SceneError(f"--restart: the checkpoint is at t = {ga.t:g} s, at or past "
                             f"solver.t_end = {t_end:g}; raise t_end to continue")
        times = np.arange(0.0, t_end + 0.5 * sol["dt"], out["every"]) if out["every"] > 0 else []
        if restart is not None:  # the checkpoint's time is in its rows already
            times = [t for t in times if t > ga.t + 1e-9 * sol["dt"]]
        vtx_next = [ga.t if restart is None else ga.t + out["vtx_every"]]
        energies = out["energies"]

        def record(t, q, v, a):
            e = problem.energies(q, v) if energies else None
            results.row(self._row(t, q, v, a, e))
            if t >= vtx_next[0] - 1e-9 * sol["dt"]:
                m.set_state(q)
                results.vtx_write(t, m.q)
                vtx_next[0] += out["vtx_every"]

        th_f = None if sol["theta_final"] is None else math.radians(sol["theta_final"])

        def after_step(ga):
            if progress is not None:
                progress(ga.t, ga.steps)
            if checkpoint_every and ga.steps % checkpoint_every == 0:
                results.checkpoint(ga)
            # no NaN check here (a reduction per step): a NaN or Inf in the state makes the
            # next residual non-finite, which SNES reports as a divergence (ConvergenceError)
            if th_f is not None and self.array is not None and \
                    self.array.deploy_angle(ga.q) <= th_f:
                return "theta_final"
            return None

        import ancf_ufl

        self.time_to_first_step = time.perf_counter() - ancf_ufl.T_IMPORT
        reason = march(ga, t_end, times, record, after_step)
        status = "incomplete" if reason.startswith("diverged") else "complete"
        results.checkpoint(ga, final=True)
        m.set_state(ga.q)
        final = self._row(ga.t, ga.q, ga.v, ga.a, problem.energies(ga.q, ga.v))
        return {"status": status, "stopped": reason, "t_reached": ga.t, "steps": ga.steps,
                "newton_iterations": ga.newton_iterations, "wall_time_solve": ga.wall_time_solve,
                "dt": ga.dt, "rho_inf": ga.rho_inf, "modified_newton": ga._auto_lag,
                "full_newton_retries": ga.retries, "final": dict(zip(self.columns(), final)),
                "time_to_first_step": self.time_to_first_step}
