"""Design files: an :class:`SPADesign` as JSON, read back with every key checked.

A design file is one JSON object: ``"schema": "spatwin-design"``, ``"version": 1`` and the
fields of :class:`SPADesign` (lengths in mm, angles in degrees). Every field is optional (a
missing one takes the default), an unknown key is refused naming it and the valid ones, and
the values are checked by :class:`SPADesign` itself (the message names the field and its
allowed range). ``spatwin design --template`` writes the default file.

>>> import json, tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "spa.json"
>>> _ = write_design(SPADesign(length_mm=160.0, n_chambers=15), path)
>>> json.loads(path.read_text())["length_mm"]
160.0
>>> read_design(path) == SPADesign(length_mm=160.0, n_chambers=15)
True
>>> try:
...     design_from_dict({"lenght_mm": 160})
... except DesignError as exc:
...     print(str(exc).split(";")[0])
unknown design key 'lenght_mm' (did you mean 'length_mm'?)
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geometry.design import SPADesign
from geometry.errors import DesignError
from geometry.store import atomic_write

__all__ = [
    "DESIGN_FORMAT_VERSION",
    "DESIGN_SCHEMA",
    "DesignField",
    "design_fields",
    "design_from_dict",
    "design_to_dict",
    "load_design",
    "read_design",
    "write_design",
]

#: Value of a design file's ``"schema"`` key.
DESIGN_SCHEMA = "spatwin-design"
#: Version of the design-file layout (bumped if a field is renamed or changes meaning).
DESIGN_FORMAT_VERSION = 1
_HEADER = ("schema", "version")


@dataclass(frozen=True)
class DesignField:
    """One :class:`SPADesign` parameter, for flags and help texts.

    Attributes
    ----------
    name : str
        Field name (``length_mm``).
    type : type
        ``float`` or ``int``.
    default : float or int
        Value of the default design.
    unit : str
        ``"mm"``, ``"deg"`` or ``""`` (a count).
    description : str
        The parameter's line of the :class:`SPADesign` docstring.
    """

    name: str
    type: type
    default: float | int
    unit: str
    description: str


def _docstring_parameters() -> dict[str, str]:
    """``name -> description`` from the Parameters section of the SPADesign docstring."""
    doc = SPADesign.__doc__ or ""
    section = doc.split("Parameters\n    ----------\n", 1)[-1].split("\n    Raises", 1)[0]
    out: dict[str, str] = {}
    for block in re.split(r"\n    (?=\S)", "\n" + section):
        head, _, body = block.strip().partition("\n")
        out[head.split(":", 1)[0].strip()] = " ".join(body.split())
    return out


def design_fields() -> tuple[DesignField, ...]:
    """Every :class:`SPADesign` field with its type, default, unit and description."""
    descriptions = _docstring_parameters()
    default = SPADesign()
    fields = []
    for f in dataclasses.fields(SPADesign):
        unit = "mm" if f.name.endswith("_mm") else "deg" if f.name.endswith("_deg") else ""
        value = getattr(default, f.name)
        text = descriptions.get(f.name, f.name.replace("_", " "))  # an undocumented field
        fields.append(DesignField(f.name, type(value), value, unit, text))
    return tuple(fields)


def design_to_dict(design: SPADesign) -> dict[str, Any]:
    """The design-file content of ``design``: schema, version and every field."""
    return {"schema": DESIGN_SCHEMA, "version": DESIGN_FORMAT_VERSION,
            **dataclasses.asdict(design)}


def _check_keys(data: dict, where: str) -> None:
    valid = [*_HEADER, *(f.name for f in dataclasses.fields(SPADesign))]
    for key in data:
        if key not in valid:
            close = difflib.get_close_matches(str(key), valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise DesignError(f"{where}unknown design key {key!r}{hint}; valid keys: "
                              f"{', '.join(valid)}")
    if data.get("schema", DESIGN_SCHEMA) != DESIGN_SCHEMA:
        raise DesignError(f"{where}'schema' must be {DESIGN_SCHEMA!r}, got "
                          f"{data['schema']!r}: not a design file")
    version = data.get("version", DESIGN_FORMAT_VERSION)
    if version != DESIGN_FORMAT_VERSION:
        raise DesignError(f"{where}design file version {version!r} is not supported (this "
                          f"spatwin reads version {DESIGN_FORMAT_VERSION}); write a new one with "
                          "`spatwin design --template`")


def design_from_dict(data: dict[str, Any], *, source: str | None = None) -> SPADesign:
    """The :class:`SPADesign` of a design-file object (missing fields take the defaults).

    Parameters
    ----------
    data : dict
        Keys ``schema`` and ``version`` (optional, checked if present) and SPADesign fields.
    source : str, optional
        Named at the start of error messages (the file).

    Raises
    ------
    DesignError
        Not an object, an unknown key (named, with the valid ones), a wrong schema or version,
        or a value :class:`SPADesign` refuses (the message names the field and its range).
    """
    where = f"{source}: " if source else ""
    if not isinstance(data, dict):
        raise DesignError(f"{where}a design file holds one JSON object of SPADesign fields, "
                          f"got {type(data).__name__}")
    _check_keys(data, where)
    values = {k: v for k, v in data.items() if k not in _HEADER}
    try:
        return SPADesign(**values)
    except DesignError as exc:
        raise DesignError(f"{where}{exc}") from None


def read_design(path: str | Path) -> SPADesign:
    """Read a design file written by :func:`write_design` (or by hand).

    Raises
    ------
    OSError
        The file cannot be read.
    DesignError
        Not JSON, or content :func:`design_from_dict` refuses; the message names the file.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8-sig"))
    except json.JSONDecodeError as exc:
        raise DesignError(f"{path}: not a JSON design file ({exc})") from None
    except UnicodeDecodeError as exc:
        raise DesignError(f"{path}: not a UTF-8 text file ({exc})") from None
    return design_from_dict(data, source=str(path))


def load_design(spec: str | Path) -> SPADesign:
    """The design of a ``--design`` value: a design file, else a preset name of
    :mod:`geometry.presets` (``default``, ``large-bending``, ...).

    Raises
    ------
    DesignError
        Neither an existing file nor a preset (the message lists the presets), or a file
        :func:`read_design` refuses.
    OSError
        A ``.json`` path that cannot be read (e.g. missing).
    """
    from geometry.presets import DESIGN_PRESETS, design_preset

    text = str(spec)
    if Path(text).is_file() or (text not in DESIGN_PRESETS and text.endswith(".json")):
        return read_design(text)
    if text in DESIGN_PRESETS:
        return design_preset(text)
    raise DesignError(f"design {text!r}: neither a design file nor a preset of "
                      f"geometry.presets ({', '.join(DESIGN_PRESETS)})")


def write_design(design: SPADesign, path: str | Path) -> Path:
    """Write ``design`` as a design file (JSON, atomically); returns the path."""
    path = Path(path)
    text = json.dumps(design_to_dict(design), indent=2) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return path
