"""Settled recordings made from the shipped nominal FEA curves with a known stiffness scale and
per-angle tip offsets (shared by the calibration and rest-zero tests)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from studies.bench_params import PRINTED_THETAS_DEG as PRINTED
from studies.calibration import ScaledCurve

__all__ = ["PRINTED", "settled_recordings"]


def settled_recordings(curves, scale: float, offsets=None, noise_mm: float = 0.0,
                       seed: int = 0) -> pd.DataFrame:
    """Settled tips (mm) of the material scaled by ``scale`` at the printed angles, 40 random
    pressures (MPa), each angle shifted by its row of ``offsets`` (4, 3) mm, camera noise
    ``noise_mm``."""
    rng = np.random.default_rng(seed)
    p = np.round(rng.uniform(0.1, 0.6, 40), 2)
    frames = []
    for i, t in enumerate(PRINTED):
        xyz = ScaledCurve(curves[t], scale).tip_at(p)
        xyz = xyz + (0.0 if offsets is None else offsets[i]) + rng.normal(0, noise_mm, xyz.shape)
        frames.append(pd.DataFrame({"theta_deg": t, "pressure_mpa": p, "x_mm": xyz[:, 0],
                                    "y_mm": xyz[:, 1], "z_mm": xyz[:, 2]}))
    return pd.concat(frames, ignore_index=True)
