"""Errors of :mod:`esn` caused by its inputs. Every class is a ``ValueError``; see
:mod:`geometry.errors` for why the packages share no base class other than ``ValueError``
(``esn`` must not import geometry or fea).
"""

from __future__ import annotations

__all__ = ["ESNError", "ModelFileError"]


class ESNError(ValueError):
    """Root of the esn input errors."""


class ModelFileError(ESNError):
    """A saved model (``.npz`` file or LSTM folder) that is unreadable, corrupt or
    inconsistent; the message names the file and the field."""
