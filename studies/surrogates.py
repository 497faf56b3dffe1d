"""The surrogate models of the generalisation study, trained and called alike.

Every model maps the inputs ``u = [pressure_mpa, theta_rad]`` of a sequence to the tip
``[x_mm, y_mm, z_mm]``. The LSTM of protocol A is one-step-ahead (its window holds the true
past positions), so every model is called as ``predict(X, times, Y_true)``; the others ignore
``Y_true``.

What to train is a list of :class:`ModelEntry` (a name, a kind and its budget), e.g. from a
study configuration file; :data:`KINDS` lists the kinds and their parameters with defaults:

- ``esn``, ``esn-tuned``, ``windowed-linear``, ``arx``, ``lstm``: today's models;
- ``esn-table1``: the source study's Table 1 ESN (:meth:`esn.PerAxisESN.paper_table1`: one
  ESN per axis with its published size, scalings, radius, sparsity and ridge, readout on
  ``[u; x]`` without intercept, reservoir seed 123 as published), trained on the study's
  training sequences;
- ``hybrid``: the FEA prior plus a learned ESN (:class:`twin.hybrid.HybridModel`). ``prior``:
  ``"nominal"`` (the nominal FEA curves shipped with the bench, the curves the bench was made
  from) or ``"calibrated"`` (those curves for the stiffness scale calibrated on the training
  recordings, :func:`studies.hybrid_prior.calibrated_prior`) or ``"dynamic"`` (the calibrated
  dynamic FEA response fitted to them, :func:`studies.hybrid_prior.dynamic_prior`: the model
  then takes each step's hold from the step times, ``Surrogate.needs_holds``, and learns and
  predicts in the frame the calibration found: the recordings minus the printed angles' mean
  offset, the camera's zero error) or ``"dynamic-unzeroed"`` (the same in the recordings'
  frame); ``mode``: ``"residual"`` (the
  ESN learns recording - prior), ``"input"`` (the prior is an extra ESN input) or ``"auto"``
  (the one with the lower CV RMSE on the training sequences); the ESN's ``sizes`` (picked by
  CV as for ``esn``), ``spectral_radius``, ``sparsity``, ``ridge`` and ``n_folds``.

An entry may carry ``ensemble=EnsembleSpec(members, bootstrap, noise_mm)`` (in a TOML file
``ensemble = {members = 8, bootstrap = true}``; every kind but ``lstm``): the model is then an
:class:`esn.Ensemble` of ``members`` copies over reservoir seeds and bootstrap resamples of the
training sequences, its prediction the members' mean, with a 90 % interval for the noise-free
tip at a new print, calibrated on the training data only (``calibration="new-group"``: the
5-fold CV by sequence's error, the spread of the printed angles' own offsets and stiffnesses
against the calibrated dynamic FEA, :mod:`studies.print_spread`, with Student's t over the
printed angles, and the interpolation error that leaving out each interior printed angle
shows beyond those, growing with the gap ``(theta - a)(b - theta)`` to the printed angles
``a < theta < b`` around the new one, in quadrature per axis; the camera noise ``noise_mm``
removed, taken from the data's metadata by :func:`resolve_entry`, which the study applies to
every entry before training; see :mod:`esn.conformal` and benchmarks/RESULTS.md).

The calling convention (what the scoring uses):

- ``Surrogate.predict(X, times, Y_true) -> P``: per sequence a (T_i, 3) tip in mm (an
  ensemble's mean);
- ``Surrogate.predict_interval(X, times, Y_true) -> (P, lo, hi)``: the same ``P`` and the
  lower / upper bounds of the 90 % interval, lists of (T_i, 3) arrays in mm; ``lo`` and ``hi``
  are None for a model without an interval (``Surrogate.has_interval`` says which). The
  scored predictions then carry ``x_lo_mm, x_hi_mm, y_lo_mm, y_hi_mm, z_lo_mm, z_hi_mm``;
  ``Surrogate.info["interval"]`` holds the level (0.9), the members, the calibration folds
  and factors.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from esn import (
    ARX,
    ESN,
    Ensemble,
    PerAxisESN,
    WindowedLinear,
    arx_lags_by_cv,
    clone,
    cross_validate,
    tune,
)

if TYPE_CHECKING:
    from studies.print_spread import PrintSpread

__all__ = ["KINDS", "EnsembleSpec", "ModelEntry", "Param", "Surrogate", "SurrogateConfig",
           "resolve_entry", "train_entry", "train_surrogates"]

logger = logging.getLogger(__name__)

#: Readout of the study's ESNs: [1; u; x], with an intercept. Without it the x axis (tip at
#: ~140 mm) must build its offset from the theta input, which then moves with theta: measured
#: x RMSE 2.1 mm at the unseen angles (max 27 mm) with the fixed ESN, against a 2.6 mm range.
READOUT = "1_u_x"
LSTM_PROTOCOLS = ("A", "A-free", "B")

Arrays = list[np.ndarray]


@dataclass(frozen=True)
class Param:
    """One parameter of a model kind: its default and what is allowed.

    ``default`` fixes the type: int, float (ints accepted), str, or a tuple of one of them.
    ``low`` is the least allowed number (``open_low``: excluded), ``high`` the largest
    (excluded); ``choices`` the allowed strings.
    """

    default: Any
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    choices: tuple[str, ...] = ()

    def allowed(self) -> str:
        """What the parameter takes, in words (for error messages)."""
        item = self.default[0] if isinstance(self.default, tuple) else self.default
        kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[
            type(item)]
        if self.choices:
            kind = "one of " + ", ".join(repr(c) for c in self.choices)
        bounds = []
        if self.low is not None:
            bounds.append(f"{'>' if self.open_low else '>='} {self.low:g}")
        if self.high is not None:
            bounds.append(f"< {self.high:g}")
        text = kind + (" " + " and ".join(bounds) if bounds else "")
        return f"a non-empty list, each {text}" if isinstance(self.default, tuple) else text

    def check(self, value: Any) -> Any:
        """``value`` in the parameter's type (lists as tuples); ValueError if not allowed."""
        if isinstance(self.default, tuple):
            if not isinstance(value, list | tuple) or not value:
                raise ValueError(self.allowed())
            item = Param(self.default[0], self.low, self.high, self.open_low, self.choices)
            try:
                return tuple(item.check(v) for v in value)
            except ValueError:
                raise ValueError(self.allowed()) from None
        want = type(self.default)
        ok = (isinstance(value, want) and not (want is not bool and isinstance(value, bool))) \
            or (want is float and isinstance(value, int) and not isinstance(value, bool))
        if ok and want in (int, float):
            ok = np.isfinite(value) and (
                self.low is None or (value > self.low if self.open_low else value >= self.low)
            ) and (self.high is None or value < self.high)
        if ok and self.choices:
            ok = value in self.choices
        if not ok:
            raise ValueError(self.allowed())
        return float(value) if want is float else value


