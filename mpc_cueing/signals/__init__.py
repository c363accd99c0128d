"""Trajectories of vehicle (or simulator) motion at the driver's head, their CSV files, and
resampling of real logs onto the uniform grid the algorithms run on.

Frames, signs and units follow ``mpc_cueing/CONVENTIONS.md``: specific force ``f`` in m/s^2 in the
body frame at the head (at rest and level ``f = (0, 0, +g)``), angular velocity ``omega`` in rad/s
in the body frame, attitude as Z-Y-X Euler angles ``(roll, pitch, yaw)`` in rad.

The subject in modules: :mod:`.trajectory` (:class:`Trajectory`, :class:`Sample`),
:mod:`.logs` (:func:`load_telemetry`, :class:`ColumnMap`), :mod:`.resample`
(:func:`resample_log`), :mod:`.checks` (the error, units, bounds and plausibility checks) and
:mod:`.csvfile` (CSV reading, :func:`atomic_write`).
"""

from __future__ import annotations

from .checks import DEG_TO_RAD, G_TO_MS2, TrajectoryError, check_gravity, check_time_unit
from .checks import GRAVITY_TOLERANCE as GRAVITY_TOLERANCE
from .checks import MAX_ANGULAR_VELOCITY as MAX_ANGULAR_VELOCITY
from .checks import MAX_SPECIFIC_FORCE as MAX_SPECIFIC_FORCE
from .checks import SOURCE_STEP_RANGE as SOURCE_STEP_RANGE
from .csvfile import atomic_write
from .logs import DEFAULT_MAX_GAP, ColumnMap, load_telemetry
from .resample import ResampleReport, resample_log
from .trajectory import Sample, Trajectory

__all__ = [
    "TrajectoryError",
    "Trajectory",
    "Sample",
    "ColumnMap",
    "ResampleReport",
    "resample_log",
    "load_telemetry",
    "check_gravity",
    "check_time_unit",
    "DEFAULT_MAX_GAP",
    "atomic_write",
    "G_TO_MS2",
    "DEG_TO_RAD",
]
