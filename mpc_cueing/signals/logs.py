"""Real logs read as trajectories: the column map of a foreign CSV (names, units) and
:func:`load_telemetry`, the one reader of a user's telemetry.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..constants import CHANNELS, OPTIONAL_COLUMNS, G
from .checks import (
    _REQUIRED_COLUMNS,
    DEG_TO_RAD,
    MAX_SPECIFIC_FORCE,
    TrajectoryError,
    _check_groups,
    _fmt,
    check_gravity,
    check_time_unit,
)
from .csvfile import _parse_numbers, _read_csv_table
from .resample import ResampleReport, resample_log
from .trajectory import Trajectory, _from_table, _rewrap_laps, _unwrap_laps


@dataclass(frozen=True)
class ColumnMap:
    """How to read a foreign telemetry CSV into the channels of ``mpc_cueing/CONVENTIONS.md``.

    Parameters
    ----------
    columns : dict
        Our column name (``t``, ``f_x`` ... ``omega_z``, optional ``roll``, ``v_x`` ...) ->
        the name in the foreign file. A foreign name may start with ``-`` to flip its sign
        (for a log whose y axis points right, say).
    time_scale : float
        Multiply the foreign time by this to get s (1e-3 for milliseconds).
    force_unit : {"m/s^2", "g"}
        Unit of the specific-force columns.
    force_is_acceleration : bool
        True when the log gives kinematic acceleration with gravity removed: +g is added to f_z
        (level-road approximation, documented in the output).
    rate_unit : {"rad/s", "deg/s"}
        Unit of the angular-velocity columns.
    angle_unit : {"rad", "deg"}
        Unit of roll, pitch, yaw and beta columns.
    speed_scale : float
        Multiply the foreign speed by this to get m/s (1/3.6 for km/h).
    """

    columns: Mapping[str, str]
    time_scale: float = 1.0
    force_unit: str = "m/s^2"
    force_is_acceleration: bool = False
    rate_unit: str = "rad/s"
    angle_unit: str = "rad"
    speed_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.force_unit not in ("m/s^2", "g"):
            raise TrajectoryError(f"force unit (--force-unit) must be 'm/s^2' or 'g', "
                                  f"got {self.force_unit!r}")
        if self.rate_unit not in ("rad/s", "deg/s"):
            raise TrajectoryError(f"rate unit (--rate-unit) must be 'rad/s' or 'deg/s', "
                                  f"got {self.rate_unit!r}")
        if self.angle_unit not in ("rad", "deg"):
            raise TrajectoryError(f"angle unit (--angle-unit) must be 'rad' or 'deg', "
                                  f"got {self.angle_unit!r}")
        known = set(_REQUIRED_COLUMNS) | {nm for names in OPTIONAL_COLUMNS.values()
                                          for nm in names}
        unknown = set(self.columns) - known
        if unknown:
            raise TrajectoryError(f"column map (--columns): unknown column(s) "
                                  f"{', '.join(sorted(unknown))} on the left of '='; expected "
                                  f"some of {', '.join(sorted(known))}")
        missing = [c for c in _REQUIRED_COLUMNS if c not in self.columns]
        if missing:
            raise TrajectoryError(f"column map (--columns): no file column given for "
                                  f"{', '.join(missing)} (ours=theirs pairs)")

    def scale_for(self, ours: str) -> float:
        """Factor from the foreign unit to SI for one of our columns.

        Parameters
        ----------
        ours : str
            Our column name (``t``, ``f_x`` ... ``omega_z``, ``roll``, ``v_x`` ...).
        """
        if ours == "t":
            return self.time_scale
        if ours.startswith("f_"):
            return G if self.force_unit == "g" else 1.0
        if ours.startswith("omega_"):
            return DEG_TO_RAD if self.rate_unit == "deg/s" else 1.0
        if ours in ("roll", "pitch", "yaw", "beta", "steer"):
            return DEG_TO_RAD if self.angle_unit == "deg" else 1.0
        if ours == "v_x":
            return self.speed_scale
        return 1.0


#: The longest interval without samples that :func:`load_telemetry` bridges by interpolation
#: unless told otherwise, s: beyond it the interpolated motion is invented, not measured.
DEFAULT_MAX_GAP = 1.0


def load_telemetry(path: str | os.PathLike[str], mapping: ColumnMap | None = None, *,
                   dt: float = 0.01, allow_large: bool = False, antialias: bool = True,
                   max_gap: float | None = DEFAULT_MAX_GAP,
                   allow_implausible: bool = False) -> tuple[Trajectory, ResampleReport]:
    """Read a trajectory file or a real telemetry log and return it on the uniform grid ``dt``.

    This is the one reader of input files (the command line's ``--input`` and every unit flag
    go through it). In order:

    1. columns: ``mapping`` names the foreign columns (a leading ``-`` flips a sign); the
       optional columns of ``mpc_cueing/CONVENTIONS.md`` (``roll,pitch,yaw``, ``heave``, ``v_x``,
       ``beta``, ``road_*``) present in the file under their own names are read too unless the
       mapping says otherwise; each group must be complete;
    2. units: ``mapping``'s time scale, force, rate, angle and speed units, then +g on f_z for
       a log of acceleration;
    3. checks: time never goes backwards; the median step is that of a log in seconds
       (:func:`check_time_unit`); f_z carries +g (:func:`check_gravity`); no gap is longer
       than ``max_gap``; magnitudes are plausible (``allow_large``);
    4. grid: a file already on the ``dt`` grid, without repeated timestamps, is kept as read;
       any other is resampled (:func:`resample_log`: repeated timestamps averaged, holds
       dropped, anti-aliased when coarser). Time starts at 0 (``report.time_shift``).

    Parameters
    ----------
    path : path
        The CSV file.
    mapping : ColumnMap, optional
        Foreign names and units; default the names of ``mpc_cueing/CONVENTIONS.md`` in SI.
    dt : float
        Step of the output grid, s.
    allow_large : bool
        Accept samples above 100 m/s^2 or 20 rad/s.
    antialias : bool
        Low-pass before decimation.
    max_gap : float or None
        Longest interval without samples bridged by interpolation, s (None: any).
    allow_implausible : bool
        Skip the time-unit and gravity checks (a log that is not vehicle motion at the head).

    Returns
    -------
    Trajectory
        Uniform at ``dt``, named after the file.
    ResampleReport
        What was done, with :attr:`ResampleReport.warnings` for the user.

    Raises
    ------
    TrajectoryError
        Naming the file, and the line and column for unreadable values, the column for
        implausible magnitudes, and the flag that fixes or overrides a failed check.
    """
    path = Path(path)
    if not (dt > 0 and math.isfinite(dt)):
        raise TrajectoryError(f"dt must be a positive number of seconds, got {float(dt)!r}")
    header, rows = _read_csv_table(path)
    if mapping is None:
        missing = [c for c in _REQUIRED_COLUMNS if c not in header]
        if missing:
            raise TrajectoryError(
                f"{path}: missing required column(s) {', '.join(missing)}; the header must "
                f"contain {','.join(_REQUIRED_COLUMNS)} (got {','.join(header)}), or map "
                "foreign names with --columns")
        mapping = ColumnMap({c: c for c in _REQUIRED_COLUMNS})
    columns = dict(mapping.columns)
    used = {theirs.lstrip("-") for theirs in columns.values()}
    for names in OPTIONAL_COLUMNS.values():
        for nm in names:
            if nm in header and nm not in columns and nm not in used:
                columns[nm] = nm
    _check_groups(str(path), set(columns))
    src = {ours: theirs.lstrip("-") for ours, theirs in columns.items()}
    missing = [f"{theirs!r} (for {ours})" for ours, theirs in src.items() if theirs not in header]
    if missing:
        raise TrajectoryError(f"{path}: missing column(s) {', '.join(missing)}; the header has "
                              f"{','.join(header)}")
    raw = _parse_numbers(path, header, rows, sorted(set(src.values())))
    table = {}
    for ours, theirs in columns.items():
        sign = -1.0 if theirs.startswith("-") else 1.0
        table[ours] = sign * mapping.scale_for(ours) * raw[theirs.lstrip("-")]
    if mapping.force_is_acceleration:
        table["f_z"] = table["f_z"] + G
    t = table.pop("t")
    d = np.diff(t)
    if np.any(d < 0):
        i = int(np.argmax(d < 0))
        raise TrajectoryError(f"{path}: line {rows[i + 1][0]}: time goes backwards "
                              f"({_fmt(t[i + 1])} s after {_fmt(t[i])} s on line {rows[i][0]}); "
                              "expected a time-ordered log")
    if t.shape[0] < 2 or t[-1] == t[0]:
        raise TrajectoryError(f"{path}: fewer than 2 distinct times; expected a log")
    f = np.column_stack([table[c] for c in CHANNELS[:3]])
    if not allow_implausible:
        check_time_unit(t, str(path))
        if allow_large or float(np.max(np.abs(f))) <= MAX_SPECIFIC_FORCE:
            # beyond the bound the magnitude check below says more (which column, when)
            check_gravity(f, str(path))
    if max_gap is not None:
        big = np.flatnonzero(d > max_gap)
        if big.size:
            i = int(big[np.argmax(d[big])])
            raise TrajectoryError(
                f"{path}: line {rows[i + 1][0]}: {big.size} gap(s) without samples longer "
                f"than {max_gap:g} s, the longest {_fmt(d[i])} s after t = {_fmt(t[i])} s; "
                "cut the log there, or pass --max-gap S (max_gap) to bridge it by "
                "interpolation")
    names = list(table)
    values = np.column_stack([table[c] for c in names])
    n = t.shape[0]
    k = np.arange(n)
    shift = float(t[0])
    on_grid = bool(np.all(d > 0)) and float(np.max(np.abs(t - t[0] - k * dt))) <= 1e-6 * dt
    warnings: list[str] = []
    if on_grid:
        t_new, v_new = dt * k, values
        report = ResampleReport(n_in=n, n_out=n, duplicate_times=0, held_rows=0, gaps=[],
                                source_dt=dt, antialiased=False, resampled=False,
                                time_shift=shift)
    else:
        if "yaw" in names:
            values[:, names.index("yaw")] = np.unwrap(values[:, names.index("yaw")])
        laps = _unwrap_laps(names, values)
        try:
            t_new, v_new, rep = resample_log(t, values, dt, antialias=antialias, max_gap=None)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{path}: {exc}") from None
        if "yaw" in names:
            j = names.index("yaw")
            v_new[:, j] = np.angle(np.exp(1j * v_new[:, j]))
        _rewrap_laps(names, v_new, laps)
        t_new = t_new - t_new[0]
        if rep.duplicate_times:
            warnings.append(f"{rep.duplicate_times} row(s) repeat the previous row's timestamp: "
                            "averaged into one sample each")
        if rep.gaps:
            longest = max(rep.gaps, key=lambda g: g[1] - g[0])
            warnings.append(f"{len(rep.gaps)} gap(s) longer than 5 source steps bridged by "
                            f"linear interpolation, the longest {_fmt(longest[1] - longest[0])} s "
                            f"at t = {_fmt(longest[0] - shift)} s")
        report = replace(rep, time_shift=shift)
    if shift != 0.0:
        warnings.append(f"time shifted by {_fmt(-shift)} s to start at 0")
    report = replace(report, warnings=tuple(warnings))
    out = dict(zip(names, v_new.T, strict=True))
    out["t"] = t_new
    try:
        traj = _from_table(out, name=path.stem, allow_large=allow_large)
    except TrajectoryError as exc:
        raise TrajectoryError(f"{path}: {exc}") from None
    return traj, report
