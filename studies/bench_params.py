"""Parameters of the virtual bench (light module: no numerics imported)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["BENCH_PROFILES", "BenchEffects", "BenchParams", "PRINTED_THETAS_DEG", "bench_profile",
           "profile_name"]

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


@dataclass(frozen=True)
class BenchEffects:
    """What a harder bench profile adds to the actuator and camera of :class:`BenchParams`.

    Every effect is off at its default, so ``BenchEffects()`` is the default profile.

    Attributes
    ----------
    print_stiffness_sd
        Standard deviation of the log of each print's own stiffness factor (>= 0): the print
        at angle theta is ``exp(sd * z)`` times stiffer, ``z ~ N(0, 1)`` drawn from the seed
        and the angle (:func:`studies.bench.print_variation`).
    print_offset_mm
        Standard deviation per axis of each print's tip offset at rest, mm (>= 0), drawn the
        same way.
    mullins_ratio
        Virgin over stabilised stiffness (>= 1) of Mullins-type softening: a sequence starts
        on the virgin material (it recovered during the rest before it) and softens with the
        largest pressure it has seen and the load cycles it has completed.
    mullins_cycles
        Load cycles (pressure peaks) over which the softening completes, e-folding (> 0).
    settle_rate_gain
        Rate dependence of the fast settling (>= 0): a step's time constant is
        ``settle_tau_s * (1 + gain * rate / settle_rate_ref_mpa_s)``, ``rate`` the pressure
        change of the step over the previous hold, MPa/s.
    settle_rate_ref_mpa_s
        Reference pressure rate of that law, MPa/s (> 0).
    camera_scale
        Scale of the camera's measured frame (> 0; 1: no scale error).
    camera_rotvec_deg
        Rotation vector of the measured frame about the clamp-face origin, degrees (x, y, z).
    camera_offset_mm
        Offset of the measured frame, mm (x, y, z). The truth stays in the true frame.
    """

    print_stiffness_sd: float = 0.0
    print_offset_mm: float = 0.0
    mullins_ratio: float = 1.0
    mullins_cycles: float = 1.0
    settle_rate_gain: float = 0.0
    settle_rate_ref_mpa_s: float = 0.1
    camera_scale: float = 1.0
    camera_rotvec_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("camera_rotvec_deg", "camera_offset_mm"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3:
                raise ValueError(f"{name} must hold 3 numbers (x, y, z), got {value!r}")
            object.__setattr__(self, name, value)
        rules = {
            "print_stiffness_sd": (self.print_stiffness_sd >= 0, ">= 0"),
            "print_offset_mm": (self.print_offset_mm >= 0, ">= 0"),
            "mullins_ratio": (self.mullins_ratio >= 1, ">= 1"),
            "mullins_cycles": (self.mullins_cycles > 0, "> 0"),
            "settle_rate_gain": (self.settle_rate_gain >= 0, ">= 0"),
            "settle_rate_ref_mpa_s": (self.settle_rate_ref_mpa_s > 0, "> 0"),
            "camera_scale": (self.camera_scale > 0, "> 0"),
        }
        bad = [f"{k} must be {rule}, got {getattr(self, k)!r}" for k, (ok, rule) in rules.items()
               if not ok]
        if bad:
            raise ValueError("; ".join(bad))

    def to_dict(self) -> dict:
        """The effects as a plain dict (for metadata; tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> BenchEffects:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


#: The bench profiles by name. "default" is the bench as it always was; "hard" adds
#: print-to-print variation (4 % stiffness, 0.25 mm offsets), Mullins softening (virgin 15 %
#: stiffer, settled over ~2 cycles), rate-dependent settling and a camera calibration bias
#: (0.4 % scale, rotation about 0.3 deg, offsets of 0.2-0.3 mm).
BENCH_PROFILES: dict[str, BenchEffects] = {
    "default": BenchEffects(),
    "hard": BenchEffects(print_stiffness_sd=0.04, print_offset_mm=0.25, mullins_ratio=1.15,
                         mullins_cycles=2.0, settle_rate_gain=1.0, camera_scale=1.004,
                         camera_rotvec_deg=(0.1, 0.25, 0.15),
                         camera_offset_mm=(0.3, -0.2, 0.25)),
}


def bench_profile(profile: str | BenchEffects | None) -> BenchEffects:
    """The effects of a profile given by name (``"default"``, ``"hard"``), as effects, or
    None (the default profile)."""
    if profile is None:
        return BENCH_PROFILES["default"]
    if isinstance(profile, BenchEffects):
        return profile
    if profile not in BENCH_PROFILES:
        raise ValueError(f"bench profile must be one of {', '.join(BENCH_PROFILES)}, got "
                         f"{profile!r}")
    return BENCH_PROFILES[profile]


def profile_name(effects: BenchEffects) -> str:
    """The name of a profile's effects, or ``"custom"``."""
    return next((k for k, v in BENCH_PROFILES.items() if v == effects), "custom")
