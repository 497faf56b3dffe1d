"""Material files: Mooney-Rivlin constants as JSON, and ``--material`` specs.

Format (``"schema": "spatwin-material"``, version 1), one JSON object per material::

    {"c10_mpa": -1.2154, "c01_mpa": 5.2666, "c20_mpa": 0.07521, "c11_mpa": 0.03059,
     "c02_mpa": 0.008532, "bulk_modulus_mpa": 810.2,
     "density_kg_m3": 1210.0}                       # optional (gravity)

- the six constants are required, in MPa (``bulk_modulus_mpa``: ``K`` of ``K/2 (J-1)^2``);
- ``density_kg_m3`` is optional (None if absent); it is not part of the Mooney-Rivlin
  constants, so not of ``MooneyRivlin.content_hash()``;
- ``"schema"`` and ``"version"`` are optional and checked if present;
- any other key is metadata, kept in the returned info (``spatwin fit-material`` writes the
  fit's errors, ranges and data beside the constants); a key that looks like a misspelt
  constant (``c10``, ``bulk_modulus``, ``c20_mpaa``) is refused, naming the expected keys.

A file may also hold several materials as ``{NAME: record, ...}`` (what ``spatwin fit-material
--json`` writes, one record per CSV); ``FILE:NAME`` picks one, and a file with one record needs
no name. `material_record` writes the required part of a record; every writer (fit-material,
calibrate) uses it.

The constants must be Drucker-stable over `fea.material.STABLE_STRETCH_RANGE` (the check of
:class:`fea.MooneyRivlin`); an unstable record is refused naming the file.

>>> mat, info = load_material("TPU_95A")
>>> info["source"], round(mat.shear_modulus_pa * 1e-6, 2)
('preset', 8.1)
>>> material_from_record(material_record(mat), source="x.json")[0] == mat
True
"""

from __future__ import annotations

import difflib
import json
import math
from pathlib import Path
from typing import Any

from fea.errors import MaterialError
from fea.material import MooneyRivlin

__all__ = [
    "CONSTANT_KEYS",
    "MATERIAL_FORMAT_VERSION",
    "MATERIAL_SCHEMA",
    "load_material",
    "material_from_record",
    "material_record",
]

#: Value of a material record's optional ``"schema"`` key.
MATERIAL_SCHEMA = "spatwin-material"
#: Version of the material-record layout.
MATERIAL_FORMAT_VERSION = 1
#: The required keys of a material record, MPa.
CONSTANT_KEYS = ("c10_mpa", "c01_mpa", "c20_mpa", "c11_mpa", "c02_mpa", "bulk_modulus_mpa")
_DENSITY_KEY = "density_kg_m3"
#: Densities outside this range, kg/m^3, are refused as a unit mix-up (g/cm^3 given).
_DENSITY_RANGE_KG_M3 = (100.0, 20_000.0)
_TYPO_LIKE = (*CONSTANT_KEYS, _DENSITY_KEY, "c10", "c01", "c20", "c11", "c02", "bulk_modulus",
              "density")


def material_record(material: MooneyRivlin, *, density_kg_m3: float | None = None
                    ) -> dict[str, Any]:
    """The required part of a material record: schema, version, constants in MPa (+ density).

    Parameters
    ----------
    material : MooneyRivlin
    density_kg_m3 : float, optional
        Mass density, kg/m^3; left out if None.
    """
    c = material.to_dict()
    record: dict[str, Any] = {"schema": MATERIAL_SCHEMA, "version": MATERIAL_FORMAT_VERSION}
    # x / 1e6 * 1e6 == x (x * 1e-6 * 1e6 not always): a record read back has the same hash
    record.update({key: c[key.removesuffix("_mpa") + "_pa"] / 1e6 for key in CONSTANT_KEYS})
    if density_kg_m3 is not None:
        record[_DENSITY_KEY] = float(density_kg_m3)
    return record


def _is_record(obj: Any) -> bool:
    return isinstance(obj, dict) and any(k in obj for k in CONSTANT_KEYS)


