"""Models of generic channel recordings: predictions after a warm-up, scored per trial.

The model is any fitted estimator of :mod:`esn` (ARX, ESN, PerAxisESN, WindowedLinear,
Standardized, LSTM) run free after ``warmup`` teacher-forced samples of each trial: the first
``warmup`` outputs are the measured ones, and the score covers only the samples after them,
which is how the model is used on a rig that starts wherever it happens to be.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from studies.channels import ChannelDataError, Trial

__all__ = ["predict_trials", "prediction_table", "score_trials"]


def predict_trials(model: Any, trials: Sequence[Trial], *, warmup: int) -> list[np.ndarray]:
    """Free-run predictions of every trial, (T_i, n_outputs) each, after ``warmup`` samples.

    ``warmup > 0`` needs the trials' measured outputs (their first ``warmup`` rows).
    """
    if warmup < 0:
        raise ChannelDataError(f"--warmup must be >= 0, got {warmup}")
    n_in = getattr(model, "n_inputs_", None)
    for trial in trials:
        if n_in is not None and trial.inputs.shape[1] != n_in:
            raise ChannelDataError(
                f"trial {trial.name!r} has {trial.inputs.shape[1]} input channels, the model "
                f"was fitted on {n_in}"
            )
        if warmup and trial.outputs is None:
            raise ChannelDataError(
                f"trial {trial.name!r}: --warmup {warmup} needs the measured outputs; name "
                "them with --outputs, or use --warmup 0"
            )
        if warmup >= len(trial.inputs):
            raise ChannelDataError(
                f"trial {trial.name!r} has {len(trial.inputs)} samples, not more than the "
                f"--warmup of {warmup}"
            )
    X = [t.inputs for t in trials]
    if not warmup:
        return model.predict(X)
    return model.predict(X, warmup=[t.outputs[:warmup] for t in trials])


def score_trials(
    trials: Sequence[Trial], predictions: Sequence[np.ndarray], outputs: Sequence[str], *,
    warmup: int,
) -> pd.DataFrame:
    """RMSE per trial and output channel over the samples after the warm-up.

    Returns a frame with columns ``trial``, ``n_scored`` and ``rmse_<output>``, plus a last row
    ``trial = "all"`` pooled over every scored sample (same units as the outputs).
    """
    rows, pooled = [], []
    for trial, pred in zip(trials, predictions, strict=True):
        err = pred[warmup:] - trial.outputs[warmup:]
        pooled.append(err)
        rows.append({"trial": trial.name, "n_scored": len(err),
                     **{f"rmse_{o}": float(np.sqrt(np.mean(err[:, k] ** 2)))
                        for k, o in enumerate(outputs)}})
    err = np.concatenate(pooled)
    rows.append({"trial": "all", "n_scored": len(err),
                 **{f"rmse_{o}": float(np.sqrt(np.mean(err[:, k] ** 2)))
                    for k, o in enumerate(outputs)}})
    return pd.DataFrame(rows)


def prediction_table(
    trials: Sequence[Trial], predictions: Sequence[np.ndarray], *, inputs: Sequence[str],
    outputs: Sequence[str], time: str | None, warmup: int,
) -> pd.DataFrame:
    """One row per sample: trial, step, time, inputs, measured outputs (when known),
    ``<output>_pred`` and ``warmup`` (True where the measured output was fed in)."""
    frames = []
    for trial, pred in zip(trials, predictions, strict=True):
        cols: dict[str, Any] = {"trial": trial.name, "step": np.arange(len(pred))}
        if time is not None and trial.time_s is not None:
            cols[time] = trial.time_s
        cols |= {name: trial.inputs[:, k] for k, name in enumerate(inputs)}
        if trial.outputs is not None:
            cols |= {name: trial.outputs[:, k] for k, name in enumerate(outputs)}
        cols |= {f"{name}_pred": pred[:, k] for k, name in enumerate(outputs)}
        cols["warmup"] = np.arange(len(pred)) < warmup
        frames.append(pd.DataFrame(cols))
    return pd.concat(frames, ignore_index=True)
