"""The generalisation study's report: tables, figures and a Markdown summary.

Everything a reader sees is also written as numbers: ``scores.{parquet,csv}``,
``scores_by_theta.{parquet,csv}``, ``table3.csv`` and ``errors.parquet``. The files are written
as one set (:mod:`studies.atomic`): all new, or, if writing fails, all as they were.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from studies.atomic import output_set
from studies.report_header import data_note, header
from studies.report_reading import reading_the_table
from studies.schema import software_versions
from studies.study_sources import recordings_source

if TYPE_CHECKING:
    from studies.generalisation import GeneralisationConfig, GeneralisationResult

__all__ = ["PAPER_RMSE_MM", "table3", "write_report"]

logger = logging.getLogger(__name__)

#: The source study's RMSE (mm) per axis: (model, source) -> (x, y, z). Its ``experiment`` is
#: real recordings; ours sit beside them whatever their source (``bench`` or ``experiment``).
PAPER_RMSE_MM = {
    ("ESN-tuned", "experiment"): (5.72162, 4.63309, 15.74720),
    ("LSTM-A", "experiment"): (1.66453, 0.83381, 0.83234),
    ("ESN-tuned", "fea"): (8.76696, 8.25630, 11.69436),
    ("LSTM-A", "fea"): (2.5964, 3.3739, 2.0618),
}
PRINTED_DEG = (35.0, 60.0, 120.0, 145.0)
AXES = ("x", "y", "z")


def table3(scores: pd.DataFrame) -> pd.DataFrame:
    """RMSE x/y/z per model and source with the source study's numbers beside ours; NRMSE,
    maximum error and, for the models with an interval, its coverage."""
    metrics = ["rmse_mm", "nrmse", "max_abs_mm"]
    metrics += ["interval_coverage"] if scores.get("interval_coverage", pd.Series()).notna(
        ).any() else []
    wide = scores.pivot_table(index=["source", "model"], columns="axis", values=metrics)
    wide.columns = [f"{metric}_{axis}" for metric, axis in wide.columns]
    wide = wide.reset_index()
    paper_source = ["experiment" if s not in ("fea", "bench-truth") else s
                    for s in wide["source"]]
    for i, a in enumerate(AXES):
        wide[f"paper_rmse_{a}_mm"] = [PAPER_RMSE_MM.get((m, s), (np.nan,) * 3)[i]
                                      for s, m in zip(paper_source, wide["model"], strict=True)]
    order = [c for a in AXES for c in (f"rmse_mm_{a}", f"paper_rmse_{a}_mm")]
    order += [f"{m}_{a}" for m in metrics[1:] for a in AXES]
    return wide[["source", "model", *order]]


def _markdown_table(df: pd.DataFrame, digits: int = 3) -> str:
    def cell(v) -> str:
        if isinstance(v, float | np.floating):
            return "–" if np.isnan(v) else f"{v:.{digits}f}"
        return str(v)

    head = "| " + " | ".join(df.columns) + " |"
    rule = "|" + "---|" * len(df.columns)
    rows = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def model_colours(models) -> dict[str, tuple]:
    """One colour per model (in first-seen order), the same in every panel of a figure:
    matplotlib's tab10 without its grey (grey is for bands and marks), then Dark2."""
    plt = _plt()
    palette = [c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 7]
    palette += list(plt.get_cmap("Dark2").colors)
    return {m: palette[i % len(palette)] for i, m in enumerate(dict.fromkeys(models))}


