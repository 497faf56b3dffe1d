"""PNG drawing of any meshed body (e.g. one read from CAD): its facets projected on x-y and x-z."""

from __future__ import annotations

from pathlib import Path

from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from geometry.spamesh import SPAMesh, _linear_triangles
from geometry.store import atomic_write

#: Fill of each facet group's projection; the cavity is drawn over the body.
_STYLE = {"outer": ("#d9e6f2", 1.0), "clamp": ("#1f3b57", 1.0), "tip": ("#2e86c1", 1.0),
          "cavity": ("#c0392b", 0.15)}


def plot_body(spa: SPAMesh, path: str | Path, *, title: str) -> None:
    """Write a PNG with the top view (x-y) and the side view (x-z), lengths in mm.

    The projections of the facet groups are filled: body light blue, clamp face dark, tip
    face blue, cavity translucent red.
    """
    fig = Figure(figsize=(10, 5.2))  # no pyplot: no global backend state
    top, side = fig.subplots(2, 1, sharex=True)
    points_mm = spa.points_m * 1e3
    for ax, axis in ((top, 1), (side, 2)):
        for name, (colour, alpha) in _STYLE.items():
            tris = _linear_triangles(spa.facets(name))
            ax.add_collection(PolyCollection(points_mm[tris][:, :, [0, axis]], facecolors=colour,
                                             edgecolors="none", alpha=alpha))
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_ylabel(f"{'xyz'[axis]} (mm)")
    top.set_title(f"{title}: top view (x-y); red: cavity")
    side.set_title("side view (x-z)")
    side.set_xlabel("x (mm), clamped face at x = 0")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=130, format="png"))
