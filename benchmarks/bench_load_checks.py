"""Cost of checking model and table files on load (issue 14): with and without the checks.

Loads the paper's per-axis ESN (x: N = 2065, y and z: N = 100, fitted on 4 short sequences)
and the shipped response table, alternating the checked loader and the same loader with the
checks replaced by a no-op, best of ``--repeats``.

    .venv/bin/python benchmarks/bench_load_checks.py
"""

from __future__ import annotations

import argparse
import datetime
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

import esn.io
from esn import PerAxisESN, load_model, save_model


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    X = [np.c_[rng.uniform(0.1, 0.6, (60, 1)), np.full((60, 1), 1.0)] for _ in range(4)]
    Y = [rng.normal(size=(60, 3)) for _ in range(4)]
    path = Path(tempfile.mkdtemp()) / "paper.npz"
    save_model(PerAxisESN.paper_table1().fit(X, Y), path)
    checked = esn.io.check_model_file
    rows = []
    for name, check in (("checked", checked), ("no checks", lambda *a: None)):
        esn.io.check_model_file = check
        rows.append((name, _best(lambda: load_model(path), args.repeats)))
    esn.io.check_model_file = checked
    print(f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, "
          f"{path.stat().st_size / 1e6:.2f} MB model file, best of {args.repeats}")
    print("| load_model | ms | ratio |\n|---|---|---|")
    for name, t in rows:
        print(f"| {name} | {t * 1e3:.2f} | {t / rows[1][1]:.2f} |")


if __name__ == "__main__":
    main()
