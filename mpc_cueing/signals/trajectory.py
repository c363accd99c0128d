"""The trajectory of vehicle motion at the driver's head (:class:`Trajectory`), one sample of it
(:class:`Sample`), and its CSV file.

Frames, signs and units follow ``mpc_cueing/CONVENTIONS.md``: specific force ``f`` in m/s^2 in the
body frame at the head (at rest and level ``f = (0, 0, +g)``), angular velocity ``omega`` in rad/s
in the body frame, attitude as Z-Y-X Euler angles ``(roll, pitch, yaw)`` in rad.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import CHANNELS, OPTIONAL_COLUMNS, G
from .checks import _REQUIRED_COLUMNS, MAX_ANGULAR_VELOCITY, MAX_SPECIFIC_FORCE, TrajectoryError
from .csvfile import _parse_numbers, _read_csv_table, atomic_write
from .resample import resample_log


@dataclass(frozen=True)
class Sample:
    """One time step of a trajectory, as the harness hands it to a cueing algorithm.

    Attributes
    ----------
    k : int
        Sample index.
    t : float
        Time, s.
    f : ndarray, shape (3,)
        Specific force at the head, body frame, m/s^2 (includes gravity: (0, 0, g) at rest).
    omega : ndarray, shape (3,)
        Angular velocity, body frame, rad/s.
    extras : dict
        Optional columns present in the trajectory (``attitude`` (3,), ``heave``, ``v_x``,
        ``beta``, ``road`` (4,), the driver's inputs ``steer``, ``throttle``, ``brake`` and
        ``lap_distance``), in SI.
    """

    k: int
    t: float
    f: np.ndarray
    omega: np.ndarray
    extras: Mapping[str, Any] = field(default_factory=dict)

    @property
    def reference(self) -> np.ndarray:
        """The six channels ``(f_x, f_y, f_z, omega_x, omega_y, omega_z)`` as one array."""
        return np.concatenate([self.f, self.omega])


def _as_readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Motion at the driver's head: time, specific force and angular velocity, plus the
    optional columns of ``mpc_cueing/CONVENTIONS.md``.

    Immutable: the arrays are read-only copies, validated when the object is built.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing time, s.
    f : array_like, shape (N, 3)
        Specific force at the head in the body frame, m/s^2 (``(0, 0, g)`` at rest and level).
    omega : array_like, shape (N, 3)
        Angular velocity in the body frame, rad/s.
    attitude : array_like, shape (N, 3), optional
        Vehicle attitude ``(roll, pitch, yaw)``, rad, Z-Y-X Euler angles.
    heave : array_like, shape (N,), optional
        Body vertical displacement, m.
    v_x : array_like, shape (N,), optional
        Forward speed, m/s.
    beta : array_like, shape (N,), optional
        Body side-slip angle, rad.
    road : array_like, shape (N, 4), optional
        Road height under the wheels fl, fr, rl, rr, m.
    steer : array_like, shape (N,), optional
        Road-wheel angle (the front wheels' steering angle, not the steering wheel's), rad,
        positive to the left.
    throttle, brake : array_like, shape (N,), optional
        Driver's pedals, 0 (released) .. 1 (fully pressed); ``throttle`` commands the drive
        force as a fraction of the most the powertrain gives at the current speed, ``brake``
        the brake force as a fraction of the largest.
    lap_distance : array_like, shape (N,), optional
        Distance along the current lap of a circuit, m, restarting from 0 at every lap.
    name : str
        A label (scenario or file name) carried into results.
    allow_large : bool
        Accept samples above 100 m/s^2 or 20 rad/s (crash data, simulator spikes).

    Raises
    ------
    TrajectoryError
        On non-finite values, non-increasing time, mismatched shapes or implausible magnitudes.
    """

    t: np.ndarray
    f: np.ndarray
    omega: np.ndarray
    attitude: np.ndarray | None = None
    heave: np.ndarray | None = None
    v_x: np.ndarray | None = None
    beta: np.ndarray | None = None
    road: np.ndarray | None = None
    steer: np.ndarray | None = None
    throttle: np.ndarray | None = None
    brake: np.ndarray | None = None
    lap_distance: np.ndarray | None = None
    name: str = ""
    allow_large: bool = False

    def __post_init__(self) -> None:
        for fld in fields(self):
            if fld.name in ("name", "allow_large"):
                continue
            object.__setattr__(self, fld.name, _as_readonly(getattr(self, fld.name)))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        where = f"trajectory {self.name!r}" if self.name else "trajectory"
        t = self.t
        if t.ndim != 1:
            raise TrajectoryError(f"{where}: t must have shape (N,), got {t.shape}")
        n = t.shape[0]
        if n < 2:
            raise TrajectoryError(f"{where}: needs at least 2 samples, got {n}")
        shapes = {"f": (n, 3), "omega": (n, 3), "attitude": (n, 3), "heave": (n,),
                  "v_x": (n,), "beta": (n,), "road": (n, 4), "steer": (n,), "throttle": (n,),
                  "brake": (n,), "lap_distance": (n,)}
        for key, shape in shapes.items():
            a = getattr(self, key)
            if a is None:
                continue
            if a.shape != shape:
                raise TrajectoryError(f"{where}: {key} must have shape {shape}, got {a.shape}")
        for key in ("t",) + tuple(shapes):
            a = getattr(self, key)
            if a is not None and not np.all(np.isfinite(a)):
                idx = np.argwhere(~np.isfinite(a))[0]
                raise TrajectoryError(
                    f"{where}: {key} has a non-finite value at sample {int(idx[0])} "
                    f"(t = {t[int(idx[0])] if np.isfinite(t[int(idx[0])]) else 'nan'}): "
                    "expected finite numbers")
        for key in ("throttle", "brake"):
            a = getattr(self, key)
            if a is not None and (np.any(a < 0.0) or np.any(a > 1.0)):
                i = int(np.argmax((a < 0.0) | (a > 1.0)))
                raise TrajectoryError(f"{where}: {key} is {float(a[i])!r} at sample {i}: "
                                      "expected a pedal position from 0 to 1")
        if self.lap_distance is not None and np.any(self.lap_distance < 0.0):
            i = int(np.argmax(self.lap_distance < 0.0))
            raise TrajectoryError(f"{where}: lap_distance is {float(self.lap_distance[i])!r} m "
                                  f"at sample {i}: expected a distance >= 0")
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.argmax(dt <= 0))
            raise TrajectoryError(
                f"{where}: time must be strictly increasing; sample {i + 1} (t = "
                f"{float(t[i + 1])!r} s) follows sample {i} (t = {float(t[i])!r} s), "
                "counting from 0")
        if not self.allow_large:
            self._check_magnitude(where, "f", MAX_SPECIFIC_FORCE, "m/s^2",
                                  "is the file in g or mm/s^2? convert it, or pass allow_large")
            self._check_magnitude(where, "omega", MAX_ANGULAR_VELOCITY, "rad/s",
                                  "is the file in deg/s? convert it, or pass allow_large")

    def _check_magnitude(self, where: str, key: str, bound: float, unit: str, hint: str) -> None:
        a = np.abs(getattr(self, key))
        if np.any(a > bound):
            i, j = np.unravel_index(int(np.argmax(a)), a.shape)
            col = CHANNELS[(0 if key == "f" else 3) + j]
            raise TrajectoryError(
                f"{where}: column {col} reaches {getattr(self, key)[i, j]:.6g} {unit} at "
                f"t = {self.t[i]:.6g} s, above the plausible {bound:g} {unit} ({hint})")

    # ------------------------------------------------------------------ basic properties
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    def __len__(self) -> int:
        return self.n

    @property
    def duration(self) -> float:
        """t[-1] - t[0], s."""
        return float(self.t[-1] - self.t[0])

    def is_uniform(self, rtol: float = 1e-6) -> bool:
        """True when every time step equals the mean step within a relative tolerance.

        Parameters
        ----------
        rtol : float
            Allowed deviation of a step from the mean step, relative to the mean step.
        """
        d = np.diff(self.t)
        return bool(np.all(np.abs(d - d.mean()) <= rtol * d.mean()))

    @property
    def dt(self) -> float:
        """The uniform sample time, s.

        Raises
        ------
        TrajectoryError
            If the grid is not uniform (call :meth:`resample` first).
        """
        if not self.is_uniform():
            raise TrajectoryError(
                f"trajectory {self.name!r} is not on a uniform grid: resample it first")
        return float((self.t[-1] - self.t[0]) / (self.n - 1))

    @property
    def reference(self) -> np.ndarray:
        """The six channels stacked, shape (N, 6): f_x, f_y, f_z, omega_x, omega_y, omega_z."""
        return np.hstack([self.f, self.omega])

    def optional(self) -> dict[str, np.ndarray]:
        """The optional columns present, by field name."""
        return {k: getattr(self, k) for k in OPTIONAL_COLUMNS if getattr(self, k) is not None}

    def sample(self, k: int) -> Sample:
        """One sample as a :class:`Sample` (copies, safe to modify).

        Parameters
        ----------
        k : int
            Index of the sample, 0-based.
        """
        extras = {key: (a[k] if a.ndim == 1 else a[k].copy()) for key, a in self.optional().items()}
        return Sample(k=k, t=float(self.t[k]), f=self.f[k].copy(), omega=self.omega[k].copy(),
                      extras=extras)

    def replace(self, **changes: Any) -> Trajectory:
        """A copy with some fields replaced (validated again).

        Parameters
        ----------
        **changes
            Field names of :class:`Trajectory` and their new values.
        """
        return replace(self, **changes)

    def slice(self, start: int, stop: int | None = None) -> Trajectory:
        """Samples ``start:stop`` as a new trajectory (time is kept, not shifted).

        Parameters
        ----------
        start : int
            Index of the first sample kept.
        stop : int, optional
            Index one past the last sample kept; None for the end.
        """
        s = np.s_[start:stop]
        kw = {k: a[s] for k, a in self.optional().items()}
        return Trajectory(self.t[s], self.f[s], self.omega[s], name=self.name,
                          allow_large=self.allow_large, **kw)

    @classmethod
    def from_reference(cls, t: np.ndarray, reference: np.ndarray, **kw: Any) -> Trajectory:
        """Build from an array of the six channels.

        Parameters
        ----------
        t : ndarray, shape (N,)
            Time, s, strictly increasing.
        reference : ndarray, shape (N, 6)
            f_x, f_y, f_z (specific force, m/s^2, with gravity) and omega_x, omega_y, omega_z
            (rad/s), in the body frame at the driver's head, ``CHANNELS`` order.
        **kw
            Further fields of :class:`Trajectory` (``name``, optional columns ...).
        """
        reference = np.asarray(reference, dtype=float)
        if reference.ndim != 2 or reference.shape[1] != 6:
            raise TrajectoryError(f"reference must have shape (N, 6), got {reference.shape}")
        return cls(t, reference[:, :3], reference[:, 3:], **kw)

    @classmethod
    def at_rest(cls, duration: float, dt: float = 0.01, name: str = "rest") -> Trajectory:
        """A vehicle standing still and level: f = (0, 0, g), omega = 0.

        Parameters
        ----------
        duration : float
            Length, s.
        dt : float
            Sample step, s.
        name : str
            Name of the trajectory.
        """
        n = int(round(duration / dt)) + 1
        t = np.arange(n) * dt
        f = np.tile([0.0, 0.0, G], (n, 1))
        return cls(t, f, np.zeros((n, 3)), name=name)

    # ------------------------------------------------------------------ CSV
    def columns(self) -> dict[str, np.ndarray]:
        """Every column of the CSV format, by its header name."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for j, c in enumerate(CHANNELS):
            cols[c] = self.f[:, j] if j < 3 else self.omega[:, j - 3]
        for key, names in OPTIONAL_COLUMNS.items():
            a = getattr(self, key)
            if a is None:
                continue
            if a.ndim == 1:
                cols[names[0]] = a
            else:
                for j, nm in enumerate(names):
                    cols[nm] = a[:, j]
        return cols

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the trajectory CSV of ``mpc_cueing/CONVENTIONS.md`` (atomically: no half-written
        file).

        Values are written with 17 significant digits, so a read gives back the same floats.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write; its folder must exist.

        Returns
        -------
        Path
            ``path``.
        """
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        header = ",".join(cols)

        def write(fh: Any) -> None:
            fh.write(header + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")

        return atomic_write(path, write)

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str], *, allow_large: bool = False,
                 name: str | None = None) -> Trajectory:
        """Read a trajectory CSV (``t,f_x,f_y,f_z,omega_x,omega_y,omega_z`` + optional columns).

        Extra columns are ignored. Time must be strictly increasing; to read a raw log with
        jitter, repeated rows or gaps use :func:`load_telemetry`.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file.
        allow_large : bool
            Accept samples above 100 m/s^2 or 20 rad/s (crash data, simulator spikes);
            otherwise they are refused.
        name : str, optional
            Name of the trajectory; None for the file's stem.

        Raises
        ------
        TrajectoryError
            Naming the file, and the line and column where a value is missing or not a number.
        """
        path = Path(path)
        header, rows = _read_csv_table(path)
        missing = [c for c in _REQUIRED_COLUMNS if c not in header]
        if missing:
            raise TrajectoryError(
                f"{path}: missing required column(s) {', '.join(missing)}; the header must "
                f"contain {','.join(_REQUIRED_COLUMNS)} (got {','.join(header)})")
        wanted = list(_REQUIRED_COLUMNS)
        groups: dict[str, tuple[str, ...]] = {}
        for key, names in OPTIONAL_COLUMNS.items():
            present = [nm for nm in names if nm in header]
            if present and len(present) != len(names):
                lacking = [nm for nm in names if nm not in header]
                raise TrajectoryError(f"{path}: column(s) {', '.join(present)} given without "
                                      f"{', '.join(lacking)}: expected all of {', '.join(names)}")
            if present:
                groups[key] = names
                wanted.extend(names)
        table = _parse_numbers(path, header, rows, wanted)
        kw = {key: (table[names[0]] if len(names) == 1 else
                    np.column_stack([table[nm] for nm in names]))
              for key, names in groups.items()}
        bad = np.flatnonzero(np.diff(table["t"]) <= 0)
        if bad.size:
            i = int(bad[0])
            raise TrajectoryError(
                f"{path}: line {rows[i + 1][0]}: time must be strictly increasing; t = "
                f"{float(table['t'][i + 1])!r} s follows t = {float(table['t'][i])!r} s on line "
                f"{rows[i][0]}")
        try:
            return cls(table["t"], np.column_stack([table[c] for c in CHANNELS[:3]]),
                       np.column_stack([table[c] for c in CHANNELS[3:]]),
                       name=path.stem if name is None else name, allow_large=allow_large, **kw)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{path}: {exc}") from None

    # ------------------------------------------------------------------ resampling
    def resample(self, dt: float, *, antialias: bool = True) -> Trajectory:
        """This trajectory on the uniform grid ``t[0], t[0] + dt, ...`` (see :func:`resample_log`).

        Yaw in ``attitude`` is unwrapped before interpolation and wrapped back to (-pi, pi].

        Parameters
        ----------
        dt : float
            Step of the new grid, s.
        antialias : bool
            Low-pass the signals first when ``dt`` is coarser than the current step (see
            :func:`resample_log`), so vibration does not fold into the cueing band.
        """
        cols = self.columns()
        names = [c for c in cols if c != "t"]
        values = np.column_stack([cols[c] for c in names])
        if "yaw" in names:
            j = names.index("yaw")
            values[:, j] = np.unwrap(values[:, j])
        laps = _unwrap_laps(names, values)
        t_new, v_new, _ = resample_log(self.t, values, dt, antialias=antialias, collapse_holds=0)
        if "yaw" in names:
            j = names.index("yaw")
            v_new[:, j] = np.angle(np.exp(1j * v_new[:, j]))
        _rewrap_laps(names, v_new, laps)
        return _from_table(dict(zip(["t"] + names, [t_new] + list(v_new.T), strict=True)),
                           name=self.name, allow_large=self.allow_large)


