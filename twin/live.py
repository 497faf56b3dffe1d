"""The live-FEA simulator: sfepy solves in a background worker, answered asynchronously.

:meth:`LiveFEASimulator.request` never waits: it hands the command to a one-worker executor
(a separate process by default, so the solver does not compete with the model loop for the
GIL) and returns the newest finished answer with its lag. While a solve runs, only the newest
command waits for the worker; older waiting commands are dropped (the twin wants to know where
the actuator is now, not to replay a backlog). The quasi-static elastic response depends on the
pressure only, so finished answers are remembered by pressure and a repeated command is
answered at once.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from multiprocessing import get_context
from typing import Any, Literal, Self

import numpy as np

from twin.simulator import NO_ANSWER, SimulatorReading

__all__ = ["LiveFEASimulator", "fea_tip_mm"]

log = logging.getLogger(__name__)

_MEMO_SIZE = 4096

# Meshes built in a worker process, by (design hash, mesh settings hash): a worker meshes once.
_WORKER_MESHES: dict[tuple[str, str], Any] = {}


def fea_tip_mm(
    pressure_mpa: float,
    *,
    design: Any,
    material: Any,
    mesh_settings: Any,
    solver_settings: Any,
    cache_dir: str | None = None,
) -> np.ndarray:
    """Tip position (3,) in mm of ``design`` at one pressure: a direct quasi-static FEA solve.

    :func:`fea.solver.solve` ramps the pressure from rest with its own load stepping; the mesh
    is built once per process (and read from ``cache_dir`` when given).

    Raises
    ------
    RuntimeError
        If the solver does not reach ``pressure_mpa`` (the solver's summary says why).
    """
    from fea.solver import solve
    from geometry import mesh_design

    key = (design.content_hash(), mesh_settings.content_hash())
    mesh = _WORKER_MESHES.get(key)
    if mesh is None:
        mesh = mesh_design(design, mesh_settings, cache_dir=cache_dir)
        _WORKER_MESHES[key] = mesh
    result = solve(mesh, material, [pressure_mpa * 1e6], settings=solver_settings)
    if not result.converged:
        raise RuntimeError(f"FEA at {pressure_mpa:g} MPa did not converge: {result.summary()}")
    return result.tip_m[-1] * 1e3


class LiveFEASimulator:
    """Asynchronous simulator around a function ``pressure_mpa -> tip_mm (3,)``.

    Parameters
    ----------
    solve : callable
        ``solve(pressure_mpa) -> (3,)`` tip in mm. With ``executor="process"`` it must be
        picklable (a module-level function or a :func:`functools.partial` of one, e.g. of
        :func:`fea_tip_mm`).
    theta_deg : float, optional
        The angle ``solve`` simulates; requests at another angle are refused.
    executor : {"process", "thread"}
        Where the worker runs. ``"process"`` (spawned) keeps the model loop free of the
        solver's Python work; ``"thread"`` suits solvers that release the GIL, and tests.

    Attributes
    ----------
    n_solved, n_dropped, n_failed : int
        Solves finished, waiting commands superseded by newer ones, and solves that raised.
    """

    def __init__(
        self,
        solve: Callable[[float], np.ndarray],
        *,
        theta_deg: float | None = None,
        executor: Literal["process", "thread"] = "process",
    ) -> None:
        if executor not in ("process", "thread"):
            raise ValueError(f"executor must be 'process' or 'thread', got {executor!r}")
        self.solve = solve
        self.theta_deg = theta_deg
        self.executor_kind = executor
        self._executor: Executor | None = None
        self._lock = threading.RLock()  # re-entrant: a done callback may run inside submit
        self.reset()

    @classmethod
    def for_design(
        cls,
        design: Any,
        material: Any,
        *,
        mesh_settings: Any,
        solver_settings: Any,
        cache_dir: str | None = None,
        executor: Literal["process", "thread"] = "process",
    ) -> Self:
        """A live simulator solving ``design`` (a :class:`geometry.SPADesign`) with sfepy."""
        from functools import partial

        solve = partial(
            fea_tip_mm,
            design=design,
            material=material,
            mesh_settings=mesh_settings,
            solver_settings=solver_settings,
            cache_dir=None if cache_dir is None else str(cache_dir),
        )
        return cls(solve, theta_deg=float(design.theta_deg), executor=executor)

    def _ensure_executor(self) -> Executor:
        if self._executor is None:
            if self.executor_kind == "process":
                self._executor = ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn"))
            else:
                self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="live-fea")
        return self._executor

    def reset(self) -> None:
        """Forget answers and waiting commands (a running solve finishes and is discarded)."""
        with self._lock:
            self._generation = getattr(self, "_generation", -1) + 1
            self._latest = NO_ANSWER
            self._latest_submitted_s = float("nan")
            self._running: tuple[int, float, float] | None = None
            self._waiting: tuple[int, float, float] | None = None
            self._memo: dict[float, np.ndarray] = {}
            self.n_solved = self.n_dropped = self.n_failed = 0

    def _submit(self, job: tuple[int, float, float]) -> None:
        """Start ``job`` = (step, pressure, submit time) on the worker (lock held)."""
        self._running = job
        future = self._ensure_executor().submit(self.solve, job[1])
        generation = self._generation
        future.add_done_callback(lambda f: self._finished(f, job, generation))

    def _finished(self, future: Future, job: tuple[int, float, float], generation: int) -> None:
        with self._lock:
            if generation != self._generation:
                return
            try:
                tip = np.asarray(future.result(), dtype=float).reshape(3)
            except Exception:  # a failed solve must not stop the twin; it is logged and counted
                log.exception("live FEA solve at %.4g MPa (step %d) failed", job[1], job[0])
                self.n_failed += 1
            else:
                self.n_solved += 1
                if len(self._memo) >= _MEMO_SIZE:
                    self._memo.clear()
                self._memo[job[1]] = tip
                if job[0] > self._latest.step:
                    self._set_latest(job, tip)
            self._running = None
            if self._waiting is not None:
                waiting, self._waiting = self._waiting, None
                self._submit(waiting)

    def _set_latest(self, job: tuple[int, float, float], tip: np.ndarray) -> None:
        self._latest = SimulatorReading(tip, job[0], 0, 0.0)
        self._latest_submitted_s = job[2]

    def request(self, step: int, pressure_mpa: float, theta_deg: float) -> SimulatorReading:
        """Hand over the command of ``step``; return the newest answer at once (never waits)."""
        if self.theta_deg is not None and abs(theta_deg - self.theta_deg) > 1e-9:
            raise ValueError(
                f"theta_deg must be {self.theta_deg:g} (the simulated design), got {theta_deg!r}"
            )
        now = time.perf_counter()
        job = (step, float(pressure_mpa), now)
        with self._lock:
            memo = self._memo.get(job[1])
            if memo is not None:
                self._set_latest(job, memo)
            elif self._running is None:
                self._submit(job)
            else:
                self.n_dropped += self._waiting is not None
                self._waiting = job
            latest, submitted = self._latest, self._latest_submitted_s
        if latest.step < 0:
            return NO_ANSWER
        return SimulatorReading(latest.tip_mm, latest.step, step - latest.step, now - submitted)

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the worker is idle (for tests and end-of-run flushes); True if it is."""
        deadline = None if timeout_s is None else time.perf_counter() + timeout_s
        while True:
            with self._lock:
                if self._running is None and self._waiting is None:
                    return True
            if deadline is not None and time.perf_counter() > deadline:
                return False
            time.sleep(0.005)

    def close(self) -> None:
        """Stop the worker (waits for a running solve to end)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
