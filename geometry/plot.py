"""PNG drawing of an :class:`SPADesign`: top and side view of the body with the cavity outline."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from geometry.design import SPADesign
from geometry.store import atomic_write

_BODY = {"facecolor": "#d9e6f2", "edgecolor": "#1f3b57", "linewidth": 1.2}
_CAVITY = {"facecolor": "white", "edgecolor": "#c0392b", "linewidth": 1.0}


def plot_design(design: SPADesign, path: str | Path, *, title: str | None = None) -> None:
    """Write a PNG with the top view (x-y) and side view (x-z), lengths in mm.

    The body is shaded; the cavity (chambers, inner channel, inlet bore) is outlined in red.
    The side view shows the chambers' and the channel's z extent (their y = 0 section).
    """
    d = design
    fig = Figure(figsize=(10, 5.2))  # no pyplot: no global backend state
    top, side = fig.subplots(2, 1, sharex=True)
    x0, x1, y0, y1, z0, z1 = d.channel_box_mm()
    r = 0.5 * d.inlet_diameter_mm

    top.add_patch(Rectangle((0, -d.width_mm / 2), d.length_mm, d.width_mm, **_BODY))
    for foot in d.chamber_footprints_mm():
        top.add_patch(Polygon(foot, closed=True, **_CAVITY))
    top.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, **_CAVITY))
    top.add_patch(Rectangle((0, -r), d.inlet_length_mm, 2 * r, **_CAVITY))
    top.set_ylabel("y (mm)")
    top.set_title(title or f"SPA theta = {d.theta_deg:g} deg: top view (x-y)")

    side.add_patch(Rectangle((0, -d.height_mm / 2), d.length_mm, d.height_mm, **_BODY))
    w = 0.5 * d.chamber_width_mm
    for c in d.chamber_centres_mm():
        side.add_patch(Rectangle((c - w, d.floor_z_mm), 2 * w, d.chamber_height_mm, **_CAVITY))
    side.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, **_CAVITY))
    zc = d.inlet_axis_z_mm()
    side.add_patch(Rectangle((0, zc - r), d.inlet_length_mm, 2 * r, **_CAVITY))
    side.add_patch(Circle((0, zc), 0.6, color="#c0392b"))
    side.axhline(-d.height_mm / 2 + d.base_thickness_mm, color="#1f3b57", lw=0.6, ls="--")
    side.set_xlabel("x (mm), clamped end at x = 0")
    side.set_ylabel("z (mm)")
    side.set_title("side view (x-z) at y = 0; dashed: top of the strain-limiting base")

    pad = 3.0
    for ax, half in ((top, d.width_mm / 2), (side, d.height_mm / 2)):
        ax.set_aspect("equal")
        ax.set_xlim(-pad, d.length_mm + pad)
        ax.set_ylim(-half - pad, half + pad)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=130, format="png"))
