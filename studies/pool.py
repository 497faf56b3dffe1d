"""Local process pools for FEA sweeps that share the machine's cores without oversubscribing.

Each FEA worker runs multithreaded native code (MKL PARDISO, numexpr, OpenBLAS). N workers
each starting one thread per core would run N x cores threads on the cores; PARDISO slows down
badly when oversubscribed. The pool's workers are spawned (not forked: sfepy and MKL state do
not survive a fork) and limited to ``cores // workers`` threads each before they import anything.

Workers die with their parent: each asks the kernel (Linux ``prctl(PR_SET_PDEATHSIG,
SIGKILL)``) to be killed when the process that started it ends, however it ends (``kill -9``
included). Without that, the workers of a killed sweep sit idle on their task queue, holding
their memory, and keep multiprocessing's resource tracker alive with them; with it, both go
within moments of the parent (the tracker ends when the last holder of its pipe is gone). Where
``prctl`` is missing (not Linux) the workers do not die with a killed parent. The request holds
for the thread that started the worker, so create and use the pool from one long-lived thread
(as the sweeps do: the main thread).
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor

__all__ = ["local_pool"]

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                     "NUMEXPR_NUM_THREADS")


logger = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel SIGKILL this process when its parent ends (Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            logger.warning("prctl(PR_SET_PDEATHSIG) failed: %s", os.strerror(ctypes.get_errno()))
    except (OSError, AttributeError):
        logger.debug("no prctl here: the worker does not die with its parent")
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


def _init_worker(threads: int, parent_pid: int) -> None:
    """Worker initializer: die with the parent, limit native threads to ``threads``."""
    _die_with_parent(parent_pid)
    for name in _THREAD_VARIABLES:
        os.environ[name] = str(threads)


def local_pool(workers: int) -> ProcessPoolExecutor:
    """A spawned pool of ``workers`` processes with ``max(1, cores // workers)`` threads each,
    which die with this process (see the module docstring)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    threads = max(1, (os.cpu_count() or 1) // workers)
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker, initargs=(threads, os.getpid()))
