"""Geometry: design validation and hashing, CAD volumes, tetra meshes, exports, cache."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import meshio
import numpy as np
import pytest
import trimesh

from geometry import (
    MeshSettings,
    SPADesign,
    cad_body_volume_mm3,
    cad_cavity_volume_mm3,
    mesh_design,
)
from geometry.errors import DesignError
from geometry.export import REGION_IDS, write_stl, write_volume_mesh
from geometry.orientation import tet_signed_volumes

#: Stated mesh-quality bound: gmsh minSICN (1 = regular tet, <= 0 = inverted) of every tet.
MIN_SICN = 0.1
COARSE = MeshSettings(size_mm=6.0, order=1, wall_size_mm=6.0)  # no wall field: fast
VTK_TET10_EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]
VTK_TRI6_EDGES = [(0, 1), (1, 2), (2, 0)]


@pytest.fixture(scope="module")
def meshes():
    """Coarse linear meshes at mirror-image angles (meshed once per module)."""
    return {t: mesh_design(SPADesign(theta_deg=t), COARSE) for t in (60.0, 120.0)}


@pytest.fixture(scope="module")
def quadratic():
    """Quadratic mesh with wall refinement (2 mm on the cavity walls)."""
    return mesh_design(
        SPADesign(theta_deg=35.0), MeshSettings(size_mm=6.0, order=2, wall_size_mm=2.0)
    )


# ---- design ----------------------------------------------------------------------------------


@pytest.mark.parametrize("theta", np.arange(35.0, 145.1, 5.0))
def test_defaults_feasible_at_every_study_angle(theta):
    d = SPADesign(theta_deg=float(theta))
    assert d.end_margin_mm >= d.wall_thickness_mm
    assert d.chamber_gap_mm * np.sin(np.radians(theta)) >= d.wall_thickness_mm


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"theta_deg": 10.0}, r"theta_deg must be in \[35, 145\] deg .*, got 10.0"),
        ({"theta_deg": 34.9}, r"theta_deg must be in \[35, 145\] deg .*, got 34.9"),
        ({"theta_deg": 145.1}, r"theta_deg must be in \[35, 145\] deg .*, got 145.1"),
        ({"length_mm": -1.0}, r"length_mm must be finite and > 0 mm, got -1.0"),
        ({"width_mm": "20"}, r"width_mm must be a number, got '20'"),
        ({"height_mm": float("nan")}, r"height_mm must be finite"),
        ({"n_chambers": 0}, r"n_chambers must be an integer >= 1, got 0"),
        ({"n_chambers": 2.5}, r"n_chambers must be an integer >= 1, got 2.5"),
        ({"wall_thickness_mm": 10.5}, r"wall_thickness_mm must be < width_mm / 2 = 10"),
        ({"chamber_height_mm": 16.5}, r"chamber_height_mm must be in \(0, 16\]"),
        (
            {"theta_deg": 35.0, "chamber_gap_mm": 1.5},
            r"chamber_gap_mm must be >= wall_thickness_mm / sin\(theta\)",
        ),
        ({"n_chambers": 18}, r"n_chambers=18 .* need length_mm >= .*got 140.0"),
        ({"theta_deg": 35.0, "length_mm": 120.0}, r"at theta_deg=35 need length_mm >= 129.7"),
        ({"channel_height_mm": 16.0, "chamber_height_mm": 15.8}, r"channel_height_mm must be"),
        ({"channel_width_mm": 18.5}, r"channel_width_mm must be in \(0, 18\)"),
        ({"theta_deg": 35.0, "channel_width_mm": 9.0}, r"channel_width_mm must be in \(0, 4.2"),
        ({"inlet_diameter_mm": 2.5}, r"inlet_diameter_mm must be in \(0, 2.5\)"),
        ({"inlet_length_mm": 20.0}, r"inlet_length_mm must be in \(0, 18\]"),
    ],
)
def test_invalid_design_raises_its_own_error(kwargs, match):
    with pytest.raises(DesignError, match=match):
        SPADesign(**kwargs)


def test_hash_stable_for_equal_designs_and_differs_otherwise():
    d = SPADesign(theta_deg=60.0)
    assert d.content_hash() == SPADesign(theta_deg=60).content_hash()  # int and float alike
    assert len(d.content_hash()) == 64
    changed = {f.name: _nudged(d, f.name) for f in dataclasses.fields(d)}
    hashes = {d.content_hash()} | {v.content_hash() for v in changed.values()}
    assert len(hashes) == len(changed) + 1
    assert MeshSettings().content_hash() != MeshSettings(order=1).content_hash()


def _nudged(d: SPADesign, name: str) -> SPADesign:
    """``d`` with one parameter changed by the smallest feasible step tried."""
    steps = (-1, 1) if name == "n_chambers" else (-1e-9, 1e-9)
    for step in steps:
        try:
            return dataclasses.replace(d, **{name: getattr(d, name) + step})
        except ValueError:
            continue
    raise AssertionError(f"no feasible nudge of {name}")


def test_hash_same_in_a_fresh_interpreter():
    code = "from geometry import SPADesign; print(SPADesign(theta_deg=60.0).content_hash())"
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == SPADesign(theta_deg=60.0).content_hash()


def test_cad_volumes_closed_form_at_90_and_shear_invariant():
    d = SPADesign()
    x0, x1, *_ = d.channel_box_mm()
    # at 90 deg the channel crosses n-1 full chambers and half of the last one
    channel = d.channel_width_mm * d.channel_height_mm
    channel *= (x1 - x0) - (d.n_chambers - 0.5) * d.chamber_width_mm
    chambers = d.n_chambers * d.chamber_width_mm * d.chamber_span_mm * d.chamber_height_mm
    inlet = np.pi / 4 * d.inlet_diameter_mm**2 * d.inlet_length_mm
    assert cad_cavity_volume_mm3(d) == pytest.approx(chambers + channel + inlet, rel=1e-12)
    box = d.length_mm * d.width_mm * d.height_mm
    assert cad_body_volume_mm3(d) == pytest.approx(box - cad_cavity_volume_mm3(d))
    for theta in (35.0, 60.0, 145.0):  # shearing preserves areas
        assert cad_cavity_volume_mm3(SPADesign(theta_deg=theta)) == pytest.approx(
            cad_cavity_volume_mm3(d), rel=1e-12
        )


# ---- mesh ------------------------------------------------------------------------------------


def test_mesh_volumes_match_cad_within_1_percent(meshes, quadratic):
    for m in [*meshes.values(), quadratic]:
        assert m.body_volume_mm3() == pytest.approx(cad_body_volume_mm3(m.design), rel=0.01)
        assert m.cavity_volume_mm3() == pytest.approx(cad_cavity_volume_mm3(m.design), rel=0.01)


def test_groups_nonempty_partition_boundary_and_lie_on_their_faces(meshes):
    m = meshes[60.0]
    assert len(m.mesh.cell_sets["body"][0]) == len(m.tetra) > 0
    idx = np.concatenate([m.mesh.cell_sets[k][1] for k in m.facet_names])
    assert sorted(m.facet_names) == ["cavity", "clamp", "outer", "tip"]
    assert all(len(m.facets(k)) > 0 for k in m.facet_names)
    np.testing.assert_array_equal(np.sort(idx), np.arange(len(m.mesh.cells[1].data)))
    x = m.points_m[:, 0]
    assert np.all(x[m.facets("clamp")] == 0.0)
    assert np.allclose(x[m.facets("tip")], m.design.length_mm * 1e-3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.tip_centroid_m(), [m.design.length_mm * 1e-3, 0, 0], atol=1e-12)
    # clamp = end face minus the inlet hole
    clamp_area = m.design.width_mm * m.design.height_mm - np.pi * m.design.inlet_diameter_mm**2 / 4
    tri = m.points_m[m.facets("clamp")] * 1e3
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert area.sum() == pytest.approx(clamp_area, rel=0.01)


def test_cavity_is_one_closed_connected_surface(meshes):
    cavity = trimesh.Trimesh(*meshes[60.0].cavity_surface_m(), process=False)
    assert cavity.is_watertight and cavity.is_winding_consistent
    assert len(cavity.split(only_watertight=False)) == 1
    assert cavity.volume > 0  # normals out of the cavity


def test_stl_watertight_and_volume_mesh_files(meshes, tmp_path):
    m = meshes[60.0]
    write_stl(m, tmp_path / "spa.stl")
    stl = trimesh.load(tmp_path / "spa.stl", force="mesh")
    assert stl.is_watertight
    assert len(stl.split(only_watertight=False)) == 1
    assert stl.volume == pytest.approx(cad_body_volume_mm3(m.design), rel=0.01)  # mm
    for suffix in (".vtu", ".msh"):
        write_volume_mesh(m, tmp_path / f"spa{suffix}")
        back = meshio.read(tmp_path / f"spa{suffix}")
        assert len(back.points) == len(m.points_m)
        assert [len(c.data) for c in back.cells] == [len(c.data) for c in m.mesh.cells]
    regions = back.cell_data["gmsh:physical"][1]
    assert np.count_nonzero(regions == REGION_IDS["cavity"]) == len(m.facets("cavity"))
    assert not list(tmp_path.glob(".*.tmp"))


def test_no_inverted_or_degenerate_tets(meshes, quadratic):
    for m in [*meshes.values(), quadratic]:
        assert m.meta["min_sicn"] > MIN_SICN
        p = m.points_m[m.tetra[:, :4]]
        edges = np.linalg.norm(p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]], axis=2)
        shape = tet_signed_volumes(m.points_m, m.tetra) / edges.max(axis=1) ** 3
        assert shape.min() > 0.01 * (1 / (6 * np.sqrt(2)))  # > 1 % of a regular tet's


def _median_edge_mm(m, name: str) -> float:
    p = m.points_m[m.facets(name)[:, :3]] * 1e3
    return float(np.median(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2)))


def test_wall_field_refines_the_cavity_walls(meshes, quadratic):
    assert quadratic.meta["wall_size_mm"] == 2.0
    refined, plain = _median_edge_mm(quadratic, "cavity"), _median_edge_mm(meshes[60.0], "cavity")
    assert refined < 0.75 * plain
    assert refined < 1.5 * quadratic.meta["wall_size_mm"]


def test_theta_and_180_minus_theta_are_mirror_images(meshes):
    a, b = meshes[60.0], meshes[120.0]
    assert a.body_volume_mm3() == pytest.approx(b.body_volume_mm3(), rel=1e-3)
    assert a.cavity_volume_mm3() == pytest.approx(b.cavity_volume_mm3(), rel=1e-3)
    for name in ("cavity", "outer"):
        pa, pb = a.points_m[a.facets(name).ravel()], b.points_m[b.facets(name).ravel()]
        lo_a, hi_a, lo_b, hi_b = pa.min(0), pa.max(0), pb.min(0), pb.max(0)
        np.testing.assert_allclose(
            [lo_a[0], hi_a[0], lo_a[2], hi_a[2]], [lo_b[0], hi_b[0], lo_b[2], hi_b[2]], atol=1e-12
        )
        np.testing.assert_allclose([lo_a[1], hi_a[1]], [-hi_b[1], -lo_b[1]], atol=1e-12)
    # a chamber corner seen in the top view lands on its mirror image
    corner_a = a.design.chamber_footprints_mm()[0, 0] * 1e-3
    corner_b = b.design.chamber_footprints_mm()[0, 3] * 1e-3
    np.testing.assert_allclose(corner_a * [1, -1], corner_b, atol=1e-12)


@pytest.mark.parametrize("which", ["linear", "quadratic"])
def test_mirrored_y_is_an_exact_positive_mirror(meshes, quadratic, which):
    m = meshes[60.0] if which == "linear" else quadratic
    r = m.mirrored_y()
    assert r.design.theta_deg == pytest.approx(180.0 - m.design.theta_deg)
    np.testing.assert_array_equal(r.points_m[:, 1], -m.points_m[:, 1])
    vol_m, vol_r = tet_signed_volumes(m.points_m, m.tetra), tet_signed_volumes(r.points_m, r.tetra)
    np.testing.assert_allclose(vol_r, vol_m, rtol=1e-12)
    assert vol_r.min() > 0
    surface = trimesh.Trimesh(*r.boundary_surface_m(), process=False)
    assert surface.is_winding_consistent and surface.volume > 0  # facets still outward
    assert r.cavity_volume_mm3() == pytest.approx(m.cavity_volume_mm3(), rel=1e-12)
    np.testing.assert_allclose(r.tip_centroid_m(), m.tip_centroid_m() * [1, -1, 1], atol=1e-15)


def test_quadratic_node_order_is_vtk(quadratic):
    m = quadratic
    assert [c.type for c in m.mesh.cells] == ["tetra10", "triangle6"]
    for mm in (m, m.mirrored_y()):
        p, t, f = mm.points_m, mm.tetra, mm.mesh.cells[1].data
        for i, (a, b) in enumerate(VTK_TET10_EDGES):
            np.testing.assert_allclose(p[t[:, 4 + i]], 0.5 * (p[t[:, a]] + p[t[:, b]]), atol=1e-14)
        for i, (a, b) in enumerate(VTK_TRI6_EDGES):
            np.testing.assert_allclose(p[f[:, 3 + i]], 0.5 * (p[f[:, a]] + p[f[:, b]]), atol=1e-14)


def test_tip_centroid_follows_a_rigid_motion(meshes):
    m = meshes[60.0]
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    moved = m.points_m @ rot.T + [0.01, 0.02, 0.03]
    np.testing.assert_allclose(
        m.tip_centroid_m(moved),
        rot @ [m.design.length_mm * 1e-3, 0, 0] + [0.01, 0.02, 0.03],
        atol=1e-12,
    )


def test_cache_second_call_reads_the_file_and_write_is_atomic(tmp_path, monkeypatch):
    d, s = SPADesign(theta_deg=145.0), COARSE
    first = mesh_design(d, s, cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    mtime = path.stat().st_mtime_ns
    second = mesh_design(d, s, cache_dir=tmp_path)
    assert (first.meta["cache_hit"], second.meta["cache_hit"]) == (False, True)
    assert path.stat().st_mtime_ns == mtime
    np.testing.assert_array_equal(first.points_m, second.points_m)
    np.testing.assert_array_equal(first.tetra, second.tetra)
    for k in first.facet_names:
        np.testing.assert_array_equal(first.facets(k), second.facets(k))
    # same seed and settings, fresh mesh: identical
    np.testing.assert_array_equal(mesh_design(d, s).tetra, first.tetra)

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        mesh_design(d, dataclasses.replace(s, seed=1), cache_dir=tmp_path)
    assert list(tmp_path.iterdir()) == [path]  # no partial file, no temp file left


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size_mm": 0.0}, "size_mm must be finite and > 0, got 0.0"),
        ({"order": 3}, "order must be 1 or 2, got 3"),
        ({"wall_size_mm": -1.0}, "wall_size_mm must be None or finite and > 0, got -1.0"),
        ({"seed": -2}, "seed must be an integer >= 0, got -2"),
    ],
)
def test_invalid_mesh_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MeshSettings(**kwargs)


def test_cli_writes_files_and_prints_volumes(tmp_path, capsys):
    from studies.cli import main

    out = tmp_path / "spa60"
    argv = ["geometry", "--theta", "60", "--mesh-size", "6", "--order", "1", "--wall-size", "6"]
    assert main([*argv, "--out", str(out), "--cache-dir", str(tmp_path / "cache")]) == 0
    text = capsys.readouterr().out
    assert "body volume" in text and "cavity volume" in text and "tets" in text
    for kind in ("stl", "vtu", "msh", "png"):
        assert out.with_name(f"spa60.{kind}").stat().st_size > 0
    assert out.with_name("spa60.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert trimesh.load(out.with_name("spa60.stl"), force="mesh").is_watertight


def test_docstring_examples():
    import doctest

    import geometry
    import geometry.design

    for module in (geometry, geometry.design):
        assert doctest.testmod(module).failed == 0


@pytest.mark.slow
@pytest.mark.parametrize("theta", np.arange(35.0, 145.1, 5.0))
def test_every_study_angle_meshes_cleanly_at_default_size(theta):
    d = SPADesign(theta_deg=float(theta))
    m = mesh_design(d, MeshSettings(order=1))
    assert m.meta["min_sicn"] > MIN_SICN
    assert m.body_volume_mm3() == pytest.approx(cad_body_volume_mm3(d), rel=0.01)
    assert m.cavity_volume_mm3() == pytest.approx(cad_cavity_volume_mm3(d), rel=0.01)
    assert trimesh.Trimesh(*m.cavity_surface_m(), process=False).is_watertight
