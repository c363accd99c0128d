"""Sockets and ports: telemetry in over UDP, set-points out over UDP or a serial port
(pyserial), and the local control socket (``park``, ``engage``, ``stop``).

Addresses are URLs: ``udp://HOST:PORT`` and ``serial:///dev/ttyX?baud=N`` (default 115200).
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlparse

__all__ = ["Endpoint", "parse_endpoint", "UdpReceiver", "UdpSender", "SerialSender",
           "open_sender", "CONTROL_COMMANDS"]

CONTROL_COMMANDS = ("park", "engage", "stop")
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


@dataclass(frozen=True)
class Endpoint:
    """A parsed address: ``scheme`` ``udp`` (``host``, ``port``) or ``serial`` (``path``,
    ``baud``)."""

    scheme: str
    host: str = ""
    port: int = 0
    path: str = ""
    baud: int = 115200


def parse_endpoint(url: str, what: str, serial_ok: bool = False) -> Endpoint:
    """Parse ``url`` for the flag ``what`` (named in the error)."""
    u = urlparse(url)
    if u.scheme == "udp":
        try:
            port = u.port
        except ValueError:
            port = None
        if not u.hostname or port is None:
            raise ValueError(f"{what}: expected udp://HOST:PORT, got {url!r}")
        return Endpoint("udp", host=u.hostname, port=port)
    if u.scheme == "serial" and serial_ok:
        if not u.path:
            raise ValueError(f"{what}: expected serial:///dev/ttyX?baud=N, got {url!r}")
        q = parse_qs(u.query)
        try:
            baud = int(q.get("baud", ["115200"])[0])
        except ValueError:
            raise ValueError(f"{what}: baud must be an integer, got {url!r}") from None
        if baud <= 0:
            raise ValueError(f"{what}: baud must be positive, got {baud}")
        return Endpoint("serial", path=u.path, baud=baud)
    kinds = "udp://HOST:PORT or serial:///dev/ttyX?baud=N" if serial_ok else "udp://HOST:PORT"
    raise ValueError(f"{what}: expected {kinds}, got {url!r}")


class UdpReceiver:
    """A bound, non-blocking UDP socket (port 0: any free port, see :attr:`port`)."""

    def __init__(self, host: str, port: int, loopback_only: bool = False,
                 what: str = "--listen") -> None:
        if loopback_only and host not in _LOOPBACK:
            raise ValueError(f"{what}: the control socket must be on loopback "
                             f"(127.0.0.1), got {host!r}")
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ValueError(f"{what}: cannot listen on {host}:{port}: {exc.strerror}") from None
        self.sock.setblocking(False)

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        return self.sock.fileno()

    def read_all(self, limit: int = 1000) -> list[bytes]:
        """Every datagram waiting (at most ``limit``)."""
        out = []
        for _ in range(limit):
            try:
                out.append(self.sock.recv(65535))
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionError:
                continue
        return out

    def close(self) -> None:
        self.sock.close()


class UdpSender:
    """Datagrams to one address; a failed send is counted, never raised."""

    def __init__(self, host: str, port: int) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.address = (host, port)
        self.errors = 0

    def send(self, data: bytes) -> bool:
        try:
            self.sock.sendto(data, self.address)
            return True
        except OSError:
            self.errors += 1
            return False

    def close(self) -> None:
        self.sock.close()


class SerialSender:
    """A serial port through pyserial, written without blocking the loop: a packet that does
    not fit in the driver's buffer is dropped and counted."""

    def __init__(self, path: str, baud: int) -> None:
        try:
            import serial
        except ImportError:
            raise ValueError("--send serial://...: needs pyserial (pip install "
                             "'mpc_cueing[runtime]')") from None
        try:
            self.port: Any = serial.Serial(path, baudrate=baud, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise ValueError(f"--send: cannot open serial port {path}: {exc}") from None
        self._timeout_exc = serial.SerialTimeoutException
        self._exc = serial.SerialException
        self.errors = 0

    def send(self, data: bytes) -> bool:
        try:
            n = self.port.write(data)
        except self._timeout_exc:
            self.errors += 1
            return False
        except (self._exc, OSError):
            self.errors += 1
            return False
        if n is not None and n != len(data):
            self.errors += 1
            return False
        return True

    def close(self) -> None:
        self.port.close()


def open_sender(url: str) -> UdpSender | SerialSender:
    """The sender of ``--send``."""
    ep = parse_endpoint(url, "--send", serial_ok=True)
    if ep.scheme == "udp":
        return UdpSender(ep.host, ep.port)
    return SerialSender(ep.path, ep.baud)
