"""Tables and figures of the fold protocols (leave-one-angle-out, n-printed).

- :func:`heldout_table`: RMSE per held-out angle (or fold), model and axis, on the recordings
  (source ``bench`` for the synthetic bench, ``experiment`` for real ones), the FEA and the
  bench truth at the fold's held-out angles.
- :func:`rmse_vs_n`: the mean over subsets of the RMSE at the unseen angles, per number of
  printed angles n.
- :func:`plot_rmse_vs_distance`: RMSE at each scored angle against its distance to the nearest
  trained angle; the held-out printed angles (recordings) drawn large.
- :func:`plot_rmse_vs_n`: the curve of :func:`rmse_vs_n`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from studies.report import _plt, legend_outside, model_colours, save_figure

__all__ = ["heldout_table", "plot_rmse_vs_distance", "plot_rmse_vs_n", "rmse_vs_n"]

AXES = ("x", "y", "z")


def heldout_table(scores: pd.DataFrame) -> pd.DataFrame:
    """Pooled RMSE (mm) at the held-out angles: one row per fold and model, one column per
    source and axis (``<source>_rmse_<axis>_mm``)."""
    index = ["fold", "heldout_theta_deg", "trained_thetas_deg", "seed", "model"]
    wide = scores.set_index([*index, "source", "axis"])["rmse_mm"].unstack(["source", "axis"])
    wide.columns = [f"{s}_rmse_{a}_mm" for s, a in wide.columns]
    wide = wide.reset_index()
    # in the order of the scores: by fold, then seed, then model
    rank = np.zeros(len(wide))
    for k in ("fold", "seed", "model"):
        order = {v: i for i, v in enumerate(dict.fromkeys(scores[k]))}
        rank = rank * len(order) + wide[k].map(order).to_numpy()
    return wide.iloc[np.argsort(rank, kind="stable")].reset_index(drop=True)


def rmse_vs_n(scores: pd.DataFrame) -> pd.DataFrame:
    """Mean, min and max over the subsets of each n (and the seeds) of the pooled RMSE at the
    unseen angles, per model, source and axis (n-printed scores); ``n_subsets`` counts the
    subsets."""
    s = scores.assign(n=scores["trained_thetas_deg"].astype(str).str.count(",") + 1)
    return (s.groupby(["model", "source", "axis", "n"], sort=False)
            .agg(rmse_mm_mean=("rmse_mm", "mean"), rmse_mm_min=("rmse_mm", "min"),
                 rmse_mm_max=("rmse_mm", "max"), n_subsets=("fold", "nunique"))
            .reset_index())


def plot_rmse_vs_distance(by_theta: pd.DataFrame, path: Path, source: str, note: str) -> Path:
    """RMSE per axis at every scored angle of every fold against the distance to the fold's
    nearest trained angle, one colour per model; the recordings at held-out angles
    (any source but ``fea`` and ``bench-truth``, distance > 0) as large squares."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharex=True)
    colours = model_colours(by_theta["model"])
    models = list(colours)
    for ax, a in zip(axes, AXES, strict=True):
        sub = by_theta[by_theta["axis"] == a]
        for m in models:
            g = sub[(sub["model"] == m) & (sub["source"] == source)]
            ax.plot(g["distance_deg"], g["rmse_mm"], ".", color=colours[m], alpha=0.5,
                    label=f"{m} ({source})")
            mean = g.groupby("distance_deg")["rmse_mm"].mean()
            ax.plot(mean.index, mean.to_numpy(), "-", color=colours[m], lw=1)
            rec = sub[(sub["model"] == m) & ~sub["source"].isin(["fea", "bench-truth"])
                      & (sub["distance_deg"] > 0)]
            ax.plot(rec["distance_deg"], rec["rmse_mm"], "s", color=colours[m], ms=8,
                    mfc="none", label=f"{m} (recordings, held out)")
        ax.set_xlabel("distance to the nearest trained angle (deg)")
        ax.set_ylabel(f"RMSE {a} (mm)")
        ax.set_title(f"{a}: dots {source} per angle and fold, line: mean", fontsize=9)
    legend_outside(fig, axes[-1], fontsize=6)
    return save_figure(fig, path, note)


def plot_rmse_vs_n(curve: pd.DataFrame, path: Path, note: str) -> Path:
    """Mean RMSE at the unseen angles against the number of printed angles, per model and
    source; bars from the best to the worst subset."""
    plt = _plt()
    sources = list(dict.fromkeys(curve["source"]))
    colours = model_colours(curve["model"])
    fig, axes = plt.subplots(len(sources), 3, figsize=(13, 3.2 * len(sources)), squeeze=False)
    for r, s in enumerate(sources):
        for c, a in enumerate(AXES):
            ax = axes[r, c]
            sub = curve[(curve["source"] == s) & (curve["axis"] == a)]
            for m, g in sub.groupby("model", sort=False):
                lo = g["rmse_mm_mean"] - g["rmse_mm_min"]
                hi = g["rmse_mm_max"] - g["rmse_mm_mean"]
                ax.errorbar(g["n"], g["rmse_mm_mean"], yerr=np.vstack([lo, hi]), marker="o",
                            capsize=3, label=m, color=colours[m])
            ax.set_title(f"{s}: RMSE {a} at the unseen angles", fontsize=9)
            ax.set_xlabel("printed angles trained on (n)")
            ax.set_ylabel("RMSE (mm)")
            ax.set_xticks(sorted(curve["n"].unique()))
    legend_outside(fig, axes[0, -1])
    return save_figure(fig, path, note)
