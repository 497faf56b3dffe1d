"""All-or-nothing outputs: stage every file of a command in temporary paths, commit them as a set.

One file::

    with atomic_path("d.parquet") as tmp:
        write(tmp)                      # d.parquet is replaced only if this succeeds

All files of a command (a table and its sidecar, STL + VTU + MSH + PNG, a report folder)::

    check_writable(out, flag="--out")   # before any computing: a one-line OSError if not
    ...
    with output_set() as outs:
        write_table(outs.file("d.csv"))
        write_meta(outs.file("d.csv.meta.json"))
        write_report(outs.folder("report"))   # a folder is staged whole and swapped in
    # here every target holds its new content; had the block raised, every target would
    # still hold what it held before and no temporary would be left

Temporary names carry the writer's process id (``.<name>.<pid>.<random>.tmp[.<suffix>]``), so
:func:`remove_stale_temps` can clear what a killed process (``kill -9``) left without touching a
live writer's; :meth:`OutputSet.file` and :meth:`OutputSet.folder` call it on the folders they
write to, so the next command cleans up after a killed one. The old content survives a kill at
any moment: a file is replaced by one ``rename``, and an existing folder is exchanged with its
staged copy in one ``renameat2(RENAME_EXCHANGE)`` (Linux); where that is missing, the old folder
is first moved to a ``.bak`` name, which :func:`remove_stale_temps` moves back if the swap did
not finish. Only the commit (a few renames) is not one atomic step across files: a kill inside
it can leave some targets new and others old, each of them whole. ``SIGTERM`` during an output
set is turned into ``SystemExit``, so ``kill`` rolls back like Ctrl-C.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import logging
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "check_writable",
           "output_set", "OutputNotWritable", "OutputSet", "remove_stale_temps"]

logger = logging.getLogger(__name__)

# the name is matched lazily: a greedy one would read a random token of decimal digits only
# (2 % of them) as the pid, and another process would remove a live writer's temporary
_TEMP_RE = re.compile(
    r"^\.(?P<name>.+?)\.(?P<pid>\d+)(?:\.[0-9a-f]{8})?\.(?P<kind>tmp|bak)(?:\.[A-Za-z0-9]+)?$")
_PROBE_BYTES = 64 * 1024
_FULL = (errno.ENOSPC, errno.EDQUOT)


class OutputNotWritable(OSError):
    """An output that cannot be written (read-only, full, a folder where a file belongs...).

    ``str()`` is the message alone (no ``[Errno N]``); ``errno`` is kept.
    """

    def __str__(self) -> str:
        return str(self.strerror)


def _temp_name(final: Path, kind: str = "tmp", suffix: str = "") -> Path:
    return final.with_name(f".{final.name}.{os.getpid()}.{secrets.token_hex(4)}.{kind}{suffix}")


def _fsync(path: Path) -> None:
    """Flush a file, or every file in a folder, to disk."""
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    for f in files:
        with open(f, "rb") as fh:
            os.fsync(fh.fileno())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, keep_suffix: bool = True) -> Iterator[Path]:
    """Yield a temporary path to write to; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path
        The final file. Its parent directory is created if missing.
    keep_suffix
        Give the temporary file the same suffix as ``path`` (some writers choose the
        format from the suffix, e.g. ``.parquet``).

    If the ``with`` block raises, the temporary file is removed and ``path`` is untouched.
    """
    with output_set() as outs:
        yield outs.file(path, keep_suffix=keep_suffix)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, f"cannot swap {b} into place: {os.strerror(err)}", str(b))


class OutputSet:
    """The files and folders one command writes, staged in temporary paths, committed together.

    Use it through :func:`output_set`, which commits when the ``with`` block ends and discards
    everything staged when it raises. Every target's parent folder is created at staging.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (final, temporary)
        self._cleaned: set[Path] = set()
        self._made: list[Path] = []  # folders created for the targets, removed on discard

    def _stage(self, final: Path, tmp: Path) -> Path:
        if any(f == final for f, _ in self._staged):
            raise ValueError(f"{final} is staged twice in one output set")
        missing = [p for p in [final.parent, *final.parent.parents] if not p.exists()]
        final.parent.mkdir(parents=True, exist_ok=True)
        self._made += missing  # deepest first
        parent = final.parent.resolve()
        if parent not in self._cleaned:
            self._cleaned.add(parent)
            for stale in remove_stale_temps(parent):
                logger.info("removed a temporary file left by an interrupted run: %s", stale)
        self._staged.append((final, tmp))
        return tmp

    def file(self, path: str | os.PathLike, *, keep_suffix: bool = True) -> Path:
        """A temporary path beside ``path`` to write ``path``'s new content to.

        ``keep_suffix`` gives it ``path``'s suffix (for writers that pick the format from it).
        """
        final = Path(path)
        if final.is_dir():
            raise IsADirectoryError(errno.EISDIR, f"{final} is a folder; a file was expected",
                                    str(final))
        return self._stage(final, _temp_name(final, suffix=final.suffix if keep_suffix else ""))

    def folder(self, path: str | os.PathLike) -> Path:
        """A new, empty temporary folder beside ``path``; on commit it replaces ``path`` whole."""
        final = Path(path)
        if final.exists() and not final.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{final} is a file; a folder was expected",
                                     str(final))
        tmp = self._stage(final, _temp_name(final))
        tmp.mkdir()
        return tmp

    def being_written(self) -> Path | None:
        """The target a failing writer was most likely writing: the last staged one if its
        temporary exists (written in place), else the first whose temporary is missing (the
        writers write in staging order); None if nothing is staged."""
        if not self._staged:
            return None
        missing = [final for final, tmp in self._staged if not tmp.exists()]
        last_final, last_tmp = self._staged[-1]
        return last_final if last_tmp.exists() or not missing else missing[0]

    def drop(self, path: str | os.PathLike) -> None:
        """Unstage ``path`` (its temporary is removed; its target is left as it is)."""
        final = Path(path)
        for i, (f, tmp) in enumerate(self._staged):
            if f == final:
                _remove(tmp)
                del self._staged[i]
                return
        raise KeyError(f"{final} is not staged")

    def commit(self) -> list[Path]:
        """Move every staged path onto its target; returns the targets.

        If a move fails, the targets already moved get their old content back, the rest of
        the staged paths are removed and the error is raised.
        """
        done: list[tuple[Path, Path | None, Path]] = []  # (final, backup of the old, temporary)
        try:
            for _, tmp in self._staged:
                if not tmp.exists():
                    raise FileNotFoundError(errno.ENOENT, f"the writer did not create {tmp}",
                                            str(tmp))
                _fsync(tmp)
            for final, tmp in self._staged:
                done.append((final, self._move(final, tmp), tmp))
        except BaseException:
            for final, backup, tmp in reversed(done):
                self._undo(final, backup, tmp)
            self.discard()
            raise
        for final, backup, tmp in done:
            if backup not in (None, final, tmp):
                _remove(backup)
            if tmp.exists():  # a folder exchange leaves the old folder under the temporary name
                _remove(tmp)
        self._staged, self._made = [], []
        return [final for final, _, _ in done]

    @staticmethod
    def _move(final: Path, tmp: Path) -> Path | None:
        """Put ``tmp`` at ``final``; returns where the old content was kept (None: there was
        none; ``final``: it could not be kept)."""
        if tmp.is_dir():
            if not final.exists():
                os.rename(tmp, final)
                return None
            if _exchange(tmp, final):
                return tmp  # the old folder now lives at tmp
            backup = _temp_name(final, kind="bak")
            os.rename(final, backup)
            os.rename(tmp, final)
            return backup
        backup = None
        if final.is_file():
            backup = _temp_name(final, kind="bak")
            try:
                os.link(final, backup)  # the old file stays at final until the replace
            except OSError:  # no hard links here: no way back, but never half-written
                backup = final
        try:
            os.replace(tmp, final)
        except BaseException:
            if backup not in (None, final):
                _remove(backup)
            raise
        return backup

    @staticmethod
    def _undo(final: Path, backup: Path | None, tmp: Path) -> None:
        with contextlib.suppress(OSError):
            if backup is None:
                _remove(final)
            elif backup == final:
                logger.error("%s: the old content could not be kept, the new one stays", final)
            elif backup == tmp:
                _exchange(tmp, final)
            else:
                if final.is_dir():
                    _remove(final)
                os.replace(backup, final)

    def discard(self) -> None:
        """Remove every staged temporary path and the folders made for them (if empty); the
        targets are not touched."""
        for _, tmp in self._staged:
            _remove(tmp)
        self._staged = []
        for folder in self._made:
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._made = []


