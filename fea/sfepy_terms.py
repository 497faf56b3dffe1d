"""sfepy's term table, imported without the note about its optional JAX terms.

``import sfepy.terms`` loads every ``terms*.py`` module of sfepy; ``terms_jax.py`` then prints
"install jax and jaxlib to use terms_jax.py!" and a three-line warning to standard output.
This project uses no JAX term, so :func:`load` imports the table with standard output captured
and passes what was printed to the debug log instead of the user's terminal.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys

__all__ = ["load"]

log = logging.getLogger(__name__)


def load() -> None:
    """Import ``sfepy.terms`` once, sending its import-time printout to the debug log."""
    if "sfepy.terms" in sys.modules:
        return
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        import sfepy.terms  # noqa: F401
    if captured.getvalue().strip():
        log.debug("sfepy.terms import printed:\n%s", captured.getvalue().rstrip())
