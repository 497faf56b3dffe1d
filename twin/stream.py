"""Live samples over UDP on the loopback interface: the packet formats, a receiver and a player.

A rig sends one datagram per sample. Two formats are accepted on the same port:

**JSON line** (UTF-8, one object, optional trailing newline)::

    {"n": 17, "t": 0.17, "p": 0.35, "x": 139.2, "y": -3.1, "z": -8.4, "seq": 2}

``n`` sample counter (int, +1 per sample), ``t`` rig time (s), ``p`` commanded pressure (MPa),
``x, y, z`` measured tip (mm; all three or none; ``null`` = tracking lost), ``seq`` sequence id
(optional; a new value means the actuator starts a new sequence from rest). ``{"end": true}``
ends the stream.

**Binary** (little-endian, 37 bytes, :data:`BINARY_FORMAT` = ``"<4sIdffffiB"``)::

    offset size  field
    0      4     magic b"SPA1"
    4      4     uint32  n        sample counter
    8      8     float64 t        rig time, s
    16     4     float32 p        pressure, MPa
    20     12    float32 x, y, z  measured tip, mm (NaN: tracking lost)
    32     4     int32   seq      sequence id (-1: none)
    36     1     uint8   flags    bit 0: the tip is measured; bit 1: end of stream

The receiver counts what a network does to a stream, and never raises on a bad packet:
*malformed* (not parseable, wrong size, a missing field, a non-finite pressure), *out of
order* (a counter at or below the last one accepted: dropped, the twin has moved on),
*missing* (counter gaps: packets that never arrived) and *late* (arrived more than
``late_s`` after its rig time, on the clock fitted at the first packet; still used).

Only loopback hosts are accepted (``udp://127.0.0.1:PORT``, ``udp://[::1]:PORT``,
``udp://localhost:PORT``); anything else is refused with a :class:`StreamAddressError`.

>>> s = Sample(n=3, t_s=0.03, pressure_mpa=0.25, tip_mm=(1.0, 2.5, -3.0), seq=0)
>>> decode(encode(s, "binary")) == decode(encode(s, "json")) == s  # float32 holds these
True
"""

from __future__ import annotations

import ipaddress
import json
import logging
import math
import socket
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from twin.errors import TwinError

__all__ = ["BINARY_FORMAT", "END", "Sample", "StreamAddressError", "StreamStats", "loopback_host",
           "UdpReceiver", "decode", "encode", "parse_address", "play"]

log = logging.getLogger(__name__)

BINARY_FORMAT = "<4sIdffffiB"
_BINARY = struct.Struct(BINARY_FORMAT)
_MAGIC = b"SPA1"
_MAX_DATAGRAM = 65507


class StreamAddressError(TwinError):
    """A stream address that is not ``udp://LOOPBACK:PORT``."""


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample of a rig.

    Attributes
    ----------
    n : int
        Sample counter.
    t_s : float
        Rig time, s.
    pressure_mpa : float
        Commanded pressure, MPa.
    tip_mm : tuple of 3 floats or None
        Measured tip, mm (NaNs: tracking lost; None: no camera).
    seq : int
        Sequence id (-1: none given).
    """

    n: int
    t_s: float
    pressure_mpa: float
    tip_mm: tuple[float, float, float] | None = None
    seq: int = -1


#: The end-of-stream marker (what :func:`decode` returns for one).
END = Sample(-1, math.nan, math.nan)


def parse_address(address: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port); the host must be a loopback address."""
    parts = urlsplit(address)
    if parts.scheme != "udp":
        raise StreamAddressError(f"stream address must be udp://127.0.0.1:PORT (loopback), "
                                 f"got {address!r}")
    host = parts.hostname or ""
    try:
        port = parts.port
    except ValueError:
        port = None
    if port is None:
        raise StreamAddressError(f"stream address {address!r} has no port: use "
                                 "udp://127.0.0.1:PORT")
    loopback = loopback_host(host)
    if loopback is None:
        raise StreamAddressError(f"stream host {host!r} refused: the twin listens and sends "
                                 "on the loopback interface only (udp://127.0.0.1:PORT)")
    return loopback, port


