"""Argument types shared by the subcommands: numbers and angles checked where they are parsed.

A bad value is refused by argparse in one line naming the flag (``argument --p-max: expected
a finite number, got 'nan'``), before anything is computed.

>>> positive_float("0.6"), angle_list("35:45:5")
(0.6, [35.0, 40.0, 45.0])
>>> finite_float("nan")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: expected a finite number, got 'nan'
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re

from geometry.design import THETA_RANGE_DEG, SPADesign
from geometry.design_file import design_fields, load_design
from geometry.errors import DesignError

__all__ = [
    "DEFAULT_MAX_ELEMENTS",
    "add_design_arguments",
    "add_material_argument",
    "add_mesh_arguments",
    "angle_list",
    "dask_address",
    "design_from_args",
    "finite_float",
    "positive_float",
    "positive_int",
    "theta_deg",
]

#: Most tetrahedra a mesh may have before ``--max-elements`` must be raised: about 9x the
#: finest mesh of the convergence study (benchmarks/RESULTS.md: 22.9k at 2 mm walls); meshing
#: takes minutes, and solving it tens of GB.
DEFAULT_MAX_ELEMENTS = 200_000

_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://\S+$")


def finite_float(text: str) -> float:
    """A finite float (no NaN, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite float > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def _check_angle(value: float, text: str) -> float:
    lo, hi = THETA_RANGE_DEG
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(
            f"angle {text!r} deg is outside the designs' range [{lo:g}, {hi:g}] deg")
    return value


def theta_deg(text: str) -> float:
    """A chamber angle in degrees inside :data:`geometry.THETA_RANGE_DEG`."""
    return _check_angle(finite_float(text), text)


def angle_list(text: str) -> list[float]:
    """Angles from ``start:stop:step`` (stop included) or a comma list, each once and in
    :data:`geometry.THETA_RANGE_DEG`."""
    from studies.sweep import parse_thetas

    try:
        values = parse_thetas(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    for v in values:
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"angles must be finite, got {text!r}")
        _check_angle(v, f"{v:g}")
    repeated = sorted({v for v in values if values.count(v) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(
            f"{', '.join(f'{v:g}' for v in repeated)} deg given more than once in {text!r}; "
            "give each angle once")
    return values


def dask_address(text: str) -> str:
    """A Dask scheduler address ``tcp://host:port``."""
    if not _ADDRESS.match(text.strip()):
        raise argparse.ArgumentTypeError(
            f"expected a scheduler address like tcp://host:8786, got {text!r}")
    return text.strip()


def add_mesh_arguments(parser: argparse.ArgumentParser, *, order_default: int | None = None,
                       wall: bool = True) -> None:
    """``--mesh-size``, ``--wall-size``, ``--edge-size``, ``--order`` and ``--max-elements``
    of the FEA mesh (see `mesh_from_args`)."""
    parser.add_argument("--mesh-size", type=positive_float, default=None,
                        help="element size, mm (default: geometry.MeshSettings)")
    if wall:
        parser.add_argument("--wall-size", type=positive_float, default=None,
                            help="element size on the cavity walls, mm")
        parser.add_argument("--edge-size", type=positive_float, default=None,
                            help="element size at the cavity's edges (the chambers' corners), "
                                 "growing 1 mm per mm away from them; what converges a "
                                 "slanted design (geometry.MeshSettings.edge_size_mm)")
    parser.add_argument("--order", type=int, choices=(1, 2), default=order_default,
                        help="element order (1: pure displacement, locks; 2: mixed u-p, the "
                             "accurate default)")
    parser.add_argument("--max-elements", type=positive_int, default=DEFAULT_MAX_ELEMENTS,
                        help="refuse meshes estimated above this many tetrahedra "
                             f"(default {DEFAULT_MAX_ELEMENTS})")


def mesh_from_args(args: argparse.Namespace, mesh):
    """``mesh`` (a :class:`geometry.MeshSettings`) with the ``--mesh-size``, ``--wall-size``
    and ``--edge-size`` that were given."""
    given = {field: getattr(args, flag, None) for flag, field in (
        ("mesh_size", "size_mm"), ("wall_size", "wall_size_mm"), ("edge_size", "edge_size_mm"))}
    return dataclasses.replace(mesh, **{k: v for k, v in given.items() if v is not None})


def add_design_arguments(parser: argparse.ArgumentParser) -> None:
    """``--design FILE`` and one flag per :class:`geometry.SPADesign` field but theta
    (``--length-mm``, ``--n-chambers``, ...); the flags override the file.

    theta is the command's own (``--theta`` or ``--thetas``): see `design_from_args`.
    """
    group = parser.add_argument_group(
        "design", "the actuator (default: geometry.SPADesign()); a flag overrides the file")
    group.add_argument("--design", default=None, metavar="FILE|PRESET",
                       help="design file (JSON; `spatwin design --template` writes the "
                            "default) or a preset of geometry.presets (default, "
                            "large-bending, ...)")
    for f in design_fields():
        if f.name == "theta_deg":
            continue
        unit = f", {f.unit}" if f.unit else ""
        group.add_argument(f"--{f.name.replace('_', '-')}", dest=f"design_{f.name}",
                           type=positive_int if f.type is int else positive_float,
                           default=None, metavar="N" if f.type is int else f.unit.upper(),
                           help=f"{f.description.rstrip('.')} ({f.name}{unit}; default "
                                f"{f.default:g})")


def design_from_args(args: argparse.Namespace, *, theta: float | None = None,
                     base: SPADesign | None = None) -> SPADesign:
    """The design of ``--design`` (or the default) with the field flags applied.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags of a parser given `add_design_arguments` (``--design``: a design file,
        or a preset name of :mod:`geometry.presets`).
    theta : float, optional
        Chamber angle, deg, replacing the design's (a sweep's angle, or ``--theta``); None
        keeps the file's (90 without a file).
    base : SPADesign, optional
        The design without ``--design`` (e.g. a study configuration's); default
        ``SPADesign()``.

    Raises
    ------
    geometry.errors.DesignError
        The file or the combination is refused; the message names the field, its allowed
        range, and the flags or file that set it.
    OSError
        The design file cannot be read.
    """
    if args.design is not None:
        base = load_design(args.design)
    elif base is None:
        base = SPADesign()
    changes = {f.name: getattr(args, f"design_{f.name}") for f in design_fields()
               if getattr(args, f"design_{f.name}", None) is not None}
    if theta is not None:
        changes["theta_deg"] = float(theta)
    if not changes:
        return base
    try:
        return dataclasses.replace(base, **changes)
    except DesignError as exc:
        flags = [f"--{k.replace('_', '-')}" for k in changes if k != "theta_deg"]
        origin = " and ".join(
            ([f"--design {args.design}"] if args.design is not None else [])
            + ([" ".join(flags)] if flags else []) + ([f"theta {theta:g}"] if theta else []))
        raise DesignError(f"design from {origin}: {exc}") from None


def add_material_argument(parser: argparse.ArgumentParser, *,
                          default: str | None = "TPU_95A",
                          default_help: str = "the configuration's") -> None:
    """``--material``: a preset of :mod:`fea.presets` or a material file (see
    `fea.material_file.load_material`, which reads it); ``default`` None: the command's own
    (e.g. a study configuration's), described in the help by ``default_help``."""
    parser.add_argument("--material", default=default, metavar="NAME|FILE[:NAME]",
                        help="material: a preset of fea.presets (TPU_95A, TPU_85A_NINJAFLEX, "
                             "...) or a material file (JSON of `spatwin fit-material --json` "
                             "or `spatwin calibrate`; FILE.json:NAME picks one of its "
                             "records); default "
                             + (default_help if default is None else default))
