"""Pictures of the data: the virtual bench's recordings beside their ground truth."""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from studies.atomic import atomic_path
from studies.bench import BenchParams, bench_trace, hysteresis_loop, loop_area
from studies.curves import AngleInterpolatedCurves

__all__ = ["plot_bench"]

logger = logging.getLogger(__name__)


def plot_bench(
    data: pd.DataFrame,
    sequences: pd.DataFrame,
    interp: AngleInterpolatedCurves,
    params: BenchParams,
    path: str | os.PathLike,
    *,
    sequence_ids: Sequence[int] | None = None,
) -> Path:
    """PNG of bench recordings: pressure and tip x, y, z over a few sequences (dense truth
    as lines, camera recordings as dots, outliers circled) and the pressure-position
    hysteresis loop (nominal FEA, the real actuator's up and down branches, the recorded
    steps by the direction they arrived from).

    Parameters
    ----------
    data
        :func:`studies.bench.bench_dataset` table.
    sequences
        The sequence table it was made from (for the hold times).
    interp, params
        The curves and bench model it was made with.
    path
        Output PNG (written atomically).
    sequence_ids
        Sequences to draw one after another; default the first three.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if sequence_ids is None:
        sequence_ids = sorted(data["sequence_id"].unique())[:3]
    ids = list(sequence_ids)
    fig = plt.figure(figsize=(15, 9), constrained_layout=True)
    grid = fig.add_gridspec(4, 3)
    axes = [fig.add_subplot(grid[i, :2]) for i in range(4)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    offset = 0.0
    for n, sid in enumerate(ids):
        rec = data[data["sequence_id"] == sid]
        seq = sequences[sequences["sequence_id"] == sid]
        theta = float(rec["theta_deg"].iloc[0])
        trace = bench_trace(interp, theta, seq, params)
        t_rec = (seq["time_s"] + seq["hold_s"]).to_numpy() + offset
        axes[0].step(trace["time_s"] + offset, trace["pressure_mpa"], where="post", color="k")
        axes[0].text(offset, 0.62, f"seq {sid}, {theta:g} deg", fontsize=8, va="bottom")
        for ax, axis in zip(axes[1:], "xyz", strict=True):
            ax.plot(trace["time_s"] + offset, trace[f"{axis}_true_mm"], color="C0", lw=1.2,
                    label="ground truth" if n == 0 else None)
            ax.plot(t_rec, rec[f"{axis}_mm"], ".", color="C3", ms=4,
                    label="recorded (camera)" if n == 0 else None)
            bad = rec["outlier"].to_numpy()
            ax.plot(t_rec[bad], rec[f"{axis}_mm"].to_numpy()[bad], "o", mfc="none", color="C1",
                    ms=9, label="tracking outlier" if n == 0 else None)
        offset = float(t_rec[-1]) + 5.0
        for ax in axes:
            ax.axvline(offset - 2.5, color="0.8", lw=0.8)
    axes[0].set_ylabel("pressure (MPa)")
    axes[0].set_ylim(0, 0.68)
    for ax, axis in zip(axes[1:], "xyz", strict=True):
        ax.set_ylabel(f"tip {axis} (mm)")
    axes[1].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s), sequences one after another")

    theta = float(data.loc[data["sequence_id"] == ids[0], "theta_deg"].iloc[0])
    loop = hysteresis_loop(interp, theta, params)
    ax = fig.add_subplot(grid[:, 2])
    p_nom = np.linspace(0.0, params.p_ref_mpa, 101)
    ax.plot(p_nom, interp.tip_at(theta, p_nom)[:, 2], "k--", lw=1, label="nominal FEA")
    for branch, color in (("up", "C2"), ("down", "C4")):
        part = loop[loop["branch"] == branch]
        ax.plot(part["pressure_mpa"], part["z_mm"], color=color, label=f"real, {branch}")
    rec = data[data["theta_deg"] == theta].sort_values(["sequence_id", "step"])
    rising = rec.groupby("sequence_id")["pressure_mpa"].diff().to_numpy() > 0
    ax.plot(rec["pressure_mpa"][rising], rec["z_true_mm"][rising], "^", color="C2", ms=4,
            alpha=0.5, label="steps arriving from below (truth)")
    ax.plot(rec["pressure_mpa"][~rising], rec["z_true_mm"][~rising], "v", color="C4", ms=4,
            alpha=0.5, label="from above or first (truth)")
    area = loop_area(loop["pressure_mpa"], loop["z_mm"])
    ax.set_title(f"hysteresis at {theta:g} deg: loop area {area:.3f} MPa mm", fontsize=10)
    ax.set_xlabel("pressure (MPa)")
    ax.set_ylabel("tip z (mm)")
    ax.legend(fontsize=8)
    fig.suptitle("virtual bench (synthetic data): recordings beside the ground truth")
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    logger.info("wrote %s", path)
    return path
