"""Load stepping from rest on a slender body (`fea.newton.march`): the large-bending preset.

Under a pressure, the tangent at rest is nearly singular for the slender 30-chamber body: the
pressure's load stiffness is there and no stress balances it yet. Newton's first step from
rest, taken with that tangent, overshot (|R| 2.4x at 0.025 MPa, 77x at 0.00625 MPa on the
default mesh) and the first increment was cut back three times. It now starts from the
tangent predictor, with the tangent at rest unloaded (the linear solution).
"""

from __future__ import annotations

import numpy as np

from fea import presets, solve
from geometry import MeshSettings, design_preset, mesh_design


def test_first_increment_from_rest_converges_without_cut_back_and_in_equilibrium():
    # before the predictor, on this mesh: 4 increments, 38 Newton iterations, 17 tangents
    spa = mesh_design(design_preset("large-bending", theta_deg=35.0), MeshSettings(size_mm=10.0))
    res = solve(spa, presets.TPU_85A_NINJAFLEX, [0.025e6], reactions=["clamp"])
    assert res.converged, res.summary()
    assert res.status[0].increments == 1
    assert res.timings["tangents"] <= 5
    # the clamp carries the pressure's resultant (the inlet opening's p A), and the cavity grew
    load = res.pressure_resultant_n[0]
    np.testing.assert_allclose(res.reactions_n["clamp"][0], -load, atol=1e-3 * np.linalg.norm(load))
    assert res.cavity_volume_m3[0] > res.reference_cavity_volume_m3
