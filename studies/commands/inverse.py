"""``spatwin inverse``: the pressure that puts the tip nearest a target point.

Through the FEA response curves (default: the shipped default-mesh curves of 23 angles,
interpolated in angle and pressure) or through a fitted forward model (``--model``). The
answer is the pressure, the tip there, the distance left and whether the target is reachable
(within ``--tolerance``, default 0.5 mm) or only approached; ``--confirm`` checks the tip with
one fresh FEA solve up to that pressure (~30 s).

``--force N`` (or ``FX,FY,FZ``) asks instead for the pressure at which the held tip pushes
with that force (magnitude, or vector), through the blocked-force FEA curve (`fea.blocked`,
`twin.inverse_force`): a curve file of ``spatwin fea --blocked`` (``--blocked-curve``), or the
default design's at ``--theta``, solved once (~1-2 min) and cached by content hash in
``--cache``. ``--confirm`` re-solves the blocked force at the answer.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    design_from_args,
    positive_float,
    theta_deg,
)

NAME = "inverse"
HELP = "pressure whose settled tip is nearest a target X,Y,Z (FEA curves or a forward model)"


def parse_triple(text: str, flag: str = "--target") -> list[float]:
    """``"X,Y,Z"`` (mm) as three floats; InverseInputError names the flag otherwise."""
    from twin.inverse import InverseInputError, check_target

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InverseInputError(f"{flag} must be X,Y,Z in mm, got {text!r}") from None
    if len(values) != 3:
        raise InverseInputError(f"{flag} must be three numbers X,Y,Z in mm, got {text!r}")
    return check_target(values, flag).tolist()


def parse_range(text: str, flag: str = "--pressure-range") -> tuple[float, float]:
    """``"LO:HI"`` as two floats; InverseInputError names the flag otherwise."""
    from twin.inverse import InverseInputError

    parts = text.split(":")
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise InverseInputError(f"{flag} must be LO:HI, got {text!r}") from None
    return lo, hi


def _read_curves(curves: Path | None) -> dict:
    """The curves of a curves file (default: the shipped bench curves), by angle."""
    from studies.shipped import read_curves_table

    path = curves or Path(__file__).resolve().parents[1] / "data" / "bench_curves.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such curves table (make one with "
                                "`spatwin fea-dataset` or use the shipped one)")
    return read_curves_table(path)


def load_table(curves: Path | None):
    """The response table of a curves file (default: the shipped bench curves)."""
    from twin import ResponseTableSimulator

    return ResponseTableSimulator.from_curves(list(_read_curves(curves).values()))


def confirm_actuator(args: argparse.Namespace, theta: float):
    """``(design, material)`` of the confirming FEA solve at ``theta``: ``--design``, the
    field flags and ``--material`` over the actuator the FEA curves were solved for (their
    metadata), or over the default actuator (a ``--model`` answer, or curves without it)."""
    from fea import TPU_95A, MooneyRivlin
    from fea.material_file import load_material
    from geometry import SPADesign

    recorded = ({} if getattr(args, "model", None) is not None else
                next(iter(_read_curves(args.curves).values())).meta)
    base = SPADesign(**recorded["design"]) if "design" in recorded else None
    design = design_from_args(args, theta=theta, base=base)
    if args.material is not None:
        material = load_material(args.material)[0]
    else:
        material = (MooneyRivlin.from_dict(recorded["material"]) if "material" in recorded
                    else TPU_95A)
    return design, material


def add_common(parser: argparse.ArgumentParser, *, target_required: bool = True) -> None:
    """Flags shared by ``inverse`` and ``design-search``."""
    parser.add_argument("--target", required=target_required, help="target tip X,Y,Z, mm")
    parser.add_argument("--pressure-range", default="0.1:0.6",
                        help="pressures allowed LO:HI, MPa (within 0:0.6; default the valve)")
    parser.add_argument("--tolerance", type=positive_float, default=None,
                        help="reachable if the tip gets this close, mm (default 0.5)")
    parser.add_argument("--curves", type=Path, default=None,
                        help="FEA curves table (.parquet; default the shipped default-mesh "
                             "curves)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_material_argument(parser, default=None)
    add_design_arguments(parser)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=theta_deg, required=True, help="actuator angle, deg")
    add_common(parser, target_required=False)
    parser.add_argument("--force", default=None, metavar="N|FX,FY,FZ",
                        help="instead of --target: a blocked tip force, N (a magnitude, or "
                             "the vector FX,FY,FZ), answered through the blocked-force FEA; "
                             "--tolerance is then in N (default 0.05)")
    parser.add_argument("--blocked-curve", type=Path, default=None, metavar="FILE",
                        help="with --force: blocked_force.parquet of `spatwin fea --blocked` "
                             "(default: the default design's at --theta, solved and cached)")
    parser.add_argument("--hold", default="xyz", choices=("xyz", "z"),
                        help="with --force and no --blocked-curve: the tip components held "
                             "(xyz: all, z: a plate normal to z)")
    parser.add_argument("--cache", type=Path, default=Path(".cache") / "fea-curves",
                        help="with --force: cache of the blocked-force curves")
    parser.add_argument("--model", type=Path, default=None,
                        help="forward model (.npz, inputs [pressure_mpa, theta_rad]) instead "
                             "of the FEA curves")
    parser.add_argument("--settle-steps", type=int, default=30,
                        help="with --model: steps a pressure is held from rest, default 30")
    parser.add_argument("--confirm", action="store_true",
                        help="check the answer with one FEA solve (default mesh, ~30 s)")


def report(answer: dict, what: str) -> str:
    """Human-readable lines of an inverse answer (a ``to_dict`` plus confirmation)."""
    tip = ", ".join(f"{v:.3f}" for v in answer["tip_mm"])
    state = ("reachable" if answer["reachable"]
             else f"approached only (nearest point; > {answer['tolerance_mm']:g} mm)")
    lines = [f"{what}: theta {answer['theta_deg']:.3f} deg, pressure "
             f"{answer['pressure_mpa']:.4f} MPa",
             f"tip ({tip}) mm, {answer['distance_mm']:.3f} mm from the target: {state}"]
    if answer["at_limit"]:
        lines.append("the answer is at the end of the allowed range: the target lies beyond it")
    if "confirmed_tip_mm" in answer:
        ctip = ", ".join(f"{v:.3f}" for v in answer["confirmed_tip_mm"])
        lines.append(f"FEA confirmation: tip ({ctip}) mm, {answer['confirmed_distance_mm']:.3f}"
                     " mm from the target")
    return "\n".join(lines)


def confirm_into(answer: dict, args: argparse.Namespace) -> dict:
    """Add ``confirmed_tip_mm`` and ``confirmed_distance_mm`` from one fresh FEA solve of
    the actuator of `confirm_actuator`."""
    from twin.inverse import confirm_tip_mm

    design, material = confirm_actuator(args, answer["theta_deg"])
    tip = confirm_tip_mm(answer["theta_deg"], answer["pressure_mpa"], design=design,
                         material=material)
    answer["confirmed_tip_mm"] = [float(v) for v in tip]
    answer["confirmed_distance_mm"] = float(math.dist(tip, answer["target_mm"]))
    return answer


def parse_force(text: str, flag: str = "--force") -> list[float]:
    """``"N"`` or ``"FX,FY,FZ"`` (N) as floats; InverseInputError names the flag otherwise."""
    from twin.inverse import InverseInputError
    from twin.inverse_force import check_force

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InverseInputError(f"{flag} must be N or FX,FY,FZ in newtons, got {text!r}") from None
    return check_force(values, flag).tolist()


def blocked_curve_for(args: argparse.Namespace, theta: float):
    """The blocked-force curve of ``--blocked-curve`` (its angle must be ``theta``) or of the
    default design at ``theta`` (solved once, cached in ``--cache``)."""
    import sys

    from fea.blocked import BlockedForce, blocked_curve
    from geometry import SPADesign
    from twin.inverse import VALVE_RANGE_MPA, InverseInputError

    if args.blocked_curve is not None:
        if not args.blocked_curve.is_file():
            raise FileNotFoundError(f"{args.blocked_curve}: no such blocked-force curve "
                                    "(`spatwin fea --blocked --out DIR` writes one)")
        curve = BlockedForce.load(args.blocked_curve)
        if abs(curve.theta_deg - theta) > 1e-9:
            raise InverseInputError(f"--blocked-curve {args.blocked_curve} is for theta "
                                    f"{curve.theta_deg:g} deg, not --theta {theta:g}")
        return curve
    print(f"blocked-force curve at theta {theta:g} deg (tip held in {args.hold}): from the "
          f"cache {args.cache}, or one FEA solve (~1-2 min)", file=sys.stderr)
    return blocked_curve(SPADesign(theta_deg=theta), p_max_mpa=VALVE_RANGE_MPA[1],
                         cache_dir=args.cache, hold=args.hold)


def force_report(answer: dict) -> str:
    """Human-readable lines of a force-inverse answer."""
    f = ", ".join(f"{v:.4g}" for v in answer["force_n"])
    state = ("reached" if answer["reachable"]
             else f"approached only (nearest; > {answer['tolerance_n']:g} N off)")
    lines = [f"through the blocked-force FEA curve: theta {answer['theta_deg']:g} deg, tip held "
             f"in {answer['hold']}, pressure {answer['pressure_mpa']:.4f} MPa",
             f"blocked force ({f}) N, |F| {answer['force_magnitude_n']:.4g} N, "
             f"{answer['error_n']:.3g} N from the target: {state}"]
    if answer["at_limit"]:
        lines.append("the answer is at the end of the allowed range: the target lies beyond it")
    if "confirmed_force_n" in answer:
        cf = ", ".join(f"{v:.4g}" for v in answer["confirmed_force_n"])
        lines.append(f"FEA confirmation: blocked force ({cf}) N")
    return "\n".join(lines)


def run_force(args: argparse.Namespace, theta: float, prange: tuple[float, float]) -> int:
    """``--force``: the pressure for a target blocked tip force."""
    from twin.inverse import InverseInputError
    from twin.inverse_force import FORCE_TOL_N, confirm_force_n, force_inverse

    for flag, value in (("--target", args.target), ("--model", args.model)):
        if value is not None:
            raise InverseInputError(f"--force and {flag} do not go together: --force asks for "
                                    "a blocked tip force, --target/--model for a tip position")
    target = parse_force(args.force)
    tol = FORCE_TOL_N if args.tolerance is None else args.tolerance
    curve = blocked_curve_for(args, theta)
    answer = force_inverse(curve, target, pressure_range_mpa=prange, tolerance_n=tol).to_dict()
    if args.confirm:
        answer["confirmed_force_n"] = [float(v) for v in
                                       confirm_force_n(curve, answer["pressure_mpa"])]
    print(json.dumps(answer) if args.json else force_report(answer))
    return 0


def run(args: argparse.Namespace) -> int:
    from twin.inverse import (
        REACH_TOL_MM,
        InverseInputError,
        check_theta,
        model_inverse,
        static_inverse,
    )

    theta = check_theta(args.theta)
    prange = parse_range(args.pressure_range)
    if args.force is not None:
        return run_force(args, theta, prange)
    if args.target is None:
        raise InverseInputError("give --target X,Y,Z (mm) or --force N (newtons)")
    target = parse_triple(args.target)
    tol = REACH_TOL_MM if args.tolerance is None else args.tolerance
    if args.model is not None:
        from esn import load_model

        if not args.model.is_file():
            raise FileNotFoundError(f"{args.model}: no such model (`spatwin study "
                                    "generalisation` saves them under OUT/models/)")
        answer = model_inverse(load_model(args.model), theta, target, pressure_range_mpa=prange,
                               tolerance_mm=tol, settle_steps=args.settle_steps).to_dict()
        what = f"through {args.model.name}"
    else:
        answer = static_inverse(load_table(args.curves), theta, target,
                                pressure_range_mpa=prange, tolerance_mm=tol).to_dict()
        what = "through the FEA curves"
    if args.confirm:
        confirm_into(answer, args)
    print(json.dumps(answer) if args.json else report(answer, what))
    return 0
