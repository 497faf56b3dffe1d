"""Analytic (CAD) volumes of an :class:`~geometry.design.SPADesign`, in mm^3."""

from __future__ import annotations

import math

import numpy as np

from geometry.design import SPADesign
from geometry.polygon import clip_convex, polygon_area


def cad_cavity_volume_mm3(design: SPADesign) -> float:
    """Exact volume of the cavity: chambers + inner channel + inlet bore, overlaps counted once.

    The chambers (parallelogram prisms) are disjoint; the channel overlaps each chamber over
    the intersection of their top-view polygons (exact convex clipping) times the channel
    height; the bore ends where the channel starts.
    """
    x0, x1, y0, y1, _, _ = design.channel_box_mm()
    channel = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    feet = design.chamber_footprints_mm()
    overlap = sum(polygon_area(clip_convex(channel, foot)) for foot in feet)
    chambers = design.n_chambers * design.chamber_width_mm * design.chamber_span_mm
    chambers *= design.chamber_height_mm
    channel_v = (polygon_area(channel) - overlap) * design.channel_height_mm
    inlet = math.pi * 0.25 * design.inlet_diameter_mm**2 * design.inlet_length_mm
    return float(chambers + channel_v + inlet)


def cad_body_volume_mm3(design: SPADesign) -> float:
    """Exact volume of the solid: outer box minus the cavity."""
    box = design.length_mm * design.width_mm * design.height_mm
    return float(box - cad_cavity_volume_mm3(design))
