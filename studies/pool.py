"""Local process pools for FEA sweeps that share the machine's cores without oversubscribing.

Each FEA worker runs multithreaded native code (MKL PARDISO, numexpr, OpenBLAS). N workers
each starting one thread per core would run N x cores threads on the cores; PARDISO slows down
badly when oversubscribed. The pool's workers are spawned (not forked: sfepy and MKL state do
not survive a fork) and limited to ``cores // workers`` threads each before they import anything.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

__all__ = ["local_pool"]

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                     "NUMEXPR_NUM_THREADS")


def _limit_threads(n: int) -> None:
    for name in _THREAD_VARIABLES:
        os.environ[name] = str(n)


def local_pool(workers: int) -> ProcessPoolExecutor:
    """A spawned pool of ``workers`` processes with ``max(1, cores // workers)`` threads each."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    threads = max(1, (os.cpu_count() or 1) // workers)
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_limit_threads, initargs=(threads,))
