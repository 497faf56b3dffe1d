"""Named designs: ``--design NAME`` on the command line, `design_preset` in code.

A preset fixes every dimension but ``theta_deg``. ``"default"`` is :class:`SPADesign`'s
defaults. ``"large-bending"`` is a PneuNet-like actuator that bends past 90 deg within the
study's 0.6 MPa with the soft NinjaFlex 85A fit (``fea.presets.LARGE_BENDING`` pairs the
two): 0.6 mm side and top walls, chambers 25.4 mm tall on a 3 mm strain-limiting base (a
thinner 1.5 mm base stretched and bent less), 17 chambers on a 7.6 mm pitch over 160 mm.
Measured at theta = 90 and 0.6 MPa (benchmarks/RESULTS.md, "Large bending"): tip rotation
92 / 98 / 109 deg and x travel -47 / -55 / -69 mm at ``MeshSettings(size_mm=6 / 4.5 / 3)``.
NOT mesh-converged: the 0.6 mm walls get one quadratic element through their thickness and
each refinement bends them more (3 mm is 11 % above 4.5 mm in tip travel). At theta = 35 and
145 the tip twists (+-135 deg) more than it bends (10 deg; x travel -9 mm, 6 mm mesh).

>>> design_preset("large-bending", theta_deg=60.0).wall_thickness_mm
0.6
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
        "wall_thickness_mm": 0.6,
        "n_chambers": 17,
        "chamber_gap_mm": 1.6,
        "chamber_height_mm": 25.4,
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
