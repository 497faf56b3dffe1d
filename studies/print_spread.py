"""How much a new print differs from the printed ones: the group term of an ensemble's interval
at an unseen angle (issue 17; :mod:`esn.conformal`, ``calibration="new-group"``).

Each printed actuator has its own tip offset and stiffness, and an actuator at an angle never
printed is a print never seen. Against a calibrated physical response shared by every print
(the dynamic FEA response, :mod:`studies.dynamic_prior`), the recordings of the print at
``theta_g`` differ by::

    r_g(t) = a_g + b_g u_g(t) + noise + what the response misses at theta_g

``a_g`` (3,) mm the print's offset, ``b_g`` its relative travel (one number per print for
every axis: a stiffer print travels less along each), ``u_g(t)`` (3,) mm the response's
displacement from rest. Both are fitted per printed angle by least squares (samples more than
five robust standard deviations off on any axis dropped: tracking outliers). Over the n prints
(n - 1 degrees of freedom) a new print's effect at displacement ``u`` has the variance
``var(a) + 2 cov(a, b) u + var(b) u^2`` per axis; :attr:`PrintSpread.sd_mm` is its root mean
over the recorded displacements. The camera's zero error is common to every print and drops
out. What the response misses and that changes from angle to angle enters too, so on a bench
without print variation the spread is not 0 (the shipped default bench: 0.03 / 0.20 / 0.06 mm
in x / y / z, most in y, against 0.22 / 0.45 / 0.28 mm on the hard bench, whose prints draw
0.25 mm offsets and 4 % stiffness; benchmarks/RESULTS.md).

>>> import numpy as np
>>> a = np.array([[0.2, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.0, 0.0, 0.0]])  # offsets, mm
>>> spread = spread_of(a, np.zeros(3), np.zeros((3, 3)), np.ones((3, 3)))
>>> spread.round(3).tolist()  # the sd of the offsets on x, nothing on y and z
[0.2, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["PrintSpread", "print_spread", "spread_of"]

Arrays = list[np.ndarray]
_OUTLIER_SD = 5.0  # samples this many robust sd off on any axis are tracking outliers
_MAD = 1.4826


@dataclass(frozen=True)
class PrintSpread:
    """The prints' own effects at the printed angles and the spread of a new print's.

    Attributes
    ----------
    sd_mm : ndarray (3,)
        Standard deviation of a new print's effect per axis x, y, z, mm (module docstring).
    thetas_deg : tuple of float
        The printed angles, degrees.
    offsets_mm : ndarray (n, 3)
        Each print's fitted offset ``a_g``, mm (with the camera's zero error in all).
    gains : ndarray (n,)
        Each print's relative travel ``b_g`` against the response (-0.04: 4 % less).
    """

    sd_mm: NDArray
    thetas_deg: tuple[float, ...]
    offsets_mm: NDArray
    gains: NDArray

    @property
    def n_prints(self) -> int:
        """Prints the spread was estimated from (its degrees of freedom + 1)."""
        return len(self.thetas_deg)

    def record(self) -> dict:
        """As plain data (for a model's info)."""
        return {"sd_mm": self.sd_mm.tolist(), "thetas_deg": list(self.thetas_deg),
                "offsets_mm": self.offsets_mm.tolist(), "gains": self.gains.tolist()}


def spread_of(offsets_mm: NDArray, gains: NDArray, mean_u_mm: NDArray, mean_u2_mm2: NDArray
              ) -> NDArray:
    """sd (3,) mm of a new print's effect from the prints' offsets (n, 3) mm and gains (n,),
    and each print's mean displacement (n, 3) mm and mean squared displacement (n, 3) mm^2
    (module docstring; n - 1 degrees of freedom)."""
    a, b = np.asarray(offsets_mm, float), np.asarray(gains, float)
    da, db = a - a.mean(axis=0), b - b.mean()
    n = len(a)
    var_a = (da**2).sum(axis=0) / (n - 1)
    cov_ab = (da * db[:, None]).sum(axis=0) / (n - 1)
    var_b = (db**2).sum() / (n - 1)
    u, u2 = np.mean(mean_u_mm, axis=0), np.mean(mean_u2_mm2, axis=0)
    return np.sqrt(np.clip(var_a + 2.0 * cov_ab * u + var_b * u2, 0.0, None))


def _fit_print(residual: NDArray, u: NDArray) -> tuple[NDArray, float]:
    """Offset (3,) mm and gain of ``residual ~ a + b u`` (samples (m, 3) mm), outliers out."""
    dev = residual - np.median(residual, axis=0)
    mad = _MAD * np.median(np.abs(dev), axis=0)
    keep = np.all(np.abs(dev) <= _OUTLIER_SD * np.where(mad > 0, mad, np.inf), axis=1)
    r, v = residual[keep], u[keep]
    m = len(r)
    design = np.zeros((3 * m, 4))
    for axis in range(3):
        design[axis::3, axis] = 1.0
    design[:, 3] = v.ravel()
    sol = np.linalg.lstsq(design, r.ravel(), rcond=None)[0]
    return sol[:3], float(sol[3])


def input_angles_deg(X: Arrays) -> list[float]:
    """Each sequence's angle (deg, rounded to 1e-6) from its inputs (T_i, >= 2)
    ``[pressure_mpa, theta_rad, ...]``: the print it belongs to."""
    return [float(np.round(np.rad2deg(x[0, 1]), 6)) for x in X]


def print_spread(X: Arrays, Y: Arrays, T: Arrays, response=None) -> PrintSpread:
    """The prints' effects and a new print's spread (module docstring) from training
    sequences: inputs (T_i, >= 2) ``[pressure_mpa, theta_rad, ...]``, tips (T_i, 3) mm and
    step times (T_i,) s at >= 2 printed angles. ``response``: the calibrated
    :class:`twin.dynamic.DynamicResponse` (None: fitted to these sequences,
    :func:`studies.hybrid_prior.dynamic_prior`, about 10 s)."""
    if response is None:
        from studies.hybrid_prior import dynamic_prior

        response, _ = dynamic_prior(X, Y, T)
    theta = np.array(input_angles_deg(X))
    tips = response.tip_sequences(theta, [x[:, 0] for x in X], list(T))
    thetas = sorted(set(theta.tolist()))
    if len(thetas) < 2:
        raise ValueError(f"a print spread needs recordings at >= 2 printed angles, got "
                         f"{thetas}")
    fits, mean_u, mean_u2 = [], [], []
    for t in thetas:
        idx = np.flatnonzero(theta == t)
        tip = np.concatenate([tips[i] for i in idx])
        u = tip - response.tip_at(t, [0.0])[0]
        fits.append(_fit_print(np.concatenate([Y[i] for i in idx]) - tip, u))
        mean_u.append(u.mean(axis=0))
        mean_u2.append((u**2).mean(axis=0))
    offsets = np.array([f[0] for f in fits])
    gains = np.array([f[1] for f in fits])
    return PrintSpread(spread_of(offsets, gains, np.array(mean_u), np.array(mean_u2)),
                       tuple(thetas), offsets, gains)
