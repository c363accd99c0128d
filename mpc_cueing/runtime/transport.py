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
    """A parsed address (see :func:`parse_endpoint`).

    Attributes
    ----------
    scheme : {"udp", "serial"}
        The kind of address.
    host : str
        Host name or IP address (``udp``).
    port : int
        UDP port (``udp``; 0 asks the system for a free one when binding).
    path : str
        Serial device, e.g. ``/dev/ttyUSB0`` (``serial``).
    baud : int
        Serial line speed, bit/s (``serial``).
    """

    scheme: str
    host: str = ""
    port: int = 0
    path: str = ""
    baud: int = 115200


def parse_endpoint(url: str, what: str, serial_ok: bool = False) -> Endpoint:
    """Parse an address URL: ``udp://HOST:PORT`` or ``serial:///dev/ttyX?baud=N``.

    Parameters
    ----------
    url : str
        The address.
    what : str
        The command-line flag it came from, named in the error message.
    serial_ok : bool
        Accept ``serial://`` addresses (only set-points may go to a serial port).

    Returns
    -------
    Endpoint
        The parsed address; a serial one without ``baud`` has 115200.

    Raises
    ------
    ValueError
        If the URL is not one of the accepted forms, lacks a host or port, or has a baud
        rate that is not a positive integer.
    """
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
    """A bound, non-blocking UDP socket with a large receive buffer.

    Parameters
    ----------
    host : str
        Address to bind (IPv4, or IPv6 if it contains ``:``).
    port : int
        Port to bind; 0 for any free port (see :attr:`port`).
    loopback_only : bool
        Refuse a host that is not loopback (the control socket accepts commands from
        whoever can reach it).
    what : str
        The command-line flag the address came from, named in error messages.

    Raises
    ------
    ValueError
        If ``loopback_only`` and the host is not loopback, or the socket cannot be bound.
    """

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
        """The port bound (the one the system chose for port 0)."""
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        """The socket's file descriptor (for ``selectors``).

        Returns
        -------
        int
            The descriptor.
        """
        return self.sock.fileno()

    def read_all(self, limit: int = 1000) -> list[bytes]:
        """Every datagram waiting, without blocking.

        Parameters
        ----------
        limit : int
            Most datagrams read in one call, so a flood cannot hold the loop.

        Returns
        -------
        list of bytes
            The datagrams in arrival order (possibly none).
        """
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
        """Close the socket."""
        self.sock.close()


class UdpSender:
    """Datagrams to one address; a failed send is counted, never raised.

    Parameters
    ----------
    host : str
        Destination address (IPv4, or IPv6 if it contains ``:``).
    port : int
        Destination UDP port.
    """

    def __init__(self, host: str, port: int) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.address = (host, port)
        self.errors = 0

    def send(self, data: bytes) -> bool:
        """Send one datagram without blocking.

        Parameters
        ----------
        data : bytes
            The packet.

        Returns
        -------
        bool
            False (and ``errors`` counts one more) if the system refused it.
        """
        try:
            self.sock.sendto(data, self.address)
            return True
        except OSError:
            self.errors += 1
            return False

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


class SerialSender:
    """A serial port through pyserial, written without blocking the loop: a packet that does
    not fit in the driver's buffer is dropped and counted.

    Parameters
    ----------
    path : str
        The serial device, e.g. ``/dev/ttyUSB0``.
    baud : int
        Line speed, bit/s.

    Raises
    ------
    ValueError
        If pyserial is not installed or the port cannot be opened.
    """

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
        """Write one packet without blocking.

        Parameters
        ----------
        data : bytes
            The packet.

        Returns
        -------
        bool
            False (and ``errors`` counts one more) if the write failed or was partial.
        """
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
        """Close the port."""
        self.port.close()


def open_sender(url: str) -> UdpSender | SerialSender:
    """Open the set-point sender of ``--send``.

    Parameters
    ----------
    url : str
        ``udp://HOST:PORT`` or ``serial:///dev/ttyX?baud=N``.

    Returns
    -------
    UdpSender or SerialSender
        The open sender.

    Raises
    ------
    ValueError
        If the URL does not parse or the serial port cannot be opened.
    """
    ep = parse_endpoint(url, "--send", serial_ok=True)
    if ep.scheme == "udp":
        return UdpSender(ep.host, ep.port)
    return SerialSender(ep.path, ep.baud)
