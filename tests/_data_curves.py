"""Closed-form stand-ins for FEA response curves, for fast tests of the data machinery.

``ArcCurve`` bends the 100 mm actuator into a circular arc whose curvature grows with pressure
(tip x = sin(kL)/k, z = -(1 - cos(kL))/k) and twists it sideways by cos(theta) (so theta and
180 - theta are mirror images: x and z equal, y opposite). Not physics of the SPA: a smooth,
known curve with the contract of :class:`fea.ResponseCurve` (``tip_at``, ``save``, ``load``,
sampled ``pressures_mpa``, ``tip_mm``, ``cavity_volume_mm3``).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LENGTH_MM = 100.0


@dataclass
class ArcCurve:
    theta_deg: float
    curvature_per_mpa: float = 0.02  # 1/mm per MPa
    meta: dict | None = None

    def tip_at(self, pressure_mpa):
        p = np.atleast_1d(np.asarray(pressure_mpa, dtype=float))
        k = self.curvature_per_mpa * p * (1.0 + 0.5 * p) * np.sin(np.radians(self.theta_deg))
        k = np.where(k == 0, 1e-300, k)
        x = np.sin(k * LENGTH_MM) / k
        z = -(1.0 - np.cos(k * LENGTH_MM)) / k
        y = 0.2 * np.cos(np.radians(self.theta_deg)) * z
        return np.stack([x, y, z], axis=1)

    @property
    def pressures_mpa(self):
        return np.linspace(0.0, 0.6, 13)

    @property
    def tip_mm(self):
        return self.tip_at(self.pressures_mpa)

    @property
    def cavity_volume_mm3(self):
        return 1000.0 * (1.0 + self.pressures_mpa)

    def save(self, path):
        Path(path).write_text(json.dumps({"theta_deg": self.theta_deg,
                                          "curvature_per_mpa": self.curvature_per_mpa,
                                          "meta": self.meta}))

    @classmethod
    def load(cls, path):
        return cls(**json.loads(Path(path).read_text()))


def arc_curve(design, *, material, p_max_mpa, mesh, solver):
    """``fea.response_curve``-shaped stand-in. Logs each call to $SPATWIN_TEST_CALLS, sleeps
    $SPATWIN_TEST_SLEEP seconds, fails at the angle $SPATWIN_TEST_FAIL."""
    log = os.environ.get("SPATWIN_TEST_CALLS")
    if log:
        with open(log, "a") as fh:
            fh.write(f"{design.theta_deg}\n")
    time.sleep(float(os.environ.get("SPATWIN_TEST_SLEEP", "0")))
    if os.environ.get("SPATWIN_TEST_FAIL") == f"{design.theta_deg:g}":
        raise RuntimeError(f"Newton stalled at theta {design.theta_deg:g}")
    return ArcCurve(float(design.theta_deg), meta={"fake": True})


def coarse_fea_curve(design, *, material, p_max_mpa, mesh, solver):
    """The real :func:`fea.response_curve` with levels every 0.05 MPa; logs each call to
    $SPATWIN_TEST_CALLS."""
    from fea import response_curve

    log = os.environ.get("SPATWIN_TEST_CALLS")
    if log:
        with open(log, "a") as fh:
            fh.write(f"{design.theta_deg}\n")
    return response_curve(design, material, p_max_mpa, mesh, solver, step_mpa=0.05)
