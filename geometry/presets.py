"""Named designs: ``--design NAME`` on the command line, `design_preset` in code.

A preset fixes every dimension but ``theta_deg``. ``"default"`` is :class:`SPADesign`'s
defaults. ``"large-bending"`` is a PneuNet-like actuator made to bend past 90 deg with the
soft NinjaFlex 85A fit at its own maximum pressure (``fea.presets``: ``DESIGN_MATERIALS`` and
``DESIGN_P_MAX_MPA`` pair it with TPU_85A_NINJAFLEX and 1.1 MPa, inside the wall-stress
limit of `fea.pressure_limit`, 3.97 MPa at theta = 90): 160 x 20 x 30 mm, 1.0 mm side and
top walls (the default design's, where H3's 0.6 mm walls got one element through their
thickness), 16 chambers 6 x 18 x 25 mm on an 8 mm pitch (2 mm walls between them) over a
3 mm strain-limiting base. Measured at theta = 90 and 1.1 MPa (benchmarks/RESULTS.md,
"Large bending with 1.0 mm walls"): tip rotation 102 / 113 deg and x travel -58 / -72 mm at
``MeshSettings(size_mm=6 / 4)``, no inverted element. NOT mesh-converged within 2 %: tip travel
changes 10.4 % from 6 to 4 mm and 4.4 % from 4 mm to 4 mm with 2 mm wall elements (bend 118
deg); the bend grows faster than linearly with the pressure (38 deg at 0.6 MPa, 93 at 1.0) and
the mesh difference with it. At theta = 35 and 145 the tip twists (147 deg at 1.0 MPa) and
the solve stalls at 1.09 MPa, short of p_max.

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
        "length_mm": 160.0,
        "height_mm": 30.0,
        "base_thickness_mm": 3.0,
        "wall_thickness_mm": 1.0,
        "n_chambers": 16,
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
