"""``spatwin study generalisation``: train on the printed angles, score on 22 simulated ones."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "study"
HELP = "run a study (generalisation: train on printed angles, score on 22 FEA angles)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=("generalisation",), help="which study")
    parser.add_argument("--quick", action="store_true",
                        help="coarse mesh, few trials and epochs: minutes on 2 cores")
    parser.add_argument("--out", type=Path, default=Path("out/generalisation"),
                        help="report folder (default out/generalisation)")
    parser.add_argument("--experiment", type=Path, default=None,
                        help="tidy dataset with a split column (default: shipped bench data)")
    parser.add_argument("--mesh-size", type=float, default=None, help="FEA element size, mm")
    parser.add_argument("--order", type=int, choices=(1, 2), default=None,
                        help="FEA element order")
    parser.add_argument("--workers", type=int, default=1, help="local FEA worker processes")
    parser.add_argument("--cache-dir", type=Path, default=None, help="FEA curve cache")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from studies.generalisation import GeneralisationConfig
    from studies.generalisation import run as run_study

    overrides = {"out_dir": str(args.out), "workers": args.workers,
                 "progress": not args.no_progress}
    for key, value in (("experiment_path", args.experiment), ("mesh_size_mm", args.mesh_size),
                       ("order", args.order), ("cache_dir", args.cache_dir)):
        if value is not None:
            overrides[key] = str(value) if isinstance(value, Path) else value
    cfg = (GeneralisationConfig.quick(**overrides) if args.quick
           else GeneralisationConfig(**overrides))
    result = run_study(cfg)
    cols = ["source", "model", "axis", "rmse_mm"]
    table = result.scores[cols].pivot_table(index=["source", "model"], columns="axis",
                                            values="rmse_mm")
    print("RMSE (mm):")
    print(table.round(3).to_string())
    if result.fea_failures:
        print(f"FEA angles that failed: {result.fea_failures}")
    print(f"report: {result.out_dir / 'report.md'}")
    return 0
