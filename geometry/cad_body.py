"""What to import: a body's file (hashed), the user's transform and the clamp and tip planes.

>>> t = CADTransform(units="m", rotate_deg=(0.0, 0.0, 90.0))
>>> (t.affine() @ [0.1, 0.0, 0.0, 1.0]).round(9).tolist()   # 0.1 m along x -> 100 mm along y
[0.0, 100.0, 0.0, 1.0]
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from geometry.errors import GeometryError
from geometry.hashing import content_hash

__all__ = ["CAD_SUFFIXES", "CADBody", "CADImportError", "CADTransform"]

#: File kinds :func:`geometry.cad_import.import_cad` reads, by suffix (lower case).
CAD_SUFFIXES = (".step", ".stp", ".stl", ".msh")
#: Millimetres per unit of a file's coordinates.
UNIT_MM = {"mm": 1.0, "m": 1e3}


class CADImportError(GeometryError):
    """A CAD or mesh file that cannot be read, is of an unknown kind, or holds no closed body."""


@dataclass(frozen=True)
class CADTransform:
    """How the user places the file's body before the frame convention applies.

    ``x_mm = T R M (scale x_file)``: the file's coordinates in ``units`` are scaled to mm,
    then multiplied by ``matrix`` or turned by ``rotate_deg`` and moved by ``translate_mm``.

    Parameters
    ----------
    units : {"mm", "m"}
        Unit of the coordinates of STL and MSH files (they carry none). STEP files declare
        their unit, and OpenCASCADE reads them in mm: keep "mm" for them.
    rotate_deg : (3,) floats
        Rotations (deg) about the x, then the y, then the z axis through the origin.
    translate_mm : (3,) floats
        Translation (mm), after the rotation.
    matrix : (16,) floats or None
        A 4x4 affine matrix by rows, acting on mm; instead of ``rotate_deg``/``translate_mm``.
    """

    units: str = "mm"
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    translate_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    matrix: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.units not in UNIT_MM:
            raise CADImportError(f"units must be 'mm' or 'm', got {self.units!r}")
        for name, size in (("rotate_deg", 3), ("translate_mm", 3), ("matrix", 16)):
            value = getattr(self, name)
            if value is None:
                continue
            value = tuple(float(v) for v in value)
            if len(value) != size or not all(map(math.isfinite, value)):
                raise CADImportError(f"{name} must be {size} finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if self.matrix is None:
            return
        m = np.reshape(self.matrix, (4, 4))
        if any(self.rotate_deg) or any(self.translate_mm):
            raise CADImportError("give either matrix or rotate_deg/translate_mm, not both")
        if not np.allclose(m[3], [0, 0, 0, 1]) or abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise CADImportError(f"matrix must be affine (last row 0 0 0 1) and invertible, "
                                 f"got {self.matrix!r}")

    def affine(self) -> np.ndarray:
        """The whole transform as a 4x4 matrix from file coordinates to mm."""
        scale = np.diag([UNIT_MM[self.units]] * 3 + [1.0])
        if self.matrix is not None:
            return np.reshape(self.matrix, (4, 4)) @ scale
        move = np.eye(4)
        for axis, angle in enumerate(self.rotate_deg):
            c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
            i, j = [k for k in range(3) if k != axis]
            turn = np.eye(4)
            turn[i, i], turn[i, j], turn[j, i], turn[j, j] = c, -s, s, c
            move = turn @ move
        move[:3, 3] = self.translate_mm
        return move @ scale


@dataclass(frozen=True)
class CADBody:
    """An actuator body in a file and how to place and tag it; the ``design`` of a
    :class:`CADMesh`.

    Build it with :meth:`from_file`, which hashes the file's content.

    Attributes
    ----------
    path : str
    sha256 : str
        Hex digest of the file's bytes.
    transform : CADTransform
    clamp_x_mm, tip_x_mm : float or None
        Planes ``x = value`` (mm, after the transform) of the clamp and the tip face; None:
        the flat end faces at the smallest and the largest x.
    """

    path: str
    sha256: str
    transform: CADTransform = field(default_factory=CADTransform)
    clamp_x_mm: float | None = None
    tip_x_mm: float | None = None

    @classmethod
    def from_file(cls, path: str | Path, transform: CADTransform | None = None, *,
                  clamp_x_mm: float | None = None, tip_x_mm: float | None = None) -> CADBody:
        """Check the suffix and hash the file (``OSError`` if it cannot be read)."""
        path = Path(path)
        if path.suffix.lower() not in CAD_SUFFIXES:
            raise CADImportError(f"{path}: unknown CAD file kind {path.suffix!r}; give a "
                                 f"{', '.join(CAD_SUFFIXES)} file")
        transform = transform or CADTransform()
        if path.suffix.lower() in (".step", ".stp") and transform.units != "mm":
            raise CADImportError(f"{path}: a STEP file declares its own unit (it is read in "
                                 f"mm); units {transform.units!r} apply to STL and MSH only")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        return cls(str(path), digest, transform, clamp_x_mm, tip_x_mm)

    @property
    def kind(self) -> str:
        """``"step"``, ``"stl"`` or ``"msh"``."""
        suffix = Path(self.path).suffix.lower()
        return "step" if suffix == ".stp" else suffix[1:]

    @property
    def theta_deg(self) -> float:
        """An imported body has no chamber angle: NaN (where curves record one)."""
        return math.nan

    def content_hash(self) -> str:
        """SHA-256 of the file's content, its kind, the transform and the planes (not the
        path: the same file elsewhere is the same body)."""
        text = ":".join([self.sha256, self.kind, content_hash(self.transform),
                         repr(self.clamp_x_mm), repr(self.tip_x_mm)])
        return hashlib.sha256(text.encode()).hexdigest()
