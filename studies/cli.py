"""The ``spatwin`` command line: a thin layer over the library.

Every public module in :mod:`studies.commands` is one subcommand. A module defines
``NAME`` (the subcommand), ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``; private modules (``_name``) hold shared helpers. The CLI is the only
place that prints.

One error path: a user-caused failure (any ``ValueError``, which the project's error classes
all are, or an ``OSError``) and a bad flag print one line ``spatwin CMD: error: ...`` on
stderr and exit 2; a solver that does not converge (:class:`studies.errors.SolverFailure`)
exits 1, Ctrl-C exits 130, and anything else is reported as an internal error (exit 1). The
traceback is shown only with ``-v``.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
import traceback
from importlib.metadata import PackageNotFoundError, version

from studies import commands
from studies.errors import SolverFailure

#: Packages whose INFO messages are shown without ``-v`` (third-party ones only warn).
_PROJECT_LOGGERS = ("geometry", "fea", "esn", "twin", "studies")


def _version() -> str:
    try:
        return version("spa-twin")
    except PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``PROG: error: MESSAGE (see --help)``."""

    def error(self, message: str) -> None:  # noqa: D102 (argparse API)
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with one subparser per public module in ``studies.commands``."""
    parser = _Parser(
        prog="spatwin",
        description="Slanted-chamber soft pneumatic actuators: geometry, FEA, surrogates, twin.",
    )
    parser.add_argument("--version", action="version", version=f"spatwin {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log debug messages; show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    infos = [m for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_")]
    for info in sorted(infos, key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _configure_logging(verbose: bool) -> None:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not verbose:
        for name in _PROJECT_LOGGERS:
            logging.getLogger(name).setLevel(logging.INFO)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    return text


def _classify(exc: Exception) -> tuple[int, str]:
    """Exit code and message of a failed command."""
    if isinstance(exc, ValueError | OSError):  # the user's input or environment
        return 2, f"error: {_one_line(exc)}"
    if isinstance(exc, SolverFailure):
        return 1, f"solver failure: {_one_line(exc)}"
    return 1, (f"internal error: {type(exc).__name__}: {_one_line(exc)} "  # a bug
               "(rerun with -v for the traceback, and please report it)")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``spatwin`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad flag (one line already printed)
        return exc.code if isinstance(exc.code, int) else 2
    _configure_logging(args.verbose)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    prog = f"spatwin {args.command}"
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        code, message = _classify(exc)
        if args.verbose:
            traceback.print_exc()
        print(f"{prog}: {message}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
