"""The force inverse: the pressure for a target blocked tip force, on synthetic curves (exact
answers), through ``spatwin inverse --force``, and confirmed by a fresh FEA solve (slow)."""

from __future__ import annotations

import doctest
import json

import numpy as np
import pytest

import fea.blocked
import fea.gravity
import twin.inverse_force
from fea.blocked import BlockedForce, blocked_curve
from fea.presets import PROTOTYPE_TPU
from studies.cli import main
from twin.inverse import InverseInputError
from twin.inverse_force import force_inverse

PRESSURES = np.linspace(0.0, 0.6, 13)
DIRECTION = np.array([0.6, 0.0, -0.8])  # a unit vector


def _curve(theta=90.0, p_max=0.6) -> BlockedForce:
    """|F| = 100 p + 50 p^2 N along a fixed direction (synthetic)."""
    p = PRESSURES[PRESSURES <= p_max + 1e-12]
    force = np.outer(100.0 * p + 50.0 * p**2, DIRECTION)
    return BlockedForce(theta, p, force, force, np.zeros_like(force), meta={"hold": "xyz"})


@pytest.mark.parametrize("module", [twin.inverse_force, fea.blocked, fea.gravity])
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("p0", [0.15, 0.37, 0.55])
def test_a_force_on_the_curve_gives_its_own_pressure(p0):
    magnitude = 100.0 * p0 + 50.0 * p0**2
    for target in (magnitude, magnitude * DIRECTION):
        answer = force_inverse(_curve(), target)
        assert answer.pressure_mpa == pytest.approx(p0, abs=1e-5)
        assert answer.error_n < 1e-3 and answer.reachable and not answer.at_limit
        np.testing.assert_allclose(answer.force_n, magnitude * DIRECTION, rtol=1e-4)


def test_a_force_beyond_the_range_gets_the_end_and_the_shortfall():
    top = 100.0 * 0.6 + 50.0 * 0.36
    answer = force_inverse(_curve(), top + 5.0)
    assert answer.pressure_mpa == pytest.approx(0.6) and answer.at_limit
    assert answer.error_n == pytest.approx(5.0) and not answer.reachable
    low = force_inverse(_curve(), 1.0)  # below what 0.1 MPa gives: the valve's bottom
    assert low.pressure_mpa == pytest.approx(0.1) and low.at_limit
    assert low.error_n == pytest.approx(100 * 0.1 + 50 * 0.01 - 1.0)


@pytest.mark.parametrize("target, match", [
    (0.0, "magnitude > 0"), (-3.0, "magnitude > 0"), (float("nan"), "finite"),
    ([1.0, 2.0], "three finite numbers"),
])
def test_bad_targets_are_refused(target, match):
    with pytest.raises(InverseInputError, match=match):
        force_inverse(_curve(), target)


def test_a_curve_short_of_the_range_is_refused_with_the_fix():
    with pytest.raises(InverseInputError, match=r"reaches 0.3 MPa only.*--pmax 0.6"):
        force_inverse(_curve(p_max=0.3), 10.0)


def test_cli_force_json_from_a_curve_file(tmp_path, capsys, monkeypatch):
    path = _curve().save(tmp_path / "blocked_force.parquet")
    monkeypatch.setattr(twin.inverse_force, "confirm_force_n",
                        lambda curve, p: curve.force_at([p])[0] * 1.001)
    code = main(["inverse", "--theta", "90", "--force", "28.125", "--blocked-curve", str(path),
                 "--confirm", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["pressure_mpa"] == pytest.approx(0.25, abs=1e-5) and out["reachable"]
    assert out["force_magnitude_n"] == pytest.approx(28.125, abs=1e-3)
    np.testing.assert_allclose(out["confirmed_force_n"], 28.153125 * DIRECTION, rtol=1e-4)


@pytest.mark.parametrize("argv, match", [
    (["--theta", "90", "--force", "10", "--target", "1,2,3"], "do not go together"),
    (["--theta", "60", "--force", "10"], "is for theta 90 deg, not --theta 60"),
    (["--theta", "90", "--force", "ten"], "--force must be N or FX,FY,FZ"),
    (["--theta", "90"], "give --target X,Y,Z (mm) or --force N"),
])
def test_cli_force_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, match):
    path = _curve().save(tmp_path / "blocked_force.parquet")
    assert main(["inverse", *argv, "--blocked-curve", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spatwin inverse: error:") and match in err[0]


@pytest.mark.slow
def test_fea_confirms_a_force_inverse(tmp_path):
    """On the coarse P1 mesh: the blocked force of a fresh solve at the answer's pressure
    matches the target (the interpolation between the curve's 0.05 MPa levels is that good)."""
    from fea import SolverSettings
    from geometry import MeshSettings, SPADesign

    coarse, fast = MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1), SolverSettings(
        order=1, mixed=False)
    curve = blocked_curve(SPADesign(theta_deg=90.0), PROTOTYPE_TPU, p_max_mpa=0.6, mesh=coarse,
                          solver=fast, cache_dir=tmp_path)
    target = 0.5 * curve.magnitude_n[-1]
    answer = force_inverse(curve, target)
    assert answer.reachable and 0.2 < answer.pressure_mpa < 0.4
    fresh = twin.inverse_force.confirm_force_n(curve, answer.pressure_mpa)
    assert np.linalg.norm(fresh) == pytest.approx(target, rel=2e-3)
