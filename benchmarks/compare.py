"""Two `make bench` runs side by side: the same benchmarks on two commits.

Reads the deployment.json and scaling.json that `make bench` wrote in two checkouts'
benchmarks/results/ folders and prints, for each timed setting both have, the two times
and their ratio (B / A); writes benchmarks/results/compare.json, which
benchmarks/report.py renders in docs/performance.md.

Run:  scripts/inenv python3 benchmarks/compare.py A_RESULTS B_RESULTS --labels A B
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import save  # noqa: E402


def _setting(d):
    adapt = f"adaptive {d['adapt']:g}" if d.get("adapt") else f"dt {d['dt']:g}"
    newton = "modified Newton" if d["lag"] else "full Newton"
    poisson = f", {d['poisson']}" if "poisson" in d else ""
    return f"{d['element']} {d['nel']} el/bar, {adapt}, rho_inf {d['rho_inf']:g}{poisson}, " \
           f"{newton}"


def timings(results: Path) -> dict:
    """{setting: seconds or ms per step} of one results folder."""
    dep = json.loads((results / "deployment.json").read_text())
    sc = json.loads((results / "scaling.json").read_text())
    out = {}
    for d in dep["runs"]:
        if d.get("element") != "rigid":
            out[f"3-SLE loop (s): {_setting(d)}"] = d["wall_time_solve"]
    for d in dep["pendulum"]["runs"]:
        if d.get("element") != "rigid":
            out[f"pendulum loop (s): {_setting(d)}"] = d["wall_time_solve"]
    for s in sc["sizes"]:
        out[f"{s['n']}-SLE ms/step, modified Newton"] = s["ms_per_step_lag"]
        out[f"{s['n']}-SLE ms/step, full Newton"] = s["ms_per_step"]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    p.add_argument("--labels", nargs=2, default=["A", "B"])
    args = p.parse_args(argv)
    ta, tb = timings(args.a), timings(args.b)
    rows = [(k, ta[k], tb[k], tb[k] / ta[k]) for k in ta if k in tb and ta[k] > 0]
    la, lb = args.labels
    for k, a, b, r in rows:
        print(f"{k:80s} {la} {a:8.3f}  {lb} {b:8.3f}  {lb}/{la} {r:5.2f}")
    ratios = sorted(r for *_, r in rows)
    med = ratios[len(ratios) // 2]
    print(f"{len(rows)} timings: {lb}/{la} median {med:.2f}, range {ratios[0]:.2f} to "
          f"{ratios[-1]:.2f}")
    save("compare", {"labels": [la, lb], "rows": rows, "median": med,
                     "min": ratios[0], "max": ratios[-1]})


if __name__ == "__main__":
    main()
