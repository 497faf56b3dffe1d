"""Echo State Networks and the models they are judged against (arrays in, arrays out).

>>> import numpy as np
>>> from scipy.signal import lfilter
>>> from esn import ESN, nrmse
>>> rng = np.random.default_rng(0)
>>> X = [rng.uniform(0.1, 0.6, (40, 2)) for _ in range(6)]          # e.g. pressure, theta
>>> Y = [lfilter([0.3], [1, -0.7], x[:, :1], axis=0) * x[:, 1:] for x in X]   # with memory
>>> model = ESN(n_reservoir=200, spectral_radius=0.9, ridge=1e-6).fit(X, Y)
>>> pred = model.predict(X)                                         # list of (40, 1) arrays
>>> bool(nrmse(Y, pred)[0] < 0.1)
True
>>> state = model.initial_state()
>>> state, y = model.step(state, X[0][0])                           # online use
>>> bool(np.allclose(model.readout_ @ model.features(state, X[0][0]), y))
True

A real rig starts wherever it is: warm-start on K measured outputs, then run free
(:mod:`esn.warmstart`). The linear ARX anchor needs its output lags from the warm-up:

>>> arx = ARX(na=2, nb=2).fit(X, Y)
>>> warm = arx.predict(X, warmup=[y[:2] for y in Y])               # first 2 rows measured
>>> bool(np.array_equal(warm[0][:2], Y[0][:2]))
True

:func:`select_model` picks among ARX and ESNs by that deployment metric (CV over whole
sequences, free run after the warm-up). :class:`Ensemble` wraps any of them: a mean and an
interval calibrated by cross-validation (:mod:`esn.ensemble`). The LSTM lives in
:mod:`esn.lstm` (imports torch; not imported here).
"""

from esn.arx import ARX, ARXState, arx_lags_by_cv
from esn.baseline import WindowedLinear
from esn.cv import CVResult, cross_validate, kfold_sequences
from esn.ensemble import Ensemble
from esn.ensemble_io import load_ensemble, save_ensemble
from esn.estimator import NotFittedError, clone
from esn.io import load_model, save_model
from esn.metrics import max_abs_error, nrmse, rmse
from esn.model import ESN, ESNState
from esn.per_axis import PerAxisESN
from esn.scaled import Standardized
from esn.select import SelectionResult, SelectionSpace, select_model
from esn.tuning import SearchSpace, TuningResult, tune

__all__ = [
    "ARX",
    "ARXState",
    "CVResult",
    "ESN",
    "ESNState",
    "Ensemble",
    "NotFittedError",
    "PerAxisESN",
    "SearchSpace",
    "SelectionResult",
    "SelectionSpace",
    "Standardized",
    "TuningResult",
    "WindowedLinear",
    "arx_lags_by_cv",
    "clone",
    "cross_validate",
    "kfold_sequences",
    "load_ensemble",
    "load_model",
    "max_abs_error",
    "nrmse",
    "rmse",
    "save_ensemble",
    "save_model",
    "select_model",
    "tune",
]