def legend_outside(fig, ax, fontsize: int = 7) -> None:
    """One legend of every labelled line in ``fig`` (each label once), right of ``ax``."""
    handles = {}
    for a in fig.axes:
        for h, label in zip(*a.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    ax.legend(handles.values(), handles.keys(), fontsize=fontsize, loc="upper left",
              bbox_to_anchor=(1.02, 1.0))


def save_figure(fig, path: Path, note: str = "") -> Path:
    """Title ``fig`` with ``note`` (where the data came from), write it as PNG, close it."""
    fig.suptitle(note, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _plt().close(fig)
    return path


def plot_histograms(errors: pd.DataFrame, path: Path, source: str = "fea",
                    note: str = "") -> Path:
    """Fig. 9 analogue: histogram of per-step absolute errors per model and axis; ``note``
    (e.g. where the data came from) as the figure's title."""
    plt = _plt()
    sub = errors[errors["source"] == source]
    colours = model_colours(sub["model"])
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    top = float(np.nanpercentile(sub[[f"abs_error_{a}_mm" for a in AXES]].to_numpy(), 99))
    bins = np.linspace(0.0, max(top, 1e-6), 40)
    for ax, a in zip(axes, AXES, strict=True):
        for m, colour in colours.items():
            ax.hist(sub.loc[sub["model"] == m, f"abs_error_{a}_mm"], bins=bins,
                    histtype="step", lw=1.5, label=m, density=True, color=colour)
        ax.set_xlabel(f"|error {a}| (mm)")
        ax.set_title(f"{a}: {source} data, all angles")
    axes[0].set_ylabel("density")
    legend_outside(fig, axes[-1], fontsize=8)
    return save_figure(fig, path, note)


def plot_rmse_vs_theta(by_theta: pd.DataFrame, path: Path, note: str = "") -> Path:
    """RMSE per axis against theta, one line per model (the mean over the folds, if several),
    printed angles marked; ``note`` as the figure's title."""
    plt = _plt()
    sources = list(dict.fromkeys(by_theta["source"]))
    colours = model_colours(by_theta["model"])
    fig, axes = plt.subplots(len(sources), 3, figsize=(13, 3.4 * len(sources)), squeeze=False,
                             sharex=True)
    for r, s in enumerate(sources):
        for c, a in enumerate(AXES):
            ax = axes[r, c]
            sub = by_theta[(by_theta["source"] == s) & (by_theta["axis"] == a)]
            for m, g in sub.groupby("model", sort=False):
                mean = g.groupby("theta_deg")["rmse_mm"].mean()  # over the folds, if several
                ax.plot(mean.index, mean.to_numpy(), marker=".", label=m, color=colours[m])
            for t in PRINTED_DEG:
                ax.axvline(t, color="0.6", ls=":", lw=1)
            ax.set_title(f"{s}: RMSE {a} (dotted: printed angles)", fontsize=9)
            ax.set_ylabel("RMSE (mm)")
            if r == len(sources) - 1:
                ax.set_xlabel("theta (deg)")
    legend_outside(fig, axes[0, -1])
    return save_figure(fig, path, note)


def plot_trajectories(traj: pd.DataFrame, thetas: tuple[float, ...], path: Path,
                      source: str = "fea", note: str = "") -> Path | None:
    """Predicted vs target tip over one test sequence for a few angles, with the pressure
    under each; ``note`` as the figure's title.

    Every sample is the tip at the end of a step's hold, so each is drawn as a stair over its
    step (``drawstyle="steps-post"`` from the step's command time, as the pressure); a model
    with an interval (``{axis}_lo_mm`` / ``{axis}_hi_mm`` columns) gets a shaded band. The
    position axes span the target's range with a margin: a model's start-up transient beyond
    it is cut, not allowed to flatten every other line.
    """
    plt = _plt()
    sub = traj[traj["source"] == source]
    colours = model_colours(sub["model"])
    if sub.empty:
        return None
    have = np.unique(sub["theta_deg"])
    picks = [float(have[np.argmin(np.abs(have - t))]) for t in thetas]
    picks = list(dict.fromkeys(picks))
    sid = sub["sequence_id"].iloc[0]
    fig, axes = plt.subplots(2 * len(picks), 3, figsize=(13, 3.8 * len(picks)), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1] * len(picks)})
    for r, t in enumerate(picks):
        seq = sub[(sub["theta_deg"] == t) & (sub["sequence_id"] == sid)]
        first = seq[seq["model"] == seq["model"].iloc[0]]
        for c, a in enumerate(AXES):
            ax, pax = axes[2 * r, c], axes[2 * r + 1, c]
            pax.sharex(ax)
            target = first[f"{a}_mm"].to_numpy()
            ax.plot(first["time_s"], target, "k-", lw=2.2, drawstyle="steps-post",
                    label=f"{source} (target)")
            for m, g in seq.groupby("model", sort=False):
                colour = colours[m]
                banded = f"{a}_lo_mm" in g and g[f"{a}_lo_mm"].notna().all()
                ax.plot(g["time_s"], g[f"{a}_pred_mm"], lw=1, drawstyle="steps-post",
                        color=colour, label=f"{m} (band: interval)" if banded else m)
                if banded:
                    ax.fill_between(g["time_s"], g[f"{a}_lo_mm"], g[f"{a}_hi_mm"], step="post",
                                    color=colour, alpha=0.25, lw=0)
            span = max(float(np.ptp(target)), 2.0)  # mm: a flat target (y at 90 deg) too
            ax.set_ylim(target.min() - 0.3 * span, target.max() + 0.3 * span)
            ax.set_title(f"theta = {t:g} deg, sequence {sid}: {a}", fontsize=9)
            ax.set_ylabel(f"{a} (mm)")
            ax.tick_params(labelbottom=False)
            pax.plot(first["time_s"], first["pressure_mpa"], "k-", lw=1, drawstyle="steps-post")
            pax.set_ylabel("p (MPa)")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    legend_outside(fig, axes[0, -1])
    return save_figure(fig, path, note)


