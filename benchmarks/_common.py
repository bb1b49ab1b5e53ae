"""Shared helpers of the benchmarks: timing, tables, JSON next to the scripts."""

import json
import os
import resource
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]


def run_env(**extra):
    """The environment of a benchmark's subprocess: this one, with the checkout first on
    PYTHONPATH (so that ``python3 -m ancf_ufl`` runs this code) and ``extra`` set."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def mpirun_json(ranks, script, args, tag):
    """Run ``script`` with ``args`` under ``mpirun -n ranks`` (the checkout's code) and
    return the JSON its rank 0 printed on the line that starts with ``tag`` and a space."""
    import subprocess

    p = subprocess.run(["mpirun", "-n", str(ranks), sys.executable, str(script), *map(str, args)],
                       env=run_env(), capture_output=True, text=True, check=True)
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith(tag + " "))
    return json.loads(line[len(tag) + 1:])


def round_robin(settings, reps, run):
    """``run(setting)`` ``reps`` times for each setting, in rounds over all settings (not
    reps runs of one setting in a row): a slow phase of this shared machine then falls on
    one run of several settings, and the fastest run of each still counts. Returns the
    runs of each setting, in the order of ``settings``."""
    runs = [[] for _ in settings]
    for _ in range(max(1, reps)):
        for i, st in enumerate(settings):
            runs[i].append(run(st))
    return runs


def table(title, header, rows, fmt):
    print(title)
    print("  ".join(f"{h:>12s}" for h in header))
    for r in rows:
        print("  ".join(str(v).rjust(12) if isinstance(v, str) else format(v, f).rjust(12)
                        for f, v in zip(fmt, r, strict=False)))
    print()


def save(name, data):
    OUT.mkdir(exist_ok=True)
    path = OUT / f"{name}.json"
    path.write_text(json.dumps(data, indent=1, default=float))
    print(f"json: {path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path}")


def peak_rss_mb():
    """Peak resident memory of this process (MB)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20
