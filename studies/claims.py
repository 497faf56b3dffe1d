"""Claim files: one process at a time works on a shared entry (e.g. one cached FEA curve).

A claim is an exclusive ``fcntl.flock`` on a lock file beside the entry. The kernel drops the
lock when its holder exits, however it exits (``kill -9`` included), so a claim of a dead
process never blocks anyone; the lock file it leaves is taken over by the next claimant. The
holder removes the lock file when it releases the claim; a claimant that locked a file which
was removed meanwhile (its inode is no longer the one at the path) tries again.

>>> import tempfile, pathlib
>>> lock = pathlib.Path(tempfile.mkdtemp()) / "entry.lock"
>>> first = claim(lock)
>>> claim(lock) is None            # held: a second claimant does not get it
True
>>> first.release(); second = claim(lock); second is not None
True
>>> second.release(); lock.exists()
False

Local file systems only: ``flock`` on NFS may not exclude processes on other hosts.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
from pathlib import Path

__all__ = ["Claim", "claim"]

logger = logging.getLogger(__name__)


class Claim:
    """A held claim on ``path`` (a lock file); :meth:`release` gives it up."""

    def __init__(self, path: Path, fd: int) -> None:
        self.path = path
        self._fd = fd

    def release(self) -> None:
        """Remove the lock file and unlock; a second call does nothing."""
        if self._fd < 0:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        os.close(self._fd)  # closing drops the flock
        self._fd = -1

    def __enter__(self) -> Claim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def claim(path: str | os.PathLike, *, wait: bool = False) -> Claim | None:
    """Claim the lock file ``path`` (created if missing).

    Parameters
    ----------
    path
        The lock file, e.g. ``<entry>.lock``.
    wait
        Block until the current holder releases it (or dies); otherwise return None at once
        when it is held.

    Returns
    -------
    Claim or None
        The held claim, or None when ``wait`` is False and another process holds it.
    """
    path = Path(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return Claim(path, fd)
        os.close(fd)  # the holder removed this file as it released it: lock the new one
