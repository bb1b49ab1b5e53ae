"""Write the example gmsh files of this folder (the paper's arrays at theta0 = 80 deg).

Run:  scripts/inenv python3 meshes/make_meshes.py
"""

from pathlib import Path

from ancf_ufl.gmsh_io import write_framework
from ancf_ufl.structures import ScissorArray

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    for n, nel, length in ((3, 1, 1.0), (3, 2, 1.0), (3, 1, 0.5)):
        arr = ScissorArray(n=n, length=length)
        bars, points = arr.geometry(nel)
        name = f"scissor{n}_L{length:g}_{nel}el.msh"
        write_framework(HERE / name, bars, points)
        print(HERE / name)
