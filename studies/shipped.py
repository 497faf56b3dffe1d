"""The data shipped in the package: the bench dataset and the nominal curves behind it.

``studies/data/bench.parquet`` is the paper-shaped virtual-bench dataset (SYNTHETIC: four
printed angles, 52 sequences, 1128 steps, the 36/16 split); ``studies/data/bench_hard.parquet``
is the same programme on the bench's ``hard`` profile (per-print variation, Mullins softening,
rate-dependent settling, camera bias; see :mod:`studies.bench`).
``studies/data/bench_curves.parquet`` holds the nominal FEA tip curves at the 23 angles both
are made from (one row per angle and pressure), so the bench's ground truth can be evaluated
at any angle in 35°..145° without running the FEA again.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path

import pandas as pd

from studies.atomic import atomic_path
from studies.curves import AngleInterpolatedCurves

__all__ = ["bench_dataset_path", "bench_curves", "bench_curves_path", "write_curves_table",
           "read_curves_table", "shipped_curves_path", "BENCH_REGENERATE",
           "BENCH_HARD_REGENERATE"]

#: How the shipped bench datasets are made (also in their metadata), by profile.
BENCH_REGENERATE = "spatwin bench --out studies/data/bench.parquet"
BENCH_HARD_REGENERATE = ("spatwin bench --bench-profile hard --out studies/data/bench_hard.parquet "
                         "--curves-out studies/data/bench_curves.parquet")
_DATASETS = {"default": ("bench.parquet", BENCH_REGENERATE),
             "hard": ("bench_hard.parquet", BENCH_HARD_REGENERATE)}
_CURVE_COLUMNS = ("theta_deg", "pressure_mpa", "x_mm", "y_mm", "z_mm", "cavity_volume_mm3")


def _data(name: str) -> Path:
    return Path(str(files("studies") / "data" / name))


def bench_dataset_path(profile: str = "default") -> Path:
    """Path of the shipped bench dataset of a profile (``"default"`` or ``"hard"``);
    FileNotFoundError says how to make it."""
    if profile not in _DATASETS:
        raise ValueError(f"profile must be one of {', '.join(_DATASETS)}, got {profile!r}")
    name, command = _DATASETS[profile]
    path = _data(name)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: shipped bench dataset missing; make it with "
                                f"`{command}`")
    return path


def shipped_curves_path() -> Path:
    """Path of the shipped nominal curves table (``studies/data/bench_curves.parquet``)."""
    return _data("bench_curves.parquet")


def write_curves_table(curves: Mapping[float, object], path: str | Path,
                       meta: dict | None = None) -> Path:
    """Write ResponseCurves keyed by angle as one long Parquet table (atomic)."""
    rows = []
    for theta, c in sorted(curves.items()):
        frame = pd.DataFrame(c.tip_mm, columns=["x_mm", "y_mm", "z_mm"])
        frame.insert(0, "pressure_mpa", c.pressures_mpa)
        frame.insert(0, "theta_deg", float(theta))
        frame["cavity_volume_mm3"] = c.cavity_volume_mm3
        rows.append(frame)
    table = pd.concat(rows, ignore_index=True)
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), b"spa_twin.curves": json.dumps(meta or {},
                                                                         default=str)})
    with atomic_path(Path(path)) as tmp:
        pq.write_table(arrow, tmp)
    return Path(path)


def read_curves_table(path: str | Path) -> dict[float, object]:
    """ResponseCurves keyed by angle from :func:`write_curves_table`'s file, each with its
    solver metadata (``meta``: key, settings, stats) when the table recorded it."""
    import pyarrow.parquet as pq

    from fea import ResponseCurve

    arrow = pq.read_table(path)
    table = arrow.to_pandas()
    missing = set(_CURVE_COLUMNS) - set(table.columns)
    if missing:
        raise ValueError(f"{path}: not a curves table, missing columns {sorted(missing)}")
    raw = (arrow.schema.metadata or {}).get(b"spa_twin.curves", b"{}")
    curve_meta = json.loads(raw).get("curves", {})
    return {float(t): ResponseCurve(theta_deg=float(t), pressures_mpa=g["pressure_mpa"],
                                    tip_mm=g[["x_mm", "y_mm", "z_mm"]].to_numpy(),
                                    cavity_volume_mm3=g["cavity_volume_mm3"],
                                    meta=curve_meta.get(f"{float(t):g}", {}))
            for t, g in table.sort_values(["theta_deg", "pressure_mpa"]).groupby("theta_deg")}


def bench_curves_path(meta: dict, dataset_path: str | Path) -> Path | None:
    """The nominal-curves table behind a bench dataset (``meta["curves_file"]``, beside the
    dataset file); None if the dataset names none or the file is gone."""
    name = meta.get("curves_file")
    path = Path(dataset_path).with_name(name) if name else None
    return path if path is not None and path.is_file() else None


def bench_curves(meta: dict, dataset_path: str | Path) -> AngleInterpolatedCurves | None:
    """The nominal curves behind a bench dataset, interpolated across angles; None if there
    are none (see :func:`bench_curves_path`)."""
    path = bench_curves_path(meta, dataset_path)
    return None if path is None else AngleInterpolatedCurves(read_curves_table(path))
