"""What a study run was: its manifest, and the differences between two runs.

Every report folder holds ``manifest.json``: the configuration and its hash, the hash of the
data file, the package versions, the model-cache counts (cached / trained) and the wall time of
each phase. :func:`compare_runs` lines two report folders up cell by cell: every score of
``scores.csv`` matched on its keys, and every manifest field that differs.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from studies.errors import InputFileError

if TYPE_CHECKING:
    from studies.generalisation import GeneralisationConfig

__all__ = ["SCORE_KEYS", "build_manifest", "compare_runs", "read_manifest", "write_manifest"]

#: Columns that identify a score row; the others are numbers to compare.
SCORE_KEYS = ("protocol", "fold", "seed", "model", "source", "axis")
_METRICS = ("rmse_mm", "nrmse", "max_abs_mm", "n_steps")
_PACKAGES = ("spa-twin", "numpy", "scipy", "pandas", "pyarrow", "torch", "optuna", "sfepy",
             "gmsh", "matplotlib")


def file_hash(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def config_hash(cfg: GeneralisationConfig) -> str:
    """SHA-256 (hex) of what the run computes: the configuration without where it writes and
    caches, how many processes it uses, how it shows progress and where it came from."""
    plain = cfg.to_dict()
    for k in ("out_dir", "progress", "config_file", "description", "workers", "dask",
              "cache_dir", "model_cache_dir"):
        plain.pop(k, None)
    return hashlib.sha256(json.dumps(plain, sort_keys=True, default=str).encode()).hexdigest()


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    found = {"python": platform.python_version()}
    for pkg in _PACKAGES:
        try:
            found[pkg] = version(pkg)
        except PackageNotFoundError:
            continue
    return found


def build_manifest(cfg: GeneralisationConfig, exp_meta: dict, timings_s: dict[str, float],
                   cache_counts: dict[str, int]) -> dict:
    """The manifest of a run (plain data)."""
    path = exp_meta.get("path")
    return {
        "config_hash": config_hash(cfg),
        "config_file": cfg.config_file,
        "config": cfg.to_dict(),
        "data": {"path": path, "sha256": file_hash(path) if path else None,
                 "source": exp_meta.get("source"), "synthetic": exp_meta.get("synthetic")},
        "versions": _versions(),
        "machine": {"host": platform.node(), "cpus": os.cpu_count()},
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "timings_s": {k: round(v, 3) for k, v in timings_s.items()},
        "model_cache": cache_counts,
    }


def write_manifest(path: Path, manifest: dict) -> Path:
    """Write ``manifest`` as JSON to ``path`` (inside a staged report folder)."""
    path.write_text(json.dumps(manifest, indent=2, default=str))
    return path


def read_manifest(folder: str | Path) -> dict:
    """The manifest of a report folder ({} for a report written before manifests)."""
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}: not a readable manifest ({exc}); rerun the study") \
            from None


def _flatten(d: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out |= _flatten(v, key + ".")
        else:
            out[key] = v
    return out


def _scores(folder: Path) -> pd.DataFrame:
    path = folder / "scores.csv"
    if not path.is_file():
        raise InputFileError(f"{folder}: no scores.csv; give a report folder of `spatwin "
                             "study run` or `spatwin study generalisation`")
    return pd.read_csv(path)


def compare_runs(a: str | Path, b: str | Path) -> tuple[pd.DataFrame, list[tuple]]:
    """Score differences cell by cell and manifest differences of two report folders.

    Returns
    -------
    scores : DataFrame
        One row per score key present in either run (the :data:`SCORE_KEYS` both have), with
        ``<metric>_a``, ``<metric>_b`` and ``<metric>_diff`` (b - a); NaN where a run lacks
        the row.
    manifest : list of (field, value in a, value in b)
        Every flattened manifest field whose values differ.
    """
    a, b = Path(a), Path(b)
    sa, sb = _scores(a), _scores(b)
    # the keys both have (a report from before the protocols has no protocol, fold, seed)
    keys = [k for k in SCORE_KEYS if k in sa.columns and k in sb.columns]
    metrics = [m for m in _METRICS if m in sa.columns and m in sb.columns]
    merged = sa[keys + metrics].merge(sb[keys + metrics], on=keys, how="outer",
                                      suffixes=("_a", "_b"))
    for m in metrics:
        merged[f"{m}_diff"] = merged[f"{m}_b"] - merged[f"{m}_a"]
    ma, mb = _flatten(read_manifest(a)), _flatten(read_manifest(b))
    if not ma or not mb:  # a report from before manifests: nothing to line up field by field
        return merged, [] if ma == mb else [("manifest.json", "present" if ma else "missing",
                                              "present" if mb else "missing")]
    diffs = [(k, ma.get(k), mb.get(k)) for k in sorted(set(ma) | set(mb))
             if ma.get(k) != mb.get(k)]
    return merged, diffs
