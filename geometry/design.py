"""The parametric slanted-chamber actuator: :class:`SPADesign`."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from geometry.errors import DesignError
from geometry.hashing import content_hash

#: Chamber angles a design may have, deg: the study's range (35..145, mirror-symmetric about
#: 90). The default dimensions are feasible down to 30 deg (see :class:`SPADesign`).
THETA_RANGE_DEG = (35.0, 145.0)


@dataclass(frozen=True)
class SPADesign:
    """Slanted-chamber PneuNet-style soft pneumatic actuator. Lengths in mm, angles in degrees.

    Frame: origin at the centre of the clamped end face; ``x`` in ``[0, length]`` toward the
    tip, ``y`` in ``[-width/2, width/2]``, ``z`` in ``[-height/2, height/2]`` with the
    strain-limiting base at ``z = -height/2``.

    A row of ``n_chambers`` prismatic air chambers sits on the chamber floor. In the top view
    each chamber is a parallelogram: its y-span is fixed (``width - 2 wall``) and its two long
    walls run at ``theta`` to the x axis, so at ``theta != 90`` it is sheared along x by
    ``span * cot(theta)``. ``chamber_width_mm`` and ``chamber_gap_mm`` are measured along x
    (perpendicular to the walls they are ``* sin(theta)``). ``theta`` and ``180 - theta`` are
    mirror images in y. The row is centred at ``x = length/2``. All chambers join through an
    inner channel (along x, on the chamber floor, centred in y) running from the inlet to the
    middle of the last chamber: ONE cavity. The inlet is a round bore through the clamped end
    face, coaxial with the channel.

    Defaults: a 140 x 20 x 20 mm TPU actuator with 1.0 mm side and top walls, 2 mm base plus
    1 mm chamber floor, 13 chambers 6 x 18 x 16 mm (x, y, z) with 2 mm walls between them on an
    8 mm pitch. The row (102 mm plus 25.7 mm of shear at theta = 35 deg) fits with >= 1 mm end
    walls down to theta = 26.6 deg, and the 2 mm gap keeps the wall between chambers >= 1 mm
    thick perpendicular to the walls down to theta = 30 deg, so every theta in [35, 145] deg
    is feasible. Why so long and thin-walled: with the 95A TPU fit (``fea.TPU_95A``) a
    100 mm, 1.2 mm-wall, 9-chamber variant moved only 9.5 mm at 0.6 MPa (theta = 90, h = 4 mm)
    and a 120 mm, 1.0 mm, 11-chamber one 18.9 mm; this default moved 25.4 mm (tip-face
    centroid, u_z = -25.3 mm, u_x = +2.6 mm), the range of the source study's plots.

    Parameters
    ----------
    theta_deg : float
        Chamber orientation in the top view, in ``THETA_RANGE_DEG``; 90 = perpendicular to x.
    length_mm : float
        Outer length along x.
    width_mm : float
        Outer width along y.
    height_mm : float
        Outer height along z.
    base_thickness_mm : float
        Strain-limiting base layer at the bottom.
    floor_thickness_mm : float
        Chamber floor above the base.
    wall_thickness_mm : float
        Side walls (y), top wall (z) and the minimum solid left anywhere around the cavity.
    n_chambers : int
        Number of chambers.
    chamber_width_mm : float
        Chamber width along x.
    chamber_gap_mm : float
        Solid between neighbouring chambers along x.
    chamber_height_mm : float
        Chamber height along z, from the chamber floor.
    channel_width_mm : float
        Width (y) of the inner channel joining the chambers.
    channel_height_mm : float
        Height (z) of the inner channel, from the chamber floor.
    inlet_diameter_mm : float
        Diameter of the round inlet bore through the clamped end face.
    inlet_length_mm : float
        Length of the inlet bore, from x = 0 to the channel.

    Raises
    ------
    DesignError
        A ``ValueError``: one message per violated rule, naming the parameter, its value and
        the allowed range.

    Examples
    --------
    >>> d = SPADesign(theta_deg=60.0)
    >>> round(d.shear_mm, 3)
    10.392
    >>> d.content_hash() == SPADesign(theta_deg=60).content_hash()
    True
    """

    theta_deg: float = 90.0
    length_mm: float = 140.0
    width_mm: float = 20.0
    height_mm: float = 20.0
    base_thickness_mm: float = 2.0
    floor_thickness_mm: float = 1.0
    wall_thickness_mm: float = 1.0
    n_chambers: int = 13
    chamber_width_mm: float = 6.0
    chamber_gap_mm: float = 2.0
    chamber_height_mm: float = 16.0
    channel_width_mm: float = 3.0
    channel_height_mm: float = 2.5
    inlet_diameter_mm: float = 2.0
    inlet_length_mm: float = 3.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "n_chambers":
                ok = isinstance(value, int | float) and not isinstance(value, bool)
                if not ok or not float(value).is_integer() or value < 1:
                    raise DesignError(f"n_chambers must be an integer >= 1, got {value!r}")
                object.__setattr__(self, f.name, int(value))
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise DesignError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value) or (f.name != "theta_deg" and value <= 0.0):
                raise DesignError(f"{f.name} must be finite and > 0 mm, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        self._check_feasible()

    def _check_feasible(self) -> None:
        lo, hi = THETA_RANGE_DEG
        if not lo <= self.theta_deg <= hi:
            raise DesignError(f"theta_deg must be in [{lo:g}, {hi:g}] deg (the study's range), "
                              f"got {self.theta_deg!r}")
        wall = self.wall_thickness_mm
        if 2.0 * wall >= self.width_mm:
            raise DesignError(
                f"wall_thickness_mm must be < width_mm / 2 = {self.width_mm / 2:g}, got {wall!r}"
            )
        max_chamber_h = self.height_mm - self.base_thickness_mm - self.floor_thickness_mm - wall
        if self.chamber_height_mm > max_chamber_h:
            raise DesignError(
                f"chamber_height_mm must be in (0, {max_chamber_h:g}] (height - base - floor - "
                f"wall), got {self.chamber_height_mm!r}"
            )
        sin_t = math.sin(math.radians(self.theta_deg))
        if self.chamber_gap_mm * sin_t < wall:
            raise DesignError(
                f"chamber_gap_mm must be >= wall_thickness_mm / sin(theta) = {wall / sin_t:.4g} "
                f"at theta_deg={self.theta_deg:g} (walls between chambers >= {wall:g} mm), "
                f"got {self.chamber_gap_mm!r}"
            )
        if self.end_margin_mm < wall:
            need = self.length_mm - 2.0 * self.end_margin_mm + 2.0 * wall
            raise DesignError(
                f"n_chambers={self.n_chambers} on a {self.pitch_mm:g} mm pitch with "
                f"{self.shear_mm:.2f} mm shear at theta_deg={self.theta_deg:g} need length_mm "
                f">= {need:.4g} (end walls >= {wall:g} mm), got {self.length_mm!r}"
            )
        if self.channel_height_mm >= self.chamber_height_mm:
            raise DesignError(
                f"channel_height_mm must be in (0, {self.chamber_height_mm:g}) "
                f"(below chamber_height_mm), got {self.channel_height_mm!r}"
            )
        max_cw = min(self.chamber_span_mm, self.chamber_width_mm / max(self._abs_cot, 1e-12))
        if self.channel_width_mm >= max_cw:
            raise DesignError(
                f"channel_width_mm must be in (0, {max_cw:.4g}) at theta_deg={self.theta_deg:g} "
                f"(inside the chambers' span and ending inside the last chamber), "
                f"got {self.channel_width_mm!r}"
            )
        max_d = min(self.channel_width_mm, self.channel_height_mm)
        if self.inlet_diameter_mm >= max_d:
            raise DesignError(
                f"inlet_diameter_mm must be in (0, {max_d:g}) (inside the channel section), "
                f"got {self.inlet_diameter_mm!r}"
            )
        max_inlet = self._first_chamber_x_in_channel_mm - wall
        if self.inlet_length_mm > max_inlet:
            raise DesignError(
                f"inlet_length_mm must be in (0, {max_inlet:.4g}] at theta_deg="
                f"{self.theta_deg:g} (>= {wall:g} mm of channel before the first chamber), "
                f"got {self.inlet_length_mm!r}"
            )

    # ---- derived layout (mm) -------------------------------------------------------------
    @property
    def _abs_cot(self) -> float:
        return abs(self.cot_theta)

    @property
    def cot_theta(self) -> float:
        """cot(theta): x shift of a chamber wall per mm of y."""
        t = math.radians(self.theta_deg)
        return math.cos(t) / math.sin(t)

    @property
    def chamber_span_mm(self) -> float:
        """Chamber extent along y: ``width - 2 wall``."""
        return self.width_mm - 2.0 * self.wall_thickness_mm

    @property
    def shear_mm(self) -> float:
        """Along-x offset between the two y-ends of a chamber: ``span |cot theta|``."""
        return self.chamber_span_mm * self._abs_cot

    @property
    def pitch_mm(self) -> float:
        """Chamber pitch along x: ``chamber_width + chamber_gap``."""
        return self.chamber_width_mm + self.chamber_gap_mm

    @property
    def end_margin_mm(self) -> float:
        """Solid between either end face and the nearest chamber corner, along x."""
        row = self.n_chambers * self.chamber_width_mm + (self.n_chambers - 1) * self.chamber_gap_mm
        return 0.5 * (self.length_mm - row - self.shear_mm)

    @property
    def floor_z_mm(self) -> float:
        """z of the chamber and channel floor."""
        return -0.5 * self.height_mm + self.base_thickness_mm + self.floor_thickness_mm

    @property
    def top_wall_mm(self) -> float:
        """Solid above the chambers."""
        return 0.5 * self.height_mm - self.floor_z_mm - self.chamber_height_mm

    def chamber_centres_mm(self) -> np.ndarray:
        """x of each chamber's centre line at ``y = 0``; shape (n_chambers,)."""
        i = np.arange(self.n_chambers) - 0.5 * (self.n_chambers - 1)
        return 0.5 * self.length_mm + i * self.pitch_mm

    def chamber_footprints_mm(self) -> np.ndarray:
        """Top-view parallelograms of the chambers, counter-clockwise; shape (n_chambers, 4, 2)."""
        h, w, c = 0.5 * self.chamber_span_mm, 0.5 * self.chamber_width_mm, self.cot_theta
        corners = np.array([[-h * c - w, -h], [-h * c + w, -h], [h * c + w, h], [h * c - w, h]])
        out = np.repeat(corners[None], self.n_chambers, axis=0)
        out[:, :, 0] += self.chamber_centres_mm()[:, None]
        return out

    def channel_box_mm(self) -> tuple[float, float, float, float, float, float]:
        """Inner channel as ``(x0, x1, y0, y1, z0, z1)``: from the inlet to the last chamber's
        centre line."""
        hw = 0.5 * self.channel_width_mm
        z0 = self.floor_z_mm
        x1 = float(self.chamber_centres_mm()[-1])
        return (self.inlet_length_mm, x1, -hw, hw, z0, z0 + self.channel_height_mm)

    def inlet_axis_z_mm(self) -> float:
        """z of the inlet bore's axis (``y = 0``): the channel's mid-height."""
        return self.floor_z_mm + 0.5 * self.channel_height_mm

    @property
    def _first_chamber_x_in_channel_mm(self) -> float:
        """Smallest x of the first chamber within the channel's y band."""
        c0 = float(self.chamber_centres_mm()[0])
        return c0 - 0.5 * self.chamber_width_mm - 0.5 * self.channel_width_mm * self._abs_cot

    def content_hash(self) -> str:
        """Stable SHA-256 hex digest of all parameters (a cache key)."""
        return content_hash(self)