def _esn_params(sizes: tuple[int, ...]) -> dict[str, Param]:
    """The fixed-parameter ESN's budget (the source study's fixed parameters by default)."""
    return {"sizes": Param(sizes, low=1), "n_folds": Param(4, low=2),
            "spectral_radius": Param(0.95, low=0, open_low=True),
            "sparsity": Param(0.97, low=0, high=1), "ridge": Param(0.1, low=0)}


#: Model kinds and their parameters (the budget), with the source study's values as defaults.
KINDS: dict[str, dict[str, Param]] = {
    "esn": _esn_params((100, 300, 1000, 2000)),
    "esn-tuned": {"trials": Param(25, low=1), "rounds": Param(3, low=1),
                  "n_folds": Param(4, low=2), "start_size": Param(100, low=1)},
    "lstm": {"hidden": Param(512, low=1), "epochs": Param(400, low=1),
             "batch": Param(64, low=1), "lr": Param(3e-3, low=0, open_low=True),
             "protocols": Param(("A", "A-free"), choices=LSTM_PROTOCOLS)},
    "windowed-linear": {"window": Param(20, low=1)},
    "arx": {"lags": Param((1, 2, 3, 4, 6, 8, 10), low=1), "warmup": Param(10, low=1),
            "n_folds": Param(4, low=2), "ridge": Param(0.0, low=0)},
    "esn-table1": {},
    "hybrid": {"prior": Param("nominal", choices=("nominal", "calibrated", "dynamic",
                                                    "dynamic-unzeroed")),
               "mode": Param("auto", choices=("residual", "input", "auto")),
               **_esn_params((100, 300))},
}
#: Kinds named in the study's design that do not exist yet, with the reason (none left).
NOT_AVAILABLE: dict[str, str] = {}
#: Level of the ensembles' intervals.
INTERVAL_LEVEL = 0.9


