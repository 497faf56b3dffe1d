"""The static and the design inverse: physics checks on the shipped FEA response surface."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from studies.cli import main
from studies.shipped import read_curves_table
from twin import ResponseTableSimulator
from twin.inverse import InverseInputError, design_search, model_inverse, static_inverse, workspace


@pytest.fixture(scope="module")
def curves():
    from studies.shipped import bench_dataset_path

    return read_curves_table(bench_dataset_path().with_name("bench_curves.parquet"))


@pytest.fixture(scope="module")
def table(curves) -> ResponseTableSimulator:
    """The shipped default-mesh FEA curves of 23 angles."""
    return ResponseTableSimulator.from_curves(list(curves.values()))


@pytest.fixture(scope="module")
def mirrored(curves) -> ResponseTableSimulator:
    """The FEA curves of 35..90 deg, mirrored to 95..145 deg (exactly symmetric)."""
    return ResponseTableSimulator.from_curves([c for t, c in curves.items() if t <= 90.0])


def _tangent(table, p, theta, h=1e-5):
    hi = min(p + h, 0.6)  # one-sided at the top of the curve
    t = (table.tip_mm(hi, theta)[0] - table.tip_mm(hi - 2 * h, theta)[0]) / (2 * h)
    return t / np.linalg.norm(t)


@pytest.mark.parametrize("theta", [35.0, 62.3, 90.0, 131.0])
@pytest.mark.parametrize("p0", [0.15, 0.37, 0.55])
def test_target_on_the_curve_returns_its_own_pressure(table, theta, p0):
    target = table.tip_mm(p0, theta)[0]
    answer = static_inverse(table, theta, target)
    assert answer.pressure_mpa == pytest.approx(p0, abs=1e-6)
    assert answer.distance_mm < 1e-4 and answer.reachable and not answer.at_limit


@pytest.mark.parametrize("theta, p0", [(50.0, 0.3), (104.0, 0.45), (140.0, 0.2)])
def test_off_curve_target_returns_the_perpendicular_foot(table, theta, p0):
    foot = table.tip_mm(p0, theta)[0]
    tangent = _tangent(table, p0, theta)
    normal = np.cross(tangent, [1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    target = foot + 2.0 * normal  # 2 mm off the path, square to it
    answer = static_inverse(table, theta, target)
    assert answer.pressure_mpa == pytest.approx(p0, abs=1e-5)
    assert answer.distance_mm == pytest.approx(2.0, abs=1e-6)
    assert abs(np.dot(answer.target_mm - answer.tip_mm, tangent)) < 1e-4  # vs 2 mm off
    assert not answer.reachable  # 2 mm > the 0.5 mm tolerance: approached only


@pytest.mark.parametrize("theta", [40.0, 57.5, 75.0])
def test_mirror_angles_need_the_same_pressure_with_y_mirrored(mirrored, theta):
    target = mirrored.tip_mm(0.42, theta)[0] + [0.3, 0.8, -0.5]
    flipped = target * [1.0, -1.0, 1.0]
    a = static_inverse(mirrored, theta, target)
    b = static_inverse(mirrored, 180.0 - theta, flipped)
    assert b.pressure_mpa == pytest.approx(a.pressure_mpa, abs=1e-7)
    np.testing.assert_allclose(b.tip_mm, a.tip_mm * [1.0, -1.0, 1.0], atol=1e-9)
    assert b.distance_mm == pytest.approx(a.distance_mm, abs=1e-9)


def test_mirror_symmetry_holds_on_the_fea_meshes_to_their_asymmetry(table):
    """The 23 FEA curves come from separate meshes: mirror angles agree to ~0.1 mm."""
    target = table.tip_mm(0.4, 60.0)[0]
    a = static_inverse(table, 60.0, target)
    b = static_inverse(table, 120.0, target * [1.0, -1.0, 1.0])
    assert b.pressure_mpa == pytest.approx(a.pressure_mpa, abs=5e-3)
    assert b.distance_mm < 0.3


def test_beyond_the_end_gets_the_end_point_and_its_distance(table):
    end = table.tip_mm(0.6, 60.0)[0]
    target = end + 5.0 * _tangent(table, 0.6, 60.0)  # 5 mm further along the path
    answer = static_inverse(table, 60.0, target)
    assert answer.pressure_mpa == pytest.approx(0.6, abs=1e-9) and answer.at_limit
    assert answer.distance_mm == pytest.approx(5.0, abs=1e-6) and not answer.reachable


def test_pressure_range_is_respected(table):
    target = table.tip_mm(0.5, 80.0)[0]
    answer = static_inverse(table, 80.0, target, pressure_range_mpa=(0.1, 0.4))
    assert answer.pressure_mpa == pytest.approx(0.4) and answer.at_limit
    assert answer.distance_mm == pytest.approx(np.linalg.norm(table.tip_mm(0.4, 80.0)[0]
                                                              - target), abs=1e-9)


class _TableModel:
    """A "forward model" that answers with the FEA table (settled, no memory)."""

    def __init__(self, table):
        self.table = table

    def predict(self, seqs):
        return [self.table.tip_mm(s[:, 0], np.degrees(s[:, 1])) for s in seqs]


def test_model_inverse_agrees_with_the_table_it_models(table):
    target = table.tip_mm(0.33, 70.0)[0] + [0.0, 0.4, 0.0]
    a = static_inverse(table, 70.0, target)
    b = model_inverse(_TableModel(table), 70.0, target)
    assert b.pressure_mpa == pytest.approx(a.pressure_mpa, abs=1e-3)
    assert b.distance_mm == pytest.approx(a.distance_mm, abs=1e-3)


@pytest.mark.parametrize("theta, p", [(38.2, 0.12), (73.4, 0.42), (118.9, 0.57)])
def test_design_search_finds_the_design_of_a_point_on_the_surface(table, theta, p):
    target = table.tip_mm(p, theta)[0]
    answer = design_search(table, target)
    assert answer.theta_deg == pytest.approx(theta, abs=0.02)
    assert answer.pressure_mpa == pytest.approx(p, abs=2e-4)
    assert answer.distance_mm < 1e-3 and answer.reachable


def test_design_search_mirrors(mirrored):
    target = mirrored.tip_mm(0.3, 55.0)[0] + [0.0, 0.2, -0.3]
    a = design_search(mirrored, target)
    b = design_search(mirrored, target * [1.0, -1.0, 1.0])
    assert b.theta_deg == pytest.approx(180.0 - a.theta_deg, abs=1e-3)
    assert b.pressure_mpa == pytest.approx(a.pressure_mpa, abs=1e-4)


def test_design_search_outside_the_workspace_answers_the_nearest_point(table):
    target = np.array([140.0, 0.0, -40.0])  # deeper than any angle bends at 0.6 MPa
    answer = design_search(table, target)
    tips = workspace(table, np.arange(35.0, 145.1, 0.5), np.linspace(0.1, 0.6, 201))
    brute = np.min(np.linalg.norm(tips - target, axis=2))
    assert not answer.reachable and answer.at_limit
    assert answer.distance_mm <= brute + 1e-9
    assert answer.distance_mm == pytest.approx(brute, abs=0.05)


@pytest.mark.parametrize("kwargs, match", [
    ({"target_mm": [140.0, 1.0]}, "three finite numbers"),
    ({"target_mm": [140.0, math.nan, 0.0]}, "three finite numbers"),
    ({"theta_deg": 30.0}, r"theta must be in \[35, 145\]"),
    ({"theta_deg": math.nan}, "theta must be"),
    ({"pressure_range_mpa": (-0.1, 0.6)}, "pressure range"),
    ({"pressure_range_mpa": (0.1, 0.8)}, "pressure range"),
    ({"pressure_range_mpa": (0.5, 0.2)}, "pressure range"),
])
def test_bad_input_is_refused(table, kwargs, match):
    args = {"theta_deg": 60.0, "target_mm": [141.0, -4.0, -8.0], **kwargs}
    with pytest.raises(InverseInputError, match=match):
        static_inverse(table, args.pop("theta_deg"), args.pop("target_mm"), **args)


def _fake_fea(table):
    def fea_tip_mm(pressure_mpa, *, design, **_):
        return table.tip_mm(pressure_mpa, design.theta_deg)[0] + [0.0, 0.0, 0.1]
    return fea_tip_mm


def test_cli_inverse_json_with_a_monkeypatched_confirmation(table, monkeypatch, capsys):
    monkeypatch.setattr("twin.live.fea_tip_mm", _fake_fea(table))
    target = table.tip_mm(0.25, 60.0)[0]
    code = main(["inverse", "--theta", "60", "--target", ",".join(map(str, target)),
                 "--confirm", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert {"pressure_mpa", "tip_mm", "distance_mm", "reachable", "confirmed_tip_mm"} <= set(out)
    assert out["pressure_mpa"] == pytest.approx(0.25, abs=1e-6) and out["reachable"]
    assert out["confirmed_distance_mm"] == pytest.approx(0.1, abs=1e-6)


@pytest.mark.parametrize("argv, match", [
    (["--theta", "60", "--target", "140,1"], "three numbers"),
    (["--theta", "60", "--target", "140,nan,1"], "finite"),
    (["--theta", "150", "--target", "140,0,1"], "outside the designs' range [35, 145]"),
    (["--theta", "60", "--target", "140,0,1", "--pressure-range", "0:0.9"], "pressure range"),
    (["--theta", "60", "--target", "140,0,1", "--pressure-range", "0.1"], "LO:HI"),
])
def test_cli_inverse_bad_input_is_one_line_and_exit_2(argv, match, capsys):
    assert main(["inverse", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spatwin inverse: error:")
    assert match in err[0]


def test_cli_design_search_json_and_workspace_png(table, monkeypatch, capsys, tmp_path):
    monkeypatch.setattr("twin.live.fea_tip_mm", _fake_fea(table))
    target = table.tip_mm(0.45, 101.0)[0]
    png = tmp_path / "ws.png"
    code = main(["design-search", "--target", ",".join(map(str, target)), "--json",
                 "--out", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and png.stat().st_size > 10_000
    assert {"theta_deg", "pressure_mpa", "tip_mm", "distance_mm", "confirmed_tip_mm"} <= set(out)
    assert out["theta_deg"] == pytest.approx(101.0, abs=0.02)


@pytest.mark.slow
def test_fea_confirms_a_static_inverse_within_half_a_millimetre(table):
    """One real FEA solve (default mesh, ~30 s) at the returned pressure."""
    from twin.inverse import confirm_tip_mm

    target = table.tip_mm(0.35, 60.0)[0] + [0.0, 0.2, 0.0]
    answer = static_inverse(table, 60.0, target)
    confirmed = confirm_tip_mm(answer.theta_deg, answer.pressure_mpa)
    assert np.linalg.norm(confirmed - target) < 0.5


def test_module_walkthrough_runs():
    import doctest

    import twin.inverse

    assert doctest.testmod(twin.inverse).failed == 0
