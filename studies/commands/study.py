"""``spatwin study generalisation``: train on the printed angles, score on 22 simulated ones."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from studies.commands._args import add_mesh_arguments, positive_int

NAME = "study"
HELP = "run a study (generalisation: train on printed angles, score on 22 FEA angles)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=("generalisation",), help="which study")
    parser.add_argument("--quick", action="store_true",
                        help="small models, few trials and epochs: minutes on 2 cores (FEA at the "
                             "default mesh, from the curves shipped with the bench data)")
    parser.add_argument("--out", type=Path, default=Path("out/generalisation"),
                        help="report folder (default out/generalisation)")
    parser.add_argument("--experiment", type=Path, default=None,
                        help="tidy dataset with a split column (default: shipped bench data)")
    add_mesh_arguments(parser)
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="local FEA worker processes (default 1; 2 with --quick)")
    parser.add_argument("--cache-dir", type=Path, default=None, help="FEA curve cache")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from studies.atomic import check_writable
    from studies.commands.fea_dataset import fea_settings
    from studies.generalisation import GeneralisationConfig, check_report_folder
    from studies.generalisation import run as run_study

    check_report_folder(args.out, flag="--out")
    if args.cache_dir is not None:
        check_writable(args.cache_dir, flag="--cache-dir", folder=True)

    overrides = {"out_dir": str(args.out), "progress": not args.no_progress}
    if args.workers is not None:
        overrides["workers"] = args.workers
    if args.experiment is not None:
        overrides["experiment_path"] = str(args.experiment)
    if args.cache_dir is not None:
        overrides["cache_dir"] = str(args.cache_dir)
    base = GeneralisationConfig.quick() if args.quick else GeneralisationConfig()
    mesh, solver = fea_settings(args, base.mesh, base.solver)
    cfg = dataclasses.replace(base, **overrides, mesh=mesh, solver=solver)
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
