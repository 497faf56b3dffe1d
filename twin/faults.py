"""Faults injected into a recorded run at a known step, to measure what the alarms find.

A run is the tidy table the twin replays (rows in replay order, ``x_mm, y_mm, z_mm`` measured).
From row ``step`` on:

- ``leak``: the pressure reaching the chamber is ``1 - size`` of the command (``size`` 0.15);
- ``stiffening``: the actuator is ``1 + size`` times stiffer, its displacement from rest divided
  by that (``size`` 0.10);
- ``offset``: the camera reads every position ``size`` mm further along ``axis`` (2 mm);
- ``dropout``: the tracker loses the marker for ``size`` seconds of the run's clock: NaN (1 s);
- ``marker_swap``: the tracker follows a neighbouring marker on the free-end face, ``size`` mm
  away along ``axis`` (5 mm), from then on.

Leak and stiffening change the actuator, so the measurement is made again: ``respond(pressure,
hold, gain)`` (e.g. :func:`studies.bench_faults.bench_responder`) gives the true tip of one
sequence, and the run's own camera noise (measured - true, so its outliers too) is added back.
The others act on the camera only.

>>> import pandas as pd
>>> run = pd.DataFrame({"sequence_id": [0, 0, 0], "time_s": [0.0, 1.0, 2.0],
...                     "x_mm": [1.0, 1.0, 1.0], "y_mm": 0.0, "z_mm": 0.0})
>>> inject(run, Fault("offset", step=1, size=2.0, axis="x"))["x_mm"].tolist()
[1.0, 3.0, 3.0]
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from twin.alarms import AXES
from twin.errors import TwinError

__all__ = ["FAULT_KINDS", "Fault", "inject"]

#: Fault kinds and their default sizes (fraction, fraction, mm, s, mm).
FAULT_KINDS = {"leak": 0.15, "stiffening": 0.10, "offset": 2.0, "dropout": 1.0,
               "marker_swap": 5.0}
_MEASURED = ["x_mm", "y_mm", "z_mm"]
_TRUE = ["x_true_mm", "y_true_mm", "z_true_mm"]

Responder = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Fault:
    """One fault from row ``step`` of a run on.

    Attributes
    ----------
    kind : str
        A key of :data:`FAULT_KINDS`.
    step : int
        First faulty row (>= 0), in replay order.
    size : float, optional
        Its size (see the module docstring; default from :data:`FAULT_KINDS`).
    axis : str
        ``"x"``, ``"y"`` or ``"z"``: direction of an offset or a marker swap.
    """

    kind: str
    step: int
    size: float | None = None
    axis: str = "y"

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise TwinError(f"fault kind must be one of {sorted(FAULT_KINDS)}, "
                             f"got {self.kind!r}")
        if self.step < 0:
            raise TwinError(f"fault step must be >= 0, got {self.step!r}")
        if self.axis not in AXES:
            raise TwinError(f"fault axis must be one of {AXES}, got {self.axis!r}")
        if self.size is None:
            object.__setattr__(self, "size", FAULT_KINDS[self.kind])
        if self.kind in ("leak", "stiffening") and not 0.0 < self.size < 1.0:
            raise TwinError(f"a {self.kind} size is a fraction in (0, 1), got {self.size!r}")

    @property
    def label(self) -> str:
        """E.g. ``"leak 15 %"`` or ``"offset 2 mm along y"``."""
        if self.kind in ("leak", "stiffening"):
            return f"{self.kind} {self.size * 100:g} %"
        if self.kind == "dropout":
            return f"dropout {self.size:g} s"
        return f"{self.kind} {self.size:g} mm along {self.axis}"


def inject(run: pd.DataFrame, fault: Fault, respond: Responder | None = None) -> pd.DataFrame:
    """A copy of ``run`` with ``fault`` in its measurements and a boolean ``fault`` column.

    Parameters
    ----------
    run : DataFrame
        Rows in replay order with ``sequence_id, time_s, x_mm, y_mm, z_mm`` (plus
        ``pressure_mpa, hold_s, x_true_mm, y_true_mm, z_true_mm`` for a leak or stiffening).
    fault : Fault
    respond : callable, optional
        ``respond(pressure_mpa (n,), hold_s (n,), gain (n,)) -> tip (n, 3)`` mm of one
        sequence; needed by a leak and a stiffening.
    """
    if not 0 <= fault.step < len(run):
        raise TwinError(f"fault step {fault.step} is outside the run's {len(run)} rows")
    out = run.reset_index(drop=True).copy()
    hit = np.arange(len(out)) >= fault.step
    meas = out[_MEASURED].to_numpy(dtype=float, copy=True)
    a = AXES.index(fault.axis)
    if fault.kind in ("offset", "marker_swap"):
        meas[hit, a] += fault.size
    elif fault.kind == "dropout":
        seq = out["sequence_id"].to_numpy()
        t = out["time_s"].to_numpy(dtype=float)
        start = fault.step
        hit = (seq == seq[start]) & (t >= t[start]) & (t < t[start] + fault.size)
        hit[start] = True
        meas[hit] = np.nan
    else:
        if respond is None:
            raise TwinError(f"a {fault.kind} changes the actuator: pass respond(pressure, "
                             "hold, gain), e.g. studies.bench_faults.bench_responder(theta)")
        noise = meas - out[_TRUE].to_numpy(dtype=float)
        p = out["pressure_mpa"].to_numpy(dtype=float)
        leak = fault.size if fault.kind == "leak" else 0.0
        gain = np.where(hit, 1.0 + fault.size, 1.0) if fault.kind == "stiffening" else None
        for _, rows in out.groupby("sequence_id", sort=False).indices.items():
            if not hit[rows].any():
                continue
            p_eff = np.where(hit[rows], p[rows] * (1.0 - leak), p[rows])
            g = np.ones(len(rows)) if gain is None else gain[rows]
            truth = respond(p_eff, out["hold_s"].to_numpy(dtype=float)[rows], g)
            meas[rows] = np.where(hit[rows, None], truth + noise[rows], meas[rows])
    out[_MEASURED] = meas
    out["fault"] = hit
    return out
