"""Figure helpers (matplotlib, Agg backend): the demos' figures and those of a results
folder (:mod:`ancf_ufl.figures`, the scene kinds' ``figures()``)."""

from __future__ import annotations

import numpy as np

LABELS = ("displacement (m)", "velocity (m/s)", "acceleration (m/s$^2$)")


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path, dpi=110, quiet=False):
    """Write ``fig`` to ``path`` (its folder is made if missing) and close it; print
    ``figure: PATH`` unless ``quiet``."""
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    if not quiet:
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

