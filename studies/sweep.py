"""FEA datasets over angles: one response curve per angle (cached), every sequence evaluated.

For each angle the sweep computes (or reuses) the tip response curve of the design at that
angle (:mod:`studies.curve_sweep`: the per-angle cache, the claims that let concurrent sweeps
solve each curve once, the executors), then evaluates every pressure sequence on it
(quasi-static FEA: the tip position at a step is the curve at the commanded pressure) and
returns one tidy table with ``source = "fea"``. Angles that failed are listed with their reason
in the result and its metadata, curves the cache could not take in ``cache_failures``.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import logging
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fea.curve import ANGLE_COLUMNS
from studies.atomic import check_writable
from studies.curve_sweep import (
    DEFAULT_CACHE_DIR,
    CurveSweep,
    callable_name,
    curve_cache_key,
    fea_defaults,
    seed_cache,
    settings_hash,
    sweep_curves,
)
from studies.schema import content_id, empty_table, validate, write_dataset
from studies.sequences import SEQUENCE_COLUMNS

__all__ = [
    "DEFAULT_CACHE_DIR",
    "CurveSweep",
    "SweepResult",
    "parse_thetas",
    "settings_hash",
    "curve_cache_key",
    "seed_cache",
    "sweep_curves",
    "fea_dataset",
]

logger = logging.getLogger(__name__)


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    data
        The tidy table of the finished angles.
    meta
        Its metadata (also written with the file).
    failures
        ``{"theta_deg": ..., "reason": ...}`` per angle that failed.
    computed, cached
        Angles computed in this run and angles taken from the cache, degrees.
    wall_time_s
        Wall time of the sweep, s.
    cache_failures
        ``{"theta_deg": ..., "reason": ...}`` per computed curve that could not be cached.
    written
        The dataset file, or None when none was asked for or no angle finished (then an
        existing file is left as it was).
    """

    data: pd.DataFrame
    meta: dict[str, Any]
    failures: list[dict[str, Any]] = field(default_factory=list)
    computed: list[float] = field(default_factory=list)
    cached: list[float] = field(default_factory=list)
    wall_time_s: float = 0.0
    cache_failures: list[dict[str, Any]] = field(default_factory=list)
    written: Path | None = None


def parse_thetas(spec: str) -> list[float]:
    """Angles from ``"start:stop:step"`` (stop included) or a comma list ``"35,60,120"``.

    >>> parse_thetas("35:145:5")[:3], len(parse_thetas("35:145:5"))
    ([35.0, 40.0, 45.0], 23)
    >>> parse_thetas("35, 60")
    [35.0, 60.0]
    """
    text = spec.strip()
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            n = int(np.floor((stop - start) / step + 1e-9)) + 1
            return [float(round(start + i * step, 9)) for i in range(n)]
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values:
        raise ValueError(f"thetas must be 'start:stop:step' or a comma list, got {spec!r}")
    return values


def _asdict(obj: Any) -> Any:
    to_dict = getattr(obj, "to_dict", None)
    if callable(to_dict):
        return to_dict()
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else repr(obj)


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=str))


def _sequences_hash(sequences: pd.DataFrame) -> str:
    cols = [c for c in SEQUENCE_COLUMNS if c in sequences.columns]
    return content_id(pd.util.hash_pandas_object(sequences[cols], index=False)
                      .to_numpy().tobytes().hex())


def _evaluate(curve, theta: float, design_id: str, sequences: pd.DataFrame) -> pd.DataFrame:
    p = sequences["pressure_mpa"].to_numpy(dtype=float)
    xyz = np.asarray(curve.tip_at(p), dtype=float)
    angles = getattr(curve, "angles_at", lambda _: None)(p)
    extra = {} if angles is None else {"bend_deg": angles[:, 0], "twist_deg": angles[:, 1]}
    return pd.DataFrame({
        "source": "fea",
        "design_id": design_id,
        "theta_deg": float(theta),
        "sequence_id": sequences["sequence_id"].to_numpy(dtype="int64"),
        "step": sequences["step"].to_numpy(dtype="int64"),
        "time_s": sequences["time_s"].to_numpy(dtype=float),
        "pressure_mpa": sequences["pressure_mpa"].to_numpy(dtype=float),
        "x_mm": xyz[:, 0], "y_mm": xyz[:, 1], "z_mm": xyz[:, 2], **extra,
    })