def loopback_host(host: str) -> str | None:
    """``host`` as a loopback IP address ("localhost" -> 127.0.0.1), or None if it is not one."""
    host = "127.0.0.1" if host == "localhost" else host
    try:
        return host if ipaddress.ip_address(host).is_loopback else None
    except ValueError:
        return None


def encode(sample: Sample, fmt: str = "json") -> bytes:
    """One datagram for ``sample`` (or :data:`END`) in ``fmt`` (``"json"`` or ``"binary"``)."""
    end = sample is END
    if fmt == "binary":
        tip = sample.tip_mm or (math.nan, math.nan, math.nan)
        flags = (sample.tip_mm is not None) | (end << 1)
        return _BINARY.pack(_MAGIC, max(sample.n, 0), sample.t_s, sample.pressure_mpa, *tip,
                            sample.seq, flags)
    if fmt != "json":
        raise TwinError(f"stream format must be 'json' or 'binary', got {fmt!r}")
    if end:
        return b'{"end": true}\n'
    obj: dict = {"n": sample.n, "t": sample.t_s, "p": sample.pressure_mpa}
    if sample.tip_mm is not None:
        obj |= {k: (None if math.isnan(v) else v) for k, v in zip("xyz", sample.tip_mm,
                                                                     strict=True)}
    if sample.seq >= 0:
        obj["seq"] = sample.seq
    return (json.dumps(obj) + "\n").encode()


def decode(data: bytes) -> Sample:
    """Parse one datagram; ValueError (or a subclass) if it is malformed."""
    if data[:4] == _MAGIC:
        if len(data) != _BINARY.size:
            raise TwinError(f"binary sample must be {_BINARY.size} bytes, got {len(data)}")
        _, n, t, p, x, y, z, seq, flags = _BINARY.unpack(data)
        if flags & 2:
            return END
        tip = (x, y, z) if flags & 1 else None
        return _checked(Sample(n, t, p, tip, seq))
    obj = json.loads(data)
    if not isinstance(obj, dict):
        raise TwinError("a JSON sample must be an object")
    if obj.get("end") is True:
        return END
    tip = None
    if any(k in obj for k in "xyz"):
        tip = tuple(math.nan if obj[k] is None else float(obj[k]) for k in "xyz")
    return _checked(Sample(int(obj["n"]), float(obj["t"]), float(obj["p"]), tip,
                           int(obj.get("seq", -1))))


def _checked(sample: Sample) -> Sample:
    if not (math.isfinite(sample.t_s) and math.isfinite(sample.pressure_mpa)):
        raise TwinError(f"sample {sample.n}: time and pressure must be finite")
    return sample


@dataclass
class StreamStats:
    """What arrived. ``dropped`` = missing + out of order: samples the twin did not step (a
    malformed packet is counted as malformed, and its sample as missing).

    Attributes
    ----------
    received, accepted, malformed, out_of_order, missing, late : int
        Datagrams received; samples handed on; and the faults of the module docstring.
    rejected : int
        Accepted samples the twin refused (a pressure outside its simulator's range).
    """

    received: int = 0
    accepted: int = 0
    malformed: int = 0
    out_of_order: int = 0
    missing: int = 0
    late: int = 0
    rejected: int = 0
    ended: bool = False
    _last_n: int = field(default=-1, repr=False)
    _clock_offset_s: float = field(default=math.nan, repr=False)

    @property
    def dropped(self) -> int:
        """Samples the twin did not step: missing (never arrived, or malformed), out of order
        or rejected."""
        return self.missing + self.out_of_order + self.rejected

    def as_dict(self) -> dict[str, int]:
        """The counts (for logs, the dashboard and the summary)."""
        return {"received": self.received, "accepted": self.accepted,
                "malformed": self.malformed, "out_of_order": self.out_of_order,
                "missing": self.missing, "late": self.late, "rejected": self.rejected,
                "dropped": self.dropped}


