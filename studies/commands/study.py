"""``spatwin study``: run a study from a configuration file, or the shipped generalisation
study, and compare two runs.

- ``spatwin study run CONFIG.toml --out DIR``: any configuration (``studies/configs/`` has
  ``paper.toml``, ``quick.toml``, ``loao.toml``, ``nprinted.toml``).
- ``spatwin study generalisation [--quick]``: shorthand for ``paper.toml`` / ``quick.toml``,
  with the data, mesh, worker and cache flags on top.
- ``--bench-profile hard`` (either): run on the shipped hard bench dataset instead.
- ``spatwin study compare DIR1 DIR2``: score differences cell by cell, manifest differences.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    design_from_args,
    positive_int,
)
from studies.study_sources import BENCH_PROFILES

NAME = "study"
HELP = "run a study (a TOML configuration, or the generalisation study) or compare two runs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="study_command", metavar="STUDY", required=True)
    run_p = sub.add_parser("run", help="run the study a configuration file describes",
                           description="run the study a configuration file describes")
    run_p.add_argument("config", type=Path, help="study configuration (TOML), e.g. "
                                                  "studies/configs/loao.toml")
    _add_common(run_p)

    gen = sub.add_parser("generalisation", help="train on the printed angles, score on the "
                         "FEA angles (paper.toml; --quick: quick.toml)",
                         description="train on the printed angles, score on 23 FEA angles")
    gen.add_argument("--quick", action="store_true",
                     help="studies/configs/quick.toml: small models, few trials and epochs, "
                          "minutes on 2 cores (FEA at the default mesh, from the curves "
                          "shipped with the bench data)")
    gen.add_argument("--experiment", type=Path, default=None,
                     help="tidy dataset with a split column (default: shipped bench data)")
    add_mesh_arguments(gen)
    gen.add_argument("--cache-dir", type=Path, default=None, help="FEA curve cache")
    _add_common(gen)

    cmp = sub.add_parser("compare", help="score and manifest differences of two study runs",
                         description="score differences cell by cell (b - a) and manifest "
                                     "differences of two report folders")
    cmp.add_argument("a", type=Path, help="first report folder")
    cmp.add_argument("b", type=Path, help="second report folder")
    cmp.add_argument("--all", action="store_true",
                     help="list every score cell, not only those that differ")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/generalisation"),
                   help="report folder (default out/generalisation)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="FEA and model-training processes (default: the configuration's)")
    p.add_argument("--model-cache", type=Path, default=None,
                   help="trained-model cache (default: the configuration's, "
                        ".cache/study-models)")
    p.add_argument("--bench-profile", choices=BENCH_PROFILES, default=None,
                   help="the shipped bench dataset to run on: default, or hard (per-print "
                        "variation, Mullins softening, rate-dependent settling, camera bias); "
                        "default: the configuration's")
    p.add_argument("--no-progress", action="store_true")
    add_material_argument(p, default=None)
    add_design_arguments(p)


def run(args: argparse.Namespace) -> int:
    if args.study_command == "compare":
        return _compare(args)
    from studies.generalisation import check_report_folder
    from studies.generalisation import run as run_study

    check_report_folder(args.out, flag="--out")
    cfg = _config(args)
    result = run_study(cfg)
    _print_scores(result)
    return 0


def _config(args: argparse.Namespace):
    """The configuration of ``study run`` / ``study generalisation`` with the flags applied."""
    from studies.atomic import check_writable
    from studies.study_config import config_path, load_config

    overrides = {"out_dir": str(args.out), "progress": not args.no_progress}
    if args.workers is not None:
        overrides["workers"] = args.workers
    if args.bench_profile is not None:
        overrides["bench_profile"] = args.bench_profile
    if args.model_cache is not None:
        check_writable(args.model_cache, flag="--model-cache", folder=True)
        overrides["model_cache_dir"] = str(args.model_cache)
    if args.material is not None:
        from fea.material_file import load_material

        load_material(args.material)  # refused here, before any work
        overrides["material"] = args.material
    if args.study_command == "run":
        if not args.config.is_file():
            raise FileNotFoundError(f"{args.config}: no such study configuration; the shipped "
                                    f"ones are in {config_path('paper').parent}")
        return _with_design(args, load_config(args.config, **overrides))
    from studies.commands.fea_dataset import fea_settings

    if args.cache_dir is not None:
        check_writable(args.cache_dir, flag="--cache-dir", folder=True)
        overrides["cache_dir"] = str(args.cache_dir)
    if args.experiment is not None:
        overrides["experiment_path"] = str(args.experiment)
    base = _with_design(args, load_config(config_path("quick" if args.quick else "paper"),
                                          **overrides))
    mesh, solver = fea_settings(args, base.mesh, base.solver, design=base.design)
    return dataclasses.replace(base, mesh=mesh, solver=solver)


def _with_design(args: argparse.Namespace, cfg):
    """``cfg`` with ``--design`` and the design field flags applied over its design."""
    given = args.design is not None or any(
        k.startswith("design_") and v is not None for k, v in vars(args).items())
    if not given:
        return cfg
    return dataclasses.replace(cfg, design=design_from_args(args, base=cfg.design))


def _print_scores(result) -> None:
    s = result.scores
    index = ["source", "model"] if s["fold"].nunique() == 1 else ["fold", "source", "model"]
    table = s.pivot_table(index=index, columns="axis", values="rmse_mm", sort=False)
    print("RMSE (mm):")
    print(table.round(3).to_string())
    counts = result.meta.get("model_cache", {})
    if counts:
        print(f"models: {counts['trained']} trained, {counts['cached']} from the cache")
    if result.fea_failures:
        print(f"FEA angles that failed: {result.fea_failures}")
    print(f"report: {result.out_dir / 'report.md'}")


def _compare(args: argparse.Namespace) -> int:
    import pandas as pd

    from studies.manifest import compare_runs

    scores, manifest = compare_runs(args.a, args.b)
    metrics = [c[:-5] for c in scores.columns if c.endswith("_diff")]
    differs = pd.Series(False, index=scores.index)
    for m in metrics:
        a, b = scores[f"{m}_a"], scores[f"{m}_b"]
        differs |= ~((a == b) | (a.isna() & b.isna()))
    shown = scores if args.all else scores[differs]
    print(f"scores: {int(differs.sum())} of {len(scores)} rows differ (b - a; a = {args.a}, "
          f"b = {args.b})")
    if len(shown):
        cols = [c for c in scores.columns if not c.startswith(("n_steps", "nrmse"))]
        with pd.option_context("display.width", 200, "display.max_rows", None,
                               "display.max_columns", None):
            print(shown[cols].to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    for m in ("rmse_mm", "max_abs_mm"):
        if f"{m}_diff" in scores:
            print(f"largest |{m} difference|: {scores[f'{m}_diff'].abs().max():.3g}")
    print(f"manifest: {len(manifest)} field(s) differ")
    for key, va, vb in manifest:
        print(f"  {key}: {va!r} -> {vb!r}")
    return 0