def _unwrap_laps(names: list[str], values: np.ndarray) -> np.ndarray | None:
    """Make a ``lap_distance`` column (in ``values``, in place) cumulative before resampling:
    interpolating across the drop at a lap's start would invent a lap running backwards.
    Returns the cumulative distances at which laps started (to wrap back), or None."""
    if "lap_distance" not in names:
        return None
    j = names.index("lap_distance")
    d = values[:, j].copy()
    # a new lap: the distance falls by more than half of where it was (not a log's jitter)
    drops = np.flatnonzero(d[1:] < 0.5 * d[:-1]) + 1
    # a value between the lap's end and the next start (an interpolating logger): the lap's
    # end held there
    if drops.size > 1:
        for i in drops[np.append(np.diff(drops) == 1, False)]:
            d[i] = d[i - 1]
        drops = np.flatnonzero(d[1:] < 0.5 * d[:-1]) + 1
    offset = np.zeros_like(d)
    starts = [0.0]
    for i in drops:
        # the step across the line is taken as long as the one before it
        step = d[i - 1] - d[i - 2] if i >= 2 else 0.0
        offset[i:] += d[i - 1] + max(step, 0.0) - d[i]
        starts.append(float(offset[i]))
    values[:, j] = d + offset
    return np.asarray(starts)


