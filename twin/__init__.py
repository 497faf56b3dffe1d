"""The running twin: a fitted surrogate stepping online beside a simulator.

A response table from FEA curves is the fast simulator; the twin steps the model and the table
for every command and reports where they part:

>>> import numpy as np
>>> from twin import ResponseTableSimulator, Twin
>>> p = np.linspace(0.0, 0.6, 7)
>>> tip = np.stack([np.stack([100 - 5 * p, 0 * p, -40 * p], axis=1)] * 2)  # (angle, p, xyz)
>>> table = ResponseTableSimulator([60.0, 90.0], p, tip)   # mirrored: covers 60..120 deg
>>> table.theta_range_deg
(60.0, 120.0)
>>> table.tip_scalar(0.3, 75.0).round(6).tolist()
[98.5, 0.0, -12.0]

``Twin(model, table, theta_deg=60.0).step(0.3, measurement_mm=...)`` then returns a
:class:`TwinStep` with the model's and the table's tip, both residuals and what the CUSUM
detectors of :mod:`twin.detect` reported (scaled by the model's :class:`PredictiveSpread`);
with ``adapt=True`` the model's readout follows the measurements (recursive least squares). A
:class:`LiveFEASimulator` runs sfepy in a background process instead and answers late, with
its lag reported. :func:`replay` streams a recorded run through a twin into a log table;
:mod:`twin.stream` takes live samples over UDP and :mod:`twin.dashboard` shows them in a
browser. :class:`HybridModel` (:mod:`twin.hybrid`) is a surrogate made of the FEA response as a
prior and a learned model of what it lacks (residual, or the prior as an extra input);
:class:`SettlingHybrid` (:mod:`twin.settling`) is told each step's hold (``Twin.step(...,
hold_s=)``): the FEA prior through play hysteresis, an ESN, and a two-stage viscoelastic lag.
"""

from twin.adapt import ReadoutAdapter
from twin.alarms import AlarmEvent
from twin.core import Twin, TwinStep
from twin.detect import DetectorSettings, ResidualDetector, cusum_arl0
from twin.drift import DriftingActuator
from twin.hybrid import HybridModel
from twin.inverse import InverseResult, design_search, model_inverse, static_inverse
from twin.inverse_force import ForceInverseResult, force_inverse
from twin.live import LiveFEASimulator, fea_tip_mm
from twin.replay import LOG_COLUMNS, replay
from twin.rls import RecursiveLeastSquares
from twin.settling import Relaxation, SettlingHybrid
from twin.simulator import Simulator, SimulatorReading
from twin.spread import PredictiveSpread, cv_residuals
from twin.table import ResponseTableSimulator
from twin.track import InverseESN, TrackResult, receding_horizon

__all__ = [
    "LOG_COLUMNS",
    "AlarmEvent",
    "DetectorSettings",
    "DriftingActuator",
    "HybridModel",
    "ForceInverseResult",
    "InverseESN",
    "InverseResult",
    "LiveFEASimulator",
    "ReadoutAdapter",
    "RecursiveLeastSquares",
    "Relaxation",
    "PredictiveSpread",
    "ResidualDetector",
    "ResponseTableSimulator",
    "SettlingHybrid",
    "Simulator",
    "SimulatorReading",
    "Twin",
    "TrackResult",
    "TwinStep",
    "cusum_arl0",
    "cv_residuals",
    "design_search",
    "fea_tip_mm",
    "force_inverse",
    "model_inverse",
    "receding_horizon",
    "replay",
    "static_inverse",
]
