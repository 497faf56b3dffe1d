"""Live input: packets counted not crashed on, loopback only, a log a kill cuts at a line, and
the twin --listen / bench --stream commands end to end."""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest

from studies.cli import main
from twin import ResponseTableSimulator, Twin
from twin.livelog import LineLog
from twin.session import LIVE_COLUMNS, run_live
from twin.stream import (
    END,
    Sample,
    StreamAddressError,
    UdpReceiver,
    decode,
    encode,
    parse_address,
    play,
)


class Linear:
    """A memoryless model tip = (100, 0, -40 p): enough for the loop."""

    def initial_state(self):
        return None

    def step(self, state, u):
        return state, np.array([100.0, 0.0, -40.0 * u[0]])


def table() -> ResponseTableSimulator:
    p = np.linspace(0.0, 0.6, 7)
    tip = np.stack([np.stack([100 + 0 * p, 0 * p, -40 * p], axis=1)] * 2)
    return ResponseTableSimulator([60.0, 90.0], p, tip)


@pytest.mark.parametrize("address", ["udp://10.0.0.1:9000", "udp://example.com:9000",
                                     "udp://0.0.0.0:9000", "tcp://127.0.0.1:9000",
                                     "udp://127.0.0.1"])
def test_only_loopback_udp_addresses(address: str) -> None:
    with pytest.raises(StreamAddressError, match="udp://127.0.0.1:PORT|loopback"):
        parse_address(address)


def test_loopback_addresses_are_accepted() -> None:
    assert parse_address("udp://127.0.0.1:9000") == ("127.0.0.1", 9000)
    assert parse_address("udp://localhost:9001") == ("127.0.0.1", 9001)
    assert parse_address("udp://[::1]:9002") == ("::1", 9002)


@pytest.mark.parametrize("fmt", ["json", "binary"])
def test_round_trip(fmt: str) -> None:
    s = Sample(7, 0.07, 0.25, (100.5, math.nan, -8.0), 3)
    back = decode(encode(s, fmt))
    assert (back.n, back.t_s, back.pressure_mpa, back.seq) == (7, 0.07, 0.25, 3)
    assert back.tip_mm[0] == 100.5 and math.isnan(back.tip_mm[1])
    assert decode(encode(Sample(8, 0.08, 0.25), fmt)).tip_mm is None
    assert decode(encode(END, fmt)) is END


def test_bad_packets_are_counted_and_the_twin_goes_on() -> None:
    with UdpReceiver("udp://127.0.0.1:0", duration_s=10.0) as rx:
        result = []
        loop = threading.Thread(target=lambda: result.append(
            run_live(Twin(Linear(), table(), 60.0), rx)))
        loop.start()
        packets = [encode(Sample(0, 0.0, 0.2, (100.0, 0.0, -8.0)), "json"),
                   b"not json", b'{"n": 1}', b"SPA1short", b'{"n": 2, "t": 0, "p": NaN}',
                   encode(Sample(3, 0.03, 0.3), "binary"),
                   encode(Sample(2, 0.02, 0.3), "json"),  # after 3: out of order
                   encode(Sample(4, 0.04, 0.9), "json")]  # beyond the table: rejected
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for packet in packets:
                tx.sendto(packet, (rx.host, rx.port))
            time.sleep(0.5)
            tx.sendto(encode(Sample(6, 0.06, 0.4), "json"), (rx.host, rx.port))  # 5 lost, late
            tx.sendto(encode(END, "json"), (rx.host, rx.port))
        loop.join(timeout=10)
    summary = result[0]
    assert summary.n_steps == 3
    assert summary.stream == {"received": 10, "accepted": 4, "malformed": 4,  # 1, 2 among them
                              "out_of_order": 1, "missing": 3, "late": 1, "rejected": 1,
                              "dropped": 5}


def test_a_silent_sender_ends_the_stream() -> None:
    with UdpReceiver("udp://127.0.0.1:0", idle_s=0.3) as rx:
        t0 = time.perf_counter()
        assert list(rx.samples()) == []
    assert 0.3 <= time.perf_counter() - t0 < 5.0


