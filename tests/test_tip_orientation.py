"""Tip orientation (`fea.tip_orientation`): exact angles of rigid rotations, mirror symmetry,
and the optional bend_deg / twist_deg columns of response curves."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from fea import ResponseCurve, SolverSettings, solve
from fea.presets import PROTOTYPE_TPU
from fea.tip_orientation import best_fit_rotation, tip_angles_deg
from fea.verification import block_mesh
from geometry import MeshSettings, SPADesign, mesh_design

MIRROR = np.diag([1.0, -1.0, 1.0])


def _about(axis, angle_deg: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = np.radians(angle_deg)
    return np.eye(3) + np.sin(a) * kx + (1.0 - np.cos(a)) * kx @ kx


def _bend_twist(bend_deg: float, twist_deg: float, swing_axis_deg: float = 0.0) -> np.ndarray:
    """Twist about the deformed normal after a swing that turns x toward -z by ``bend``
    about an axis tilted ``swing_axis_deg`` from +y toward z... in the y-z plane."""
    a = np.radians(swing_axis_deg)
    swing = _about([0.0, np.cos(a), np.sin(a)], bend_deg)
    return _about(swing @ [1.0, 0.0, 0.0], twist_deg) @ swing


@pytest.fixture(scope="module")
def tip_face():
    """The x1 face of a 40 x 10 x 8 mm block: points (m) and its triangles."""
    mesh = block_mesh((0.04, 0.01, 0.008), (2, 3, 2))
    tris = mesh.cells[1].data[mesh.cell_sets["x1"][1]]
    return mesh.points - [0.0, 0.005, 0.004], tris  # tip face centred on the x axis


@pytest.mark.parametrize(("bend", "twist"), [(30.0, 0.0), (95.0, 7.5), (150.0, -20.0)])
def test_rigid_rotation_of_the_tip_gives_its_exact_angles(tip_face, bend, twist):
    pts, tris = tip_face
    rot = _bend_twist(bend, twist)
    moved = pts @ rot.T + [0.01, -0.002, -0.03]
    got = tip_angles_deg(pts, tris, (moved - pts)[None])[0]
    np.testing.assert_allclose(got, [bend, twist], atol=1e-9)
    face = np.unique(tris)
    np.testing.assert_allclose(best_fit_rotation(pts[face], moved[face], np.ones(len(face))),
                               rot, atol=1e-12)


def test_bend_is_the_angle_in_the_x_z_plane_and_out_of_plane_swing_has_no_twist(tip_face):
    pts, tris = tip_face
    swing = _bend_twist(60.0, 0.0, swing_axis_deg=30.0)  # normal leaves the x-z plane
    bend, twist = tip_angles_deg(pts, tris, (pts @ swing.T - pts)[None])[0]
    n = swing @ [1.0, 0.0, 0.0]
    assert bend == pytest.approx(np.degrees(np.arctan2(-n[2], n[0])), abs=1e-9)
    assert twist == pytest.approx(0.0, abs=1e-9)


def test_mirror_image_keeps_the_bend_and_flips_the_twist(tip_face):
    pts, tris = tip_face
    rng = np.random.default_rng(0)
    rot = _bend_twist(70.0, 12.0, swing_axis_deg=15.0)
    u = pts @ rot.T - pts + 1e-5 * rng.standard_normal(pts.shape)  # not quite rigid
    mirrored_pts, mirrored_u = pts @ MIRROR, u @ MIRROR  # y -> -y of points and field
    a = tip_angles_deg(pts, tris, u[None])[0]
    b = tip_angles_deg(mirrored_pts, tris[:, ::-1], mirrored_u[None])[0]
    assert b[0] == pytest.approx(a[0], abs=1e-9)
    assert b[1] == pytest.approx(-a[1], abs=1e-9)
    assert a[1] == pytest.approx(12.0, abs=0.05)


def _curve(angles: bool) -> ResponseCurve:
    p = np.array([0.0, 0.3, 0.6])
    extra = (p * 100.0, -p) if angles else (None, None)
    return ResponseCurve(60.0, p, np.outer(p, [1.0, 0.5, -2.0]), 1000.0 + p, {"n": 1}, *extra)


def test_curve_files_carry_the_angle_columns_and_old_files_still_load(tmp_path):
    curve = _curve(angles=True)
    back = ResponseCurve.load(curve.save(tmp_path / "new.parquet"))
    np.testing.assert_array_equal(back.bend_deg, curve.bend_deg)
    np.testing.assert_array_equal(back.twist_deg, curve.twist_deg)
    assert list(back.to_frame().columns)[-2:] == ["bend_deg", "twist_deg"]
    old = _curve(angles=False).save(tmp_path / "old.parquet")
    assert "bend_deg" not in pq.read_table(old).column_names
    back = ResponseCurve.load(old)
    assert back.bend_deg is None and back.twist_deg is None
    assert "bend_deg" not in back.to_frame().columns
    with pytest.raises(ValueError, match="bend_deg must have shape"):
        ResponseCurve(60.0, [0.0, 0.6], np.zeros((2, 3)), [1.0, 1.0], {}, [0.0], [0.0, 0.0])


@pytest.mark.slow
def test_fea_mirror_designs_bend_alike_and_twist_opposite():
    """theta = 60 and its mirror image (the exact mesh of theta = 120), coarse P1 mesh."""
    spa = mesh_design(SPADesign(theta_deg=60.0),
                      MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1))
    settings = SolverSettings(order=1, mixed=False)
    a, b = (solve(m, PROTOTYPE_TPU, [0.1e6, 0.2e6], settings=settings).tip_angles_deg()
            for m in (spa, spa.mirrored_y()))
    assert a[-1, 0] > 1.0  # it bends (toward the base)
    assert abs(a[-1, 1]) > 1e-3  # the slant twists it
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=1e-6 * abs(a[-1, 0]))
    np.testing.assert_allclose(b[:, 1], -a[:, 1], atol=1e-6 * abs(a[-1, 0]))


def _angle_curve(design, *, material, p_max_mpa, mesh, solver) -> ResponseCurve:
    """Closed-form stand-in for `fea.response_curve` that records angles except at 50 deg."""
    p = np.linspace(0.0, p_max_mpa, 7)
    theta = design.theta_deg
    angles = (100.0 * p, (90.0 - theta) * p / 10.0) if theta != 50.0 else (None, None)
    return ResponseCurve(theta, p, np.outer(p, [1.0, 90.0 - theta, -20.0]), 1.0 + p, {}, *angles)


@pytest.mark.parametrize("thetas", [[60.0, 120.0], [50.0, 60.0]], ids=["all", "one-without"])
def test_fea_dataset_carries_the_angles_when_every_curve_has_them(tmp_path, thetas):
    from studies.schema import read_dataset
    from studies.sequences import generate_sequences
    from studies.sweep import fea_dataset

    seqs = generate_sequences(n_sequences=2, n_steps=20, seed=1)
    res = fea_dataset(thetas, seqs, compute_curve=_angle_curve, load_curve=ResponseCurve.load,
                      cache_dir=tmp_path / "cache", out=tmp_path / "d.parquet", progress=False)
    data = read_dataset(tmp_path / "d.parquet")[0]
    if 50.0 in thetas:
        assert "bend_deg" not in data.columns and "twist_deg" not in data.columns
        return
    p = data["pressure_mpa"].to_numpy()
    np.testing.assert_allclose(data["bend_deg"], 100.0 * p, atol=1e-9)
    a, b = (data[data["theta_deg"] == t] for t in thetas)
    np.testing.assert_allclose(a["bend_deg"].to_numpy(), b["bend_deg"].to_numpy())
    np.testing.assert_allclose(a["twist_deg"].to_numpy(), -b["twist_deg"].to_numpy())
    assert res.data.shape == data.shape
