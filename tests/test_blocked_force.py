"""Blocked tip force: the equilibrium of the held actuator, the pressure on the open inlet,
mirror symmetry, the held components, caching and the curve file.

The fast test stands a block in for the actuator (its top face loaded as the "cavity"); the
actuator's solves (slow, ~5-10 s each) use the coarse linear mesh of tests/test_fea_spa.py (P1
pure displacement: it locks, which does not matter for balances of forces). The
mesh-convergence figure at the default discretisation is benchmarks/bench_blocked.py's
(RESULTS.md).
"""

from __future__ import annotations

import numpy as np
import pytest

import fea.blocked
from fea import SolverSettings
from fea.blocked import BlockedForce, blocked_curve, blocked_force
from fea.presets import PROTOTYPE_TPU
from fea.verification import VERIFICATION_MATERIAL, block_mesh
from geometry import MeshSettings, SPADesign, mesh_design

COARSE = MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1)
FAST = SolverSettings(order=1, mixed=False)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("blocked-cache")


@pytest.fixture(scope="module")
def curve90(cache):
    return blocked_curve(SPADesign(theta_deg=90.0), PROTOTYPE_TPU, p_max_mpa=0.2, mesh=COARSE,
                         solver=FAST, cache_dir=cache, step_mpa=0.1)


def test_block_held_at_both_ends_balances_the_pressure_on_its_top():
    """A 40 x 10 x 10 mm block, clamped at x = 0, its far end held, 0.1 MPa on its top face:
    the holders carry the pressure's resultant, about p A along -z, and nothing else."""
    mesh = block_mesh((0.04, 0.01, 0.01), (4, 1, 1))
    mesh.cell_sets = {{"x0": "clamp", "x1": "tip", "z1": "cavity"}.get(k, k): v
                      for k, v in mesh.cell_sets.items()}
    p_pa = 0.1e6
    held = blocked_force(mesh, VERIFICATION_MATERIAL, [p_pa / 2, p_pa], SolverSettings())
    load = p_pa * 0.04 * 0.01
    np.testing.assert_allclose(held.cavity_force_n[-1], [0.0, 0.0, -load], rtol=2e-2,
                               atol=2e-3 * load)  # the deformed face has grown
    # the block sags between its holders: each takes about half the load, pushed down
    assert held.force_n[-1, 2] == pytest.approx(-load / 2, rel=0.1)
    np.testing.assert_array_less(held.equilibrium_error_n, 1e-7 * load)


def _inlet_opening_m2(spa) -> float:
    """Area of the cavity's opening in the clamped face: the cap that closes the cavity."""
    pts, faces = spa.cavity_surface_m()
    cap = faces[np.all(np.isclose(pts[faces][:, :, 0], 0.0), axis=1)]
    tri = pts[cap]
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                      axis=1).sum())


@pytest.mark.slow
def test_tip_reaction_clamp_reaction_and_cavity_pressure_balance(curve90):
    assert curve90.pressures_mpa.tolist() == [0.0, 0.1, 0.2]
    f = curve90.magnitude_n
    assert f[0] == 0.0 and f[2] > f[1] > 1.0  # newtons: p x a cavity section of ~90 mm^2
    np.testing.assert_array_less(curve90.equilibrium_error_n, 1e-7 * f[-1])


