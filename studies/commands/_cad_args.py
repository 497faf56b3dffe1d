"""``--cad FILE`` and its placement flags, shared by ``spatwin geometry`` and ``spatwin fea``.

>>> clamp_plane("x=12.5"), triple("0,0,90")
(12.5, (0.0, 0.0, 90.0))
>>> clamp_plane("y=0")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
argparse.ArgumentTypeError: expected x=VALUE (mm; the plane normal to x, ...), got 'y=0'; ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from studies.commands._args import finite_float

__all__ = ["add_cad_arguments", "cad_body_from_args", "clamp_plane", "matrix16", "triple"]


def clamp_plane(text: str) -> float:
    """The x (mm) of a plane given as ``x=VALUE``."""
    axis, _, value = text.partition("=")
    if axis.strip().lower() != "x" or not value:
        raise argparse.ArgumentTypeError(
            f"expected x=VALUE (mm; the plane normal to x, the actuator's length), got "
            f"{text!r}; turn the body with --cad-rotate if its length runs along another axis")
    return finite_float(value.strip())


def triple(text: str) -> tuple[float, float, float]:
    """Three finite numbers ``A,B,C``."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers A,B,C, got {text!r}")
    a, b, c = (finite_float(p) for p in parts)
    return a, b, c


def matrix16(text: str) -> tuple[float, ...]:
    """A 4x4 matrix by rows: 16 comma-separated numbers, or a text file of 4 rows of 4."""
    if "," not in text:
        try:
            values = np.loadtxt(text, ndmin=2).ravel()
        except (OSError, ValueError) as exc:
            raise argparse.ArgumentTypeError(
                f"expected 16 numbers a,b,...,p or a text file of a 4x4 matrix, got {text!r} "
                f"({exc})") from None
        text = ",".join(repr(float(v)) for v in values)
    values = tuple(finite_float(p) for p in text.split(","))
    if len(values) != 16:
        raise argparse.ArgumentTypeError(f"expected 16 numbers (a 4x4 matrix by rows), got "
                                         f"{len(values)}")
    return values


def add_cad_arguments(parser: argparse.ArgumentParser) -> None:
    """``--cad`` and the flags that place and tag the imported body."""
    group = parser.add_argument_group(
        "your own CAD", "mesh an actuator body from a file instead of the parametric design; "
        "the transform applies first, then the frame: origin at the centre of the clamp face, "
        "x toward the tip")
    group.add_argument("--cad", type=Path, default=None, metavar="FILE",
                       help="body: .step/.stp (solid), .stl (closed surface) or .msh (volume "
                            "mesh, taken as it is; physical groups clamp/cavity/tip if named)")
    group.add_argument("--cad-units", choices=("mm", "m"), default="mm",
                       help="unit of STL/MSH coordinates (default mm; STEP files carry theirs)")
    group.add_argument("--cad-rotate", type=triple, default=(0.0, 0.0, 0.0), metavar="RX,RY,RZ",
                       help="rotations, deg, about x, then y, then z (through the origin)")
    group.add_argument("--cad-translate", type=triple, default=(0.0, 0.0, 0.0),
                       metavar="X,Y,Z", help="translation, mm, after the rotation")
    group.add_argument("--cad-matrix", type=matrix16, default=None, metavar="M",
                       help="4x4 affine matrix on mm, by rows (16 comma-separated numbers or a "
                            "text file), instead of --cad-rotate/--cad-translate")
    group.add_argument("--clamp-plane", type=clamp_plane, default=None, metavar="x=VALUE",
                       help="plane of the clamped face, mm after the transform (default: the "
                            "flat end face at the smallest x)")
    group.add_argument("--tip-plane", type=clamp_plane, default=None, metavar="x=VALUE",
                       help="plane of the tip face (default: the flat end face at the "
                            "largest x); the tip marker is its centroid")


def cad_body_from_args(args: argparse.Namespace):
    """The :class:`geometry.cad_import.CADBody` of ``--cad``, or None without it.

    Raises
    ------
    studies.errors.UsageError
        If parametric design flags are given with ``--cad``, or CAD flags without it.
    geometry.cad_import.CADImportError
        Unknown file kind or a bad transform.
    OSError
        The file cannot be read.
    """
    from geometry.cad_import import CADBody, CADTransform
    from studies.errors import UsageError

    cad_flags = [flag for flag, value, default in (
        ("--cad-units", args.cad_units, "mm"), ("--cad-rotate", args.cad_rotate, (0.0,) * 3),
        ("--cad-translate", args.cad_translate, (0.0,) * 3), ("--cad-matrix", args.cad_matrix,
                                                              None),
        ("--clamp-plane", args.clamp_plane, None), ("--tip-plane", args.tip_plane, None))
        if value != default]
    if args.cad is None:
        if cad_flags:
            raise UsageError(f"{', '.join(cad_flags)}: only with --cad FILE (they place the "
                             "body it reads); give --cad, or drop them")
        return None
    design_flags = [f"--{k.removeprefix('design_').replace('_', '-')}"
                    for k, v in vars(args).items()
                    if v is not None and (k in ("theta", "design") or k.startswith("design_"))]
    if design_flags:
        raise UsageError(f"--cad {args.cad} replaces the parametric design; drop "
                         f"{', '.join(design_flags)}")
    if args.cad_matrix is not None and ("--cad-rotate" in cad_flags
                                        or "--cad-translate" in cad_flags):
        raise UsageError("give --cad-matrix or --cad-rotate/--cad-translate, not both")
    transform = CADTransform(units=args.cad_units, rotate_deg=args.cad_rotate,
                             translate_mm=args.cad_translate, matrix=args.cad_matrix)
    return CADBody.from_file(args.cad, transform, clamp_x_mm=args.clamp_plane,
                             tip_x_mm=args.tip_plane)
