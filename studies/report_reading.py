"""The "reading the table" paragraphs of the study report, written from the numbers.

From the Table 3 analogue (:func:`studies.report.table3`) and the configuration they say:

- which model has the lowest RMSE on each axis of each source (ties named together), and
  where the tuned ESN equals the fixed one (its tuning kept the untuned start);
- how big the reference gap is (the bench truth scored against the nominal FEA) and what share
  of the ``fea`` column it is, and how much of it the calibrated FEA closes;
- where our ESN / LSTM ordering reverses the source study's, and what differs (in quick mode:
  the LSTM's budget).

Nothing here is fixed text about the result: every claim is chosen by a comparison of numbers.

>>> import pandas as pd
>>> t3 = pd.DataFrame({"source": ["fea", "fea"], "model": ["A", "B"],
...                    "rmse_mm_x": [1.0, 2.0], "rmse_mm_y": [2.0, 2.0],
...                    "rmse_mm_z": [3.0, 1.0]})
>>> winners(t3, "fea", ["A", "B"])
'x: A (1.000 mm); y: A and B (2.000 mm); z: B (1.000 mm)'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from studies.generalisation import GeneralisationConfig

__all__ = ["reading_the_table", "unseen_rmse", "winners"]

AXES = ("x", "y", "z")
#: The source study's LSTM (Table 2 analogue of its trial 2): units, epochs, batch.
PAPER_LSTM = {"hidden": 512, "epochs": 500, "batch": 1}
#: RMSEs closer than this (mm) count as equal (the same model, e.g. an untuned start).
TIE_MM = 1e-9


def _rmse(t3: pd.DataFrame, source: str, model: str) -> np.ndarray | None:
    """RMSE x/y/z (mm) of one row of the table, or None if it has no such row."""
    row = t3[(t3["source"] == source) & (t3["model"] == model)]
    if row.empty:
        return None
    return row[[f"rmse_mm_{a}" for a in AXES]].to_numpy(float)[0]


def _triple(v, unit: str = "mm", fmt: str = ".3f") -> str:
    return " / ".join(f"{x:{fmt}}" for x in v) + (f" {unit}" if unit else "")


def _names(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def winners(t3: pd.DataFrame, source: str, models: list[str]) -> str:
    """Per axis, the model(s) with the lowest RMSE on ``source`` among ``models``."""
    sub = t3[(t3["source"] == source) & t3["model"].isin(models)]
    parts = []
    for a in AXES:
        col = sub[f"rmse_mm_{a}"].to_numpy(float)
        best = float(np.nanmin(col))
        tied = [m for m, v in zip(sub["model"], col, strict=True) if v - best <= TIE_MM]
        parts.append(f"{a}: {_names(tied)} ({best:.3f} mm)")
    return "; ".join(parts)


def _entry(cfg: GeneralisationConfig, kind: str):
    return next((e for e in cfg.model_entries if e.kind == kind), None)


def _untuned(t3: pd.DataFrame, cfg: GeneralisationConfig) -> str:
    """Where ESN-tuned equals ESN-fixed on every source (the tuning kept its start)."""
    tuned, fixed = _entry(cfg, "esn-tuned"), _entry(cfg, "esn")
    if tuned is None or fixed is None:
        return ""
    same = []
    for i, a in enumerate(AXES):
        pairs = [(_rmse(t3, s, tuned.name), _rmse(t3, s, fixed.name))
                 for s in dict.fromkeys(t3["source"])]
        pairs = [(t, f) for t, f in pairs if t is not None and f is not None]
        if pairs and all(abs(t[i] - f[i]) <= TIE_MM for t, f in pairs):
            same.append(a)
    if not same:
        return ""
    return (f"{tuned.name} equals {fixed.name} on {_names(same)} on every source: on "
            f"{'that axis' if len(same) == 1 else 'those axes'} the tuning "
            f"({tuned.get('trials')} trials x at most {tuned.get('rounds')} rounds) found "
            "nothing better than its untuned start, which is what was kept.")


def _unseen(by_theta: pd.DataFrame, source: str, model: str) -> pd.DataFrame:
    """The per-angle rows of one model and source at the angles it was not trained on
    (``trained_thetas_deg`` as ``"35,60,..."``)."""
    sub = by_theta[(by_theta["source"] == source) & (by_theta["model"] == model)]
    trained = sub["trained_thetas_deg"].astype(str).str.split(",").map(
        lambda ts: {float(t) for t in ts})
    return sub[[t not in tr for t, tr in zip(sub["theta_deg"], trained, strict=True)]]


def _pooled(sub: pd.DataFrame, column: str, squared: bool) -> np.ndarray:
    """Per axis, the step-weighted mean of ``column`` over the rows (of its square, rooted,
    if ``squared``: the RMSE over all the rows' steps)."""
    out = []
    for a in AXES:
        g = sub[sub["axis"] == a]
        v = g[column] ** 2 if squared else g[column]
        mean = np.sum(v * g["n_steps"]) / np.sum(g["n_steps"])
        out.append(np.sqrt(mean) if squared else mean)
    return np.array(out)


def unseen_rmse(by_theta: pd.DataFrame, source: str, model: str
                ) -> tuple[np.ndarray, int] | None:
    """RMSE x/y/z (mm) of one row pooled over the angles it was not trained on, and how many
    angles that is; None without such rows. ``by_theta``: the study's per-angle scores;
    pooled as the root of the step-weighted mean of the squared per-angle RMSEs (exactly the
    RMSE over those angles' steps)."""
    sub = _unseen(by_theta, source, model)
    if sub.empty:
        return None
    return _pooled(sub, "rmse_mm", squared=True), int(sub["theta_deg"].nunique())


def _intervals(by_theta: pd.DataFrame | None, learned: list[str]) -> str:
    """How often each model's interval holds the bench truth at the angles never trained on."""
    from studies.surrogates import INTERVAL_LEVEL

    if by_theta is None or "interval_coverage" not in by_theta:
        return ""
    source = "bench-truth" if (by_theta["source"] == "bench-truth").any() else "fea"
    parts = []
    for m in learned:
        sub = _unseen(by_theta, source, m)
        if sub.empty or sub["interval_coverage"].isna().any():
            continue
        cover = _pooled(sub, "interval_coverage", squared=False)
        parts.append(f"{m}'s covers {_triple(100 * cover, '%', '.0f')} of the `{source}` "
                     f"samples at the {sub['theta_deg'].nunique()} angles never trained on")
    if not parts:
        return ""
    return (f"Intervals ({100 * INTERVAL_LEVEL:.0f} %, x / y / z): " + "; ".join(parts) +
            f". A calibrated interval covers about {100 * INTERVAL_LEVEL:.0f} %; less is "
            "overconfident, more is wider than it needs to be.")


def _gap(t3: pd.DataFrame, learned: list[str], meta: dict,
         by_theta: pd.DataFrame | None) -> str:
    """The reference gap, its share of the ``fea`` column and what the calibration closes."""
    from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP

    gap = _rmse(t3, "fea", REFERENCE_GAP)
    if gap is None:
        return ""
    fea = t3[(t3["source"] == "fea") & t3["model"].isin(learned)]
    best = fea[[f"rmse_mm_{a}" for a in AXES]].min().to_numpy(float)
    share = gap / best
    params = meta.get("bench_params") or {}
    warp = (f" (a stiffness ratio of {params['stiffness_ratio']:g} and a pressure "
            f"nonlinearity of {params['nonlinearity']:g})"
            if {"stiffness_ratio", "nonlinearity"} <= set(params) else "")
    mostly = int((share >= 0.5).sum())
    verdict = ("so on most axes the `fea` column measures the bench's own difference from the "
               "FEA more than the models' error" if mostly >= 2 else
               "so on most axes the models' own error dominates the `fea` column")
    text = (f"The reference gap, the bench truth scored against the nominal FEA, is "
            f"{_triple(gap)} (x / y / z): the difference the bench builds in{warp}, which "
            f"every model's `fea` score contains. It is {_triple(100 * share, '%', '.0f')} of "
            f"the best learned model's `fea` RMSE ({_triple(best)}), {verdict}")
    if (share > 1.0).any():
        over = [a for a, s in zip(AXES, share, strict=True) if s > 1.0]
        text += (f"; on {_names(over)} the best model is nearer the nominal FEA than the bench "
                 "truth itself is")
    text += "."
    cal = _rmse(t3, "bench-truth", CALIBRATED_FEA)
    if cal is not None:
        closed = 100 * (1 - cal / gap)
        text += (f" The FEA calibrated on the training recordings is {_triple(cal)} from the "
                 f"bench truth: it closes {_triple(closed, '%', '.0f')} of the gap.")
    unseen = None if by_theta is None else (unseen_rmse(by_theta, "fea", REFERENCE_GAP),
                                            unseen_rmse(by_theta, "bench-truth", CALIBRATED_FEA))
    if unseen is not None and None not in unseen:
        (g, n), (c, _) = unseen
        text += (f" At the {n} angles never trained on alone, the gap is {_triple(g)} and the "
                 f"calibrated FEA {_triple(c)}: it closes {_triple(100 * (1 - c / g), '%', '.0f')}"
                 " there.")
    return text


def _hybrid(by_theta: pd.DataFrame | None, cfg: GeneralisationConfig, meta: dict) -> str:
    """How far each hybrid is below the best pure ESN at the angles never trained on (and,
    on synthetic data, what a dynamic prior's figure measures)."""
    if by_theta is None:
        return ""
    source = "bench-truth" if (by_theta["source"] == "bench-truth").any() else "fea"
    names = {e.name: e.kind for e in cfg.model_entries}
    pure = {n: unseen_rmse(by_theta, source, n) for n, k in names.items()
            if k in ("esn", "esn-tuned", "esn-table1")}
    pure = {n: v for n, v in pure.items() if v is not None}
    parts = []
    for name in (n for n, k in names.items() if k == "hybrid"):
        hybrid = unseen_rmse(by_theta, source, name)
        if hybrid is None or not pure:
            continue
        best = np.min([v[0] for v in pure.values()], axis=0)
        which = [min(pure, key=lambda n, i=i: pure[n][0][i]) for i in range(len(AXES))]
        lower = 100 * (1 - hybrid[0] / best)
        parts.append(f"{name} is {_triple(hybrid[0])} from `{source}` at the {hybrid[1]} "
                     f"angles never trained on, {_triple(lower, '%', '.0f')} below the best "
                     f"pure ESN there ({_triple(best)}: {' / '.join(which)})")
    text = "; ".join(parts) + "." if parts else ""
    dynamic = [e.name for e in cfg.model_entries
               if e.kind == "hybrid" and e.get("prior").startswith("dynamic")]
    if text and dynamic and meta.get("synthetic"):
        text += (f" {_names(dynamic)}'s prior, the calibrated dynamic FEA response (play "
                 "hysteresis, two relaxation stages, a power-law pressure warp, Mullins "
                 "softening), has the very forms the bench makes its SYNTHETIC recordings "
                 "with, so its fit can be close to exact by construction: the figure measures "
                 "how well those constants are identified from the printed angles and carried "
                 "to the others, not how well the forms fit a real actuator.")
    return text


def _reversal(t3: pd.DataFrame, cfg: GeneralisationConfig, recorded: str,
              meta: dict) -> str:
    """Where ESN-tuned beats LSTM-A (the source study's pair) against its finding, and why."""
    from studies.report import PAPER_RMSE_MM

    lstm = _entry(cfg, "lstm")
    esn, net = "ESN-tuned", None if lstm is None else f"{lstm.name}-A"
    out = []
    for source, paper in ((recorded, "experiment"), ("fea", "fea")):
        ours_esn, ours_lstm = _rmse(t3, source, esn), _rmse(t3, source, net or "")
        if ours_esn is None or ours_lstm is None:
            continue
        p_esn, p_lstm = PAPER_RMSE_MM[("ESN-tuned", paper)], PAPER_RMSE_MM[("LSTM-A", paper)]
        flipped = [a for i, a in enumerate(AXES) if (ours_esn[i] < ours_lstm[i])
                   != (p_esn[i] < p_lstm[i])]
        if flipped:
            idx = [AXES.index(a) for a in flipped]
            out.append(f"on `{source}`, {esn} beats {net} on {_names(flipped)} "
                       f"({_triple(ours_esn[idx])} against {_triple(ours_lstm[idx])}), where "
                       f"the source study's LSTM beat its ESN ({_triple(np.take(p_lstm, idx))} "
                       f"against {_triple(np.take(p_esn, idx))})")
    if not out:
        return (f"As in the source study, {net} beats {esn} on every axis where both are "
                "scored." if net and _rmse(t3, "fea", net) is not None else "")
    text = "Our result reverses the source study's " + "; ".join(out) + ". "
    hidden, epochs = lstm.get("hidden"), lstm.get("epochs")
    small = hidden < PAPER_LSTM["hidden"] or epochs < 0.5 * PAPER_LSTM["epochs"]
    if small:
        cut = "This quick run's" if cfg.mode == "quick" else "This run's"
        text += (f"{cut} LSTM has {hidden} units and trains for {epochs} epochs, against "
                 f"the source study's {PAPER_LSTM['hidden']} units for {PAPER_LSTM['epochs']} "
                 f"epochs (batch {PAPER_LSTM['batch']}); the ESN's readout is a closed-form "
                 "ridge fit that no budget cut shortens. The two are not compared at equal "
                 "footing here: read the ordering from the full study "
                 "(`studies/configs/paper.toml`), not from this run.")
    else:
        text += (f"This run's LSTM has {hidden} units and trains up to {epochs} epochs, near "
                 f"the source study's {PAPER_LSTM['hidden']} units for "
                 f"{PAPER_LSTM['epochs']} epochs, so its budget does not explain the "
                 "reversal. What still differs: ")
        text += ("the recordings are synthetic (the nominal FEA warped, with camera noise), "
                 "not a real actuator's; " if meta.get("synthetic") else "")
        text += (f"the LSTM trains on the step-end samples in batches of "
                 f"{lstm.get('batch')} with early stopping, where the source study's trained "
                 "on data interpolated between the steps at batch 1.")
    return text


def reading_the_table(t3: pd.DataFrame, cfg: GeneralisationConfig, recorded: str,
                      meta: dict, by_theta: pd.DataFrame | None = None) -> str:
    """The report's "Reading the table" section (Markdown), from the Table 3 analogue.

    Parameters
    ----------
    t3
        :func:`studies.report.table3` of the study's pooled scores (``rmse_mm_<axis>``).
    cfg
        The study's configuration (its mode and model budgets).
    recorded
        Source label of the test recordings (``bench`` or ``experiment``).
    meta
        The recordings' metadata (``synthetic``, ``bench_params``).
    by_theta
        The per-angle scores, for the gap and the calibration at the angles never trained on
        (None: not said).
    """
    from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP

    learned = [m for m in dict.fromkeys(t3["model"]) if m not in (REFERENCE_GAP,
                                                                  CALIBRATED_FEA)]
    kinds = {"bench": "the SYNTHETIC bench recordings", "experiment": "the recordings",
             "fea": "the FEA", "bench-truth": "the bench truth"}
    lines = [f"- Lowest RMSE on {kinds.get(s, s)} (`{s}`): {winners(t3, s, learned)}."
             for s in dict.fromkeys(t3["source"])]
    paras = ["\n".join(lines)]
    paras += [p for p in (_untuned(t3, cfg), _gap(t3, learned, meta, by_theta),
                          _hybrid(by_theta, cfg, meta), _intervals(by_theta, learned),
                          _reversal(t3, cfg, recorded, meta))
              if p]
    return "## Reading the table\n\n" + "\n\n".join(paras) + "\n"
