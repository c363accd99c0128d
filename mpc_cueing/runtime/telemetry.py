"""Telemetry in: CSV lines, JSON lines and the Live for Speed / BeamNG *OutSim* packet, converted
to the toolkit's frames (ISO 8855 body frame at the head, specific force with gravity,
``CONVENTIONS.md``), and the input checks every sample passes before the loop trusts it.

Formats (one UDP datagram may hold several lines of the text formats):

``csv``
    ``t,f_x,f_y,f_z,omega_x,omega_y,omega_z`` (s, m/s^2, rad/s) plus any optional column of the
    trajectory format (``roll,pitch,yaw,heave,v_x,beta,road_fl..road_rr,steer,throttle,brake,
    lap_distance``: every column of ``constants.OPTIONAL_COLUMNS``), in the order of the
    last header line received (a line whose first field is not a number), else that default
    order of the seven required columns.
``json``
    One object per line with the same names as keys: ``{"t": 0.01, "f_x": 0.2, ...}``.
``outsim``
    LFS's ``OutSimPack`` (``InSim.txt``; BeamNG sends the same packet), little-endian, 64 bytes
    or 68 with the optional ID: ``Time`` (uint32, ms), ``AngVel`` (3 float32, rad/s),
    ``Heading, Pitch, Roll`` (float32, rad), ``Accel`` (3 float32, m/s^2), ``Vel`` (3 float32,
    m/s), ``Pos`` (3 int32, 1/65536 m), ``ID`` (int32). LFS's axes are X right, Y forward, Z
    up, on the ground; heading is anticlockwise from above, pitch anticlockwise about X
    (nose up), roll anticlockwise about Y (seen from the front). ``Accel`` and ``Vel`` are
    world vectors, as other projects' decoders read them (``tests/test_runtime_outsim.py``
    cites them); the frame of ``AngVel`` is documented nowhere we found: it is read as a world
    vector by default, in the car's axes as a parser option. The angles compose as the
    toolkit's yaw-pitch-roll. ``Accel`` is the kinematic acceleration; gravity is added here:
    ``f = R^T (a - g_world)``.

The input checks (:class:`InputGate`) and the resampling onto the control grid
(:class:`Resampler`) are in :mod:`mpc_cueing.runtime.input_gate`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..constants import CHANNELS, OPTIONAL_COLUMNS, G
from ..kinematics import rotation_matrix
from .input_gate import InputGate, Resampler
from .input_gate import faded_sample as faded_sample

__all__ = ["TELEMETRY_FORMATS", "Telemetry", "TelemetryFormatError", "TelemetryParser",
           "InputGate", "Resampler", "encode_outsim", "encode_csv", "encode_json",
           "OUTSIM_STRUCT"]


TELEMETRY_FORMATS = ("csv", "json", "outsim")
DEFAULT_ORDER: tuple[str, ...] = ("t",) + CHANNELS
#: Every column name a text packet may carry, with the Sample extra it feeds and its index.
_OPTIONAL = {name: (key, j, len(names)) for key, names in OPTIONAL_COLUMNS.items()
             for j, name in enumerate(names)}
_KNOWN = set(DEFAULT_ORDER) | set(_OPTIONAL)


#: ``OutSimPack`` without the optional ID; ``<`` little-endian, no padding (64 bytes).
OUTSIM_STRUCT = struct.Struct("<I3f3f3f3f3i")
_OUTSIM_ID = struct.Struct("<i")
#: LFS (X right, Y forward, Z up) -> ISO 8855 (x forward, y left, z up).
_LFS_TO_ISO = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_G_WORLD = np.array([0.0, 0.0, -G])


class TelemetryFormatError(ValueError):
    """A packet that cannot be read in the expected format (counted and dropped by the loop)."""


@dataclass
class Telemetry:
    """One vehicle sample as it arrived, in the toolkit's frames.

    Attributes
    ----------
    t : float
        The source's time, s.
    reference : ndarray, shape (6,)
        ``f_x, f_y, f_z`` (specific force at the head, body frame, m/s^2, with gravity) and
        ``omega_x, omega_y, omega_z`` (body rates, rad/s).
    extras : dict
        Optional columns by their key in :data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`
        (``attitude`` (3,), ``heave``, ``v_x``, ``beta``, ``road`` (4,), ``steer``,
        ``throttle``, ``brake``, ``lap_distance``).
    position : ndarray (3,), optional
        World position (m), OutSim only: the teleport check uses it.
    velocity : ndarray (3,), optional
        World velocity (m/s, ISO world frame), OutSim only: the teleport check bounds the
        distance a sample may move by it.
    arrival : float
        Monotonic arrival time of the packet, s.
    """

    t: float
    reference: np.ndarray
    extras: dict[str, Any] = field(default_factory=dict)
    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
    arrival: float = 0.0


# ---------------------------------------------------------------------- parsing
class TelemetryParser:
    """Decode datagrams of one format into :class:`Telemetry` samples.

    Parameters
    ----------
    fmt : {"csv", "json", "outsim"}
        The telemetry format (see the module docstring).
    outsim_angvel : {"world", "body"}
        Frame of OutSim's ``AngVel`` (see the module docstring).

    Raises
    ------
    ValueError
        If ``fmt`` or ``outsim_angvel`` is not one of the values above.
    """

    def __init__(self, fmt: str = "csv", outsim_angvel: str = "world") -> None:
        if fmt not in TELEMETRY_FORMATS:
            raise ValueError(f"--format: unknown telemetry format {fmt!r}; expected one of "
                             f"{', '.join(TELEMETRY_FORMATS)}")
        if outsim_angvel not in ("world", "body"):
            raise ValueError(f"--outsim-angvel: expected world or body, got {outsim_angvel!r}")
        self.fmt = fmt
        self.outsim_angvel = outsim_angvel
        self.order: tuple[str, ...] = DEFAULT_ORDER

    def parse(self, data: bytes, arrival: float = 0.0) -> list[Telemetry]:
        """The samples of one datagram, converted to the toolkit's frames.

        A CSV header line changes the column order for the lines after it and yields no
        sample.

        Parameters
        ----------
        data : bytes
            One UDP datagram (several lines for the text formats, one packet for OutSim).
        arrival : float
            Monotonic arrival time of the datagram, s; stamped on every sample.

        Returns
        -------
        list of Telemetry
            The samples, in the order they appear (possibly none).

        Raises
        ------
        TelemetryFormatError
            If the datagram is not of the parser's format (not text, a field not a number,
            the wrong field count, a header lacking a required column, a packet of the wrong
            size).
        """
        if self.fmt == "outsim":
            return [self._outsim(data, arrival)]
        try:
            text = data.decode("ascii")
        except UnicodeDecodeError:
            raise TelemetryFormatError("not ASCII text") from None
        out = []
        for line in text.splitlines():
            line = line.strip()
            if not line:
                continue
            row = self._csv_line(line) if self.fmt == "csv" else self._json_line(line)
            if row is not None:
                out.append(_from_row(row, arrival))
        return out

    def _csv_line(self, line: str) -> dict[str, float] | None:
        parts = [p.strip() for p in line.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            if parts and parts[0] and not _is_number(parts[0]):
                self._set_header(parts)
                return None
            raise TelemetryFormatError(f"a field is not a number: {line[:60]!r}") from None
        if len(values) != len(self.order):
            raise TelemetryFormatError(f"{len(values)} fields, expected {len(self.order)} "
                                       f"({','.join(self.order)})")
        return dict(zip(self.order, values, strict=True))

    def _set_header(self, names: list[str]) -> None:
        missing = [c for c in DEFAULT_ORDER if c not in names]
        if missing:
            raise TelemetryFormatError(f"header lacks {', '.join(missing)}")
        if len(set(names)) != len(names):
            raise TelemetryFormatError("header repeats a column")
        self.order = tuple(names)

    @staticmethod
    def _json_line(line: str) -> dict[str, float]:
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise TelemetryFormatError(f"not JSON: {exc.msg}") from None
        if not isinstance(obj, dict):
            raise TelemetryFormatError("a JSON line must be an object")
        missing = [c for c in DEFAULT_ORDER if c not in obj]
        if missing:
            raise TelemetryFormatError(f"JSON object lacks {', '.join(missing)}")
        try:
            return {k: float(v) for k, v in obj.items() if k in _KNOWN}
        except (TypeError, ValueError):
            raise TelemetryFormatError("a JSON value is not a number") from None

    def _outsim(self, data: bytes, arrival: float) -> Telemetry:
        if len(data) not in (OUTSIM_STRUCT.size, OUTSIM_STRUCT.size + _OUTSIM_ID.size):
            raise TelemetryFormatError(f"OutSim packet of {len(data)} bytes, expected 64 or 68")
        v = OUTSIM_STRUCT.unpack_from(data)
        time_ms, angvel, hpr = v[0], np.array(v[1:4]), v[4:7]
        accel, vel, pos = np.array(v[7:10]), np.array(v[10:13]), np.array(v[13:16]) / 65536.0
        heading, pitch, roll = hpr
        # pitch about LFS's right axis (nose up) is minus pitch about ISO's left axis
        attitude = np.array([roll, -pitch, heading], dtype=float)
        rot = rotation_matrix(attitude)
        a_w, v_w = _LFS_TO_ISO @ accel, _LFS_TO_ISO @ vel
        w = _LFS_TO_ISO @ angvel
        omega = rot.T @ w if self.outsim_angvel == "world" else w
        f = rot.T @ (a_w - _G_WORLD)
        v_body = rot.T @ v_w
        extras: dict[str, Any] = {"attitude": attitude, "v_x": float(v_body[0]),
                                  "beta": (float(math.atan2(v_body[1], v_body[0]))
                                           if v_body[0] > 1.0 else 0.0)}
        return Telemetry(time_ms / 1e3, np.concatenate([f, omega]), extras,
                         position=_LFS_TO_ISO @ pos, velocity=v_w, arrival=arrival)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _from_row(row: dict[str, float], arrival: float) -> Telemetry:
    ref = np.array([row[c] for c in CHANNELS], dtype=float)
    extras: dict[str, Any] = {}
    for name, value in row.items():
        if name not in _OPTIONAL:
            continue
        key, j, width = _OPTIONAL[name]
        if width == 1:
            extras[key] = value
        else:
            extras.setdefault(key, np.full(width, math.nan))[j] = value
    return Telemetry(float(row["t"]), ref, extras, arrival=arrival)


# ---------------------------------------------------------------------- encoding (replay)
def encode_csv(t: float, reference: np.ndarray, extras: dict[str, Any] | None = None,
               header: bool = False) -> bytes:
    """One CSV telemetry line; 17 significant digits, so the receiver reads the same floats.

    Parameters
    ----------
    t : float
        The sample's time, s.
    reference : ndarray, shape (6,)
        Specific force at the head (m/s^2, with gravity) and angular velocity (rad/s), body
        frame.
    extras : dict, optional
        Optional columns by their key in :data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`
        (``attitude``, ``v_x``, ...); written after the channels in that table's order.
    header : bool
        Put the header line (the column names) before the values.

    Returns
    -------
    bytes
        The line (or the header line and the line), ASCII, newline-terminated.
    """
    names, values = list(DEFAULT_ORDER), [t, *np.asarray(reference, float).tolist()]
    for key, cols in OPTIONAL_COLUMNS.items():
        if extras and key in extras:
            names += list(cols)
            values += np.atleast_1d(np.asarray(extras[key], float)).tolist()
    line = ",".join(f"{v:.17g}" for v in values) + "\n"
    return ((",".join(names) + "\n") if header else "").encode() + line.encode()


def encode_json(t: float, reference: np.ndarray, extras: dict[str, Any] | None = None) -> bytes:
    """One JSON telemetry line: an object keyed by the column names.

    Parameters
    ----------
    t : float
        The sample's time, s.
    reference : ndarray, shape (6,)
        Specific force at the head (m/s^2, with gravity) and angular velocity (rad/s), body
        frame.
    extras : dict, optional
        Optional columns by their key in :data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`,
        written under their column names.

    Returns
    -------
    bytes
        The JSON object, newline-terminated.
    """
    obj: dict[str, float] = {"t": float(t)}
    obj.update(zip(CHANNELS, np.asarray(reference, float).tolist(), strict=True))
    for key, cols in OPTIONAL_COLUMNS.items():
        if extras and key in extras:
            obj.update(zip(cols, np.atleast_1d(np.asarray(extras[key], float)).tolist(),
                           strict=True))
    return (json.dumps(obj) + "\n").encode()


def encode_outsim(t: float, reference: np.ndarray, attitude: np.ndarray | None = None,
                  velocity: np.ndarray | None = None, position: np.ndarray | None = None,
                  ident: int | None = None, angvel_frame: str = "world") -> bytes:
    """The ``OutSimPack`` LFS would send for a vehicle sample (the inverse of the parser).

    Parameters
    ----------
    t : float
        Time, s (sent in whole ms).
    reference : ndarray (6,)
        Specific force with gravity and body rates (ISO body frame).
    attitude : ndarray (3,), optional
        ``(roll, pitch, yaw)`` ISO, rad (default level, heading 0).
    velocity, position : ndarray (3,), optional
        World velocity (m/s) and position (m), ISO world frame (default zero).
    ident : int, optional
        The optional ``ID`` field; without it the packet is 64 bytes, with it 68.
    angvel_frame : {"world", "body"}
        Frame ``AngVel`` is sent in (what the receiving parser's ``outsim_angvel`` expects).

    Returns
    -------
    bytes
        The packet, little-endian.
    """
    att = np.zeros(3) if attitude is None else np.asarray(attitude, float)
    rot = rotation_matrix(att)
    ref = np.asarray(reference, float)
    a_w = rot @ ref[:3] + _G_WORLD
    w = rot @ ref[3:] if angvel_frame == "world" else ref[3:]
    iso_to_lfs = _LFS_TO_ISO.T
    vel = np.zeros(3) if velocity is None else iso_to_lfs @ np.asarray(velocity, float)
    pos = np.zeros(3) if position is None else iso_to_lfs @ np.asarray(position, float)
    data = OUTSIM_STRUCT.pack(int(round(t * 1e3)) & 0xFFFFFFFF, *(iso_to_lfs @ w),
                              float(att[2]), float(-att[1]), float(att[0]),
                              *(iso_to_lfs @ a_w), *vel,
                              *(int(round(p * 65536.0)) for p in pos))
    return data + (_OUTSIM_ID.pack(ident) if ident is not None else b"")
