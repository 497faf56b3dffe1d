"""The consistent predictor of displacement-driven increments (`fea.newton`)."""

from __future__ import annotations

import numpy as np

from fea import SolverSettings, solve
from fea.verification import VERIFICATION_MATERIAL, block_mesh, uniaxial_nominal_stress_pa


def test_pure_displacement_p2_block_reaches_stretch_1_5_on_the_closed_form():
    """P2 pure-displacement form (``SolverSettings(mixed=False)``), 4 x 4 x 4 block.

    Before the consistent predictor this failed: an increment moved only the constrained
    nodes, which inverted the first element layer, and the march stopped at the first level
    (``step fell below min_step_pa``, no level reached).
    """
    side = 0.01
    stretches = np.array([1.1, 1.25, 1.5])
    mesh = block_mesh((side, side, side), (4, 4, 4))
    res = solve(mesh, VERIFICATION_MATERIAL, np.zeros(len(stretches)), pressure_on=None,
                fixed={"x0": "x", "y0": "y", "z0": "z"},
                prescribed={"x1": ("x", (stretches - 1.0) * side)},
                settings=SolverSettings(mixed=False), reactions=["x1"])
    assert res.converged, res.summary()
    nominal = res.reactions_n["x1"][:, 0] / side**2
    exact = uniaxial_nominal_stress_pa(VERIFICATION_MATERIAL, stretches)
    np.testing.assert_allclose(nominal, exact, rtol=2e-3)
    lateral = (mesh.points[:, 1] + res.displacement_m[-1][:, 1]).max() / side
    assert abs(lateral * 1.5**0.5 - 1) < 2e-3  # incompressible: lateral stretch 1/sqrt(1.5)
