"""Parametric slanted-chamber soft pneumatic actuators: design, CAD, tetrahedral mesh.

>>> from geometry import SPADesign, MeshSettings, mesh_design, cad_body_volume_mm3
>>> d = SPADesign(theta_deg=60.0)
>>> m = mesh_design(d, MeshSettings(size_mm=6.0, order=1, wall_size_mm=6.0))
>>> sorted(m.facet_names)
['cavity', 'clamp', 'outer', 'tip']
>>> bool(abs(m.body_volume_mm3() / cad_body_volume_mm3(d) - 1.0) < 0.01)
True
>>> [round(float(v), 6) for v in m.tip_centroid_m()]
[0.14, 0.0, 0.0]

Your own body, from a STEP, STL or MSH file (`geometry.cad_import`), tagged the same way:

>>> import pathlib, tempfile
>>> from geometry import CADBody, CADTransform, import_cad
>>> from geometry.export import write_volume_mesh
>>> path = pathlib.Path(tempfile.mkdtemp()) / "spa.msh"
>>> write_volume_mesh(m, path)  # in metres
>>> body = import_cad(CADBody.from_file(path, CADTransform(units="m")))
>>> sorted(body.facet_names), [round(float(v), 6) for v in body.tip_centroid_m()]
(['cavity', 'clamp', 'outer', 'tip'], [0.14, 0.0, 0.0])
"""

from geometry.cad_import import CADBody, CADMesh, CADTransform, import_cad
from geometry.design import THETA_RANGE_DEG, SPADesign
from geometry.meshing import MeshSettings, cache_key, mesh_design
from geometry.presets import DESIGN_PRESETS, design_preset
from geometry.spamesh import SPAMesh
from geometry.volumes import cad_body_volume_mm3, cad_cavity_volume_mm3

__all__ = [
    "DESIGN_PRESETS",
    "CADBody",
    "CADMesh",
    "CADTransform",
    "THETA_RANGE_DEG",
    "MeshSettings",
    "SPADesign",
    "SPAMesh",
    "cad_body_volume_mm3",
    "cache_key",
    "cad_cavity_volume_mm3",
    "design_preset",
    "import_cad",
    "mesh_design",
]
