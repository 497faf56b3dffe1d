"""The live dashboard in a real headless Chromium (selenium): the page loads, updates live, and
shows the values and the alarms of a twin that is stepping."""

from __future__ import annotations

import math
import shutil
import threading
import time
import urllib.request

import numpy as np
import pytest

from twin import ResponseTableSimulator, Twin
from twin.dashboard import BoardState, DashboardServer, parse_bind
from twin.session import run_live
from twin.stream import Sample, StreamStats

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


class Linear:
    """Memoryless tip = (100, 20 p, -40 p)."""

    def initial_state(self):
        return None

    def step(self, state, u):
        return state, np.array([100.0, 20.0 * u[0], -40.0 * u[0]])


class PacedSamples:
    """A receiver stand-in: samples at ``rate_hz``, a 2 mm camera offset on z from ``fault``."""

    def __init__(self, n: int, rate_hz: float, fault: int) -> None:
        self.n, self.rate_hz, self.fault = n, rate_hz, fault
        self.stats = StreamStats()

    def samples(self):
        rng = np.random.default_rng(0)
        levels = np.round(np.arange(0.1, 0.61, 0.05), 2)
        p = levels[np.cumsum(rng.integers(1, levels.size, self.n)) % levels.size]
        start = time.perf_counter()
        for i in range(self.n):
            time.sleep(max(0.0, start + i / self.rate_hz - time.perf_counter()))
            tip = np.array([100.0, 20.0 * p[i], -40.0 * p[i]]) + rng.normal(0, 0.05, 3)
            tip[2] += 2.0 * (i >= self.fault)
            self.stats.received += 1
            self.stats.accepted += 1
            yield Sample(i, i / self.rate_hz, float(p[i]), tuple(tip.tolist()), 0), \
                time.perf_counter()


def table() -> ResponseTableSimulator:
    p = np.linspace(0.0, 0.6, 7)
    tip = np.stack([np.stack([100 + 0 * p, 20 * p, -40 * p], axis=1)] * 2)
    return ResponseTableSimulator([60.0, 90.0], p, tip)


def test_bind_is_loopback_only() -> None:
    assert parse_bind(":8050") == ("127.0.0.1", 8050)
    with pytest.raises(ValueError, match="loopback interface only"):
        parse_bind("0.0.0.0:8050")
    with pytest.raises(ValueError, match=r"\[HOST\]:PORT"):
        parse_bind("8050")


def test_state_endpoint_serves_the_steps() -> None:
    board = BoardState()
    server = DashboardServer(board, "127.0.0.1:0").start()
    try:
        run_live(Twin(Linear(), table(), 60.0), PacedSamples(50, 1000.0, 10_000), board=board)
        with urllib.request.urlopen(server.url + "state", timeout=10) as r:
            import json

            state = json.load(r)
        page = urllib.request.urlopen(server.url, timeout=10).read().decode()
    finally:
        server.stop()
    assert len(state["steps"]) == 50 and state["finished"] and state["counts"]["steps"] == 50
    assert math.isclose(state["steps"][-1]["model"][2], -40 * state["steps"][-1]["p"],
                        abs_tol=1e-3)
    assert 'id="alarm-list"' in page and "EventSource" in page


def test_reading_while_the_twin_writes_is_safe() -> None:
    """The server copies the board while the loop appends (a bare deque iteration raised)."""
    board = BoardState(keep=200)
    errors = []

    def read() -> None:
        try:
            for _ in range(3000):
                board.update(-1, -1)
        except Exception as exc:  # pragma: no cover - the failure being tested for
            errors.append(exc)

    reader = threading.Thread(target=read)
    reader.start()
    run_live(Twin(Linear(), table(), 60.0), PacedSamples(6000, 1e9, 10**9), board=board)
    reader.join()
    assert errors == [] and board.counts["steps"] == 6000


def browser(profile):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1500,1100",
                 f"--user-data-dir={profile}"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None,
                    reason="needs Debian's chromium and chromium-driver "
                           "(apt-get install -y chromium chromium-driver)")
def test_page_updates_live_with_values_and_alarms(tmp_path) -> None:
    pytest.importorskip("selenium", reason="needs selenium (pip install selenium)")
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    board = BoardState()
    server = DashboardServer(board, "127.0.0.1:0").start()
    twin = Twin(Linear(), table(), 60.0)
    feed = threading.Thread(target=run_live, args=(twin, PacedSamples(1500, 100.0, 300)),
                            kwargs={"board": board}, daemon=True)
    feed.start()
    driver = browser(tmp_path / "profile")
    try:
        driver.get(server.url)
        wait = WebDriverWait(driver, 30, poll_frequency=0.2)
        text = lambda id_: driver.find_element(By.ID, id_).text  # noqa: E731
        wait.until(lambda d: int(text("updates")) >= 5 and int(text("steps")) > 0)
        u0, t0 = int(text("updates")), time.perf_counter()
        time.sleep(2.0)
        rate = (int(text("updates")) - u0) / (time.perf_counter() - t0)
        assert rate >= 5.0, rate  # the page is pushed 10 updates a second
        p, z = map(float, driver.execute_script(  # one step's values, read together
            "return [document.getElementById('last-pressure').textContent,"
            " document.getElementById('last-model-z').textContent]"))
        assert 0.1 <= p <= 0.6 and abs(z + 40 * p) < 0.02  # the model's own value
        assert text("state") == "live" and int(text("dropped")) == 0
        wait.until(lambda d: "fault" in text("alarm-list"))  # the offset from sample 300
        rows = driver.find_elements(By.CSS_SELECTOR, "#alarm-list tr.fault")
        assert any("measurement" in r.text and " z " in f" {r.text} " for r in rows)
        driver.save_screenshot(str(tmp_path / "dashboard.png"))
        assert (tmp_path / "dashboard.png").stat().st_size > 20_000
    finally:
        driver.quit()
        server.stop()