def _raise_exit(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def output_set() -> Iterator[OutputSet]:
    """An :class:`OutputSet` committed when the block ends, discarded if it raises.

    In the main thread, ``SIGTERM`` inside the block raises ``SystemExit`` (so the staged files
    are removed and the targets kept, as for Ctrl-C); the previous handler is restored after.
    An ``OSError`` of a writer is raised again as :class:`OutputNotWritable` naming the output
    being written and saying that nothing was changed (writers' own messages can be as bare as
    "26943 requested and 13576 written" for a full disk).
    """
    outs = OutputSet()
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_exit) if main else None
    try:
        try:
            yield outs
        except OutputNotWritable:
            outs.discard()
            raise
        except OSError as exc:
            target = outs.being_written()
            explained = None if target is None else _explained(exc, target)
            outs.discard()
            if explained is None:
                raise
            raise explained from exc
        except BaseException:
            outs.discard()
            raise
        outs.commit()
    finally:
        if main:
            # None: the previous handler was not set from Python; the default is the best guess
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def _explained(exc: OSError, target: Path) -> OutputNotWritable:
    """``exc`` of a writer of ``target`` as one clear line, its errno kept (ENOSPC if the
    file system turns out to be full)."""
    try:
        stat = os.statvfs(_nearest_existing(target.parent))
        full = stat.f_bavail * stat.f_frsize < _PROBE_BYTES
    except OSError:
        full = False
    code = exc.errno or (errno.ENOSPC if full else None)
    if code:
        why = os.strerror(code)
    else:  # writers that check their byte counts ("N requested and M written")
        why = f"{' '.join(str(exc).split())}: a short write, most likely a full disk"
    fix = ("free some space or choose another location" if code in _FULL or not code else
           "choose another location")
    return OutputNotWritable(code or errno.EIO, f"{target}: could not be written ({why}); "
                             f"nothing was changed; {fix}")