def test_log_rows_match_the_steps(tmp_path) -> None:
    path = tmp_path / "live.csv"
    with UdpReceiver("udp://127.0.0.1:0", duration_s=10.0) as rx:
        samples = [Sample(n, n / 100, 0.1 + 0.05 * (n % 10), (100.0, 0.0, -40 * 0.1), n // 20)
                   for n in range(60)]
        sender = threading.Thread(target=play, args=(samples, f"udp://127.0.0.1:{rx.port}"),
                                  kwargs={"rate_hz": 1000.0})
        sender.start()
        with LineLog(path, list(LIVE_COLUMNS)) as log:
            summary = run_live(Twin(Linear(), table(), 60.0), rx, log=log)
        sender.join()
    frame = pd.read_csv(path)
    assert list(frame.columns) == LIVE_COLUMNS and len(frame) == summary.n_steps == 60
    np.testing.assert_allclose(frame["model_z_mm"], -40.0 * frame["pressure_mpa"])
    assert frame["seq"].tolist() == [n // 20 for n in range(60)]
    with pytest.raises(OSError, match="a log with other columns"):
        LineLog(path, ["a", "b"])


_WRITER = """
import sys, time
from twin.livelog import LineLog
with LineLog(sys.argv[1], ["i", "t"], flush_s=1.0) as log:
    i = 0
    while True:
        log.append(f"{i},{time.time():.3f}")
        i += 1
        time.sleep(0.001)
"""


def test_a_kill_loses_at_most_the_last_second(tmp_path) -> None:
    path = tmp_path / "log.csv"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)])
    time.sleep(3.3)
    proc.send_signal(signal.SIGKILL)
    killed = time.time()
    proc.wait()
    text = path.read_text()
    assert text.endswith("\n")  # whole lines only
    rows = pd.read_csv(path)
    assert (rows["i"] == np.arange(len(rows))).all()
    assert killed - rows["t"].iloc[-1] < 1.5  # at most the last second (+ scheduling)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cli_listen_and_stream_end_to_end(tmp_path, capsys) -> None:
    from esn import ESN, save_model

    tab = table()
    tab.save(tmp_path / "table.npz")
    p = np.tile(np.round(np.arange(0.1, 0.61, 0.05), 2), 8)
    X = [np.c_[p, np.full(p.size, math.radians(60.0))]]
    save_model(ESN(n_reservoir=20, seed=1).fit(X, [tab.tip_mm(p, 60.0)]), tmp_path / "m.npz")
    port = free_port()
    args = ["twin", "--listen", f"udp://127.0.0.1:{port}", "--theta", "60", "--model",
            str(tmp_path / "m.npz"), "--table", str(tmp_path / "table.npz"), "--out",
            str(tmp_path / "live"), "--duration", "60"]
    codes = []
    listener = threading.Thread(target=lambda: codes.append(main(args)))
    listener.start()
    time.sleep(1.5)
    assert main(["bench", "--stream", f"udp://127.0.0.1:{port}", "--rate", "2000",
                 "--theta", "60", "--fault", "offset@100:z"]) == 0
    listener.join(timeout=60)
    assert codes == [0]
    text = capsys.readouterr().out
    assert "streamed 334 samples" in text and "live twin: 334 steps" in text
    assert "dropped 0" in text and "fault:measurement:z" in text
    assert len(pd.read_csv(tmp_path / "live" / "twin-live.csv")) == 334


@pytest.mark.parametrize("argv", [["twin", "--listen", "udp://192.168.1.2:9000", "--theta",
                                   "60", "--model", "m.npz"],
                                  ["bench", "--stream", "udp://8.8.8.8:53"]])
def test_cli_refuses_other_hosts(argv: list[str], tmp_path, capsys) -> None:
    (tmp_path / "m.npz").write_bytes(b"")
    argv = [str(tmp_path / a) if a == "m.npz" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "loopback" in err and err.count("\n") == 1
