"""Errors of :mod:`studies` and the ``spatwin`` CLI.

User-caused failures are ``ValueError`` subclasses (one root per package: ``GeometryError``,
``FEAError``, ``ESNError``, ``TwinError`` and :class:`StudiesError` here); the CLI turns any
``ValueError`` and ``OSError`` into one line ``spatwin CMD: error: ...`` and exit 2.
:class:`SolverFailure` is not the user's fault: the CLI reports it in one line with exit 1.
"""

from __future__ import annotations

__all__ = ["ConfigError", "InputFileError", "SolverFailure", "StudiesError", "UsageError"]


class StudiesError(ValueError):
    """Root of the studies input errors."""


class UsageError(StudiesError):
    """Command-line values that are out of range or do not fit together."""


class InputFileError(StudiesError):
    """An input file (dataset, model, table) that is unreadable or of the wrong kind for the
    command; the message names the file, the row or field, and the fix."""


class ConfigError(StudiesError):
    """A study configuration file (TOML) with a wrong key, type or value; the message names
    the file, the key and what is allowed."""


class SolverFailure(RuntimeError):
    """The FEA did not converge for valid input (exit 1, not a user error)."""