def fea_dataset(
    thetas: Iterable[float],
    sequences: pd.DataFrame,
    *,
    design=None,
    material=None,
    mesh=None,
    solver=None,
    p_max_mpa: float = 0.6,
    compute_curve: Callable | None = None,
    load_curve: Callable[[Path], Any] | None = None,
    cache_dir: str | os.PathLike = DEFAULT_CACHE_DIR,
    executor: cf.Executor | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
) -> SweepResult:
    """The FEA dataset of a design over angles, every sequence evaluated at every angle.

    Parameters
    ----------
    thetas
        Angles, degrees.
    sequences
        Pressure sequences (``sequence_id, step, time_s, pressure_mpa`` ...).
    design
        Base :class:`geometry.SPADesign` (its angle is replaced); default ``SPADesign()``.
    material, mesh, solver
        FEA inputs; defaults ``fea.TPU_95A``, ``geometry.MeshSettings()``,
        ``fea.SolverSettings()``.
    p_max_mpa
        Top of each response curve, MPa (>= the largest pressure in ``sequences``).
    compute_curve
        ``fn(design, material=, p_max_mpa=, mesh=, solver=) -> curve`` with ``tip_at`` and
        ``save(path)``; default :func:`fea.response_curve`. Must be importable by the workers.
    load_curve
        ``fn(path) -> curve`` reading what ``curve.save`` wrote; default
        ``fea.ResponseCurve.load``.
    cache_dir
        Folder of the per-angle curve cache.
    executor
        Where the angles run (see the module docstring); ``None``: serially, here.
    out
        If given, the dataset is written there (``.parquet`` or ``.csv``), atomically, even
        when some angles failed (they are listed in its metadata) — but not when no angle
        finished: then an existing file is left as it was (``result.written`` is None). Its
        suffix and writability are checked before any angle is computed.
    progress
        Show a progress bar over angles with ETA.

    Returns
    -------
    SweepResult
    """
    start = time.perf_counter()
    if out is not None:
        check_writable(out, flag="out", suffixes=(".parquet", ".csv"))
    validate(sequences, required=tuple(c for c in SEQUENCE_COLUMNS if c != "hold_s"))
    p_top = float(sequences["pressure_mpa"].max())
    if p_top > p_max_mpa:
        raise ValueError(f"p_max_mpa={p_max_mpa!r} is below the sequences' top {p_top!r} MPa")
    design, material, mesh, solver, compute_curve, load_curve = fea_defaults(
        design, material, mesh, solver, compute_curve, load_curve)
    sweep = sweep_curves(thetas, design=design, material=material, mesh=mesh, solver=solver,
                         p_max_mpa=p_max_mpa, compute_curve=compute_curve,
                         load_curve=load_curve, cache_dir=cache_dir, executor=executor,
                         progress=progress)
    frames = []
    for t in sorted(sweep.curves):
        design_id = content_id(settings_hash(sweep.designs[t]), settings_hash(material))
        frames.append(_evaluate(sweep.curves[t], t, design_id, sequences))
        sweep.info[t].update(design_id=design_id,
                             curve_meta=getattr(sweep.curves[t], "meta", {}))
    data = pd.concat(frames, ignore_index=True) if frames else empty_table()
    partial = [c for c in ANGLE_COLUMNS if c in data and data[c].isna().any()]
    if partial:  # curves cached or shipped before the angles were recorded: all or none
        logger.info("not every curve records the tip angles; %s left out", partial)
        data = data.drop(columns=list(ANGLE_COLUMNS))
    meta = _jsonable({
        "source": "fea",
        "thetas_requested_deg": sorted(sweep.designs),
        "thetas_done_deg": sorted(sweep.curves),
        "failures": sweep.failures,
        "design": _asdict(design),
        "material": _asdict(material),
        "material_hash": settings_hash(material),
        "mesh": _asdict(mesh),
        "solver": _asdict(solver),
        "p_max_mpa": p_max_mpa,
        "curve_function": callable_name(compute_curve),
        "sequences": {"n_sequences": int(sequences["sequence_id"].nunique()),
                      "n_steps": len(sequences), "hash": _sequences_hash(sequences)},
        "angles": {f"{t:g}": sweep.info[t] for t in sorted(sweep.curves)},
        "cache_failures": sweep.cache_failures,
    })
    result = SweepResult(data=data, meta=meta, failures=sweep.failures,
                         computed=sweep.computed, cached=sweep.cached,
                         wall_time_s=time.perf_counter() - start,
                         cache_failures=sweep.cache_failures)
    if out is not None and sweep.curves:
        result.written = write_dataset(data, out, meta)
    elif out is not None:
        logger.error("no angle finished; %s not written", out)
    return result