@pytest.mark.slow
def test_cavity_resultant_is_pressure_times_the_inlet_opening(cache, curve90):
    """The cavity is closed but for the inlet in the held clamp face, so the pressure on its
    walls adds up to p times the opening's area along +x, whatever the walls do."""
    spa = mesh_design(SPADesign(theta_deg=90.0), COARSE, cache_dir=cache / "meshes")
    expected = curve90.pressures_mpa * 1e6 * _inlet_opening_m2(spa)
    np.testing.assert_allclose(curve90.cavity_force_n[:, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(curve90.cavity_force_n[:, 1:], 0.0, atol=1e-9 * expected[-1])


@pytest.mark.slow
def test_cached_curve_is_read_back_without_solving(cache, curve90, monkeypatch):
    def no_solve(*args, **kwargs):
        raise AssertionError("solved again instead of reading the cache")

    monkeypatch.setattr(fea.blocked, "blocked_force", no_solve)
    again = blocked_curve(SPADesign(theta_deg=90.0), PROTOTYPE_TPU, p_max_mpa=0.2,
                          mesh=COARSE, solver=FAST, cache_dir=cache, step_mpa=0.1)
    np.testing.assert_array_equal(again.force_n, curve90.force_n)
    assert again.meta["key"] == curve90.meta["key"]
    other = fea.blocked.blocked_key(SPADesign(theta_deg=90.0), PROTOTYPE_TPU, COARSE, FAST,
                                    curve90.pressures_mpa, hold="z")
    assert other != curve90.meta["key"]


@pytest.mark.slow
def test_held_only_normal_to_z_the_tip_slides_free(cache):
    spa = mesh_design(SPADesign(theta_deg=90.0), COARSE, cache_dir=cache / "meshes")
    plate = blocked_force(spa, PROTOTYPE_TPU, [0.1e6, 0.2e6], FAST, hold="z")
    fz = plate.force_n[:, 2]
    assert fz[2] < fz[1] < 0.0  # the tip bends toward -z and pushes the plate that way
    np.testing.assert_allclose(plate.force_n[:, :2], 0.0, atol=1e-6 * abs(fz[-1]))
    np.testing.assert_array_less(plate.equilibrium_error_n, 1e-7 * abs(fz[-1]))


@pytest.mark.slow
def test_mirrored_mesh_gives_mirrored_blocked_force(cache):
    """theta and 180 - theta are mirror images in y: fx, fz equal, fy opposite."""
    spa = mesh_design(SPADesign(theta_deg=60.0), COARSE, cache_dir=cache / "meshes")
    a, b = (blocked_force(m, PROTOTYPE_TPU, [0.1e6, 0.2e6], FAST)
            for m in (spa, spa.mirrored_y()))
    scale = a.magnitude_n[-1]
    np.testing.assert_allclose(b.force_n * [1.0, -1.0, 1.0], a.force_n, atol=1e-6 * scale)
    assert abs(a.force_n[-1, 1]) > 1e-3 * scale  # the slant pushes sideways: not trivially 0


def _synthetic() -> BlockedForce:
    p = np.array([0.0, 0.3, 0.6])
    force = np.outer(p, [10.0, -1.0, 2.0])
    clamp = np.outer(p, [9.0, -1.0, 2.0])
    return BlockedForce(90.0, p, force, clamp, force - clamp, meta={"note": "synthetic"})


def test_curve_file_round_trip_and_columns(tmp_path):
    curve = _synthetic()
    back = BlockedForce.load(curve.save(tmp_path / "blocked.parquet"))
    for name in ("pressures_mpa", "force_n", "clamp_reaction_n", "cavity_force_n", "weight_n"):
        np.testing.assert_array_equal(getattr(back, name), getattr(curve, name))
    assert back.theta_deg == 90.0 and back.meta == {"note": "synthetic"}
    frame = curve.to_frame()
    assert list(frame.columns[:5]) == ["pressure_mpa", "fx_n", "fy_n", "fz_n", "force_n"]
    np.testing.assert_allclose(frame["force_n"], 0.0 + curve.magnitude_n)
    np.testing.assert_allclose(frame["equilibrium_error_n"], 0.0, atol=1e-12)


def test_force_is_interpolated_never_extrapolated(tmp_path):
    curve = _synthetic()
    np.testing.assert_allclose(curve.force_at([0.45]), [[4.5, -0.45, 0.9]])
    with pytest.raises(ValueError, match=r"pressure_mpa must be in \[0, 0.6\]"):
        curve.force_at([0.7])
    from fea.curve import ResponseCurve

    path = ResponseCurve(90.0, [0.0, 0.6], np.zeros((2, 3)), [1.0, 2.0]).save(
        tmp_path / "tip.parquet")
    with pytest.raises(ValueError, match="not a blocked-force curve"):
        BlockedForce.load(path)


@pytest.mark.parametrize("flag, value", [("--hold", "xw"), ("--hold", "zz"),
                                         ("--gravity", "0,0,0")])
def test_spatwin_fea_refuses_a_bad_hold_or_direction(tmp_path, capsys, flag, value):
    from studies import cli

    code = cli.main(["fea", "--out", str(tmp_path), "--blocked", flag, value])
    err = capsys.readouterr().err
    assert code == 2 and f"argument {flag}" in err


@pytest.mark.slow
def test_spatwin_fea_blocked_writes_the_curve_set_with_gravity(tmp_path, capsys):
    """End to end: a material file with a density, the tip on a plate, the self weight."""
    import json

    from fea.material_file import material_record
    from studies import cli

    mat = tmp_path / "tpu.json"
    mat.write_text(json.dumps(material_record(PROTOTYPE_TPU, density_kg_m3=1210.0)))
    out = tmp_path / "out"
    code = cli.main(["fea", "--out", str(out), "--blocked", "--hold", "z", "--gravity",
                     "--material", str(mat), "--pmax", "0.2", "--steps", "2", "--order", "1",
                     "--mesh-size", "10", "--wall-size", "10", "--mesh-cache",
                     str(tmp_path / "m")])
    assert code == 0, capsys.readouterr().err
    curve = BlockedForce.load(out / "blocked_force.parquet")
    assert curve.meta["hold"] == "z" and curve.meta["material_source"]["density_kg_m3"] == 1210.0
    assert curve.weight_n[2] < 0 and curve.weight_n[:2].tolist() == [0.0, 0.0]
    # at rest the plate carries part of the weight: pushed down; more so under pressure
    assert curve.force_n[2, 2] < curve.force_n[0, 2] < 0
    np.testing.assert_array_less(curve.equilibrium_error_n, 1e-7 * curve.magnitude_n[-1])
    frame = curve.to_frame()
    assert (out / "blocked_force.png").stat().st_size > 0
    assert list(frame.columns) == list(
        __import__("pandas").read_csv(out / "blocked_force.csv").columns)


@pytest.mark.slow
def test_tip_held_at_a_position_first_takes_the_linear_tip_stiffness(cache):
    """Pressed 0.05 and 0.1 mm toward -z at rest, the tip pushes back (+z) in proportion; the
    pressure then bends it into the plate (the force falls toward -z)."""
    spa = mesh_design(SPADesign(theta_deg=90.0), COARSE, cache_dir=cache / "meshes")
    a, b = (blocked_force(spa, PROTOTYPE_TPU, [0.1e6], FAST, hold="z", hold_at_mm=d)
            for d in (-0.05, -0.1))
    assert a.force_n[0, 2] > 0.0 and a.meta["hold_at_mm"] == -0.05
    assert b.force_n[0, 2] / a.force_n[0, 2] == pytest.approx(2.0, rel=1e-2)
    assert b.force_n[1, 2] < b.force_n[0, 2]
    # a displacement-driven increment converges against its own out-of-balance force
    np.testing.assert_array_less(b.equilibrium_error_n, 1e-3 * abs(b.force_n[:, 2]).max())
