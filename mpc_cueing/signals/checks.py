"""What motion data must be to be used: the error every reader raises, the unit factors, the
plausibility bounds of a sample, and the checks of a log's time unit and gravity.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import CHANNELS, OPTIONAL_COLUMNS, G

#: Multiply a value in g by this to get m/s^2.
G_TO_MS2 = G


#: Multiply a value in degrees (or deg/s) by this to get rad (or rad/s).
DEG_TO_RAD = math.pi / 180.0


#: Default plausibility bounds: a sample beyond these is an error unless explicitly allowed.
MAX_SPECIFIC_FORCE = 100.0  # m/s^2, about 10 g


MAX_ANGULAR_VELOCITY = 20.0  # rad/s


_REQUIRED_COLUMNS = ("t",) + CHANNELS


class TrajectoryError(ValueError):
    """Invalid trajectory data; the message names the file, line, column or field at fault."""


#: The plausible median source step, s: a log sampled slower than 2 Hz carries no motion cue,
#: and one faster than 10 kHz is almost surely in the wrong time unit.
SOURCE_STEP_RANGE = (1e-4, 0.5)


#: How far (in g) the median f_z may sit from +g: the specific force at the head of a vehicle on
#: any drivable slope, with gravity in it and z up (``mpc_cueing/CONVENTIONS.md``).
GRAVITY_TOLERANCE = 0.35


_IMPLAUSIBLE_OVERRIDE = "or pass --allow-implausible (allow_implausible=True) to use it as it is"


def _fmt(x: float) -> str:
    return f"{float(x):.4g}"


def check_time_unit(t: np.ndarray, where: str) -> None:
    """Refuse a time column whose median step is not that of a motion log in seconds.

    Parameters
    ----------
    t : ndarray, shape (N,)
        The time column after ``--time-scale``, s.
    where : str
        Name of the file (or source) for the error message.

    Raises
    ------
    TrajectoryError
        Suggesting the ``--time-scale`` that would make the step plausible.
    """
    steps = np.diff(t)
    steps = steps[steps > 0]
    if steps.size == 0:
        return
    step = float(np.median(steps))
    lo, hi = SOURCE_STEP_RANGE
    if lo <= step <= hi:
        return
    hint = ""
    for scale, unit in ((1e-3, "milliseconds"), (1e-6, "microseconds"), (1e-9, "nanoseconds")):
        if lo <= step * scale <= hi:
            hint = f" (time in {unit}? pass --time-scale {scale:g})"
            break
    if not hint and step < lo:
        hint = " (is --time-scale too small?)"
    raise TrajectoryError(
        f"{where}: the median time step is {_fmt(step)} s, a {_fmt(1 / step)} Hz log lasting "
        f"{_fmt(t[-1] - t[0])} s; expected a step between {lo:g} and {hi:g} s{hint}; "
        + _IMPLAUSIBLE_OVERRIDE)


def check_gravity(f: np.ndarray, where: str) -> None:
    """Refuse specific force that does not carry gravity along +z (``mpc_cueing/CONVENTIONS.md``).

    The median over the log of each component is taken (robust to manoeuvres and spikes): a
    vehicle's f_z stays near +g on any road, so a median f_z near 1 means g units, near 0 a log
    with gravity removed, near -g a z axis pointing down.

    Parameters
    ----------
    f : ndarray, shape (N, 3)
        Specific force f_x, f_y, f_z after unit conversion, m/s^2, body frame.
    where : str
        Name of the file (or source) for the error message.

    Raises
    ------
    TrajectoryError
        Naming the likely mistake and the flag that fixes it.
    """
    med = np.median(f, axis=0)
    fz, norm = float(med[2]), float(np.linalg.norm(med))
    tol = GRAVITY_TOLERANCE
    if abs(fz - G) <= tol * G:
        return
    if abs(fz - 1.0) <= tol:
        why = "about 1: the file looks like it is in g; pass --force-unit g"
    elif abs(fz - G * G) <= tol * G * G:
        why = "about g^2: the file is in m/s^2 already; drop --force-unit g"
    elif abs(fz + G) <= tol * G:
        why = ("about -g: gravity points the wrong way (z axis down, or acceleration with its "
               "sign flipped); flip the axes with --columns f_z=-NAME,...")
    elif norm <= tol * G:
        why = ("about 0: gravity is missing (acceleration, not specific force); pass "
               "--force-is-acceleration to add +g")
    elif abs(norm - G) <= tol * G:
        why = (f"while the median of f is ({_fmt(med[0])}, {_fmt(med[1])}, {_fmt(med[2])}): "
               "gravity lies along another axis, so the axes are not the head's (x forward, "
               "y left, z up); map them with --columns")
    else:
        why = "expected about +g (specific force with gravity)"
    raise TrajectoryError(f"{where}: the median of f_z is {_fmt(fz)} m/s^2, {why}; "
                          + _IMPLAUSIBLE_OVERRIDE)


def _check_groups(where: str, names: set[str]) -> None:
    for group in OPTIONAL_COLUMNS.values():
        present = [nm for nm in group if nm in names]
        if present and len(present) != len(group):
            lacking = [nm for nm in group if nm not in names]
            raise TrajectoryError(f"{where}: column(s) {', '.join(present)} given without "
                                  f"{', '.join(lacking)}: expected all of {', '.join(group)}")
