"""Named designs: ``--design NAME`` on the command line, `design_preset` in code.

A preset fixes every dimension but ``theta_deg``. ``"default"`` is :class:`SPADesign`'s
defaults. ``"large-bending"`` is a long PneuNet-like actuator made to bend past 90 deg with the
soft NinjaFlex 85A fit at its own maximum pressure (``fea.presets``: ``DESIGN_MATERIALS`` and
``DESIGN_P_MAX_MPA`` pair it with TPU_85A_NINJAFLEX and 0.7 MPa, inside the wall-stress
limit of `fea.pressure_limit`, 3.97 MPa at theta = 90): 266 x 20 x 30 mm, 1.0 mm side and
top walls, 30 chambers 6 x 18 x 25 mm on an 8 mm pitch (2 mm walls between them) over a
3 mm strain-limiting base. Why so long: the bend of these walls grows faster than linearly
with the pressure (the chamber walls balloon), and the mesh error grows with it (H10's
16-chamber, 160 mm version needed 1.1 MPa for 90 deg and its tip travel changed 4.4 % under
wall refinement). 30 chambers reach 90 deg at 0.7 MPa: at theta = 90 the tip turns 92 deg
and moves x -82 mm, z -190 mm, no inverted element, and the default 4 mm mesh is within
1.6 % of an edge-graded 4:2:1.41 mesh (725k DOFs) at every level. At theta = 35 and 145 the
tip twists (137 deg) instead of bending; there the chambers' acute edges need graded
elements: a ``MeshSettings(wall_size_mm=4, edge_size_mm=2)`` mesh is within 0.94 % of a
4:2:1.41 one, and the default 4 mm mesh is 1.7-5.6 % off (benchmarks/RESULTS.md, "Large
bending at theta = 35 / 145 mesh-converged on edge-graded meshes").

>>> design_preset("large-bending", theta_deg=60.0).wall_thickness_mm
1.0
>>> design_preset("default") == SPADesign()
True
"""

from __future__ import annotations

import difflib

from geometry.design import SPADesign
from geometry.errors import DesignError

__all__ = ["DESIGN_PRESETS", "design_preset"]

#: Preset name -> the :class:`SPADesign` fields it sets (all but ``theta_deg``).
DESIGN_PRESETS: dict[str, dict[str, float]] = {
    "default": {},
    "large-bending": {
        "length_mm": 266.0,
        "height_mm": 30.0,
        "base_thickness_mm": 3.0,
        "wall_thickness_mm": 1.0,
        "n_chambers": 30,
        "chamber_gap_mm": 2.0,
        "chamber_height_mm": 25.0,
    },
}


def design_preset(name: str, theta_deg: float = 90.0, **overrides: float) -> SPADesign:
    """The preset design ``name`` at ``theta_deg`` (deg), with optional field ``overrides``.

    Raises
    ------
    DesignError
        For an unknown name (the message lists the presets) or an infeasible design.
    """
    if name not in DESIGN_PRESETS:
        close = difflib.get_close_matches(name, DESIGN_PRESETS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise DesignError(f"unknown design preset {name!r}{hint}; presets: "
                          f"{', '.join(DESIGN_PRESETS)}")
    return SPADesign(theta_deg=theta_deg, **{**DESIGN_PRESETS[name], **overrides})
