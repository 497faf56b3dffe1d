"""``spatwin bench``: the virtual bench's paper-shaped dataset (4 angles, 52 sequences)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    angle_list,
    design_from_args,
    finite_float,
    positive_float,
    positive_int,
    theta_deg,
)

NAME = "bench"
HELP = ("virtual-bench recordings with ground truth at the printed angles "
        "(synthetic; 52 sequences, 1128 steps, 36/16 split)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from studies.bench_params import BENCH_PROFILES, PRINTED_THETAS_DEG, BenchParams

    parser.add_argument("--out", type=Path, default=None,
                        help="output .parquet or .csv (required unless --stream)")
    stream = parser.add_argument_group("streaming a bench run to a live twin (--stream)")
    stream.add_argument("--stream", metavar="URL", default=None,
                        help="play a bench run to udp://127.0.0.1:PORT as a rig would (one "
                             "sample per step at --rate; JSON lines or --format binary, see "
                             "twin.stream) instead of writing a dataset")
    stream.add_argument("--rate", type=positive_float, default=100.0,
                        help="samples per second (default 100)")
    stream.add_argument("--theta", type=theta_deg, default=60.0,
                        help="angle of the streamed run, deg (default 60): the shipped "
                             "bench's 16 test sequences recorded again at it (synthetic)")
    stream.add_argument("--rest-steps", type=int, default=0,
                        help="steps at rest (0 MPa) before the sequences")
    stream.add_argument("--fault", action="append", default=[], metavar="KIND@STEP[:AXIS]",
                        help="inject a fault at a step of the run: leak, stiffening, offset, "
                             "dropout, marker_swap (repeatable)")
    stream.add_argument("--format", choices=("json", "binary"), default="json")
    stream.add_argument("--clock", choices=("rate", "recorded"), default="rate",
                        help="rig time of the samples: n / rate (default), or the recorded end "
                             "of each step's hold, for a twin whose model needs the holds "
                             "(twin.settling; the run then plays faster than recorded)")
    stream.add_argument("--duration", type=positive_float, default=None,
                        help="stop after this many seconds (the run repeats until then); "
                             "default: play the run once")
    parser.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                        help="also draw the recordings (default file: OUT with .png)")
    parser.add_argument("--thetas", type=angle_list,
                        default=",".join(f"{t:g}" for t in PRINTED_THETAS_DEG),
                        help="printed angles, deg (comma list or start:stop:step)")
    parser.add_argument("--curve-thetas", type=angle_list, default="35:145:5",
                        help="angles of the nominal FEA curves the ground truth is "
                             "interpolated over, deg (must include the printed angles)")
    parser.add_argument("--curves-out", type=Path, default=None,
                        help="also write the nominal curves table (ground truth at any angle); "
                             "default OUT with _curves.parquet")
    parser.add_argument("--bench-profile", choices=tuple(BENCH_PROFILES), default="default",
                        help="default: the bench as shipped; hard: adds per-print stiffness "
                             "and offset, Mullins softening, rate-dependent settling and a "
                             "camera calibration bias (see studies.bench)")
    parser.add_argument("--seed", type=int, default=0,
                        help="camera noise, outliers, split (and the prints of --bench-profile "
                             "hard)")
    parser.add_argument("--sequence-seed", type=int, default=0, help="pressure sequences")
    parser.add_argument("--n-sequences", type=positive_int, default=52)
    parser.add_argument("--n-steps", type=positive_int, default=1128)
    parser.add_argument("--n-test", type=int, default=16, help="test sequences")
    parser.add_argument("--n-test-steps", type=int, default=334,
                        help="steps in the test sequences (-1: any)")
    for f in dataclasses.fields(BenchParams):
        kind = finite_float if isinstance(f.default, float) else type(f.default)
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=kind,
                            default=f.default, help=f"bench parameter (default {f.default})")
    add_mesh_arguments(parser)
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="FEA curve cache (default .cache/fea-curves)")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="local FEA worker processes")
    parser.add_argument("--no-progress", action="store_true")
    add_material_argument(parser)
    add_design_arguments(parser)


_DATA_OPTIONS = ("thetas", "curve_thetas", "seed", "sequence_seed", "n_sequences", "n_steps",
                 "n_test", "n_test_steps", "mesh_size", "wall_size", "edge_size", "order")


def _command(args: argparse.Namespace) -> str:
    """The command line that regenerates this dataset exactly (every data option spelled)."""
    from studies.bench_params import BenchParams

    names = [*_DATA_OPTIONS, *(f.name for f in dataclasses.fields(BenchParams))]
    words = ["spatwin", "bench", "--out", str(args.out)]
    if args.bench_profile != "default":  # the default profile's command reads as it always did
        words += ["--bench-profile", args.bench_profile]
    if args.curves_out is not None:
        words += ["--curves-out", str(args.curves_out)]
    for name in names:
        value = getattr(args, name)
        if isinstance(value, list):  # angles
            value = ",".join(f"{v:g}" for v in value)
        if value is not None:
            words += [f"--{name.replace('_', '-')}", str(value)]
    if args.material != "TPU_95A":  # the actuator, when not the default one
        words += ["--material", args.material]
    if args.design is not None:
        words += ["--design", str(args.design)]
    for name, value in sorted(vars(args).items()):
        if name.startswith("design_") and value is not None:
            words += [f"--{name.removeprefix('design_').replace('_', '-')}", f"{value:g}"]
    return shlex.join(words)


def _stream(args: argparse.Namespace) -> int:
    """Play a bench run to a live twin (``--stream``)."""
    from studies.bench_faults import bench_responder, bench_run, bench_samples, parse_fault
    from twin.faults import inject
    from twin.stream import parse_address, play

    parse_address(args.stream)  # refuse a non-loopback host before any work
    if args.rest_steps < 0:
        raise ValueError(f"--rest-steps must be >= 0, got {args.rest_steps}")
    run = bench_run(args.theta, rest_steps=args.rest_steps, seed=args.seed)
    for text in args.fault:
        run = inject(run, parse_fault(text), bench_responder(args.theta))
    samples = bench_samples(run, rate_hz=args.rate, repeat=args.duration is not None,
                            clock=args.clock)
    sent = play(samples, args.stream, rate_hz=args.rate, fmt=args.format,
                duration_s=args.duration)
    print(f"streamed {sent} samples of a bench run at theta = {args.theta:g} deg "
          f"(synthetic; {len(run)} steps{', repeated' if args.duration else ''}"
          f"{', faults ' + ', '.join(args.fault) if args.fault else ''}) to {args.stream} at "
          f"{args.rate:g} Hz ({args.format})")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.stream is not None:
        return _stream(args)
    if args.out is None:
        raise ValueError("--out is required (or --stream URL to play a run to a live twin)")
    from fea.material_file import load_material
    from fea.pressure_limit import check_pressure
    from geometry import SPADesign
    from studies.atomic import check_writable, output_set
    from studies.bench import BenchParams, bench_dataset
    from studies.commands.fea_dataset import executor_for, fea_settings
    from studies.curves import AngleInterpolatedCurves
    from studies.errors import UsageError
    from studies.schema import write_dataset
    from studies.sequences import generate_sequences
    from studies.shipped import read_curves_table, shipped_curves_path, write_curves_table
    from studies.sweep import DEFAULT_CACHE_DIR, seed_cache, settings_hash, sweep_curves

    curves_out = args.curves_out or args.out.with_name(args.out.stem + "_curves.parquet")
    png = None
    if args.plot is not None and args.bench_profile != "default":
        raise UsageError(f"--plot draws the default profile's truth; leave it out with "
                         f"--bench-profile {args.bench_profile}")
    if args.plot is not None:
        png = Path(args.plot) if args.plot else args.out.with_suffix(".png")
        check_writable(png, flag="--plot", suffixes=(".png",))
    check_writable(args.out, flag="--out", suffixes=(".parquet", ".csv"))
    check_writable(curves_out, flag="--curves-out", suffixes=(".parquet",))
    check_writable(args.cache_dir or DEFAULT_CACHE_DIR, flag="--cache-dir", folder=True)
    params = BenchParams(**{f.name: getattr(args, f.name)
                            for f in dataclasses.fields(BenchParams)})
    thetas = args.thetas
    curve_thetas = sorted(set(args.curve_thetas) | set(thetas))
    seqs = generate_sequences(args.n_sequences, args.n_steps, seed=args.sequence_seed)
    if not 0 < args.n_test < args.n_sequences:  # checked here, before the FEA sweep
        raise UsageError(f"--n-test must be in [1, {args.n_sequences - 1}] (fewer than "
                         f"--n-sequences {args.n_sequences}), got {args.n_test}")
    material, _ = load_material(args.material)
    design = design_from_args(args)
    for theta in curve_thetas:  # the design is feasible, and the curves' 0.6 MPa in range
        check_pressure(0.6, design_from_args(args, theta=theta), material,
                       flag="the bench's top pressure")
    mesh, solver = fea_settings(args, design=design)
    cache_dir = args.cache_dir or DEFAULT_CACHE_DIR
    seed_cache(read_curves_table(shipped_curves_path()), design=design, material=material,
               mesh=mesh, solver=solver, cache_dir=cache_dir)  # where the settings are the same
    with executor_for(args.workers, None) as executor:
        sweep = sweep_curves(curve_thetas, design=design, material=material, mesh=mesh,
                             solver=solver, cache_dir=cache_dir, executor=executor,
                             progress=not args.no_progress)
    if sweep.failures:
        for failure in sweep.failures:
            print(f"  FAILED theta {failure['theta_deg']:g} deg: {failure['reason']}")
        raise ValueError("the FEA curves of the bench failed; nothing written")
    interp = AngleInterpolatedCurves(sweep.curves)
    design_ids = {t: settings_hash(d)[:16] for t, d in sweep.designs.items()}
    df, meta = bench_dataset(interp, seqs, params, args.seed, thetas=thetas, n_test=args.n_test,
                             n_test_steps=None if args.n_test_steps < 0 else args.n_test_steps,
                             design_ids=design_ids, profile=args.bench_profile)
    meta["sequences"] = {"n_sequences": args.n_sequences, "n_steps": args.n_steps,
                         "seed": args.sequence_seed}
    meta["fea"] = {"mesh": mesh.to_dict(), "solver": dataclasses.asdict(solver),
                   "curves": {f"{t:g}": getattr(c, "meta", {}) for t, c in sweep.curves.items()}}
    if args.material != "TPU_95A" or design != SPADesign():  # the default's stays bit for bit
        meta["fea"] = {"design": dataclasses.asdict(design), "material": material.to_dict(),
                       **meta["fea"]}
    meta["regenerate"] = _command(args)
    meta["curves_file"] = curves_out.name
    with output_set() as outs:  # dataset, its curves and the plot together, or none
        write_curves_table(sweep.curves, outs.file(curves_out), meta["fea"])
        write_dataset(df, args.out, meta, outputs=outs)
        if png is not None:
            from studies.plots_data import plot_bench

            plot_bench(df, seqs, interp, params, outs.file(png))
    profile = "" if args.bench_profile == "default" else f", {args.bench_profile} profile"
    print(f"wrote {len(df)} steps in {df['sequence_id'].nunique()} sequences at "
          f"{', '.join(f'{t:g}' for t in thetas)} deg to {args.out} (synthetic bench "
          f"data{profile})")
    if png is not None:
        print(f"plot: {png}")
    return 0
