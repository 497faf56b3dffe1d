"""Actuator bodies from CAD files (geometry.cad_import): STEP, STL and MSH round trips, tagging,
the frame, the cache, and the physics of a body the test builds itself.

The STEP files are written by gmsh from OpenCASCADE solids (tests/_cad_bodies.py): the
parametric design (`geometry.cad.build_solid`), turned or with a peg; a cylinder with a closed
cavity; a bellows of hollow discs on a strain-limiting strip, which must bend toward the strip.
The slow cases solve with the default discretisation (P2, mixed u-p).
"""

from __future__ import annotations

import math
import shutil

import gmsh
import meshio
import numpy as np
import pytest
import trimesh
from _cad_bodies import CYL, bellows, cylinder, write_step

from fea import SolverSettings, solve
from fea.presets import TPU_95A
from geometry import MeshSettings, SPADesign, mesh_design
from geometry.cad import build_solid
from geometry.cad_groups import CADGroupError
from geometry.cad_import import CADBody, CADImportError, CADTransform, import_cad
from geometry.export import write_stl, write_volume_mesh

COARSE = MeshSettings(size_mm=6.0, order=1, wall_size_mm=6.0)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cad")
    f = {"spa": d / "spa.step", "bellows": d / "bellows.step", "closed": d / "closed.step",
         "turned": d / "turned.step", "peg": d / "peg.step"}
    write_step(f["spa"], lambda: build_solid(SPADesign()))
    write_step(f["bellows"], bellows)
    write_step(f["closed"], cylinder)

    def turned():  # the design turned 90 deg about z and moved: its length along y
        tags = build_solid(SPADesign())
        gmsh.model.occ.rotate([(3, tags.body)], 0, 0, 0, 0, 0, 1, math.pi / 2)
        gmsh.model.occ.translate([(3, tags.body)], 5.0, 6.0, 7.0)

    def peg():  # a mounting peg below the inlet sticks out of the clamp face to x = -5
        tags = build_solid(SPADesign())
        stub = gmsh.model.occ.addCylinder(-5, 0, -7, 5, 0, 0, 2.0)
        gmsh.model.occ.fuse([(3, tags.body)], [(3, stub)])

    write_step(f["turned"], turned)
    write_step(f["peg"], peg)
    return f


@pytest.fixture(scope="module")
def parametric():
    return mesh_design(SPADesign(), COARSE)


def _groups(spa) -> dict[str, int]:
    return {name: len(spa.facets(name)) for name in ("clamp", "tip", "cavity", "outer")}


# ---- STEP --------------------------------------------------------------------------------------


def test_step_of_the_design_meshes_like_the_design(files, parametric):
    spa = import_cad(CADBody.from_file(files["spa"]), COARSE)
    assert _groups(spa) == _groups(parametric)  # the same surface mesh, group by group
    assert spa.body_volume_mm3() == pytest.approx(parametric.body_volume_mm3(), rel=1e-9)
    assert spa.cavity_volume_mm3() == pytest.approx(parametric.cavity_volume_mm3(), rel=1e-9)
    np.testing.assert_allclose(spa.tip_centroid_m(), [0.14, 0.0, 0.0], atol=1e-12)
    assert spa.meta["min_sicn"] > 0.1
    assert spa.design.sha256 == spa.meta["cad_hash"]


