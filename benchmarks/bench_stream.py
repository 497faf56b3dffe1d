"""A live twin fed at 100 Hz for minutes: dropped packets, latency, dashboard update rate.

    .venv/bin/python benchmarks/bench_stream.py [--minutes 10] [--rate 100] [--format json]
        [--model settling|esn]
    .venv/bin/python benchmarks/bench_stream.py --minutes 0.5 --screenshot docs/dashboard.png

Three processes, as on a rig: ``spatwin twin --listen udp://127.0.0.1:PORT --dashboard
127.0.0.1:PORT2`` (the twin: by default the hold-aware hybrid of ``bench_alarms.py``,
:class:`twin.settling.SettlingHybrid` on the study's fixed ESN N = 300, or with ``--model esn``
that ESN alone, fitted on the shipped bench's training split; the shipped FEA table; the CV
spread from ``--train``), ``spatwin bench --stream ... --rate R --duration S`` (the shipped
bench's 16 test sequences at theta = 60, SYNTHETIC, repeated for S seconds; for the hybrid on
the recorded clock, ``--clock recorded``, so that each sample's hold reaches the twin) and this
script, which reads the dashboard's event stream (SSE) the
whole time and counts its updates per second. The twin's own summary gives the packets
(received, dropped, late, malformed) and its latency (datagram arrival -> step done, logged and
on the board). ``--screenshot`` also opens the page in headless Chromium near the end (with a
2 mm camera offset injected so that alarms show) and saves a PNG.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPATWIN = [sys.executable, "-m", "studies.cli"]


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_inputs(folder: Path, kind: str = "settling") -> tuple[Path, Path]:
    """The model (fitted on the bench's training split) and the response table."""
    from bench_alarms import unfitted

    from esn import save_model
    from studies.shipped import read_curves_table
    from twin import ResponseTableSimulator

    model, X, Y = unfitted(kind)
    model.fit(X, Y)
    if kind == "settling":
        path = model.save(folder / "model")
    else:
        path = folder / "model.npz"
        save_model(model, path)
    curves = read_curves_table(ROOT / "studies" / "data" / "bench_curves.parquet")
    ResponseTableSimulator.from_curves(list(curves.values())).save(folder / "table.npz")
    return path, folder / "table.npz"


def watch(url: str, stop: threading.Event, counts: list[float], breaks: list[str]) -> None:
    """Read the dashboard's event stream; record the time of every update (and reconnect, with
    the break recorded, if the stream is cut)."""
    while not stop.is_set():
        try:
            with httpx.Client(timeout=None) as client, client.stream("GET", url) as r:
                for line in r.iter_lines():
                    if line.startswith("data: "):
                        counts.append(time.perf_counter())
                        if json.loads(line[6:]).get("finished") or stop.is_set():
                            return
        except httpx.HTTPError as exc:
            breaks.append(repr(exc))
            time.sleep(0.1)


def screenshot(url: str, path: Path) -> None:
    import shutil

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    with tempfile.TemporaryDirectory() as profile:
        for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                     "--no-first-run", "--disable-background-networking",
                     "--disable-component-update", "--disable-sync", "--window-size=1500,1350",
                     f"--user-data-dir={profile}"):
            options.add_argument(flag)
        driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
        try:
            driver.get(url)
            time.sleep(8.0)  # let the page fill up
            path.parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(path))
        finally:
            driver.quit()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--format", choices=("json", "binary"), default="json")
    parser.add_argument("--screenshot", type=Path, default=None)
    parser.add_argument("--model", choices=("settling", "esn"), default="settling",
                        help="the hold-aware hybrid (default) or the study's ESN alone")
    args = parser.parse_args()
    duration = args.minutes * 60.0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        model, table = make_inputs(folder, args.model)
        udp, http = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
        twin = subprocess.Popen(
            [*SPATWIN, "twin", "--listen", f"udp://127.0.0.1:{udp}", "--theta", "60",
             "--model", str(model), "--table", str(table), "--train",
             str(ROOT / "studies" / "data" / "bench.parquet"), "--out", str(folder / "live"),
             "--dashboard", f"127.0.0.1:{http}", "--duration", f"{duration + 120:.0f}",
             "--linger", "2"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = ""
        while "listening on" not in line:  # the CV spread and the server come first
            line = twin.stdout.readline()
            if not line and twin.poll() is not None:
                raise SystemExit(f"the twin did not start: {twin.stderr.read()}")
        updates: list[float] = []
        breaks: list[str] = []
        stop = threading.Event()
        watcher = threading.Thread(target=watch, args=(f"http://127.0.0.1:{http}/events",
                                                       stop, updates, breaks), daemon=True)
        watcher.start()
        faults = ["--fault", "offset@150:z"] if args.screenshot else []
        sender = subprocess.Popen(
            [*SPATWIN, "bench", "--stream", f"udp://127.0.0.1:{udp}", "--rate",
             f"{args.rate:g}", "--theta", "60", "--duration", f"{duration:g}", "--format",
             args.format, "--clock", "recorded" if args.model == "settling" else "rate",
             *faults], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        t_start = time.perf_counter()
        if args.screenshot:
            time.sleep(max(0.0, duration - 12.0))
            screenshot(f"http://127.0.0.1:{http}/", args.screenshot)
        sent = sender.communicate()[0].strip()
        out, err = twin.communicate(timeout=300)
        stop.set()
        watcher.join(timeout=10)
        wall = time.perf_counter() - t_start
    times = np.array(updates)
    live = times[(times > times[0] + 5.0) & (times < times[-1] - 5.0)] if times.size else times
    seconds = np.bincount(np.floor(live - live[0]).astype(int)) if live.size else np.zeros(1)
    print(f"## Live twin streamed at {args.rate:g} Hz for {args.minutes:g} min ({args.format}, "
          f"model {args.model})")
    print(f"sender: {sent}")
    print(out.strip())
    print(f"dashboard: {times.size} updates read over the session; per whole second (first and "
          f"last 5 s left out): min {seconds[:-1].min() if seconds.size > 1 else math.nan}, "
          f"median {np.median(seconds[:-1]) if seconds.size > 1 else math.nan:.0f}, "
          f"mean {live.size / max(live[-1] - live[0], 1e-9) if live.size else math.nan:.2f} "
          f"per s; event stream cut {len(breaks)} times")
    m = re.search(r"p50 / p99 / max: (\d+) / (\d+) / (\d+) us", out)
    if m:
        print(f"twin latency p99 {m.group(2)} us (target < 1000 us)")
    if err.strip():
        warnings = [ln for ln in err.splitlines() if "fault alarm" not in ln]
        print(f"(twin stderr: {len(err.splitlines())} lines, "
              f"{len(warnings)} other than fault alarms)")
    print(f"(took {wall:.0f} s)")


if __name__ == "__main__":
    main()
