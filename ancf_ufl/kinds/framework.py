"""A framework drawn in gmsh (meshes/README.md) with supports and forces at named points."""

from __future__ import annotations

from ..errors import SceneError
from ..schema import REQUIRED, STR
from . import SceneKind, register


class FrameworkKind(SceneKind):
    """Bars and named points from a gmsh file; every named point on two or more bars is a
    pin joint; [[supports]] and [[forces]] at named points."""

    name, order, solver = "framework", 50, "dynamic"
    geometry = {"file": (STR, REQUIRED, None)}
    loads: dict | None = {}
    points = None  # the named points of the file
    list_tables = True

    def build(self, sim, options, elements_per_bar):
        from pathlib import Path

        from ..errors import FrameworkError
        from ..framework import Framework
        from ..model import BeamModel

        scene, kw = sim.scene, dict(options)
        f = Path(scene["geometry"]["file"])
        if not f.is_absolute() and scene.path is not None:
            f = scene.path.parent / f
        if not f.is_file():
            raise SceneError(f"geometry.file = {scene['geometry']['file']!r}: file {f} not found")
        try:
            fw = Framework.from_gmsh(sim.comm, path=f, element=kw.pop("element"))
        except FrameworkError as e:
            raise SceneError(f"geometry.file: {e}") from None
        bars = fw.bars
        sim.model = m = BeamModel(bars, framework=fw, **kw)
        located = fw.locate()
        for name, nodes in located.items():
            if len(nodes) >= 2:
                m.join(nodes, name)
        sim.nodes = {k: v[0] for k, v in located.items()}

        def node(entry, what):
            if entry["point"] not in sim.nodes:
                raise SceneError(f"{what}.point = {entry['point']!r}: no such named point in "
                                 f"{f.name}; allowed: {', '.join(sorted(sim.nodes))}")
            return sim.nodes[entry["point"]]

        for e in scene["supports"]:
            b, fr = node(e, "supports")
            if e["type"] == "pin":
                m.pin(b, fr)
            elif e["type"] == "clamp":
                m.clamp(b, fr)
            else:
                m.slider(b, fr, e["type"][-1])  # slider_x | slider_y
        for e in scene["forces"]:
            m.add_force(*node(e, "forces"), e["value"])
        if not scene["supports"]:
            raise SceneError("[[supports]]: a framework needs at least one support, e.g. "
                             "[[supports]] point = \"b1\" type = \"pin\"")
        # every bar must reach a support through joints (else it floats: a singular system)
        reach = {sim.nodes[e["point"]][0] for e in scene["supports"]}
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


register(FrameworkKind())
