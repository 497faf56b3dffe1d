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
import math
import re

from geometry.design import THETA_RANGE_DEG

__all__ = [
    "DEFAULT_MAX_ELEMENTS",
    "add_mesh_arguments",
    "angle_list",
    "dask_address",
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
    """``--mesh-size``, ``--wall-size``, ``--order`` and ``--max-elements`` of the FEA mesh."""
    parser.add_argument("--mesh-size", type=positive_float, default=None,
                        help="element size, mm (default: geometry.MeshSettings)")
    if wall:
        parser.add_argument("--wall-size", type=positive_float, default=None,
                            help="element size on the cavity walls, mm")
    parser.add_argument("--order", type=int, choices=(1, 2), default=order_default,
                        help="element order (1: pure displacement, locks; 2: mixed u-p, the "
                             "accurate default)")
    parser.add_argument("--max-elements", type=positive_int, default=DEFAULT_MAX_ELEMENTS,
                        help="refuse meshes estimated above this many tetrahedra "
                             f"(default {DEFAULT_MAX_ELEMENTS})")
