"""Edge refinement (`geometry.MeshSettings.edge_size_mm`): graded elements at the cavity's
edges, its estimate, its keys, and its series in ``spatwin mesh-convergence``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from geometry import MeshSettings, SPADesign, mesh_design
from geometry.cad_body import CADBody
from geometry.cad_import import import_cad
from geometry.errors import MeshTooLargeError
from geometry.estimate import cavity_edge_length_mm, check_mesh_size, estimate_n_tets
from geometry.export import write_stl
from geometry.hashing import fields_hash
from studies import cli
from studies.commands.mesh_convergence import _label, mesh_list

COARSE = MeshSettings(size_mm=8.0, order=1)
EDGED = dataclasses.replace(COARSE, edge_size_mm=3.0)


@pytest.fixture(scope="module")
def meshes():
    design = SPADesign(theta_deg=35)
    return design, mesh_design(design, COARSE), mesh_design(design, EDGED)


@pytest.mark.parametrize("value", [0, -1.0, float("inf"), True])
def test_a_bad_edge_size_names_the_field(value):
    with pytest.raises(ValueError, match="edge_size_mm must be None or finite and > 0"):
        MeshSettings(edge_size_mm=value)


def test_the_keys_of_meshes_without_edges_are_as_before_the_field():
    plain = dataclasses.asdict(MeshSettings(wall_size_mm=2.0))
    del plain["edge_size_mm"]
    assert MeshSettings(wall_size_mm=2.0).content_hash() == fields_hash("MeshSettings", plain)
    assert EDGED.content_hash() != COARSE.content_hash()
    assert dataclasses.replace(EDGED, edge_size_mm=2.0).content_hash() != EDGED.content_hash()


def test_an_edge_size_at_or_above_the_wall_size_refines_nothing():
    assert MeshSettings(edge_size_mm=4.0).edge_size_for(SPADesign()) is None
    assert MeshSettings(wall_size_mm=2.0, edge_size_mm=3.0).edge_size_for(SPADesign()) is None
    assert MeshSettings(wall_size_mm=2.0, edge_size_mm=1.0).edge_size_for(SPADesign()) == 1.0


def _shortest_edges_mm(spa) -> np.ndarray:
    """Each tetrahedron's shortest edge, mm."""
    pts, tets = spa.mesh.points * 1e3, spa.mesh.cells[0].data
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    return np.min([np.linalg.norm(pts[tets[:, a]] - pts[tets[:, b]], axis=1)
                   for a, b in pairs], axis=0)


def test_elements_at_the_cavity_edges_are_graded_to_the_edge_size(meshes):
    design, plain, edged = meshes
    assert edged.meta["edge_size_mm"] == 3.0 and "edge_size_mm" not in plain.meta
    assert edged.meta["n_tets"] > 2 * plain.meta["n_tets"]
    short_plain, short = _shortest_edges_mm(plain), _shortest_edges_mm(edged)
    assert np.median(short) < 0.8 * np.median(short_plain)
    assert (short <= 1.5 * EDGED.edge_size_mm).sum() > 3 * (short_plain <= 4.5).sum()
    # the estimate counts them, from above (module doc of geometry.estimate)
    estimate = estimate_n_tets(design, EDGED.size_mm, None, EDGED.edge_size_mm)
    assert edged.meta["n_tets"] <= estimate <= 3 * edged.meta["n_tets"]


def test_the_edge_length_of_the_default_design():
    # 13 parallelogram chambers of 12 edges, the channel and the inlet bore: 3.08 m
    assert cavity_edge_length_mm(SPADesign(theta_deg=35)) == pytest.approx(3084, rel=0.01)


def test_a_too_fine_edge_size_is_refused_by_name():
    with pytest.raises(MeshTooLargeError, match=r"edge size 0.1 mm gives about .* tetrahedra"):
        check_mesh_size(SPADesign(), 4.0, None, 1_000_000, edge_size_mm=0.1)


def test_an_stl_body_is_graded_at_its_discrete_edges(meshes, tmp_path):
    _, plain, _ = meshes
    write_stl(plain, tmp_path / "spa.stl")
    body = CADBody.from_file(tmp_path / "spa.stl")
    coarse = import_cad(body, COARSE)
    edged = import_cad(body, EDGED, max_elements=10_000_000)
    assert edged.meta["n_tets"] > 2 * coarse.meta["n_tets"]
    with pytest.raises(MeshTooLargeError, match="edge size 3 mm"):
        import_cad(body, EDGED, max_elements=1000)


def test_a_series_takes_an_edge_size_per_mesh():
    meshes = mesh_list("4:2:1.41,4:2:1, 4")
    assert meshes == [(4.0, 2.0, 1.41), (4.0, 2.0, 1.0), (4.0, None, None)]
    assert [_label(m) for m in meshes] == ["4:2:1.41", "4:2:1", "4"]


def test_geometry_meshes_with_an_edge_size(meshes, tmp_path, capsys):
    assert cli.main(["geometry", "--theta", "35", "--mesh-size", "8", "--order", "1",
                     "--edge-size", "3", "--out", str(tmp_path / "spa")]) == 0
    assert f"tets {meshes[2].meta['n_tets']} " in capsys.readouterr().out  # EDGED's mesh
    assert cli.main(["geometry", "--edge-size", "0", "--out", str(tmp_path / "x.vtu")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--edge-size" in err and "\n" not in err