def _rewrap_laps(names: list[str], values: np.ndarray, starts: np.ndarray | None) -> None:
    """Undo :func:`_unwrap_laps` on resampled ``values`` (in place), and keep the pedals in
    0..1 where the anti-alias filter overshot a step."""
    for key in ("throttle", "brake"):
        if key in names:
            j = names.index(key)
            np.clip(values[:, j], 0.0, 1.0, out=values[:, j])
    if starts is None:
        return
    j = names.index("lap_distance")
    c = values[:, j]
    # the lap a sample is on: the last start at or before it (a lap start is kept whole)
    base = np.zeros_like(c)
    for s0 in starts[1:]:
        base[c >= s0 - 1e-9] = s0
    values[:, j] = np.maximum(c - base, 0.0)


def _from_table(table: Mapping[str, np.ndarray], *, name: str, allow_large: bool) -> Trajectory:
    kw = {}
    for key, names in OPTIONAL_COLUMNS.items():
        if all(nm in table for nm in names):
            kw[key] = table[names[0]] if len(names) == 1 else np.column_stack(
                [table[nm] for nm in names])
    return Trajectory(table["t"], np.column_stack([table[c] for c in CHANNELS[:3]]),
                      np.column_stack([table[c] for c in CHANNELS[3:]]), name=name,
                      allow_large=allow_large, **kw)
