"""Helpers of the subcommands that read tidy recordings (``calibrate``, ``twin-model``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd


def rows_of_split(df: pd.DataFrame, split: str | None, path: Path) -> pd.DataFrame:
    """The rows of ``df`` (read from ``path``) whose ``split`` column is ``split`` (all rows
    for None); a missing column or an unknown split is an :class:`InputFileError` naming the
    splits the file has."""
    from studies.errors import InputFileError

    if split is None:
        return df
    if "split" not in df.columns:
        raise InputFileError(f"{path}: --split {split} needs a 'split' column")
    splits = sorted(df["split"].astype(str).unique())
    if split not in splits:
        raise InputFileError(f"{path}: no row has split {split!r}; its splits are "
                             f"{', '.join(splits)}")
    return df[df["split"].astype(str) == split]


def curves_path(curves: Path | None, meta: dict, data: Path) -> Path:
    """The curves table to use: ``curves`` if given, else the one the dataset ``data`` (with
    metadata ``meta``) names beside it, else the shipped one."""
    from studies.shipped import bench_curves_path, shipped_curves_path

    if curves is not None:
        return curves
    return bench_curves_path(meta, data) or shipped_curves_path()
