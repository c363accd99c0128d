"""Set-points out: the pose or the actuator lengths, in a text or a binary packet with a
sequence number.

``pose-text``
    One ASCII line ``seq,t,x,y,z,roll,pitch,yaw\\n``: the pose relative to neutral (m, rad).
``legs-text``
    ``seq,t,l_1,...,l_n\\n``: the actuator lengths (m; strokes or joint coordinates, as the
    platform's inverse kinematics gives them).
``pose-binary`` / ``legs-binary``
    Little-endian, no padding: ``uint32 seq``, ``float64 t`` (s), ``uint16 n``, then ``n``
    ``float32`` values (the pose, n = 6, or the n lengths): ``14 + 4 n`` bytes.

``seq`` counts every packet sent from 0 and wraps at 2^32; ``t`` is the loop's time (s from
the start of the run). Text values have 17 significant digits (read back exactly).
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["SETPOINT_FORMATS", "encode_setpoint", "decode_setpoint"]

SETPOINT_FORMATS = ("pose-text", "legs-text", "pose-binary", "legs-binary")
_HEAD = struct.Struct("<IdH")


def _check(fmt: str) -> None:
    if fmt not in SETPOINT_FORMATS:
        raise ValueError(f"--send-format: unknown set-point format {fmt!r}; expected one of "
                         f"{', '.join(SETPOINT_FORMATS)}")


def encode_setpoint(fmt: str, seq: int, t: float, pose: np.ndarray,
                    lengths: np.ndarray) -> bytes:
    """The packet of one set-point, in one of the formats of the module docstring.

    Parameters
    ----------
    fmt : str
        One of :data:`SETPOINT_FORMATS`.
    seq : int
        Sequence number; taken modulo 2^32.
    t : float
        The loop's time, s from the start of the run.
    pose : ndarray, shape (6,)
        Pose relative to neutral (x, y, z in m; roll, pitch, yaw in rad); sent by the
        ``pose-*`` formats.
    lengths : ndarray, shape (n,)
        Actuator lengths, m (strokes or joint coordinates); sent by the ``legs-*`` formats.

    Returns
    -------
    bytes
        The packet: an ASCII line or the binary record.

    Raises
    ------
    ValueError
        If ``fmt`` is not a set-point format.
    """
    _check(fmt)
    values = np.asarray(pose if fmt.startswith("pose") else lengths, dtype=float).reshape(-1)
    seq &= 0xFFFFFFFF
    if fmt.endswith("text"):
        return (f"{seq},{t:.17g}," + ",".join(f"{v:.17g}" for v in values.tolist())
                + "\n").encode("ascii")
    return _HEAD.pack(seq, t, values.size) + values.astype("<f4").tobytes()


def decode_setpoint(fmt: str, data: bytes) -> tuple[int, float, np.ndarray]:
    """Read one set-point packet back: what a rig controller does with it.

    Parameters
    ----------
    fmt : str
        One of :data:`SETPOINT_FORMATS`, the format the packet was sent in.
    data : bytes
        The packet.

    Returns
    -------
    seq : int
        Sequence number.
    t : float
        The loop's time, s.
    values : ndarray
        The pose (6,; m, rad) or the actuator lengths (n,; m). Binary packets carry
        float32, so values are exact to float32 only.

    Raises
    ------
    ValueError
        If ``fmt`` is not a set-point format or the packet is not of ``fmt``.
    """
    _check(fmt)
    if fmt.endswith("text"):
        parts = data.decode("ascii").strip().split(",")
        if len(parts) < 3:
            raise ValueError(f"{fmt}: expected seq,t,values..., got {data[:40]!r}")
        return int(parts[0]), float(parts[1]), np.array([float(p) for p in parts[2:]])
    if len(data) < _HEAD.size:
        raise ValueError(f"{fmt}: packet of {len(data)} bytes is shorter than its header")
    seq, t, n = _HEAD.unpack_from(data)
    if len(data) != _HEAD.size + 4 * n:
        raise ValueError(f"{fmt}: packet of {len(data)} bytes, expected {_HEAD.size + 4 * n}")
    return seq, t, np.frombuffer(data, dtype="<f4", offset=_HEAD.size).astype(float)