def write_report(result: GeneralisationResult, cfg: GeneralisationConfig,
                 folder: Path | None = None) -> Path:
    """Write tables, figures and ``report.md``; returns the path of ``report.md`` in
    ``result.out_dir``.

    Parameters
    ----------
    result, cfg
        The study's result and configuration.
    folder
        Write into this folder as it is (e.g. the staged copy of the report folder that
        :func:`studies.generalisation.run` swaps in whole at the end). Default: into
        ``result.out_dir``, the files replaced together as one set.
    """
    with output_set() as outs:
        def target(name: str) -> Path:
            return folder / name if folder is not None else outs.file(result.out_dir / name)

        split = cfg.protocol == "printed-split"
        t3 = table3(result.scores) if split else None
        for df, stem in ((result.scores, "scores"), (result.scores_by_theta, "scores_by_theta")):
            df.to_parquet(target(f"{stem}.parquet"), index=False)
            df.to_csv(target(f"{stem}.csv"), index=False)
        if split:
            t3.to_csv(target("table3.csv"), index=False)
        result.errors.to_parquet(target("errors.parquet"), index=False)
        note = f"{cfg.protocol}; {data_note(result.meta['recordings'], cfg.mode)}"
        plot_histograms(result.errors, target("error_histograms.png"), note=note)
        plot_rmse_vs_theta(result.scores_by_theta, target("rmse_vs_theta.png"), note=note)
        traj = target("trajectories.png")
        truth = (result.trajectories["source"] == "bench-truth").any()
        has_traj = plot_trajectories(result.trajectories, cfg.trajectory_thetas_deg, traj,
                                     source="bench-truth" if truth else "fea",
                                     note=note) is not None
        if not has_traj and folder is None:
            outs.drop(result.out_dir / "trajectories.png")
        protocol_md = "" if split else _protocol_outputs(result, cfg, target)
        target("report.md").write_text(_report_text(result, cfg, t3, has_traj, protocol_md))
    path = result.out_dir / "report.md"
    logger.info("report written to %s", path)
    return path


def _protocol_outputs(result: GeneralisationResult, cfg: GeneralisationConfig, target) -> str:
    """Write the fold protocol's tables and figures; returns their Markdown section."""
    from studies.report_protocols import (
        heldout_table,
        plot_rmse_vs_distance,
        plot_rmse_vs_n,
        rmse_vs_n,
    )

    recordings = result.meta["recordings"]
    note = f"{cfg.protocol}; {data_note(recordings, cfg.mode)}"
    held = heldout_table(result.scores)
    held.to_csv(target("heldout_table.csv"), index=False)
    by = result.scores_by_theta
    source = "bench-truth" if (by["source"] == "bench-truth").any() else "fea"
    plot_rmse_vs_distance(by, target("rmse_vs_distance.png"), source, note)
    text = f"""## {cfg.protocol}: RMSE (mm) at the held-out angles

One row per fold and model; columns per source and axis (`{recordings_source(recordings)}` =
the held-out angles' test recordings; `fea` / `bench-truth` = the held-out angles of the fold).
Also `heldout_table.csv`.

{_markdown_table(held)}

Figure `rmse_vs_distance.png`: RMSE at every scored angle of every fold against the distance
to the fold's nearest trained angle ({source}; squares: the recordings at held-out angles).
"""
    if cfg.protocol == "n-printed":
        curve = rmse_vs_n(result.scores)
        curve.to_csv(target("rmse_vs_n.csv"), index=False)
        plot_rmse_vs_n(curve, target("rmse_vs_n.png"), note)
        text += f"""
## Unseen-angle RMSE against the number of printed angles n

Mean (min, max) over the subsets of n printed angles of the pooled RMSE at every angle not
trained on. Also `rmse_vs_n.csv`, figure `rmse_vs_n.png`.

{_markdown_table(curve)}
"""
    return text


def _coverage_table(banded: pd.DataFrame, cols: list[str]) -> str:
    """The models with an interval: the share of each source's samples inside it."""
    if banded.empty:
        return ""
    from studies.surrogates import INTERVAL_LEVEL

    return f"""
## Interval coverage

Share of the samples inside the model's {100 * INTERVAL_LEVEL:.0f} % interval, all scored angles
(the reading above gives it at the angles never trained on). Where the data state their camera
noise (the bench's `noise_mm`), the interval is for the tip itself, so it is meant to hold the
bench truth, not each noisy recording; against the nominal FEA it measures the reference gap as
much as the model.

{_markdown_table(banded[["source", "model", *cols]])}
"""


