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
    payload = {"class": type(obj).__name__, "fields": dataclasses.asdict(obj)}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
