"""Figures like the paper's, from recorded histories (matplotlib, Agg backend)."""

from __future__ import annotations

import numpy as np

LABELS = ("displacement (m)", "velocity (m/s)", "acceleration (m/s$^2$)")


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path, dpi=110):
    """Write ``fig`` to ``path`` (its folder is made if missing) and close it."""
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    print(f"figure: {path}")


def motion_grid(series: dict, path, title, ylabel_prefix="", styles=None):
    """3 x 2 grid (displacement, velocity, acceleration; X, Y) vs time, as Fig. 17 and 18.

    ``series``: {label: rows (t, x, y, vx, vy, ax, ay)}; displacements are
    taken from each series' first row.
    """
    plt = pyplot()
    fig, axs = plt.subplots(3, 2, figsize=(10, 9), sharex=True)
    for k, (label, rows) in enumerate(series.items()):
        h = np.asarray(rows)
        style = "-" if styles is None else styles[k]
        for row in range(3):
            for c, comp in enumerate("XY"):
                j = 1 + 2 * row + c
                axs[row, c].plot(h[:, 0], h[:, j] - (h[0, j] if row == 0 else 0.0), style,
                                 label=label)
                axs[row, c].set_ylabel(f"{ylabel_prefix}{comp} {LABELS[row]}")
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    axs[0, 0].legend()
    fig.suptitle(title)
    save(fig, path)


def plot_results(results_dir, out_dir=None):
    """Figures from an ``ancf-ufl run`` results directory; returns the written paths.

    Dynamic runs: motion of every output point (Fig. 18-like), energies; pendulum: the
    tip X displacement (Fig. 14); force-driven scissor arrays: the last point flexible vs
    the rigid model (Fig. 17), prescribed drives: the X displacement of the end point
    (Fig. 20); static runs: the load path of every point (Fig. 12-like data).
    """
    import json
    import math
    import tomllib
    from pathlib import Path

    from .scene import SceneError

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
    if summary["kind"] in ("cantilever", "simply_supported") or "t_reached" not in summary:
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
    scene = tomllib.loads((d / "scene.toml").read_text())
    if summary["kind"] == "pendulum" and "tip" in pts:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(data[:, 0], data[:, col["tip_x"]] - data[0, col["tip_x"]])
        ax.set(xlabel="t (s)", ylabel="X displacement of the tip (m)", title="Fig. 14")
        save(fig, out / "fig14.png")
        written.append(out / "fig14.png")
    if summary["kind"] == "scissor_array":
        from .rigid import RigidScissorArray
        from .scene import parse_scene
        from .simulation import _material, _section

        sc = parse_scene((d / "scene.toml").read_text())
        geo, dr = sc["geometry"], sc["drive"]
        last = pts[-1]
        if dr["type"] == "force":
            mat, sec = _material(sc["material"]), _section(sc["section"])
            rig = RigidScissorArray(geo["n"], geo["length"], mat.rho * sec.area, mat.rho * sec.I,
                                    force_y=dr["force"], gravity=sc["model"]["gravity"])
            sol = rig.solve(math.radians(geo["theta0"]), float(data[-1, 0]) + 1e-9)
            rr = np.array([[t, *np.concatenate(sol.joint(last, t))] for t in data[:, 0]])
            motion_grid({"flexible": rows[last], "rigid": rr}, out / "fig17.png",
                        "Fig. 17: flexible vs rigid", f"{last} ", styles=["-", "--"])
            written.append(out / "fig17.png")
        else:
            fig, ax = plt.subplots(figsize=(7, 4))
            ax.plot(data[:, 0], rows[last][:, 1] - rows[last][0, 1])
            ax.set(xlabel="t (s)", ylabel=f"X displacement of {last} (m)", title="Fig. 20")
            save(fig, out / "fig20.png")
            written.append(out / "fig20.png")
    del scene
    return written
