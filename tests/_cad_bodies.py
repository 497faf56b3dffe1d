"""Bodies the CAD-import tests build with gmsh's OpenCASCADE kernel and write as STEP."""

from __future__ import annotations

import gmsh

#: A closed cylindrical cavity in a cylinder along x (mm): length, radii, end walls.
CYL = {"length": 80.0, "radius": 10.0, "cavity": 6.0, "end": 3.0}
#: A bellows (mm): ``n`` hollow discs on a core along x, joined by a channel from the inlet at
#: x = 0, on a strain-limiting strip below (``strip``: width, z from, z to). Walls ``wall`` thick.
BELLOWS = {"n": 5, "disc": 6.0, "gap": 3.0, "radius": 10.0, "core": 6.0, "wall": 1.5,
           "channel": 2.0, "strip": (16.0, -13.0, -9.0)}


def write_step(path, build) -> None:
    """Run ``build()`` (OCC calls) in a fresh gmsh model and write it as STEP to ``path``."""
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("test")
        build()
        gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


def cylinder() -> None:
    """A solid cylinder along x with a closed, centred cylindrical cavity."""
    occ = gmsh.model.occ
    c = CYL
    body = occ.addCylinder(0, 0, 0, c["length"], 0, 0, c["radius"])
    cavity = occ.addCylinder(c["end"], 0, 0, c["length"] - 2 * c["end"], 0, 0, c["cavity"])
    occ.cut([(3, body)], [(3, cavity)])


def bellows() -> None:
    """The :data:`BELLOWS` body: symmetric in y, stiff on the -z side (the strip)."""
    occ = gmsh.model.occ
    b = BELLOWS
    pitch = b["disc"] + b["gap"]
    length = b["n"] * b["disc"] + (b["n"] - 1) * b["gap"]
    width, z0, z1 = b["strip"]
    parts = [(3, occ.addCylinder(i * pitch, 0, 0, b["disc"], 0, 0, b["radius"]))
             for i in range(b["n"])]
    parts += [(3, occ.addCylinder(0, 0, 0, length, 0, 0, b["core"])),
              (3, occ.addBox(0, -width / 2, z0, length, width, z1 - z0))]
    body, _ = occ.fuse(parts[:1], parts[1:])
    w = b["wall"]
    holes = [(3, occ.addCylinder(i * pitch + w, 0, 0, b["disc"] - 2 * w, 0, 0,
                                 b["radius"] - w)) for i in range(b["n"])]
    holes.append((3, occ.addCylinder(0, 0, 0, length - b["disc"] / 2, 0, 0, b["channel"])))
    cavity, _ = occ.fuse(holes[:1], holes[1:])
    occ.cut(body, cavity)


def box() -> None:
    """A solid box: no cavity."""
    gmsh.model.occ.addBox(0, -10, -10, 100, 20, 20)


def sphere() -> None:
    """A hollow sphere: no flat face for a clamp."""
    occ = gmsh.model.occ
    occ.cut([(3, occ.addSphere(0, 0, 0, 20))], [(3, occ.addSphere(0, 0, 0, 15))])
