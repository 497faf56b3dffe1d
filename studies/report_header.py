"""What a study report says it measured: the data source, the bench profile, the mode and the
FEA's mesh.

- :func:`header`: the Markdown lines at the top of ``report.md``;
- :func:`data_note`: the same in one line, the title of every figure.

The recordings' metadata (``meta``: ``path``, ``source``, ``synthetic``, ``bench_profile``)
is what :func:`studies.study_sources.load_experiment` read. Synthetic recordings are named
as such everywhere; ``experiment`` is reserved for real ones
(:func:`studies.study_sources.recordings_source`).

>>> data_note({"path": "b.parquet", "source": "bench", "synthetic": True}, "quick")
'QUICK mode; data: SYNTHETIC (virtual bench, default profile), b.parquet'
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from studies.generalisation import GeneralisationConfig

__all__ = ["DEFAULT_MESH_ERROR", "PROFILES", "bench_profile", "data_note", "fea_line", "header"]

#: The default design's default mesh against finer ones (`spatwin mesh-convergence`,
#: benchmarks/RESULTS.md "Mesh convergence as a command" and "Edge refinement converges the
#: slanted design").
DEFAULT_MESH_ERROR = ("within 2 % of every finer mesh at theta = 90 deg (0.2-0.6 MPa), but "
                      "3.4-6.5 % (0.1-0.6 MPa) from an edge-graded series converged within "
                      "0.7 % at theta = 35 deg, and 4.0-7.1 % at 145 deg (the tip's direction: "
                      "the sharp chamber corners)")

#: What each bench profile builds into its recordings (the header says it).
PROFILES = {
    "default": "the nominal FEA warped the same way at every angle (one stiffness ratio and "
               "one pressure nonlinearity), with hysteresis, settling, creep and camera noise",
    "hard": "the default bench plus per-print variation (each angle its own stiffness and "
            "offset), Mullins-type softening over the first cycles, rate-dependent settling "
            "and a camera calibration bias",
}


def bench_profile(meta: dict) -> str | None:
    """The bench profile of synthetic recordings (``default`` if unrecorded); None if real."""
    if not meta.get("synthetic") and meta.get("source") != "bench":
        return None
    return str(meta.get("bench_profile") or "default")


def data_note(meta: dict, mode: str | None) -> str:
    """One line on the mode and where the recordings came from, for figure titles."""
    profile = bench_profile(meta)
    kind = "recorded (real)" if profile is None else \
        f"SYNTHETIC (virtual bench, {profile} profile)"
    run = f"{mode.upper()} mode; " if mode else ""
    return f"{run}data: {kind}, {Path(str(meta.get('path'))).name}"


def header(meta: dict, cfg: GeneralisationConfig) -> str:
    """The report's header lines (Markdown): data, bench profile, mode and what it cuts."""
    from studies.study_sources import recordings_source

    profile = bench_profile(meta)
    where = f"`{meta.get('path')}`, source `{recordings_source(meta)}`"
    if profile is None:
        data = f"recorded: real recordings of an actuator ({where})"
        bench = "none (real recordings)"
    else:
        data = (f"SYNTHETIC: recordings of the virtual bench ({where}), made from the FEA; "
                "no real actuator was measured")
        bench = f"{profile}: {PROFILES.get(profile, 'not a shipped profile')}"
    about = cfg.description or "Train on the printed angles, score on angles never seen."
    if cfg.mode is None:
        mode = f"not stated in {cfg.config_file or 'the configuration'}. {about}"
    else:
        mode = f"{cfg.mode.upper()}. {about}"
    return (f"- **Data**: {data}.\n- **Bench profile**: {bench}.\n- **Mode**: {mode}\n"
            f"- **FEA mesh**: {fea_line(cfg)}\n")


def fea_line(cfg: GeneralisationConfig) -> str:
    """The FEA mesh of the study and what is known of its discretisation error."""
    from geometry import MeshSettings, SPADesign

    m = cfg.mesh
    wall = "" if m.wall_size_mm is None else f", {m.wall_size_mm:g} mm on the cavity walls"
    edge = "" if m.edge_size_mm is None else f", {m.edge_size_mm:g} mm at the cavity's edges"
    what = f"{m.size_mm:g} mm P{m.order} tetrahedra{wall}{edge}"
    if m == MeshSettings() and cfg.design in (None, SPADesign()):
        return f"{what}, the default design's default mesh: {DEFAULT_MESH_ERROR}."
    return (f"{what}; its discretisation error is not measured here (`spatwin "
            "mesh-convergence` measures it at an angle).")
