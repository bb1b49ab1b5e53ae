"""The figures of an ``ancf-ufl run`` results folder (``ancf-ufl plot``).

The figures every run gets (deformed shapes; the load path of a static run; the motion of
the output points and the energies of a dynamic one) are drawn here; each scene kind adds
its own (:meth:`ancf_ufl.kinds.SceneKind.figures`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError
from .kinds import REGISTRY
from .plots import motion_grid, pyplot, save
from .scene import Scene, parse_scene


@dataclass
class ResultsData:
    """What a results folder holds, for the figures.

    Attributes
    ----------
    summary : dict
        summary.json.
    columns : list of str
    col : dict
        {column name: index}.
    data : numpy.ndarray
        series.npz's rows (one per output time).
    points : list of str
        The output points.
    motion : dict
        {point: rows (t, x, y, vx, vy, ax, ay)} (dynamic runs; empty for static ones).
    scene : Scene
        The scene the run was made from (scene.toml, parsed).
    out : pathlib.Path
        Where the figures go.
    """

    summary: dict
    columns: list
    col: dict
    data: np.ndarray
    points: list
    motion: dict
    scene: Scene
    out: Path


def plot_results(results_dir, out_dir=None):
    """Figures from an ``ancf-ufl run`` results directory; returns the written paths.

    Dynamic runs: motion of every output point (Fig. 18-like), energies and the kind's own
    figures (pendulum: the tip X displacement, Fig. 14; scissor arrays: Fig. 17 or 20);
    static runs: the load path of every point (Fig. 12-like data).
    """
    d = Path(results_dir)
    if not (d / "summary.json").is_file() or not (d / "series.npz").is_file():
        raise SceneError(f"{d}: not a results directory of ancf-ufl run (no summary.json / "
                         "series.npz)")
    out = Path(out_dir) if out_dir else d
    out.mkdir(parents=True, exist_ok=True)
    summary = json.loads((d / "summary.json").read_text())
    z = np.load(d / "series.npz")
    cols, data = [str(c) for c in z["columns"]], z["data"]
    col = {c: i for i, c in enumerate(cols)}
    pts = summary["points"]
    written = []
    if len(data) == 0:
        return written
    plt = pyplot()
    if "shape_xy" in z.files and len(z["shape_t"]):
        fig, ax = plt.subplots(figsize=(7, 5))
        ts, xy = z["shape_t"], z["shape_xy"]
        pick = np.unique(np.linspace(0, len(ts) - 1, min(len(ts), 6)).round().astype(int))
        for i in pick:
            ax.plot(xy[i][:, 0], xy[i][:, 1], ".", ms=2, label=f"t = {ts[i]:.3g}")
        ax.set(xlabel="X (m)", ylabel="Y (m)", aspect="equal",
               title="deformed bars (Fig. 12 / 15 / 16-like)")
        ax.legend(fontsize=7)
        save(fig, out / "shapes.png")
        written.append(out / "shapes.png")
    kind = REGISTRY[summary["kind"]]
    if kind.solver == "static" or "t_reached" not in summary:
        fig, ax = plt.subplots(figsize=(7, 4))
        for p in pts:
            ax.plot(data[:, col[f"{p}_y"]] - data[0, col[f"{p}_y"]] if len(data) > 1 else
                    data[:, col[f"{p}_y"]], data[:, 0], "o-", label=f"{p} y")
        ax.set(xlabel="displacement y (m)", ylabel="load factor", title="load path")
        ax.legend()
        save(fig, out / "load_path.png")
        return written + [out / "load_path.png"]
    rows = {p: data[:, [0] + [col[f"{p}_{c}"] for c in ("x", "y", "vx", "vy", "ax", "ay")]]
            for p in pts}
    motion_grid(rows, out / "motion.png", f"{summary['kind']}: output points")
    written.append(out / "motion.png")
    if "kinetic" in col:
        fig, ax = plt.subplots(figsize=(7, 4))
        T, U, V = (data[:, col[c]] for c in ("kinetic", "strain", "gravity"))
        V = V - V[0]  # the potential's change
        W = data[:, col["work"]] if "work" in col else np.zeros_like(T)
        curves = [(T, "kinetic", "-"), (U, "strain", "-"), (V, "gravity (change)", "-")]
        if np.any(W):
            curves.append((W, "work of the loads", "--"))
        curves.append((T + U + V - W, "kinetic + strain + gravity - work", ":"))
        for y, lab, style in curves:
            ax.plot(data[:, 0], y, style, lw=2, label=lab)
        ax.set(xlabel="t (s)", ylabel="energy (J)", title="energies")
        ax.legend()
        save(fig, out / "energy.png")
        written.append(out / "energy.png")
    scene = parse_scene((d / "scene.toml").read_text())
    run = ResultsData(summary, cols, col, data, pts, rows, scene, out)
    return written + kind.figures(run)
