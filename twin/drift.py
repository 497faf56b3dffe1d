"""A bench actuator whose material softens with use, for showing online adaptation.

The actuator answers from an FEA response table with every Mooney-Rivlin modulus (bulk modulus
included) scaled by ``1 - d``. For a pressure-loaded hyperelastic body that scaling is exact:
the equilibrium with moduli ``s * c`` at pressure p is the one with moduli ``c`` at ``p / s``
(stresses are linear in the moduli, the load linear in p), so the softened tip is
``tip(p / (1 - d))`` read from the original table. The softening grows with the number of
pressure cycles c (cumulative pressure travel over ``2 * reference_pressure_mpa``, one cycle
being 0 -> reference -> 0) and saturates, like fatigue softening of a printed elastomer:

    d(c) = max_softening * (1 - exp(-c / cycles_scale)).

The table must reach ``p_max / (1 - max_softening)`` for the commands it will receive.
"""

from __future__ import annotations

import math

import numpy as np

from twin.table import ResponseTableSimulator

__all__ = ["DriftingActuator"]


class DriftingActuator:
    """Measured tip of an actuator that softens with pressure cycles (camera noise added).

    Parameters
    ----------
    table : ResponseTableSimulator
        Response of the fresh actuator.
    theta_deg : float
        Its orientation angle, degrees.
    max_softening : float
        Saturated modulus loss d_max in [0, 1).
    cycles_scale : float
        Cycles (> 0) over which the loss approaches d_max (e-folding).
    reference_pressure_mpa : float
        Pressure amplitude (> 0) that defines one cycle, MPa.
    noise_mm : float
        Standard deviation (>= 0) of the Gaussian measurement noise per axis, mm.
    seed : int
        Seed of the noise.
    """

    def __init__(
        self,
        table: ResponseTableSimulator,
        theta_deg: float,
        *,
        max_softening: float = 0.15,
        cycles_scale: float = 50.0,
        reference_pressure_mpa: float = 0.6,
        noise_mm: float = 0.05,
        seed: int = 0,
    ) -> None:
        if not 0.0 <= max_softening < 1.0:
            raise ValueError(f"max_softening must be in [0, 1), got {max_softening!r}")
        if not cycles_scale > 0.0:
            raise ValueError(f"cycles_scale must be > 0, got {cycles_scale!r}")
        if not reference_pressure_mpa > 0.0:
            raise ValueError(
                f"reference_pressure_mpa must be > 0 MPa, got {reference_pressure_mpa!r}"
            )
        if not noise_mm >= 0.0:
            raise ValueError(f"noise_mm must be >= 0 mm, got {noise_mm!r}")
        self.table = table
        self.theta_deg = float(theta_deg)
        self.max_softening = float(max_softening)
        self.cycles_scale = float(cycles_scale)
        self.reference_pressure_mpa = float(reference_pressure_mpa)
        self.noise_mm = float(noise_mm)
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        """A fresh actuator: no cycles, no softening, the noise stream restarted."""
        self.cycles = 0.0
        self._last_p = self.table.pressure_range_mpa[0]
        self._rng = np.random.default_rng(self.seed)

    @property
    def softening(self) -> float:
        """Current modulus loss d in [0, max_softening)."""
        return self.max_softening * (1.0 - math.exp(-self.cycles / self.cycles_scale))

    def true_tip_mm(self, pressure_mpa: float) -> np.ndarray:
        """Noise-free tip (3,) in mm at the current softening (does not count a cycle)."""
        p_eff = pressure_mpa / (1.0 - self.softening)
        hi = self.table.pressure_range_mpa[1]
        if p_eff > hi:
            raise ValueError(
                f"pressure_mpa={pressure_mpa!r} at softening {self.softening:.3f} needs the "
                f"table up to {p_eff:.4g} MPa, it ends at {hi:g} MPa; build the table to "
                f">= p_max / (1 - max_softening)"
            )
        return self.table.tip_scalar(p_eff, self.theta_deg)

    def measure(self, pressure_mpa: float) -> np.ndarray:
        """Apply one pressure command and return the measured tip (3,) in mm.

        The command's pressure travel is counted towards the cycles after the measurement.
        """
        tip = self.true_tip_mm(pressure_mpa)
        if self.noise_mm > 0.0:
            tip = tip + self._rng.normal(0.0, self.noise_mm, 3)
        self.cycles += abs(pressure_mpa - self._last_p) / (2.0 * self.reference_pressure_mpa)
        self._last_p = pressure_mpa
        return tip