class UdpReceiver:
    """Receives samples on a loopback UDP port until the end marker or ``duration_s``.

    Parameters
    ----------
    address : str
        ``udp://127.0.0.1:PORT`` (PORT 0: any free port, see :attr:`port`).
    duration_s : float, optional
        Stop after this many seconds (from the first call of :meth:`samples`); without it the
        stream runs until the sender's end marker.
    late_s : float
        Lateness beyond which a sample counts as late, s.
    idle_s : float
        Stop when nothing has arrived for this long (> 0), s: a sender that died without its
        end marker does not keep the twin waiting forever.
    """

    def __init__(self, address: str, *, duration_s: float | None = None,
                 late_s: float = 0.1, idle_s: float = 60.0) -> None:
        host, port = parse_address(address)
        if duration_s is not None and not duration_s > 0:
            raise TwinError(f"duration must be > 0 s, got {duration_s!r}")
        if not idle_s > 0:
            raise TwinError(f"idle timeout must be > 0 s, got {idle_s!r}")
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._sock.bind((host, port))
        self.host, self.port = host, self._sock.getsockname()[1]
        self.duration_s = duration_s
        self.late_s = late_s
        self.idle_s = idle_s
        self.stats = StreamStats()

    def samples(self) -> Iterator[tuple[Sample, float]]:
        """Yield ``(sample, arrival perf_counter s)`` in counter order until the stream ends."""
        stats = self.stats
        now = time.perf_counter()
        deadline = math.inf if self.duration_s is None else now + self.duration_s
        heard = now
        while not stats.ended:
            now = time.perf_counter()
            left = min(deadline, heard + self.idle_s) - now
            if left <= 0:
                if now >= heard + self.idle_s:
                    log.warning("nothing received for %g s: the stream is over", self.idle_s)
                break
            self._sock.settimeout(min(left, 0.25))
            try:
                data = self._sock.recv(_MAX_DATAGRAM)
            except TimeoutError:
                continue
            arrival = heard = time.perf_counter()
            stats.received += 1
            try:
                sample = decode(data)
            except (ValueError, KeyError, TypeError, struct.error) as exc:
                stats.malformed += 1
                log.debug("malformed packet (%s): %r", exc, data[:80])
                continue
            if sample is END:
                stats.ended = True
                break
            if sample.n <= stats._last_n:
                stats.out_of_order += 1
                continue
            if stats._last_n >= 0:
                stats.missing += sample.n - stats._last_n - 1
            stats._last_n = sample.n
            if math.isnan(stats._clock_offset_s):
                stats._clock_offset_s = arrival - sample.t_s
            elif arrival - (sample.t_s + stats._clock_offset_s) > self.late_s:
                stats.late += 1
            stats.accepted += 1
            yield sample, arrival

    def close(self) -> None:
        """Release the port."""
        self._sock.close()

    def __enter__(self) -> UdpReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def play(samples: Iterable[Sample], address: str, *, rate_hz: float = 100.0,
         fmt: str = "json", duration_s: float | None = None) -> int:
    """Send ``samples`` to ``address`` at ``rate_hz`` on the wall clock, then the end marker.

    Each sample leaves at its slot ``start + i / rate_hz`` (no drift: a late slot is sent at
    once and the next keeps its time). Stops after ``duration_s`` if given. Returns the number
    of samples sent.
    """
    host, port = parse_address(address)
    if not rate_hz > 0:
        raise TwinError(f"rate must be > 0 Hz, got {rate_hz!r}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sent = 0
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        start = time.perf_counter()
        end = math.inf if duration_s is None else start + duration_s
        for i, sample in enumerate(samples):
            slot = start + i / rate_hz
            if slot >= end:
                break
            wait = slot - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            sock.sendto(encode(sample, fmt), (host, port))
            sent += 1
        for _ in range(3):  # the end marker, thrice: a lost datagram must not hang the twin
            sock.sendto(encode(END, fmt), (host, port))
    return sent
