"""Hyperelastic FEA of soft pneumatic actuators in sfepy: verified, robust, cached.

Five-parameter Mooney-Rivlin solid (`MooneyRivlin`, nearly incompressible), total-Lagrangian
quasi-static analysis with a follower pressure on the cavity, mixed u-p Taylor-Hood elements
(P2 displacement / P1 pressure) by default, quasi-Newton iterations on a factorised tangent and
load stepping with extrapolation and automatic cut-back. A load the structure cannot take ends
in a reported failure that keeps the converged levels.

Walkthrough: uniaxial tension of a block against the incompressible closed form.

>>> import numpy as np
>>> from fea import MooneyRivlin, SolverSettings, solve
>>> from fea.verification import block_mesh, uniaxial_nominal_stress_pa
>>> mat = MooneyRivlin.from_mpa(c10=1.0, c01=0.3, c20=0.05, c11=0.02, c02=0.01,
...                             bulk_modulus=2000.0)
>>> mesh = block_mesh((0.01, 0.01, 0.01), (1, 1, 1))        # metres, named faces x0 ... z1
>>> res = solve(mesh, mat, [0.0], pressure_on=None,
...             fixed={"x0": "x", "y0": "y", "z0": "z"},      # symmetry rollers
...             prescribed={"x1": ("x", 0.005)},              # stretch 1.5
...             reactions=["x1"])
>>> res.converged
True
>>> nominal = res.reactions_n["x1"][0, 0] / 0.01**2
>>> bool(abs(nominal / uniaxial_nominal_stress_pa(mat, 1.5) - 1) < 5e-3)
True

For an SPA design, `response_curve` meshes (through `geometry`), solves 0 -> p_max once and
caches the tip curve; `simulate` reads trajectories for any pressure sequence off it::

    from geometry import SPADesign
    curve = response_curve(SPADesign(theta_deg=60), p_max_mpa=0.6, cache_dir=".cache/fea")
    curve.tip_at([0.1, 0.35, 0.6])          # (3, 3) tip positions in mm
"""

from fea.blocked import BlockedForce, blocked_curve, blocked_force
from fea.curve import ResponseCurve, response_curve, simulate
from fea.material import MooneyRivlin
from fea.material_file import load_material
from fea.presets import TPU_95A
from fea.result import LevelStatus, SolveResult
from fea.settings import SolverSettings
from fea.solver import solve

__all__ = [
    "TPU_95A",
    "BlockedForce",
    "LevelStatus",
    "MooneyRivlin",
    "ResponseCurve",
    "SolveResult",
    "SolverSettings",
    "blocked_curve",
    "blocked_force",
    "load_material",
    "response_curve",
    "simulate",
    "solve",
]
