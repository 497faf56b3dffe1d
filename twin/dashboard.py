"""The live twin in a browser: a Starlette app served by uvicorn, pushed by Server-Sent Events.

``spatwin twin --listen ... --dashboard :8050`` serves, on 127.0.0.1 (loopback only):

- ``/``: one page (:mod:`twin.dashboard_page`, no external scripts) drawing the stairs of the
  pressure; model, simulator and measurement per axis; the model - measurement residual per
  axis with its alarm band (the detector's normal +- 3 sigma); the alarm list; the rates
  (steps/s, received, dropped, late, malformed packets);
- ``/events``: a ``text/event-stream`` of JSON updates every ``period_s`` (0.1 s: 10 a
  second): the steps since the last update, the new events and the counts;
- ``/state``: the last update as JSON (for scripts and tests).

:class:`BoardState` is what the twin's loop writes into (deques: appends are thread-safe and
cheap); the server thread reads copies taken under a lock (iterating a deque that another
thread appends to raises).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections import deque
from typing import Any

from twin.errors import TwinError
from twin.stream import loopback_host

__all__ = ["BoardState", "DashboardServer", "make_app", "parse_bind"]

log = logging.getLogger(__name__)


def parse_bind(spec: str) -> tuple[str, int]:
    """``":8050"`` or ``"127.0.0.1:8050"`` -> (host, port); loopback hosts only."""
    host, sep, port = spec.rpartition(":")
    if not sep or not port.isdigit():
        raise TwinError(f"--dashboard must be [HOST]:PORT (e.g. :8050), got {spec!r}")
    host = host.strip("[]") or "127.0.0.1"
    loopback = loopback_host(host)
    if loopback is None:
        raise TwinError(f"--dashboard host {host!r} refused: the dashboard binds the loopback "
                         "interface only (e.g. :8050 or 127.0.0.1:8050)")
    return loopback, int(port)


def _num(v: float) -> float | None:
    return None if v != v else round(v, 4)


class BoardState:
    """Recent steps, events and counts of a live twin, for the dashboard.

    Parameters
    ----------
    keep : int
        Steps kept for a page that connects late.
    """

    def __init__(self, keep: int = 1500) -> None:
        self.steps: deque[dict] = deque(maxlen=keep)
        self.events: deque[dict] = deque(maxlen=200)
        self.counts: dict[str, Any] = {}
        self.finished = False
        self._rate: deque[float] = deque(maxlen=4096)
        self._lock = threading.Lock()

    def push(self, out: Any, sample: Any, model: list[float], meas: list[float] | tuple,
             res_meas: list[float] | tuple, stats: Any, detector: Any = None) -> None:
        """Record one :class:`twin.TwinStep` (called by the twin's loop); ``detector`` (the
        measurement channel's) gives the alarm band: its normal +- 3 sigma."""
        step = {"k": out.step, "t": round(sample.t_s, 4), "p": round(out.pressure_mpa, 4),
                "model": [_num(v) for v in model], "sim": [_num(v) for v in out.simulator_mm],
                "meas": [_num(v) for v in meas], "res": [_num(v) for v in res_meas],
                "alarm": len(out.active)}
        if detector is not None:
            base, sigma = detector.baseline_mm, detector.sigma_mm
            step["lo"] = [_num(b - 3.0 * s) for b, s in zip(base, sigma, strict=True)]
            step["hi"] = [_num(b + 3.0 * s) for b, s in zip(base, sigma, strict=True)]
        events = [{"k": e.step, "kind": e.kind, "channel": e.channel, "lane": e.axis,
                   "residual_mm": _num(e.residual_mm), "statistic": _num(e.statistic)}
                  for e in out.alarms]
        counts = stats.as_dict() | {"steps": out.step + 1}
        with self._lock:
            self.steps.append(step)
            self.events.extend(events)
            self._rate.append(time.perf_counter())
            self.counts = counts

    def finish(self, stats: Any) -> None:
        """The stream ended."""
        self.counts = stats.as_dict() | {"steps": self.counts.get("steps", 0)}
        self.finished = True

    def update(self, after_step: int, after_event: int) -> dict:
        """Steps after ``after_step``, events after step ``after_event``, the counts and the
        steps of the last second."""
        with self._lock:
            steps, events, rate = list(self.steps), list(self.events), list(self._rate)
            counts = dict(self.counts)
        now = time.perf_counter()
        return {"steps": [s for s in steps if s["k"] > after_step],
                "events": [e for e in events if e["k"] > after_event], "counts": counts,
                "steps_per_s": float(sum(1 for t in rate if now - t <= 1.0)),
                "finished": self.finished, "time": time.time()}


def make_app(board: BoardState, *, period_s: float = 0.1):
    """The Starlette app of the dashboard."""
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse, StreamingResponse
    from starlette.routing import Route

    from twin.dashboard_page import PAGE

    async def page(request):
        return HTMLResponse(PAGE)

    async def state(request):
        return JSONResponse(board.update(-1, -1))

    async def events(request):
        async def stream():
            last_step = last_event = -1
            n = 0
            while True:
                if await request.is_disconnected():
                    return
                try:
                    update = board.update(last_step, last_event)
                except Exception:  # a dashboard fault must not end the page's stream
                    log.exception("dashboard update failed")
                    await asyncio.sleep(period_s)
                    continue
                if update["steps"]:
                    last_step = update["steps"][-1]["k"]
                if update["events"]:
                    last_event = update["events"][-1]["k"]
                n += 1
                update["update"] = n
                yield f"data: {json.dumps(update, allow_nan=False)}\n\n"
                await asyncio.sleep(period_s)

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache"})

    return Starlette(routes=[Route("/", page), Route("/state", state),
                             Route("/events", events)])


class DashboardServer:
    """uvicorn serving :func:`make_app` in a daemon thread, until :meth:`stop`.

    Parameters
    ----------
    board : BoardState
    bind : str
        ``[HOST]:PORT`` (:func:`parse_bind`; port 0 picks a free one, see :attr:`port`).
    """

    def __init__(self, board: BoardState, bind: str = ":8050", *, period_s: float = 0.1
                 ) -> None:
        import uvicorn

        self.host, port = parse_bind(bind)
        config = uvicorn.Config(make_app(board, period_s=period_s), host=self.host, port=port,
                                log_level="warning", lifespan="off", timeout_graceful_shutdown=1)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name="dashboard", daemon=True)

    def start(self, timeout_s: float = 10.0) -> DashboardServer:
        """Start serving; returns once the socket listens."""
        self._thread.start()
        deadline = time.perf_counter() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.perf_counter() > deadline:
                raise OSError(f"the dashboard did not start on {self.host} (port in use?)")
            time.sleep(0.02)
        return self

    @property
    def port(self) -> int:
        """The port it listens on."""
        return self._server.servers[0].sockets[0].getsockname()[1]

    @property
    def url(self) -> str:
        """``http://HOST:PORT/``."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def stop(self) -> None:
        """Stop serving (open event streams are closed)."""
        self._server.should_exit = True
        self._thread.join(timeout=5.0)
        if self._thread.is_alive():
            log.warning("the dashboard server did not stop within 5 s")