@dataclass(frozen=True)
class EnsembleSpec:
    """An ensemble over reservoir seeds and bootstrap resamples (:class:`esn.Ensemble`).

    Attributes
    ----------
    members
        Number of members, >= 1.
    bootstrap
        Train each member on a resample of the training sequences (within each angle).
    noise_mm
        The camera's noise (standard deviation per axis, mm) in the training recordings: the
        interval is then for the noise-free tip (:mod:`esn.ensemble`); 0 makes it one for a
        new recording. None: the data's own figure, filled in by :func:`resolve_entry` (the
        bench's ``bench_params.noise_mm`` in its metadata; 0 for data without one).
    """

    members: int = 8
    bootstrap: bool = True
    noise_mm: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.members, bool) or not isinstance(self.members, int) \
                or self.members < 1:
            raise ValueError(f"ensemble members must be an integer >= 1, got {self.members!r}")
        if not isinstance(self.bootstrap, bool):
            raise ValueError(f"ensemble bootstrap must be true or false, got "
                             f"{self.bootstrap!r}")
        if self.noise_mm is not None and not (
                isinstance(self.noise_mm, int | float) and not isinstance(self.noise_mm, bool)
                and np.isfinite(self.noise_mm) and self.noise_mm >= 0):
            raise ValueError(f"ensemble noise_mm must be a number >= 0, got {self.noise_mm!r}")

    @classmethod
    def of(cls, value: EnsembleSpec | dict | None) -> EnsembleSpec | None:
        """An EnsembleSpec from itself, a mapping (``{members, bootstrap, noise_mm}``) or
        None."""
        if value is None or isinstance(value, EnsembleSpec):
            return value
        fields = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(value, dict) or set(value) - fields:
            raise ValueError(f"ensemble takes {', '.join(sorted(fields))}, got {value!r}")
        return cls(**value)


def resolve_entry(entry: ModelEntry, data_meta: dict) -> ModelEntry:
    """``entry`` with its ensemble's ``noise_mm`` taken from the data's metadata when it is
    None (the bench's ``bench_params.noise_mm``, else 0); other entries unchanged."""
    spec = entry.ensemble
    if spec is None or spec.noise_mm is not None:
        return entry
    noise = float((data_meta.get("bench_params") or {}).get("noise_mm", 0.0))
    return dataclasses.replace(entry, ensemble=dataclasses.replace(spec, noise_mm=noise))


