"""The results directory of a run: complete or not at all.

Everything is first written to ``DIR.partial`` and renamed to ``DIR`` at the end (the
old ``DIR`` is replaced), so a results directory is never half written; an interrupted
run leaves only ``DIR.partial`` (with its last checkpoint, to restart from). Files:

- ``series.csv`` and ``series.npz``: a row per output time (positions, velocities,
  accelerations and section thickness of the requested points, energies, the largest
  hinge gap, theta for scissor arrays), written by rank 0; the npz file also holds the
  sampled centre lines of all bars at the VTX times (``shape_t``, ``shape_xy``);
- ``bars.bp``: the displacement r_c - X and the section vector r_y of every bar, in
  vector P3 Lagrange, for ParaView (``dolfinx.io.VTXWriter``, collective; open it with
  the ADIOS2 reader and apply "Warp By Vector" with ``displacement``);
- ``summary.json``: status (complete | incomplete), why it stopped, DOFs, steps, Newton
  iterations, wall times, the final state;
- ``scene.toml`` (the scene as given) and ``petsc_options.txt`` (every option in the
  database at the end of the run);
- ``checkpoint.npz``: q, v, a, t (and the rows so far) of the last checkpoint.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc


class Results:
    def __init__(self, outdir, model, columns, scene_text, comm=MPI.COMM_WORLD, vtx=True):
        self.final = Path(outdir)
        self.tmp = self.final.with_name(self.final.name + ".partial")
        self.comm, self.model, self.columns = comm, model, list(columns)
        self.scene_text = scene_text
        if comm.rank == 0:
            if self.tmp.exists():
                shutil.rmtree(self.tmp)
            self.tmp.mkdir(parents=True)
        comm.barrier()
        self.rows = []
        self.shapes = []
        self.vtx = None
        if vtx:
            import dolfinx.fem as fem
            import dolfinx.io
            import ufl

            P3 = fem.functionspace(model.mesh, ("Lagrange", 3, (2,)))
            self.u = fem.Function(P3, name="displacement")
            self.ry = fem.Function(P3, name="r_y")
            self._X = fem.Function(P3)
            self._X.interpolate(fem.Expression(ufl.SpatialCoordinate(model.mesh),
                                               P3.element.interpolation_points))
            self._subs = (model.q.sub(0), model.q.sub(1))
            self.vtx = dolfinx.io.VTXWriter(comm, str(self.tmp / "bars.bp"), [self.u, self.ry],
                                            engine="BP4")

    def row(self, r):
        self.rows.append([float(x) for x in r])

    def vtx_write(self, t, q):
        """The deformed bars at time t: VTX, and centre-line samples for the shape plots."""
        shape = self.model.sample(8)  # collective
        self.shapes.append((float(t), [rc for _, rc, _ in shape]))
        if self.vtx is None:
            return
        self.u.interpolate(self._subs[0])
        self.u.x.array[:] -= self._X.x.array
        self.ry.interpolate(self._subs[1])
        self.vtx.write(float(t))

    # -- checkpoints ------------------------------------------------------------------
    def _owned(self, vec):
        n = self.model.n_owned
        with vec.localForm() as vl:
            return np.array(vl.array[:n])

    def checkpoint(self, ga, final=False):
        """State (q, v, a, t) and the rows so far, gathered on rank 0 (atomic write)."""
        parts = [self.comm.gather(self._owned(x), root=0) for x in (ga.q, ga.v, ga.a)]
        if self.comm.rank == 0:
            path = self.tmp / "checkpoint.npz"
            tmp = self.tmp / "checkpoint.tmp.npz"
            np.savez(tmp, t=ga.t, steps=ga.steps, newton=ga.newton_iterations, dt=ga.dt,
                     ranks=self.comm.size, rows=np.array(self.rows),
                     **{f"{name}{r}": p[r] for name, p in zip("qva", parts)
                        for r in range(self.comm.size)})
            os.replace(tmp, path)

    def load_checkpoint(self, path, ga):
        """Continue from a checkpoint: (q, v, a, t) and the rows so far. The time step may
        differ (a retry with a smaller dt after a failure); the number of ranks may not."""
        from .scene import SceneError

        err, data = None, None
        if self.comm.rank == 0:
            try:
                with np.load(path) as z:
                    data = {k: z[k] for k in z.files}
                if int(data["ranks"]) != self.comm.size:
                    err = (f"--restart {path}: written by {int(data['ranks'])} MPI ranks, this "
                           f"run has {self.comm.size}; restart with mpirun -n {int(data['ranks'])}")
            except (OSError, KeyError, ValueError) as e:
                err = f"--restart {path}: not a checkpoint of ancf-ufl ({e})"
        err = self.comm.bcast(err, root=0)
        if err:
            raise SceneError(err)
        data = self.comm.bcast(data, root=0)
        r = self.comm.rank
        for name, vec in zip("qva", (ga.q, ga.v, ga.a)):
            arr = data[f"{name}{r}"]
            if len(arr) != self.model.n_owned:
                raise SceneError(f"--restart {path}: the checkpoint is for another model")
            with vec.localForm() as vl:
                vl.array[:len(arr)] = arr
            vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        ga.t, ga.steps, ga.newton_iterations = float(data["t"]), int(data["steps"]), int(data["newton"])
        self.rows = [list(x) for x in data["rows"]] if data["rows"].size else []

    # -- the end ------------------------------------------------------------------------
    def discard(self):
        """Remove DIR.partial after a run that raised. On one rank the VTX file is closed
        first: its writer would otherwise write into the removed directory at exit, and
        ADIOS2 aborts the process there. (On several ranks the caller aborts the run
        right after: closing is collective, and the other ranks may be elsewhere.)"""
        if self.vtx is not None and self.comm.size == 1:
            self.vtx.close()
            self.vtx = None
        if self.comm.rank == 0:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def finish(self, summary):
        """Write the tables and the summary, close the VTX file, move DIR.partial to DIR."""
        if self.vtx is not None:
            self.vtx.close()
        if self.comm.rank == 0:
            rows = np.array(self.rows) if self.rows else np.zeros((0, len(self.columns)))
            shapes = {}
            if self.shapes:
                shapes = {"shape_t": np.array([t for t, _ in self.shapes]),
                          "shape_xy": np.array([np.concatenate(bars) for _, bars in self.shapes])}
            np.savez(self.tmp / "series.npz", columns=np.array(self.columns), data=rows, **shapes)
            np.savetxt(self.tmp / "series.csv", rows, delimiter=",", header=",".join(self.columns),
                       comments="", fmt="%.12g")
            (self.tmp / "scene.toml").write_text(self.scene_text)
            opts = PETSc.Options().getAll()
            (self.tmp / "petsc_options.txt").write_text(
                "".join(f"-{k} {v}\n".replace(" \n", "\n") for k, v in sorted(opts.items())))
            (self.tmp / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
            if self.final.exists():
                shutil.rmtree(self.final)
            os.replace(self.tmp, self.final)
        self.comm.barrier()
