"""The actuator as a gmsh OpenCASCADE solid: box minus chambers, inner channel and inlet bore."""

from __future__ import annotations

from dataclasses import dataclass

import gmsh

from geometry.design import SPADesign

#: Bounding-box tolerance (mm) for telling outer planar faces from cavity faces. Cavity
#: faces stay >= wall_thickness_mm (validated > 0, ~1 mm) away from every outer face.
_FACE_TOL_MM = 1e-3


@dataclass(frozen=True)
class SolidTags:
    """gmsh entity tags of the built solid (model units: mm).

    Attributes
    ----------
    body : int
        Volume tag of the solid.
    clamp, tip, outer, cavity : tuple of int
        Surface tags: clamped end face (x = 0, with the inlet hole), free end face
        (x = length), the four long outer faces, and every inner face of the cavity.
    """

    body: int
    clamp: tuple[int, ...]
    tip: tuple[int, ...]
    outer: tuple[int, ...]
    cavity: tuple[int, ...]


def build_solid(design: SPADesign) -> SolidTags:
    """Build the solid in the current gmsh model (mm) and classify its boundary faces.

    Parameters
    ----------
    design : SPADesign

    Returns
    -------
    SolidTags
        Requires an initialised gmsh session; the model is synchronised on return.
    """
    occ = gmsh.model.occ
    d = design
    box = occ.addBox(
        0.0, -0.5 * d.width_mm, -0.5 * d.height_mm, d.length_mm, d.width_mm, d.height_mm
    )
    tools = [
        (3, _chamber(foot, d.floor_z_mm, d.chamber_height_mm)) for foot in d.chamber_footprints_mm()
    ]
    x0, x1, y0, y1, z0, z1 = d.channel_box_mm()
    tools.append((3, occ.addBox(x0, y0, z0, x1 - x0, y1 - y0, z1 - z0)))
    tools.append(
        (
            3,
            occ.addCylinder(
                0.0,
                0.0,
                d.inlet_axis_z_mm(),
                d.inlet_length_mm,
                0.0,
                0.0,
                0.5 * d.inlet_diameter_mm,
            ),
        )
    )
    cavity, _ = occ.fuse(tools[:1], tools[1:])
    if len(cavity) != 1:
        raise RuntimeError(f"cavity fused into {len(cavity)} volumes, expected 1")
    body, _ = occ.cut([(3, box)], cavity)
    if len(body) != 1:
        raise RuntimeError(f"solid cut into {len(body)} volumes, expected 1")
    occ.synchronize()
    return _classify(body[0][1], d)


def _chamber(foot, z0: float, height: float) -> int:
    """A parallelogram prism: footprint (4, 2) at ``z0`` extruded by ``height``; volume tag."""
    occ = gmsh.model.occ
    pts = [occ.addPoint(float(x), float(y), z0) for x, y in foot]
    lines = [occ.addLine(a, b) for a, b in zip(pts, pts[1:] + pts[:1], strict=True)]
    surface = occ.addPlaneSurface([occ.addCurveLoop(lines)])
    out = occ.extrude([(2, surface)], 0.0, 0.0, height)
    return next(tag for dim, tag in out if dim == 3)


def _classify(body: int, d: SPADesign) -> SolidTags:
    groups: dict[str, list[int]] = {"clamp": [], "tip": [], "outer": [], "cavity": []}
    for _, tag in gmsh.model.getBoundary([(3, body)], combined=False, oriented=False):
        xmin, ymin, zmin, xmax, ymax, zmax = gmsh.model.getBoundingBox(2, abs(tag))
        flat_x = xmax - xmin < _FACE_TOL_MM
        if flat_x and abs(xmin) < _FACE_TOL_MM:
            groups["clamp"].append(abs(tag))
        elif flat_x and abs(xmin - d.length_mm) < _FACE_TOL_MM:
            groups["tip"].append(abs(tag))
        elif (ymax - ymin < _FACE_TOL_MM and abs(abs(ymin) - 0.5 * d.width_mm) < _FACE_TOL_MM) or (
            zmax - zmin < _FACE_TOL_MM and abs(abs(zmin) - 0.5 * d.height_mm) < _FACE_TOL_MM
        ):
            groups["outer"].append(abs(tag))
        else:
            groups["cavity"].append(abs(tag))
    if len(groups["clamp"]) != 1 or len(groups["tip"]) != 1 or len(groups["outer"]) != 4:
        raise RuntimeError(f"unexpected boundary faces: {groups}")
    return SolidTags(body=body, **{k: tuple(v) for k, v in groups.items()})
