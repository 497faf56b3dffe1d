"""``spatwin compare``: one trained model against the simulator at one angle."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    design_from_args,
    theta_deg,
)

NAME = "compare"
HELP = "score a saved model against the FEA at one angle (numbers and a PNG)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=theta_deg, required=True, help="angle, deg (35..145)")
    parser.add_argument("--model", type=Path, required=True,
                        help="saved model: .npz (ESN, PerAxisESN, WindowedLinear; e.g. "
                             "out/generalisation/models/ESN-tuned.npz) or an LSTM folder")
    parser.add_argument("--experiment", type=Path, default=None,
                        help="dataset whose test pressure sequences are replayed "
                             "(default: shipped bench data)")
    add_mesh_arguments(parser)
    parser.add_argument("--cache-dir", type=Path, default=None, help="FEA curve cache")
    parser.add_argument("--out", type=Path, default=None,
                        help="PNG path (default out/compare-THETA.png)")
    add_material_argument(parser)
    add_design_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from studies.atomic import check_writable
    from studies.commands.fea_dataset import fea_settings
    from studies.generalisation import GeneralisationConfig, compare_at_theta
    from studies.surrogate_files import load_model_file

    out = args.out or Path("out") / f"compare-{args.theta:g}.png"
    check_writable(out, flag="--out", suffixes=(".png",))
    if args.cache_dir is not None:
        check_writable(args.cache_dir, flag="--cache-dir", folder=True)
    if not args.model.exists():
        raise FileNotFoundError(
            f"{args.model}: no such model; `spatwin study generalisation` saves them under "
            "out/generalisation/models/")
    base = GeneralisationConfig(thetas_deg=(args.theta,))
    overrides = {k: str(v) for k, v in (("experiment_path", args.experiment),
                                        ("cache_dir", args.cache_dir)) if v is not None}
    from fea.material_file import load_material

    load_material(args.material)  # refused here, before any work
    design = design_from_args(args, theta=args.theta)  # feasible at this angle
    mesh, solver = fea_settings(args, base.mesh, base.solver, design=design)
    cfg = dataclasses.replace(base, **overrides, mesh=mesh, solver=solver, design=design,
                              material=args.material)
    scores = compare_at_theta(load_model_file(args.model), args.model.stem, cfg, out)
    print(f"{args.model.stem} vs FEA at theta = {args.theta:g} deg (test pressure sequences):")
    print(scores[["axis", "rmse_mm", "nrmse", "max_abs_mm"]].round(3).to_string(index=False))
    print(f"plot: {out}")
    return 0
