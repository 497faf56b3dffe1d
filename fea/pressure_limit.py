"""The highest pressure a design is solved to: where the chamber walls leave the material's
validated range.

A wall of thickness ``t`` closing a chamber of free span ``2 r`` carries, as a membrane, the
stress ``sigma = p r / t``. The Mooney-Rivlin constants are fitted and required stable up to
the stretch ``STABLE_STRETCH_RANGE[1]`` (2.0); above the pressure at which ``sigma`` reaches
the material's uniaxial true stress at that stretch the walls are strained beyond what the
material law was fitted and checked on, and a solution is an extrapolation of the material
law (issue 14 found the default design's tip folded over to z = +96 mm at 40 MPa).
The span is the chamber width perpendicular to its walls, ``chamber_width * sin(theta)``; the
walls are ``wall_thickness``. For the default design and `fea.TPU_95A` the limit is 4.2 MPa at
theta = 90 deg, 7x the 0.6 MPa of the source study; at 0.6 MPa the estimate gives a wall
stress of 1.8 MPa (uniaxial stretch 1.08).

>>> from geometry import SPADesign
>>> from fea.presets import TPU_95A
>>> round(max_pressure_mpa(SPADesign(theta_deg=90.0), TPU_95A), 1)
4.2
"""

from __future__ import annotations

import math

from fea.errors import LoadRangeError
from fea.material import STABLE_STRETCH_RANGE, MooneyRivlin

__all__ = ["check_pressure", "max_pressure_mpa"]


def max_pressure_mpa(design, material: MooneyRivlin) -> float:
    """Pressure (MPa) at which the membrane stress of the thinnest chamber wall reaches the
    material's uniaxial true stress at the top of its stable stretch range (module doc).

    Parameters
    ----------
    design : geometry.SPADesign
    material : MooneyRivlin
    """
    half_span_mm = 0.5 * design.chamber_width_mm * math.sin(math.radians(design.theta_deg))
    stretch = STABLE_STRETCH_RANGE[1]
    sigma_mpa = float(material.uniaxial_true_stress_pa(stretch)) * 1e-6
    return sigma_mpa * design.wall_thickness_mm / half_span_mm


def check_pressure(p_max_mpa: float, design, material: MooneyRivlin, *,
                   flag: str = "p_max_mpa") -> None:
    """Raise :class:`LoadRangeError` unless ``0 < p_max_mpa <= max_pressure_mpa``; ``flag``
    names the input in the message."""
    limit = max_pressure_mpa(design, material)
    if not 0.0 < p_max_mpa <= limit:
        raise LoadRangeError(
            f"{flag} {p_max_mpa:g} MPa is outside (0, {limit:.3g}] MPa for this design at "
            f"theta = {design.theta_deg:g} deg: above {limit:.3g} MPa the membrane stress in "
            f"its {design.wall_thickness_mm:g} mm walls passes the material's stress at stretch "
            f"{STABLE_STRETCH_RANGE[1]:g}, the end of the range its constants were fitted and "
            "checked on (a solution there extrapolates the material law; at 40 MPa the tip "
            "folds over); use a lower pressure")