def _nearest_existing(path: Path) -> Path:
    for candidate in [path, *path.parents]:
        if candidate.exists():
            return candidate
    return Path.cwd()


def check_writable(path: str | os.PathLike, *, flag: str = "output", folder: bool = False,
                   suffixes: tuple[str, ...] | None = None) -> Path:
    """Refuse, before any work, an output that could not be written.

    Checks that the suffix is one of ``suffixes`` (if given), that the target is not a folder
    (or not a file, for ``folder=True``), and that the nearest existing folder on its way
    takes a 64 KiB probe file (written, flushed to disk and removed), which catches read-only
    and full file systems and missing permissions. Nothing is left behind.

    Parameters
    ----------
    path
        The output file or folder.
    flag
        How the user named it (e.g. ``"--out"``), for the message.
    folder
        The output is a folder.
    suffixes
        Allowed suffixes, lower case with the dot (e.g. ``(".parquet", ".csv")``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A wrong suffix.
    OutputNotWritable
        (an ``OSError``) The target cannot be written; the message names the flag, the path
        and the reason.
    """
    target = Path(path)
    if suffixes is not None and target.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} {str(target)!r} must end in {' or '.join(suffixes)}")
    if not folder and target.is_dir():
        raise OutputNotWritable(errno.EISDIR, f"{flag} {target} is a folder; give a file name")
    if folder and target.exists() and not target.is_dir():
        raise OutputNotWritable(errno.ENOTDIR, f"{flag} {target} is a file; give a folder")
    base = _nearest_existing(target if folder else target.parent)
    if not base.is_dir():
        raise OutputNotWritable(errno.ENOTDIR, f"{flag} {target}: {base} is a file, not a "
                                "folder; choose another location")
    probe = _temp_name(base / (target.name or "probe"))
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            block = memoryview(b"\0" * _PROBE_BYTES)
            while block:  # a short write is how a filling disk first shows; go on to ENOSPC
                block = block[os.write(fd, block):]
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        why = os.strerror(exc.errno) if exc.errno else str(exc)
        fix = ("free some space or choose another location" if exc.errno in _FULL else
               "choose a writable location")
        raise OutputNotWritable(exc.errno, f"{flag} {target}: cannot write in {base} ({why}); "
                                f"{fix}") from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()
    return target


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def remove_stale_temps(directory: str | os.PathLike) -> list[Path]:
    """Delete temporary files and folders in ``directory`` left by writers that no longer run.

    A stale ``.bak`` (the old content of a folder whose swap a kill interrupted) is moved back
    to its target if the target is missing, and deleted otherwise. Returns the removed paths.
    Entries of running processes are kept.
    """
    removed = []
    folder = Path(directory)
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        m = _TEMP_RE.match(entry.name)
        if not m or _pid_alive(int(m.group("pid"))):
            continue
        target = folder / m.group("name")
        if m.group("kind") == "bak" and not target.exists():
            with contextlib.suppress(OSError):
                os.rename(entry, target)
                logger.warning("restored %s from an interrupted swap", target)
            continue
        _remove(entry)
        removed.append(entry)
    return removed