def _calibration_lines(calibration: dict[str, dict]) -> str:
    """One line per fold on the material calibrated on its training recordings."""
    lines = [f"- {fold}: stiffness scale {c['scale']:.4f} on {c['n_rows']} settled training "
             f"samples; residual {c['residual_mm']['3d']:.3f} mm 3D (nominal FEA "
             f"{c['nominal_residual_mm']['3d']:.3f} mm); {c['n_solves']} FEA solves"
             for fold, c in calibration.items()]
    return "\nCalibrated FEA (studies.calibration, the stiffness scale):\n" + "\n".join(lines) + \
        "\n" if lines else ""


def _reference_rows(t3: pd.DataFrame) -> str:
    """What the table's rows that are not learned models are (those it has)."""
    from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP

    about = {REFERENCE_GAP: "the bench truth scored against the nominal FEA: the gap the "
                            "bench builds in, which every model's `fea` score contains",
             CALIBRATED_FEA: "the FEA with the material calibrated on the training "
                             "recordings only"}
    rows = [f"`{m}` on `{s}` is {about[m]}" for s, m in zip(t3["source"], t3["model"],
                                                            strict=True) if m in about]
    return " Rows that are not learned models: " + "; ".join(rows) + "." if rows else ""


def _report_text(result: GeneralisationResult, cfg: GeneralisationConfig,
                 t3: pd.DataFrame | None, has_trajectories: bool, protocol_md: str) -> str:
    models = "\n".join(
        f"- **{m.name}**: trained in {m.train_time_s:.1f} s; "
        f"{json.dumps(m.info, default=str)}" for m in result.models)
    failures = ("none" if not result.fea_failures else
                "; ".join(f"{f['theta_deg']:g}°: {f['reason']}" for f in result.fea_failures))
    traj_png = "trajectories.png" if has_trajectories else "-"
    recordings = result.meta["recordings"]
    recorded = recordings_source(recordings)
    kind = ("SYNTHETIC noisy recordings of the virtual bench" if recorded == "bench" else
            "real recordings")
    if t3 is not None:
        rmse_cols = ["source", "model"] + [c for c in t3.columns
                                           if "rmse" in c and "nrmse" not in c]
        other_cols = ["source", "model"] + [c for c in t3.columns
                                            if c.startswith(("nrmse", "max_abs"))]
        cover_cols = [c for c in t3.columns if c.startswith("interval_coverage")]
        banded = t3[t3[cover_cols].notna().any(axis=1)] if cover_cols else t3.iloc[:0]
        tables = f"""## Table 3 analogue: RMSE (mm) per axis, ours beside the source study's

{_markdown_table(t3[rmse_cols])}

Sources: `{recorded}` = the test split ({kind}; the source study's numbers beside it are
its real recordings); `fea` = FEA tip of every test pressure sequence at
{len(cfg.thetas_deg)} angles; `bench-truth` = the bench actuator's noise-free truth at the
same angles. `LSTM-A` sees the true past positions (one-step-ahead, as the source study's
LSTM did); `LSTM-A-free` and the ESNs run free.{_reference_rows(t3)}

{reading_the_table(t3, cfg, recorded, recordings, result.scores_by_theta)}
## NRMSE and maximum error

{_markdown_table(t3[other_cols])}
{_coverage_table(banded, cover_cols)}"""
    else:
        tables = protocol_md
    counts = result.meta.get("model_cache", {})
    return f"""# Generalisation study ({cfg.protocol})

{header(recordings, cfg)}
{tables}
## Figures

- Error histograms (Fig. 9 analogue): `error_histograms.png`
- RMSE against theta, printed angles dotted: `rmse_vs_theta.png`
- Predicted trajectories against the bench truth (the FEA for real recordings), drawn as
  stairs (one sample per step, at the end of its hold) above the pressure; shaded: a model's
  interval where it has one: `{traj_png}`

## What was run

Folds: {", ".join(result.meta.get("folds", []))}; seeds {list(cfg.seed_list)}. Models of the
first fold:
{models}

Model cache `{cfg.model_cache_dir}`: {counts.get("cached", 0)} of {counts.get("jobs", 0)}
trained models reused, {counts.get("trained", 0)} trained in this run. `manifest.json` holds
the configuration hash, the data hash, the package versions and the time of each phase.

FEA failures: {failures}.
{_calibration_lines(result.meta.get("calibration", {}))}
Timings (s): {json.dumps({k: round(v, 1) for k, v in result.timings_s.items()})}

Configuration:
```json
{json.dumps(result.meta, indent=2, default=str)}
```

Software: `{json.dumps(software_versions())}`
"""
