"""``spatwin twin``: replay a recorded or bench run through the digital twin.

The model (a saved ESN/PerAxisESN) steps beside the simulator (the FEA response table, or live
FEA with ``--live-fea``) for every recorded command; the log (Parquet) and a PNG of model vs
simulator vs measurement over time go to ``--out``. ``--make-table`` builds the response table
from FEA response curves (cached; shared with ``spatwin fea-dataset``).

``--listen udp://127.0.0.1:PORT`` runs the twin live instead: one step per received sample
(:mod:`twin.stream`), the log appended to ``OUT/twin-live.csv`` a second at a time, and with
``--dashboard :8050`` a page in the browser (:mod:`twin.dashboard`). ``spatwin bench --stream``
plays a bench run to it::

    spatwin twin --listen udp://127.0.0.1:9870 --theta 60 --model M.npz --dashboard :8050 &
    spatwin bench --stream udp://127.0.0.1:9870 --rate 100 --theta 60 --fault leak@150
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    angle_list,
    design_from_args,
    positive_float,
    theta_deg,
)

NAME = "twin"
HELP = "replay a run through the digital twin (model beside FEA table or live FEA), log + PNG"

DEFAULT_TABLE = Path(".cache/twin/response-table.npz")
_THETA_TOL_DEG = 1e-6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=theta_deg, help="actuator angle, deg (35..145)")
    parser.add_argument("--model", type=Path,
                        help="saved ESN/PerAxisESN (.npz), or a saved hold-aware hybrid "
                             "(folder with settling.json, twin.settling.SettlingHybrid.save)")
    parser.add_argument("--replay", type=Path, help="run to replay: tidy table (.parquet/.csv)")
    parser.add_argument("--table", type=Path, default=DEFAULT_TABLE,
                        help=f"response table (.npz) (default {DEFAULT_TABLE})")
    parser.add_argument("--make-table", action="store_true",
                        help="build --table from FEA response curves over --thetas and exit")
    parser.add_argument("--curves", type=Path, default=None,
                        help="for --make-table: a curves table (.parquet, e.g. the shipped "
                             "studies/data/bench_curves.parquet) instead of solving the FEA")
    parser.add_argument("--thetas", type=angle_list, default="35:90:5",
                        help="angles for --make-table (mirrored to 180 - theta), deg")
    parser.add_argument("--p-max", type=positive_float, default=0.6,
                        help="table top pressure, MPa")
    add_mesh_arguments(parser, wall=False)
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="FEA curve cache (default: the one of `spatwin fea-dataset`)")
    add_material_argument(parser)
    add_design_arguments(parser)
    parser.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                        help="arithmetic of the model's steps (float32: ~1.3x faster, tip "
                             "within ~1e-4 mm)")
    parser.add_argument("--live-fea", action="store_true",
                        help="simulator: sfepy in a background process instead of the table")
    parser.add_argument("--realtime", action="store_true", help="keep the recorded pace")
    parser.add_argument("--speed", type=positive_float, default=1.0,
                        help="pace factor for --realtime")
    parser.add_argument("--adapt", action="store_true",
                        help="adapt the readout to the measurements (RLS)")
    parser.add_argument("--forgetting", type=positive_float, default=0.999,
                        help="RLS forgetting factor, in (0, 1]")
    parser.add_argument("--train", type=Path, default=None,
                        help="the model's training data (tidy table; its split=train rows if "
                             "it has a split): a 5-fold CV of the model on it gives the "
                             "predictive spread the alarms are scaled by (default: each run "
                             "learns its scale in its first steps)")
    parser.add_argument("--cusum-h", type=positive_float, default=12.0,
                        help="alarm threshold of the CUSUM, sigmas (default 12)")
    parser.add_argument("--cusum-k", type=positive_float, default=0.5,
                        help="CUSUM reference, sigmas (default 0.5)")
    parser.add_argument("--gain-size", type=positive_float, default=0.07,
                        help="change of the actuator's travel the gain lane looks for, as a "
                             "fraction in (0, 1) (default 0.07)")
    parser.add_argument("--gain-h", type=positive_float, default=12.0,
                        help="alarm threshold of the gain lane, nats (default 12)")
    live = parser.add_argument_group("live twin (--listen)")
    live.add_argument("--listen", metavar="URL", default=None,
                      help="take live samples from udp://127.0.0.1:PORT (JSON lines or the "
                           "binary layout of twin.stream) instead of --replay; log appended "
                           "to OUT/twin-live.csv once a second")
    live.add_argument("--duration", type=positive_float, default=None,
                      help="stop listening after this many seconds (default: at the "
                           "sender's end marker)")
    live.add_argument("--dashboard", metavar="[HOST]:PORT", default=None,
                      help="serve the live dashboard in a browser, e.g. :8050 "
                           "(127.0.0.1 only)")
    live.add_argument("--linger", type=float, default=0.0,
                      help="keep the dashboard up this many seconds after the stream ends")
    live.add_argument("--late", type=positive_float, default=0.1,
                      help="a sample arriving this many seconds after its rig time is late")
    live.add_argument("--idle", type=positive_float, default=60.0,
                      help="stop when nothing arrives for this many seconds (default 60)")
    parser.add_argument("--sequences", default=None,
                        help="replay only these sequence ids (comma list)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default out/twin-THETA)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _make_table(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from fea.curve import response_curve
    from fea.material_file import load_material
    from fea.pressure_limit import check_pressure
    from studies.atomic import check_writable
    from studies.commands.fea_dataset import fea_settings
    from studies.sweep import DEFAULT_CACHE_DIR
    from twin import ResponseTableSimulator

    check_writable(args.table, flag="--table", suffixes=(".npz",))
    if args.curves is None:
        check_writable(args.cache_dir or DEFAULT_CACHE_DIR, flag="--cache-dir", folder=True)
    if args.curves is not None:
        from studies.shipped import read_curves_table

        curves = list(read_curves_table(args.curves).values())
    else:
        material, _ = load_material(args.material)
        mesh, solver = fea_settings(args, design=design_from_args(args))
        cache = args.cache_dir or DEFAULT_CACHE_DIR
        designs = [design_from_args(args, theta=t) for t in args.thetas]
        for design in designs:
            check_pressure(args.p_max, design, material, flag="--p-max")
        curves = [
            response_curve(design, material, args.p_max, mesh, solver, cache)
            for design in tqdm(designs, desc="FEA curves", disable=args.no_progress)
        ]
    table = ResponseTableSimulator.from_curves(curves)
    table.save(args.table)
    lo, hi = table.theta_range_deg
    print(f"response table: {table.theta_deg.size} angles ({lo:g}..{hi:g} deg), "
          f"{table.pressures_mpa.size} pressures (0..{table.pressure_range_mpa[1]:g} MPa) "
          f"-> {args.table}")
    return 0


def _missing(args: argparse.Namespace) -> None:
    """Refuse missing inputs, saying what makes them."""
    from studies.errors import UsageError

    if args.listen:
        from twin.stream import parse_address

        parse_address(args.listen)  # refuse a non-loopback host before anything else
    for flag in ("theta", "model") + (() if args.listen else ("replay",)):
        if getattr(args, flag) is None:
            raise UsageError(f"--{flag} is required (or use --make-table)")
    if args.listen and args.replay is not None:
        raise UsageError("--listen and --replay exclude each other: a live stream or a file")
    if not 0.0 < args.forgetting <= 1.0:
        raise UsageError(f"--forgetting must be in (0, 1], got {args.forgetting:g}")
    if not args.model.exists():
        raise FileNotFoundError(
            f"{args.model}: no such model; `spatwin study generalisation` saves fitted models "
            "under out/generalisation/models/ (e.g. ESN-tuned.npz)")
    if args.replay is not None and not args.replay.is_file():
        raise FileNotFoundError(
            f"{args.replay}: no such run; record one, or make a bench run with "
            f"`spatwin bench --out {args.replay}`")
    if not args.live_fea and not args.table.is_file():
        raise FileNotFoundError(
            f"{args.table}: no response table; build it with `spatwin twin --make-table "
            f"--table {args.table}` (FEA curves over 35..90 deg, mirrored; cached; add "
            "`--curves studies/data/bench_curves.parquet` to use the shipped curves), "
            "or use --live-fea")


def _select(run, theta: float, sequences: str | None):
    from studies.errors import UsageError

    available = sorted(float(t) for t in run["theta_deg"].unique())
    rows = run[(run["theta_deg"] - theta).abs() < _THETA_TOL_DEG]
    if rows.empty:
        raise UsageError(f"--theta {theta:g}: the run has no rows at that angle; it has "
                         f"{available} deg")
    if sequences:
        try:
            wanted = [int(s) for s in sequences.split(",")]
        except ValueError:
            raise UsageError(f"--sequences must be a comma list of sequence ids (integers), "
                             f"got {sequences!r}") from None
        rows = rows[rows["sequence_id"].isin(wanted)]
        if rows.empty:
            raise UsageError(f"--sequences {sequences}: none of them is in the run at "
                             f"{theta:g} deg")
    return rows


def _load_model(path: Path):
    """A saved hold-aware hybrid (folder with settling.json) or an esn model file."""
    from esn import load_model
    from twin.settling import SETTLING_FILE, SettlingHybrid

    if (path / SETTLING_FILE).is_file():
        return SettlingHybrid.load(path)
    return load_model(path)


def _check_model(model, path: Path) -> None:
    """Refuse a model that cannot step beside the simulator (the twin's contract)."""
    from twin.errors import ModelKindError

    if callable(getattr(model, "runner", None)):  # steps itself (twin.settling)
        return
    fix = ("give a saved ESN or PerAxisESN fitted on [pressure_mpa, theta_rad] -> tip "
           "[x_mm, y_mm, z_mm] (e.g. out/generalisation/models/ESN-tuned.npz)")
    if not (callable(getattr(model, "step", None))
            and callable(getattr(model, "initial_state", None))):
        raise ModelKindError(f"--model {path}: a {type(model).__name__} has no online step, so "
                             f"it cannot run in the twin; {fix}")
    widths = (getattr(model, "n_inputs_", None), getattr(model, "n_outputs_", None))
    if widths != (2, 3):
        raise ModelKindError(f"--model {path}: the model has {widths[0]} inputs and "
                             f"{widths[1]} outputs, the twin needs 2 and 3; {fix}")


def _simulator(args: argparse.Namespace):
    from twin import LiveFEASimulator, ResponseTableSimulator

    if args.live_fea:
        from fea.material_file import load_material
        from studies.commands.fea_dataset import fea_settings

        design = design_from_args(args, theta=args.theta)
        mesh, solver = fea_settings(args, design=design)
        return LiveFEASimulator.for_design(design, load_material(args.material)[0],
                                           mesh_settings=mesh, solver_settings=solver)
    return ResponseTableSimulator.load(args.table)


def _detector(args: argparse.Namespace):
    from twin import DetectorSettings

    return DetectorSettings(k=args.cusum_k, h=args.cusum_h, gain_size=args.gain_size,
                            gain_h=args.gain_h)


def _spread(args: argparse.Namespace, model):
    """The model's predictive spread from a CV on ``--train`` (None without it)."""
    if args.train is None:
        return None
    from studies.generalisation import sequences_of
    from studies.schema import read_dataset
    from twin import PredictiveSpread, cv_residuals

    if not args.train.is_file():
        raise FileNotFoundError(f"--train {args.train}: no such file (the tidy table the "
                                "model was fitted on, e.g. studies/data/bench.parquet)")
    data, _ = read_dataset(args.train)
    if "split" in data.columns:
        data = data[data["split"] == "train"]
    X, Y, _, _ = sequences_of(data)
    if callable(getattr(model, "runner", None)):  # a hold-aware model: [p, theta, hold_s]
        from studies.bench_faults import with_holds

        X = with_holds(data, X)
    if len(X) < 5:
        raise ValueError(f"--train {args.train}: a 5-fold CV needs >= 5 sequences, it has "
                         f"{len(X)}")
    return PredictiveSpread.from_residuals(*cv_residuals(model, X, Y, n_folds=5))


def plot_log(log, path: Path, title: str, measured: str = "measurement") -> Path:
    """PNG of model vs simulator vs measurement over the replay, alarms marked; ``measured``
    labels the measured points (e.g. "synthetic measurement (virtual bench)")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from studies.atomic import atomic_path

    # one continuous time axis: sequences laid end to end
    t = log["time_s"].to_numpy()
    seq = log["sequence_id"].to_numpy()
    new = np.r_[True, seq[1:] != seq[:-1]]
    step = np.where(new, 0.0, np.diff(t, prepend=t[0]))
    clock = np.cumsum(np.maximum(step, 0.0))
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    for ax, axis in zip(axes[:3], "xyz", strict=True):
        ax.plot(clock, log[f"meas_{axis}_mm"], ".", ms=3, color="0.45", label=measured)
        ax.plot(clock, log[f"sim_{axis}_mm"], lw=1.2, color="tab:blue", label="simulator",
                drawstyle="steps-post")
        ax.plot(clock, log[f"model_{axis}_mm"], lw=1.0, color="tab:orange", label="model",
                drawstyle="steps-post")
        hit = log["alarms"].str.contains(f":{axis}", regex=False).to_numpy()
        if hit.any():
            ax.plot(clock[hit], log[f"model_{axis}_mm"].to_numpy()[hit], "v", color="red",
                    ms=6, label="alarm")
        ax.set_ylabel(f"{axis} (mm)")
    axes[0].legend(loc="upper right", ncol=4, fontsize=8)
    axes[3].step(clock, log["pressure_mpa"], where="post", color="k", lw=0.8)
    axes[3].set_ylabel("pressure (MPa)")
    axes[3].set_xlabel("time (s, sequences end to end)")
    for x in clock[new][1:]:
        for ax in axes:
            ax.axvline(x, color="0.85", lw=0.5, zorder=0)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _rms(values) -> str:
    import numpy as np

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v).all(axis=1)]
    if v.size == 0:
        return "n/a"
    return " / ".join(f"{x:.3f}" for x in np.sqrt(np.mean(v**2, axis=0)))


def _listen(args: argparse.Namespace) -> int:
    """The live twin: samples from --listen, log appended each second, optional dashboard."""
    from twin import Twin
    from twin.dashboard import BoardState, DashboardServer, parse_bind
    from twin.livelog import LineLog
    from twin.session import LIVE_COLUMNS, run_live
    from twin.stream import UdpReceiver

    if args.dashboard:
        parse_bind(args.dashboard)
    out = args.out or Path("out") / f"twin-live-{args.theta:g}"
    model = _load_model(args.model)
    _check_model(model, args.model)
    if args.dtype != "float64":
        model = model.astype(args.dtype)
    simulator = _simulator(args)
    twin = Twin(model, simulator, args.theta, adapt=args.adapt, forgetting=args.forgetting,
                spread=_spread(args, model), detector=_detector(args))
    board = BoardState() if args.dashboard else None
    server = DashboardServer(board, args.dashboard).start() if board is not None else None
    log_path = out / "twin-live.csv"
    try:
        with UdpReceiver(args.listen, duration_s=args.duration, late_s=args.late,
                         idle_s=args.idle) as rx, \
                LineLog(log_path, list(LIVE_COLUMNS)) as log:
            if server is not None:
                print(f"dashboard: {server.url}", flush=True)
            print(f"listening on udp://{rx.host}:{rx.port} (theta = {args.theta:g} deg)",
                  flush=True)
            summary = run_live(twin, rx, log=log, board=board)
        if server is not None and args.linger > 0:
            time.sleep(args.linger)
    finally:
        if server is not None:
            server.stop()
        close = getattr(simulator, "close", None)
        if close is not None:
            close()
    st = summary.stream
    print(f"live twin: {summary.n_steps} steps in {summary.wall_s:.1f} s "
          f"({summary.n_steps / max(summary.wall_s, 1e-9):.0f} steps/s)")
    print(f"  packets: received {st['received']}, dropped {st['dropped']} (missing "
          f"{st['missing']}, out of order {st['out_of_order']}, rejected {st['rejected']}), "
          f"malformed {st['malformed']}, late {st['late']}")
    print(f"  latency arrival -> step logged p50 / p99 / max: {summary.percentile_us(50):.0f} / "
          f"{summary.percentile_us(99):.0f} / {summary.percentile_us(100):.0f} us")
    counts = summary.alarm_counts
    print(f"  fault alarms: simulator {sum(counts['simulator'].values())}, measurement "
          f"{sum(counts['measurement'].values())}; events: {len(summary.events)}")
    for line in summary.events[:20]:
        print(f"    {line}")
    print(f"log: {log_path}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.make_table:
        return _make_table(args)
    _missing(args)
    if args.listen:
        return _listen(args)
    from studies.atomic import check_writable, output_set
    from studies.schema import read_dataset
    from studies.study_sources import recordings_source
    from twin import Twin
    from twin.replay import replay

    out = args.out or Path("out") / f"twin-{args.theta:g}"
    check_writable(out, flag="--out", folder=True)
    model = _load_model(args.model)
    _check_model(model, args.model)
    if args.dtype != "float64":
        model = model.astype(args.dtype)
    run_table, run_meta = read_dataset(args.replay)
    rows = _select(run_table, args.theta, args.sequences)
    simulator = _simulator(args)
    try:
        twin = Twin(model, simulator, args.theta, adapt=args.adapt, forgetting=args.forgetting,
                    spread=_spread(args, model), detector=_detector(args))
        log = replay(twin, rows, realtime=args.realtime, speed=args.speed,
                     progress=not args.no_progress)
    finally:
        close = getattr(simulator, "close", None)
        if close is not None:
            close()
    log_path, png = out / "twin-log.parquet", out / "twin.png"
    source = "live FEA" if args.live_fea else "FEA table"
    with output_set() as outs:  # the log and its plot together, or neither
        log.to_parquet(outs.file(log_path), index=False)
        synthetic = recordings_source(run_meta) == "bench"
        plot_log(log, outs.file(png),
                 f"twin at theta = {args.theta:g} deg: {args.model.stem} vs {source} vs "
                 f"{args.replay.name}" + (" (SYNTHETIC: virtual bench)" if synthetic else "")
                 + (" (adapting)" if args.adapt else ""),
                 measured="synthetic measurement" if synthetic else "measurement")
    counts = twin.alarm_counts
    lat = log["step_latency_us"]
    print(f"replayed {len(log)} steps ({log['sequence_id'].nunique()} sequences) at "
          f"theta = {args.theta:g} deg")
    print(f"  rms model - simulator   x / y / z: "
          f"{_rms(log[[f'res_sim_{a}_mm' for a in 'xyz']])} mm")
    print(f"  rms model - measurement x / y / z: "
          f"{_rms(log[[f'res_meas_{a}_mm' for a in 'xyz']])} mm")
    print(f"  fault alarms: simulator {sum(counts['simulator'].values())}, "
          f"measurement {sum(counts['measurement'].values())} (steps with an alarm on: "
          f"{int((log['n_alarms'] > 0).sum())}; dropouts: "
          f"{int(log['events'].str.contains('dropout:', regex=False).sum())})")
    print(f"  step latency p50 / p99: {lat.quantile(0.5):.1f} / {lat.quantile(0.99):.1f} us; "
          f"simulator lag max {int(log['lag_steps'].max())} steps")
    print(f"log: {log_path}\nplot: {png}")
    return 0
