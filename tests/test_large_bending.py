"""The large-bending design preset: feasible over the study's angles, inside the wall-stress
limit at its p_max (0.7 MPa), and (slow) bending toward 90 deg with >= 30 mm of x travel on a
coarse mesh.

The >= 90 deg at p_max on the preset's own mesh (the default 4 mm one: 91.8 deg), the mesh
convergence, theta = 35/145 and the per-angle times are benchmarks/bench_large_bending.py's
(benchmarks/RESULTS.md, "Large bending, mesh-converged").
"""

from __future__ import annotations

import numpy as np
import pytest

from fea import SolverSettings, presets
from fea.curve import curve_from_result, curve_pressures_mpa
from fea.pressure_limit import check_pressure
from fea.solver import solve
from geometry import DESIGN_PRESETS, MeshSettings, design_preset, mesh_design
from geometry.errors import DesignError

P_MAX_MPA = presets.DESIGN_P_MAX_MPA["large-bending"]
COARSE = MeshSettings(size_mm=6.0)


def _material(name: str):
    return getattr(presets, presets.DESIGN_MATERIALS[name])


@pytest.mark.parametrize("theta", [35.0, 90.0, 145.0])
def test_preset_is_feasible_and_inside_the_wall_stress_limit(theta):
    design = design_preset("large-bending", theta_deg=theta)
    assert design.wall_thickness_mm == DESIGN_PRESETS["large-bending"]["wall_thickness_mm"]
    check_pressure(P_MAX_MPA, design, _material("large-bending"))  # raises if above the limit


def test_every_design_preset_names_a_material_preset():
    assert set(presets.DESIGN_MATERIALS) == set(DESIGN_PRESETS)
    assert set(presets.DESIGN_P_MAX_MPA) == set(DESIGN_PRESETS)
    assert presets.DESIGN_P_MAX_MPA["default"] == 0.6  # the source study's
    assert set(presets.DESIGN_MATERIALS.values()) <= set(presets.__all__)
    with pytest.raises(DesignError, match="did you mean 'large-bending'"):
        design_preset("large_bending")


@pytest.mark.slow
def test_large_bending_preset_bends_toward_90_deg_at_its_p_max_on_a_coarse_mesh():
    """6 mm elements bend less than the preset's 4 mm mesh at p_max (the coarse mesh is the
    stiffer one at these pressures), so 85 deg bounds them from below; the 4 mm figure
    (91.8 deg, and 92.3 with 2 mm wall elements) is the benchmark's."""
    design = design_preset("large-bending", theta_deg=90.0)
    material = _material("large-bending")
    spa = mesh_design(design, COARSE)
    levels = curve_pressures_mpa(P_MAX_MPA, 0.1)
    res = solve(spa, material, levels[1:] * 1e6)
    assert res.converged, res.summary()
    curve = curve_from_result(design, res, material, COARSE, SolverSettings(), spa.meta)
    assert curve.bend_deg[-1] >= 85.0
    assert abs(curve.tip_mm[-1, 0] - curve.tip_mm[0, 0]) >= 30.0
    assert abs(curve.twist_deg[-1]) < 1.0  # theta = 90: bending in the x-z plane
    assert np.all(np.diff(curve.bend_deg) > 0)  # the bend grows with the pressure
    assert res.min_jacobian().min() > 0.0
