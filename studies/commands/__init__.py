"""Subcommands of ``spatwin``; one module each (see :mod:`studies.cli`)."""
