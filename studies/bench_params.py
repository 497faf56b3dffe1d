"""Parameters of the virtual bench (light module: no numerics imported)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["BenchParams", "PRINTED_THETAS_DEG"]

#: Angles of the printed actuators of the source study, degrees.
PRINTED_THETAS_DEG = (35.0, 60.0, 120.0, 145.0)


@dataclass(frozen=True)
class BenchParams:
    """How the bench's "real" actuator and camera differ from the nominal FEA.

    Attributes
    ----------
    stiffness_ratio
        Real over nominal stiffness (> 0); displacement is divided by it.
    nonlinearity
        Exponent of the pressure warp (> 0); 1 keeps the FEA curve's shape.
    p_ref_mpa
        Pressure the warp is anchored at (the curve's top), MPa.
    hysteresis_mpa
        Largest play-operator radius, MPa (>= 0; 0 switches hysteresis off).
    n_play
        Number of play operators (>= 1).
    settle_tau_s
        Time constant of the fast settling, s (>= 0).
    creep_fraction
        Share of each displacement change that arrives by slow creep, in [0, 1).
    creep_tau_s
        Time constant of the creep, s (> 0).
    noise_mm
        Camera noise standard deviation per axis, mm (>= 0).
    outlier_rate
        Probability that a recording is a tracking outlier, in [0, 1].
    outlier_mm
        Distance of an outlier from the truth, mm (>= 0).
    """

    stiffness_ratio: float = 1.15
    nonlinearity: float = 1.2
    p_ref_mpa: float = 0.6
    hysteresis_mpa: float = 0.04
    n_play: int = 5
    settle_tau_s: float = 0.8
    creep_fraction: float = 0.05
    creep_tau_s: float = 30.0
    noise_mm: float = 0.3
    outlier_rate: float = 0.005
    outlier_mm: float = 8.0

    def __post_init__(self) -> None:
        rules = {
            "stiffness_ratio": (self.stiffness_ratio > 0, "> 0"),
            "nonlinearity": (self.nonlinearity > 0, "> 0"),
            "p_ref_mpa": (0 < self.p_ref_mpa <= 0.6, "in (0, 0.6]"),
            "hysteresis_mpa": (0 <= self.hysteresis_mpa <= 0.2, "in [0, 0.2]"),
            "n_play": (self.n_play >= 1, ">= 1"),
            "settle_tau_s": (self.settle_tau_s >= 0, ">= 0"),
            "creep_fraction": (0 <= self.creep_fraction < 1, "in [0, 1)"),
            "creep_tau_s": (self.creep_tau_s > 0, "> 0"),
            "noise_mm": (self.noise_mm >= 0, ">= 0"),
            "outlier_rate": (0 <= self.outlier_rate <= 1, "in [0, 1]"),
            "outlier_mm": (self.outlier_mm >= 0, ">= 0"),
        }
        bad = [f"{k} must be {rule}, got {getattr(self, k)!r}" for k, (ok, rule) in rules.items()
               if not ok]
        if bad:
            raise ValueError("; ".join(bad))

    def to_dict(self) -> dict:
        """The parameters as a plain dict (for metadata)."""
        return dataclasses.asdict(self)
