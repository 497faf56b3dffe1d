"""The application layer: datasets, experiment import, the virtual bench, FEA sweeps, the CLI.

Names are loaded on first use, so ``import studies`` (and the ``spatwin`` CLI) stays light.

>>> from studies import generate_sequences
>>> seqs = generate_sequences(n_sequences=3, n_steps=30, seed=0)
>>> int(seqs["sequence_id"].nunique()), len(seqs)
(3, 30)
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "studies.schema": ("COLUMNS", "OPTIONAL_COLUMNS", "validate", "write_dataset",
                       "read_dataset"),
    "studies.atomic": ("atomic_path", "atomic_write_bytes", "atomic_write_text"),
    "studies.sequences": ("generate_sequences", "read_sequences", "write_sequences",
                          "split_sequences"),
    "studies.curves": ("AngleInterpolatedCurves",),
    "studies.bench_params": ("BenchParams", "BenchEffects", "BENCH_PROFILES",
                             "PRINTED_THETAS_DEG"),
    "studies.bench": ("bench_dataset", "bench_truth", "bench_trace", "bench_settings",
                      "hysteresis_loop", "loop_area"),
    "studies.calibration": ("calibrate", "Calibration"),
    "studies.sweep": ("fea_dataset", "sweep_curves", "parse_thetas", "SweepResult"),
    "studies.importer": ("import_csv",),
    "studies.plots_data": ("plot_bench",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'studies' has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