def test_a_turned_and_moved_step_comes_back_into_the_frame(files, parametric):
    # turned back by -90 deg about z; the translation is undone by the frame (clamp centre)
    body = CADBody.from_file(files["turned"], CADTransform(rotate_deg=(0.0, 0.0, -90.0)))
    spa = import_cad(body, COARSE)
    np.testing.assert_allclose(spa.meta["frame_shift_mm"], [6.0, -5.0, 7.0], atol=1e-9)
    np.testing.assert_allclose(spa.tip_centroid_m(), [0.14, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(spa.facet_centroid_m("clamp")[0], 0.0, atol=1e-12)
    assert spa.body_volume_mm3() == pytest.approx(parametric.body_volume_mm3(), rel=1e-4)


def test_a_4x4_matrix_does_what_rotate_and_translate_do():
    turn = CADTransform(rotate_deg=(0.0, 0.0, 90.0), translate_mm=(1.0, 2.0, 3.0))
    matrix = CADTransform(matrix=(0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1))
    np.testing.assert_allclose(turn.affine(), matrix.affine(), atol=1e-15)
    assert CADTransform(units="m").affine()[0, 0] == 1e3
    with pytest.raises(CADImportError, match="either matrix or rotate_deg"):
        CADTransform(rotate_deg=(0, 0, 1), matrix=tuple(np.eye(4).ravel()))
    with pytest.raises(CADImportError, match="invertible"):
        CADTransform(matrix=tuple(np.zeros(16)))


def test_a_peg_beyond_the_clamp_face_needs_the_clamp_plane(files, parametric):
    body = CADBody.from_file(files["peg"])
    with pytest.raises(CADGroupError, match=r"no cavity found.*clamp face"):
        import_cad(body, COARSE)  # the clamp is the peg's end at x = -5: the inlet is outside
    spa = import_cad(CADBody.from_file(files["peg"], clamp_x_mm=0.0), COARSE)
    assert spa.cavity_volume_mm3() == pytest.approx(parametric.cavity_volume_mm3(), rel=1e-3)
    assert spa.points_m[:, 0].min() == pytest.approx(-0.005)  # the peg, behind the clamp


def test_a_closed_cavity_is_found_and_its_volume_is_the_cylinder(files):
    spa = import_cad(CADBody.from_file(files["closed"]), MeshSettings(size_mm=3.0, order=1))
    c = CYL
    exact = math.pi * c["cavity"] ** 2 * (c["length"] - 2 * c["end"])
    assert spa.cavity_volume_mm3() == pytest.approx(exact, rel=0.04)  # 3 mm chords: -2.9 %
    # the tets fill exactly the space between the outside and the closed cavity
    outside = trimesh.Trimesh(spa.points_m, np.concatenate(
        [spa.facets(n) for n in ("clamp", "tip", "outer")]), process=False)
    assert outside.is_watertight
    assert spa.body_volume_mm3() + spa.cavity_volume_mm3() == pytest.approx(
        outside.volume * 1e9, rel=1e-12)
    np.testing.assert_allclose(spa.tip_centroid_m(), [0.08, 0.0, 0.0], atol=1e-6)


def test_user_planes_pick_the_faces_and_must_keep_the_tip_beyond_the_clamp(files):
    with pytest.raises(CADGroupError, match=r"no tip face found.*--tip-plane x=VALUE"):
        import_cad(CADBody.from_file(files["spa"], tip_x_mm=70.0), COARSE)
    with pytest.raises(CADGroupError, match=r"tip face .* beyond the clamp face.*0,0,180"):
        import_cad(CADBody.from_file(files["spa"], clamp_x_mm=140.0, tip_x_mm=0.0), COARSE)


def test_the_cache_key_is_the_content_the_transform_and_the_settings(files, tmp_path):
    body = CADBody.from_file(files["spa"])
    first = import_cad(body, COARSE, cache_dir=tmp_path)
    copy = shutil.copy(files["spa"], tmp_path / "copy.step")  # same content, other path
    again = import_cad(CADBody.from_file(copy), COARSE, cache_dir=tmp_path)
    assert not first.meta["cache_hit"] and again.meta["cache_hit"]
    np.testing.assert_array_equal(first.tetra, again.tetra)
    moved = CADBody.from_file(files["spa"], CADTransform(translate_mm=(0.0, 0.0, 1.0)))
    assert moved.content_hash() != body.content_hash()
    finer = import_cad(body, MeshSettings(size_mm=5.0, order=1), cache_dir=tmp_path)
    assert not finer.meta["cache_hit"]


# ---- STL and MSH -------------------------------------------------------------------------------


def test_stl_round_trip(parametric, tmp_path):
    write_stl(parametric, tmp_path / "spa.stl")  # mm
    spa = import_cad(CADBody.from_file(tmp_path / "spa.stl"), COARSE)
    assert spa.body_volume_mm3() == pytest.approx(parametric.body_volume_mm3(), rel=1e-3)
    assert spa.cavity_volume_mm3() == pytest.approx(parametric.cavity_volume_mm3(), rel=1e-3)
    np.testing.assert_allclose(spa.tip_centroid_m(), [0.14, 0.0, 0.0], atol=1e-9)
    clamp = spa.points_m[np.unique(spa.facets("clamp"))]
    np.testing.assert_allclose(clamp[:, 0], 0.0, atol=1e-12)


def test_an_open_stl_is_refused(parametric, tmp_path):
    points, faces = parametric.boundary_surface_m()
    trimesh.Trimesh(points * 1e3, faces[1:], process=False).export(tmp_path / "open.stl")
    with pytest.raises(CADImportError, match=r"open.stl: the STL surface is not closed"):
        import_cad(CADBody.from_file(tmp_path / "open.stl"), COARSE)


def test_msh_round_trip_keeps_the_mesh_and_its_named_groups(parametric, tmp_path):
    write_volume_mesh(parametric, tmp_path / "spa.msh")  # metres, named physical groups
    spa = import_cad(CADBody.from_file(tmp_path / "spa.msh", CADTransform(units="m")))
    np.testing.assert_allclose(spa.points_m, parametric.points_m, atol=1e-15)
    np.testing.assert_array_equal(spa.tetra, parametric.tetra)
    for name in ("clamp", "tip", "cavity", "outer"):
        a = np.sort(np.sort(spa.facets(name), axis=1), axis=0)
        np.testing.assert_array_equal(a, np.sort(np.sort(parametric.facets(name), axis=1),
                                                 axis=0))


def test_msh_without_names_is_tagged_from_its_geometry(parametric, tmp_path):
    bare = meshio.Mesh(parametric.points_m * 1e3, [("tetra", parametric.tetra)])
    meshio.write(tmp_path / "bare.msh", bare, file_format="gmsh22")
    spa = import_cad(CADBody.from_file(tmp_path / "bare.msh"))
    assert _groups(spa) == _groups(parametric)
    assert spa.cavity_volume_mm3() == pytest.approx(parametric.cavity_volume_mm3(), rel=1e-9)


def test_unknown_and_unreadable_files(files, tmp_path):
    with pytest.raises(CADImportError, match=r"spa.step: a STEP file declares its own unit"):
        CADBody.from_file(files["spa"], CADTransform(units="m"))
    (tmp_path / "a.obj").write_text("v 0 0 0\n")
    with pytest.raises(CADImportError, match=r"a.obj: unknown CAD file kind '.obj'"):
        CADBody.from_file(tmp_path / "a.obj")
    (tmp_path / "bad.step").write_text("not a step file\n")
    with pytest.raises(CADImportError, match=r"bad.step: not a readable STEP file"):
        import_cad(CADBody.from_file(tmp_path / "bad.step"), COARSE)
    with pytest.raises(OSError):
        CADBody.from_file(tmp_path / "missing.step")


# ---- physics (slow: the default P2 mixed discretisation) --------------------------------------


@pytest.mark.slow
def test_bellows_bends_toward_its_strip_and_more_with_pressure(files):
    spa = import_cad(CADBody.from_file(files["bellows"]), MeshSettings(size_mm=6.0))
    result = solve(spa, TPU_95A, np.array([0.1, 0.2, 0.3, 0.4]) * 1e6, settings=SolverSettings())
    assert result.converged, result.summary()
    travel = (result.tip_m - result.reference_tip_m) * 1e3
    assert np.all(travel[:, 2] < 0.0) and np.all(travel[:, 0] > 0.0)  # down to the strip
    assert np.all(np.diff(np.linalg.norm(travel, axis=1)) > 0.0)  # grows with the pressure
    assert np.all(np.abs(travel[:, 1]) < 0.02 * np.abs(travel[:, 2]))  # symmetric in y


@pytest.mark.slow
def test_design_file_step_and_material_file_give_the_parametric_curve(tmp_path):
    """Issue 16's round trip: a design file, the STEP of that design, a material file."""
    import json

    from fea import ResponseCurve
    from fea.material_file import material_record
    from geometry.design_file import read_design, write_design
    from studies import cli

    design = write_design(SPADesign(theta_deg=60.0, n_chambers=10), tmp_path / "spa.json")
    step = tmp_path / "spa.step"
    write_step(step, lambda: build_solid(read_design(design)))
    material = tmp_path / "tpu.json"
    material.write_text(json.dumps(material_record(TPU_95A, density_kg_m3=1210.0)))
    # the default mesh (4 mm, P2): gmsh triangulates a few faces of the STEP differently, and
    # at 6 mm that mesh noise alone is 0.8 % of travel here (benchmarks/RESULTS.md)
    common = ["--material", str(material), "--pmax", "0.6", "--no-vtu", "--mesh-cache",
              str(tmp_path / "meshes")]
    assert cli.main(["fea", "--design", str(design), "--out", str(tmp_path / "param"),
                     *common]) == 0
    assert cli.main(["fea", "--cad", str(step), "--out", str(tmp_path / "cad"), *common]) == 0
    param = ResponseCurve.load(tmp_path / "param" / "tip_curve.parquet")
    cad = ResponseCurve.load(tmp_path / "cad" / "tip_curve.parquet")
    np.testing.assert_array_equal(cad.pressures_mpa, param.pressures_mpa)
    travel = np.linalg.norm(param.tip_mm[-1] - param.tip_mm[0])
    assert travel > 10.0
    assert np.linalg.norm(cad.tip_mm - param.tip_mm, axis=1).max() < 0.005 * travel
    assert cad.meta["design"]["sha256"] == CADBody.from_file(step).sha256
    assert cad.meta["material"] == param.meta["material"]