@dataclass(frozen=True)
class ModelEntry:
    """One model to train: a name (label in tables), a kind of :data:`KINDS`, the parameters
    that differ from the kind's defaults (sorted ``(key, value)`` pairs) and, optionally, an
    ensemble (:class:`EnsembleSpec`, or a mapping ``{members, bootstrap}``)."""

    name: str
    kind: str
    params: tuple[tuple[str, Any], ...] = ()
    ensemble: EnsembleSpec | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(NOT_AVAILABLE.get(self.kind) or
                             f"model kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        unknown = sorted(set(dict(self.params)) - set(KINDS[self.kind]))
        if unknown:
            raise ValueError(f"{self.kind} takes {', '.join(KINDS[self.kind])}; got {unknown}")
        object.__setattr__(self, "params", tuple(sorted(self.params)))
        object.__setattr__(self, "ensemble", EnsembleSpec.of(self.ensemble))
        if self.ensemble is not None and self.kind == "lstm":
            raise ValueError(f"{self.name}: ensemble is not available for lstm entries in "
                             "the study (the LSTM-A and A-free pair shares one network); "
                             "esn.Ensemble takes an LSTMRegressor directly")

    def get(self, key: str) -> Any:
        """The parameter ``key``, or the kind's default."""
        return dict(self.params).get(key, KINDS[self.kind][key].default)

    def as_dict(self) -> dict:
        """Name, kind, every parameter (defaults included) and the ensemble if any, as plain
        data."""
        out = {"name": self.name, "kind": self.kind,
               "params": {k: self.get(k) for k in KINDS[self.kind]}}
        if self.ensemble is not None:
            out["ensemble"] = dataclasses.asdict(self.ensemble)
        return out


@dataclass(frozen=True)
class SurrogateConfig:
    """Today's five models in one place (the study's defaults).

    Attributes
    ----------
    esn_sizes
        Reservoir sizes of the fixed-parameter ESN sweep (the source study's fixed
        parameters: spectral radius 0.95, sparsity 0.97, ridge 0.1); the size with the
        best cross-validated RMSE is kept.
    n_folds
        Folds of the cross-validation by sequence (size sweep and tuning).
    tune_trials, tune_rounds
        optuna trials per round and the most rounds of the alternation, per axis.
    baseline_window
        Past inputs seen by the windowed linear baseline (steps).
    lstm_protocols
        LSTM protocols to score ("A" one-step-ahead, "A-free" closed loop; "B" optional).
    lstm_hidden, lstm_epochs, lstm_batch, lstm_lr
        LSTM size and training (see :class:`esn.lstm.LSTMRegressor`; the paper's batch 1 for
        500 epochs is hours on a laptop, the batched default reaches the same validation error
        far faster, see benchmarks/RESULTS.md).
    seed
        Seed of every model and split.
    """

    esn_sizes: tuple[int, ...] = (100, 300, 1000, 2000)
    n_folds: int = 4
    tune_trials: int = 25
    tune_rounds: int = 3
    baseline_window: int = 20
    lstm_protocols: tuple[str, ...] = ("A", "A-free")
    lstm_hidden: int = 512
    lstm_epochs: int = 400
    lstm_batch: int = 64
    lstm_lr: float = 3e-3
    seed: int = 42

    def __post_init__(self) -> None:
        self.entries()  # checks every value

    def entries(self) -> tuple[ModelEntry, ...]:
        """The models as entries: ESN-fixed, ESN-tuned, Linear-window, LSTM (-A, -A-free)."""
        def entry(name: str, kind: str, **params) -> ModelEntry:
            checked = []
            for k, v in params.items():
                try:
                    checked.append((k, KINDS[kind][k].check(v)))
                except ValueError as exc:
                    raise ValueError(f"SurrogateConfig: {name} {k} must be {exc}, "
                                     f"got {v!r}") from None
            return ModelEntry(name, kind, tuple(checked))

        return (
            entry("ESN-fixed", "esn", sizes=self.esn_sizes, n_folds=self.n_folds),
            entry("ESN-tuned", "esn-tuned", trials=self.tune_trials, rounds=self.tune_rounds,
                  n_folds=self.n_folds),
            entry("Linear-window", "windowed-linear", window=self.baseline_window),
            entry("LSTM", "lstm", hidden=self.lstm_hidden, epochs=self.lstm_epochs,
                  batch=self.lstm_batch, lr=self.lstm_lr, protocols=self.lstm_protocols),
        )


@dataclass
class Surrogate:
    """A trained model with the study's calling convention.

    Attributes
    ----------
    name
        Label in tables and plots.
    model
        The fitted estimator.
    needs_true_past
        Whether predictions read the true past outputs (LSTM protocol A).
    train_time_s
        Wall time of training (including any tuning), s.
    info
        Chosen hyperparameters and other facts for the report.
    """

    name: str
    model: Any
    needs_true_past: bool = False
    train_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def needs_holds(self) -> bool:
        """Whether the model takes every step's hold as a third input (a hybrid with a
        dynamic prior, :mod:`twin.hybrid`; or an ensemble of them)."""
        from twin.hybrid import takes_holds

        model = getattr(self.model, "estimator", self.model)  # an ensemble's template
        return takes_holds(getattr(model, "prior", None))

    def inputs(self, X: Arrays, times: Arrays) -> Arrays:
        """The model's inputs: ``X`` (T_i, 2), with the holds from the step times (T_i,) s
        as a third column if :attr:`needs_holds`."""
        if not self.needs_holds:
            return X
        from studies.hybrid_prior import with_holds

        return with_holds(X, times)

    def predict(self, X: Arrays, times: Arrays, Y_true: Arrays) -> Arrays:
        """Tip (T_i, 3) mm for each sequence's inputs (T_i, 2) and step times (T_i,) s."""
        if hasattr(self.model, "protocol"):  # the LSTM takes times (and A the true past)
            return self.model.predict(X, times, y_true_past=Y_true if self.needs_true_past
                                      else None)
        return self.model.predict(self.inputs(X, times))

    @property
    def has_interval(self) -> bool:
        """Whether the model gives an interval (an ensemble)."""
        return isinstance(self.model, Ensemble)

    def predict_interval(self, X: Arrays, times: Arrays, Y_true: Arrays
                         ) -> tuple[Arrays, Arrays | None, Arrays | None]:
        """Tip and the 90 % interval's lower and upper bounds, lists of (T_i, 3) mm (the
        bounds None for a model without an interval); arguments as :meth:`predict`."""
        if not self.has_interval:
            return self.predict(X, times, Y_true), None, None
        from studies.print_spread import input_angles_deg

        return self.model.predict_interval(self.inputs(X, times), groups=input_angles_deg(X))

    def save(self, folder: Path) -> Path:
        """Write the model under ``folder`` (:func:`studies.surrogate_files.save_model_file`:
        ``.npz`` + JSON for ESNs, a directory for LSTMs, ensembles and hybrids)."""
        folder.mkdir(parents=True, exist_ok=True)
        if isinstance(self.model, WindowedLinear):
            return folder  # a linear baseline is refitted in milliseconds; nothing to keep
        from studies.surrogate_files import save_model_file

        return folder / save_model_file(self.model, folder, self.name)


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def _fixed_esn_template(e: ModelEntry, n: int, seed: int) -> ESN:
    """The fixed-parameter ESN of entry ``e`` with ``n`` reservoir units."""
    return ESN(n_reservoir=n, spectral_radius=e.get("spectral_radius"),
               sparsity=e.get("sparsity"), ridge=e.get("ridge"), readout=READOUT, seed=seed)


def _best_by_cv(X: Arrays, Y: Arrays, e: ModelEntry, seed: int, candidates: dict) -> tuple:
    """The key of ``candidates`` (key -> unfitted model) with the lowest CV RMSE, and every
    key's CV RMSE (mm, mean over folds and axes)."""
    scores = {}
    for key, model in candidates.items():
        scores[key] = cross_validate(model, X, Y, n_folds=e.get("n_folds"), seed=seed).mean()
        logger.info("%s %s: CV RMSE %.3f mm", e.name, key, scores[key])
    return min(scores, key=scores.get), scores


def _fixed_esn(X: Arrays, Y: Arrays, e: ModelEntry, seed: int) -> list[Surrogate]:
    """The source study's fixed-parameter ESN with its size picked by cross-validation."""
    start = time.perf_counter()
    best, scores = _best_by_cv(X, Y, e, seed, {n: _fixed_esn_template(e, n, seed)
                                              for n in e.get("sizes")})
    model = _fixed_esn_template(e, best, seed).fit(X, Y)
    return [Surrogate(e.name, model, train_time_s=time.perf_counter() - start,
                      info={"n_reservoir": best, "cv_rmse_mm_by_size": scores})]


def _table1_esn(X: Arrays, Y: Arrays, e: ModelEntry) -> list[Surrogate]:
    """The source study's Table 1 per-axis ESN, as published (its own seed 123)."""
    model, dt = _timed(PerAxisESN.paper_table1().fit, X, Y)
    return [Surrogate(e.name, model, train_time_s=dt,
                      info={"published": "Table 1 (x / y / z sizes 2065 / 100 / 100, seed "
                                         "123, readout [u; x])"})]


def _hybrid(X: Arrays, Y: Arrays, T: Arrays, e: ModelEntry, seed: int) -> list[Surrogate]:
    """FEA prior + fixed-parameter ESN; the ESN's size and (``mode="auto"``) the mode picked
    together by cross-validation on the training sequences."""
    from studies.hybrid_prior import calibrated_prior, dynamic_prior, nominal_prior, with_holds
    from twin.hybrid import MODES, HybridModel

    start = time.perf_counter()
    info = {"prior": e.get("prior")}
    if e.get("prior") == "nominal":
        prior = nominal_prior()
    elif e.get("prior") == "calibrated":
        prior, cal = calibrated_prior(X, Y, T)
        info["calibration"] = {"scale": cal.scale, "residual_mm": cal.residual_mm,
                               "nominal_residual_mm": cal.nominal_residual_mm}
    else:
        prior, cal = dynamic_prior(X, Y, T)
        info["dynamic"] = cal.record()
        X = with_holds(X, T)
        if e.get("prior") == "dynamic":  # learn in the frame the calibration found
            info["recording_offset_mm"] = prior.recording_offset_mm.tolist()
            Y = [y - prior.recording_offset_mm for y in Y]
    modes = MODES if e.get("mode") == "auto" else (e.get("mode"),)
    candidates = {(mode, n): HybridModel(_fixed_esn_template(e, n, seed), prior=prior,
                                         mode=mode)
                  for mode in modes for n in e.get("sizes")}
    best, scores = _best_by_cv(X, Y, e, seed, candidates)
    model = candidates[best].fit(X, Y)
    return [Surrogate(e.name, model, train_time_s=time.perf_counter() - start,
                      info={**info, "mode": best[0], "n_reservoir": best[1],
                            "cv_rmse_mm": {f"{m} N={n}": v for (m, n), v in scores.items()}})]


def _ensembled(s: Surrogate, X: Arrays, Y: Arrays, spec: EnsembleSpec, seed: int,
               prints: PrintSpread | None) -> Surrogate:
    """``s`` with its model replaced by an ensemble of its kind (its chosen settings), the
    interval calibrated for a new print at an unseen angle (``calibration="new-group"``,
    :mod:`esn.conformal`): the error of a new sequence (5-fold CV by sequence), the new
    print's own offset and stiffness (``prints``, the spread of the printed angles' own
    effects, :mod:`studies.print_spread`; Student's t over the printed angles) and the
    interpolation error beyond those two that holding out each printed angle strictly
    inside the printed range shows (60 and 120 deg of the bench's four), in units of the
    members' spread and of the gap geometry ``(theta - a)(b - theta)`` between the printed
    angles around it (:func:`esn.conformal.gap_geometry`: zero at a printed angle, 900 deg^2
    at 90 deg between 60 and 120). The end angles are not held out: that is an extrapolation
    25 deg past every trained angle, and every angle the study scores lies inside the
    printed range (benchmarks/RESULTS.md). With fewer than three printed angles there is no
    interior one: k-fold alone. The settings of ``s`` (its size, mode, lags) were chosen on
    all the training sequences, the held-out angle's among them."""
    from studies.print_spread import input_angles_deg

    start = time.perf_counter()
    groups = input_angles_deg(X)
    new_group = len(set(groups)) >= 3
    ens = Ensemble(clone(s.model), members=spec.members, bootstrap=spec.bootstrap,
                   level=INTERVAL_LEVEL, calibration="new-group" if new_group else "k-fold",
                   n_folds=5, noise_sd=spec.noise_mm or 0.0,
                   group_sd=prints.sd_mm.tolist() if new_group else 0.0, seed=seed)
    ens.fit(X, Y, groups=groups)
    info = dict(s.info, interval={"level": INTERVAL_LEVEL, **dataclasses.asdict(spec),
                                  **ens.calibration_,
                                  "scale": ens.scale_.tolist(),
                                  "spread_floor_mm": ens.spread_floor_.tolist(),
                                  "group_half_width_mm": ens.group_half_width_.tolist(),
                                  "interpolation_scale_per_deg":
                                      ens.interpolation_scale_.tolist(),
                                  **({"prints": prints.record()} if new_group else {})})
    return dataclasses.replace(s, model=ens, info=info,
                               train_time_s=s.train_time_s + time.perf_counter() - start)


def _prints(s: Surrogate, X: Arrays, Y: Arrays, T: Arrays) -> PrintSpread | None:
    """The printed angles' print spread (:func:`studies.print_spread.print_spread`) against
    the dynamic prior of ``s`` if it has one, else against one fitted to the recordings; None
    with fewer than three printed angles (no interior one: the ensemble is k-fold only)."""
    from studies.print_spread import input_angles_deg, print_spread
    from twin.dynamic import DynamicResponse

    if len(set(input_angles_deg(X))) < 3:
        return None
    prior = getattr(s.model, "prior", None)
    return print_spread(X, Y, T, prior if isinstance(prior, DynamicResponse) else None)


def _tuned_esn(X: Arrays, Y: Arrays, e: ModelEntry, seed: int, storage: str | None,
               progress: bool) -> list[Surrogate]:
    """Per-axis ESN tuned by optuna with the source study's alternation."""
    start = ESN(n_reservoir=e.get("start_size"), spectral_radius=0.95, sparsity=0.97,
                ridge=0.1, readout=READOUT, seed=seed)
    result, dt = _timed(tune, X, Y, start=start, per_axis=True,
                        n_trials_per_round=e.get("trials"), max_rounds=e.get("rounds"),
                        n_folds=e.get("n_folds"), cv_seed=seed, seed=seed, storage=storage,
                        study_name=f"generalisation-{seed}", progress=progress)
    return [Surrogate(e.name, result.model, train_time_s=dt,
                      info={"best_params": result.best_params,
                            "cv_rmse_mm": result.best_value,
                            "cv_rmse_mm_start": result.start_value})]


def _windowed_linear(X: Arrays, Y: Arrays, e: ModelEntry) -> list[Surrogate]:
    model, dt = _timed(WindowedLinear(window=e.get("window")).fit, X, Y)
    return [Surrogate(e.name, model, train_time_s=dt, info={"window": e.get("window")})]


def _arx(X: Arrays, Y: Arrays, e: ModelEntry, seed: int) -> list[Surrogate]:
    """The linear ARX anchor on standardised inputs and outputs, its lags chosen by CV on the
    free run after ``warmup`` measured steps (:func:`esn.arx_lags_by_cv`, issue 15's
    deployment metric). In the study it runs free from the first step like every other model;
    standardised, its outputs before the start are the training mean, not 0 (from 0 the tip's
    140 mm offset decays through the slow output poles: measured z RMSE 28 mm against 4.3 mm
    standardised, held-out 60 deg)."""
    from esn.scaled import Standardized

    start = time.perf_counter()
    best, scores = arx_lags_by_cv(X, Y, lags=e.get("lags"), warmup=e.get("warmup"),
                                  n_folds=e.get("n_folds"), seed=seed, ridge=e.get("ridge"))
    model = Standardized(ARX(na=best.na, nb=best.nb, ridge=e.get("ridge"))).fit(X, Y)
    return [Surrogate(e.name, model, train_time_s=time.perf_counter() - start,
                      info={"na": best.na, "nb": best.nb, "standardized": True,
                            "cv_rmse_mm_best_warm": min(scores.values())})]


def _lstm_net(X: Arrays, Y: Arrays, T: Arrays, e: ModelEntry, protocol: str, seed: int,
              progress: bool) -> Any:
    from esn.lstm import LSTMRegressor  # torch is imported only when an LSTM is asked for

    hidden = (e.get("hidden"),) if protocol != "B" else None
    model = LSTMRegressor(protocol=protocol, hidden_sizes=hidden, epochs=e.get("epochs"),
                          batch_size=e.get("batch"), learning_rate=e.get("lr"),
                          validation_fraction=0.2, seed=seed, progress=progress)
    return model.fit(X, Y, times=T)


def _lstms(X: Arrays, Y: Arrays, T: Arrays, e: ModelEntry, seed: int,
           progress: bool) -> list[Surrogate]:
    """The LSTM of each protocol asked for, named ``NAME-PROTOCOL``; A and A-free are one
    network (trained once) predicting with and without the true past."""
    out = []
    protocols = e.get("protocols")
    if {"A", "A-free"} & set(protocols):
        net, dt = _timed(_lstm_net, X, Y, T, e, "A", seed, progress)
        info = {"best_epoch": list(net.best_epoch_), "protocol": "A / A-free (same network)"}
        for protocol in ("A", "A-free"):
            if protocol in protocols:
                model = net if protocol == "A" else with_protocol(net, "A-free")
                out.append(Surrogate(f"{e.name}-{protocol}", model,
                                     needs_true_past=protocol == "A", train_time_s=dt,
                                     info=info))
    if "B" in protocols:
        net, dt = _timed(_lstm_net, X, Y, T, e, "B", seed, progress)
        out.append(Surrogate(f"{e.name}-B", net, train_time_s=dt,
                             info={"best_epoch": list(net.best_epoch_)}))
    return out


def with_protocol(net: Any, protocol: str) -> Any:
    """A shallow copy of a fitted LSTM that predicts with another protocol (same weights)."""
    twin = copy.copy(net)
    twin.protocol = protocol
    return twin


def train_entry(entry: ModelEntry, X: Sequence[np.ndarray], Y: Sequence[np.ndarray],
                T: Sequence[np.ndarray], *, seed: int, storage: str | None = None,
                progress: bool = False) -> list[Surrogate]:
    """Train one model entry on the training sequences.

    Parameters
    ----------
    entry
        What to train.
    X, Y, T
        Per sequence: inputs (T_i, 2) ``[pressure_mpa, theta_rad]``, tip (T_i, 3) mm and step
        times (T_i,) s.
    seed
        Seed of the model, its cross-validation folds and its tuning.
    storage
        optuna storage URL of the tuning (None: in memory).
    progress
        Show progress bars.

    Returns
    -------
    list of Surrogate
        One per model the entry makes (an ``lstm`` entry makes one per protocol).
    """
    X, Y, T = list(X), list(Y), list(T)
    if entry.kind == "esn":
        out = _fixed_esn(X, Y, entry, seed)
    elif entry.kind == "esn-table1":
        out = _table1_esn(X, Y, entry)
    elif entry.kind == "hybrid":
        out = _hybrid(X, Y, T, entry, seed)
    elif entry.kind == "esn-tuned":
        out = _tuned_esn(X, Y, entry, seed, storage, progress)
    elif entry.kind == "windowed-linear":
        out = _windowed_linear(X, Y, entry)
    elif entry.kind == "arx":
        out = _arx(X, Y, entry, seed)
    else:
        out = _lstms(X, Y, T, entry, seed, progress)
    if entry.ensemble is not None:  # in the model's inputs and frame (a dynamic hybrid's)
        out = [_ensembled(s, s.inputs(X, T), [y - np.asarray(s.info.get(
            "recording_offset_mm", np.zeros(3))) for y in Y], entry.ensemble, seed,
            _prints(s, X, Y, T)) for s in out]
    for m in out:
        logger.info("trained %s in %.1f s", m.name, m.train_time_s)
    return out


def train_surrogates(
    X: Sequence[np.ndarray],
    Y: Sequence[np.ndarray],
    T: Sequence[np.ndarray],
    cfg: SurrogateConfig,
    *,
    storage: str | None = None,
    progress: bool = False,
) -> list[Surrogate]:
    """Train every model of ``cfg`` (:meth:`SurrogateConfig.entries`) with ``cfg.seed``;
    arguments as in :func:`train_entry`."""
    return [s for e in cfg.entries()
            for s in train_entry(e, X, Y, T, seed=cfg.seed, storage=storage,
                                 progress=progress)]