def _number(record: dict, key: str, where: str) -> float:
    value = record[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MaterialError(f"{where}{key} must be a finite number, got {value!r}")
    return float(value)


def material_from_record(record: dict[str, Any], *, source: str
                         ) -> tuple[MooneyRivlin, dict[str, Any]]:
    """The material of one record, and its info.

    Parameters
    ----------
    record : dict
        A material record (module doc).
    source : str
        Where it came from (``fits.json:NAME``), named in errors and kept in the info.

    Returns
    -------
    material : MooneyRivlin
    info : dict
        ``source``, ``density_kg_m3`` (float or None), ``content_hash`` (of the constants)
        and ``metadata`` (the record's other keys).

    Raises
    ------
    MaterialError
        A missing, misspelt or non-numeric constant, a wrong schema/version, an implausible
        density, or Drucker-unstable constants; the message names ``source``.
    """
    where = f"{source}: "
    if not isinstance(record, dict):
        raise MaterialError(f"{where}a material record is a JSON object, got "
                            f"{type(record).__name__}")
    known = {*CONSTANT_KEYS, _DENSITY_KEY, "schema", "version"}
    for key in record:
        if key not in known and difflib.get_close_matches(key, _TYPO_LIKE, n=1, cutoff=0.75):
            raise MaterialError(f"{where}unknown key {key!r} looks like a material constant; "
                                f"the constants are {', '.join(CONSTANT_KEYS)} (MPa) and "
                                f"optional {_DENSITY_KEY}")
    missing = [k for k in CONSTANT_KEYS if k not in record]
    if missing:
        raise MaterialError(f"{where}missing {', '.join(missing)}; a material record needs "
                            f"{', '.join(CONSTANT_KEYS)} (MPa) and optionally {_DENSITY_KEY}")
    if record.get("schema", MATERIAL_SCHEMA) != MATERIAL_SCHEMA:
        raise MaterialError(f"{where}'schema' must be {MATERIAL_SCHEMA!r}, got "
                            f"{record['schema']!r}")
    if record.get("version", MATERIAL_FORMAT_VERSION) != MATERIAL_FORMAT_VERSION:
        raise MaterialError(f"{where}material record version {record['version']!r} is not "
                            f"supported (this spatwin reads {MATERIAL_FORMAT_VERSION})")
    c = [_number(record, k, where) for k in CONSTANT_KEYS]
    density = None
    if record.get(_DENSITY_KEY) is not None:
        density = _number(record, _DENSITY_KEY, where)
        lo, hi = _DENSITY_RANGE_KG_M3
        if not lo <= density <= hi:
            raise MaterialError(f"{where}{_DENSITY_KEY} must be in [{lo:g}, {hi:g}] kg/m^3 "
                                f"(TPU: ~1200), got {density!r}; check the unit")
    try:
        material = MooneyRivlin.from_mpa(*c[:5], bulk_modulus=c[5])
    except MaterialError as exc:
        raise MaterialError(f"{where}{exc}") from None
    metadata = {k: v for k, v in record.items() if k not in known}
    return material, {"source": source, "density_kg_m3": density,
                      "content_hash": material.content_hash(), "metadata": metadata}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"))
    except json.JSONDecodeError as exc:
        raise MaterialError(f"{path}: not a JSON material file ({exc})") from None
    except UnicodeDecodeError as exc:
        raise MaterialError(f"{path}: not a UTF-8 text file ({exc})") from None


def _split_spec(spec: str) -> tuple[Path, str | None]:
    """``FILE`` or ``FILE:NAME`` (a file whose own name holds ':' is taken whole)."""
    path = Path(spec)
    if path.exists() or ":" not in spec:
        return path, None
    file, _, name = spec.rpartition(":")
    return Path(file), name


def load_material(spec: str) -> tuple[MooneyRivlin, dict[str, Any]]:
    """The material of a ``--material`` value: a preset name, ``FILE.json`` or
    ``FILE.json:NAME``.

    Parameters
    ----------
    spec : str
        A name in ``fea.presets.__all__`` (``TPU_95A``), or a material file (module doc); a
        file holding several records needs ``:NAME``.

    Returns
    -------
    material : MooneyRivlin
    info : dict
        ``spec``, ``name`` (the preset, the record's name or the file stem), ``source``
        (``"preset"`` or the file), ``density_kg_m3`` (None for presets and files without
        one), ``content_hash`` and ``metadata`` (the record's other keys).

    Raises
    ------
    MaterialError
        Neither a preset nor a readable material file (the message lists the presets), a
        several-record file without a valid ``:NAME`` (it lists the names), or a record
        `material_from_record` refuses.
    OSError
        The file exists but cannot be read.
    """
    from fea import presets

    if spec in presets.__all__:
        material = getattr(presets, spec)
        return material, {"spec": spec, "name": spec, "source": "preset", "density_kg_m3": None,
                          "content_hash": material.content_hash(), "metadata": {}}
    path, name = _split_spec(spec)
    if not path.is_file():
        raise MaterialError(f"--material {spec!r}: neither a preset of fea.presets "
                            f"({', '.join(presets.__all__)}) nor a material file (JSON written "
                            "by `spatwin fit-material --json`, or FILE.json:NAME)")
    data = _read_json(path)
    if _is_record(data):
        if name is not None:
            raise MaterialError(f"{path} holds one material, not named records; drop "
                                f"':{name}'")
        name, record = path.stem, data
    else:
        records = ({k: v for k, v in data.items() if _is_record(v)}
                   if isinstance(data, dict) else {})
        if not records:
            raise MaterialError(f"{path}: no material record in it; a record holds "
                                f"{', '.join(CONSTANT_KEYS)} (MPa), a file one record or "
                                "{NAME: record, ...}")
        if name is None and len(records) == 1:
            name = next(iter(records))
        if name not in records:
            what = "holds several materials" if name is None else f"has no material {name!r}"
            raise MaterialError(f"{path} {what}; give one as {path}:NAME with NAME one of "
                                f"{', '.join(records)}")
        record = records[name]
    material, info = material_from_record(record, source=f"{path}:{name}")
    return material, {"spec": spec, "name": name, **info}
