"""An append-only CSV log that a kill can cut only at a line boundary, losing at most ~1 s.

Rows are kept in memory and written by a background thread once per ``flush_s``: all rows of
that second as one ``os.write`` of whole lines to a file opened with ``O_APPEND``, then
``os.fsync``. A process killed at any moment leaves every earlier batch on disk, whole; only the
rows of the unfinished second are lost. (One ``write`` of a few kB to a local file is not cut
by a signal; a short write is completed in a loop before the next batch.) The twin's loop only
appends a string to a list, so the disk never sits in its latency.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
>>> with LineLog(path, ["step", "p"]) as out:
...     out.append("0,0.1")
>>> path.read_text().splitlines()
['step,p', '0,0.1']
"""

from __future__ import annotations

import logging
import os
import threading
from collections import deque
from pathlib import Path

from twin.errors import TwinError

__all__ = ["LineLog"]

log = logging.getLogger(__name__)


class LineLog:
    """Append-only CSV at ``path`` (header written when the file is new or empty).

    Parameters
    ----------
    path : path-like
    columns : list of str
        The header; a file that exists must have the same one (OSError otherwise).
    flush_s : float
        Seconds between batches (> 0).
    """

    def __init__(self, path: str | os.PathLike, columns: list[str], *,
                 flush_s: float = 1.0) -> None:
        if not flush_s > 0:
            raise TwinError(f"flush_s must be > 0, got {flush_s!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        header = ",".join(columns)
        if self.path.is_file() and self.path.stat().st_size > 0:
            with open(self.path, encoding="utf-8") as fh:
                first = fh.readline().rstrip("\n")
            if first != header:
                raise OSError(f"{self.path}: a log with other columns is in the way "
                              f"(header {first[:80]!r}); choose another --out")
            pending = []
        else:
            pending = [header]
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self._rows: deque[str] = deque(pending)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.flush_s = flush_s
        self.n_written = 0
        self._thread = threading.Thread(target=self._run, name="twin-log", daemon=True)
        self._thread.start()

    def append(self, row: str) -> None:
        """Queue one CSV row (no newline)."""
        self._rows.append(row)  # deque.append and popleft are thread-safe

    def _run(self) -> None:
        while not self._stop.wait(self.flush_s):
            self.flush()

    def flush(self) -> None:
        """Write the queued rows now (one write of whole lines, then fsync)."""
        with self._lock:
            rows = [self._rows.popleft() for _ in range(len(self._rows))]
            if not rows:
                return
            data = ("\n".join(rows) + "\n").encode()
            view = memoryview(data)
            while view:
                view = view[os.write(self._fd, view):]
            os.fsync(self._fd)
            self.n_written += len(rows)

    def close(self) -> None:
        """Write what is queued and close the file."""
        self._stop.set()
        self._thread.join()
        self.flush()
        os.close(self._fd)

    def __enter__(self) -> LineLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
