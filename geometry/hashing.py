"""Stable content hashes of frozen dataclasses (cache keys downstream)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any


def content_hash(obj: Any) -> str:
    """SHA-256 hex digest of a dataclass's class name and field values.

    The fields are serialised as canonical JSON (sorted keys, ``repr`` of floats),
    so the digest is the same across runs, processes and platforms.

    Parameters
    ----------
    obj : dataclass instance
        Fields must be JSON-serialisable scalars (float, int, bool, str, None).

    Returns
    -------
    str
        64 hex characters.
    """
    return fields_hash(type(obj).__name__, dataclasses.asdict(obj))


def fields_hash(name: str, fields: dict[str, Any]) -> str:
    """:func:`content_hash` of a class ``name`` with these ``fields`` (for a dataclass that
    leaves an unset field out, so that the keys made before the field existed still hold)."""
    payload = {"class": name, "fields": fields}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
