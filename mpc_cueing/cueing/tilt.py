"""Tilt coordination's limits: the angle, rate and angular-acceleration limiter of one tilt axis
(:class:`TiltLimiter`), the acceleration bound that keeps the head's tangential specific force
below the perception threshold (:func:`tilt_acceleration_limit`), and the tilt that renders a
sustained specific force (:func:`tilt_target`). Used by the classical washout and the papers'
washouts.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import G
from ..platforms.base import Platform


# ---------------------------------------------------------------------- the algorithm
class TiltLimiter:
    """Angle, rate and acceleration limits of a tilt channel, one axis, with a consistent
    motion: the angle moves with one constant acceleration per step, integrated exactly.

    Per step the rate wanted is the target's own rate (its change over the step) plus the
    remaining error over :data:`TILT_FOLLOW_TIME` (at least four steps); it is (1) at most
    ``rate_limit`` in magnitude, (2) no faster than ``sqrt(2 a |e|)`` toward the remaining
    error ``e`` (so it can stop on the target without overshoot), and (3) within
    ``accel_limit * dt`` of the previous rate. The angle then advances by the mean of the old
    and new rates times ``dt``: angle, rate and acceleration are one trajectory (what the
    platform can perform), and the angle stays in ``+-angle_limit``. ``rate_limit = 0``,
    ``angle_limit = 0`` or ``accel_limit = inf`` mean no such limit.

    Parameters
    ----------
    rate_limit : float
        Largest tilt rate, rad/s (0: none).
    angle_limit : float
        Largest tilt angle, rad (0: none, then pi/2 bounds it).
    dt : float
        Control step, s.
    accel_limit : float
        Largest tilt acceleration, rad/s^2 (inf or 0: none).
    """

    __slots__ = ("vmax", "amax", "acc", "dt", "follow", "angle", "rate", "target")

    def __init__(self, rate_limit: float, angle_limit: float, dt: float,
                 accel_limit: float = math.inf) -> None:
        self.vmax = rate_limit if rate_limit > 0 else math.inf
        self.amax = angle_limit if angle_limit > 0 else math.pi / 2
        self.acc = accel_limit if accel_limit > 0 else math.inf
        self.dt = dt
        self.follow = max(TILT_FOLLOW_TIME, 4.0 * dt)
        self.angle = 0.0
        self.rate = 0.0
        self.target: float | None = None

    def reset(self, angle: float, rate: float = 0.0) -> None:
        """Start from an angle and rate (each clipped into its limit), with no target yet.

        Parameters
        ----------
        angle : float
            Tilt angle, rad.
        rate : float
            Tilt rate, rad/s.
        """
        self.angle = min(max(angle, -self.amax), self.amax)
        self.rate = min(max(rate, -self.vmax), self.vmax)
        self.target = None

    def step(self, target: float) -> tuple[float, float, float]:
        """One step toward a target angle, inside the limits.

        Parameters
        ----------
        target : float
            The tilt angle wanted, rad (clipped into the angle limit); its change from the
            previous step's target is followed as a rate.

        Returns
        -------
        angle : float
            The new angle, rad.
        rate : float
            The new rate, rad/s.
        acceleration : float
            The constant acceleration over the step, rad/s^2.
        """
        dt = self.dt
        target = min(max(target, -self.amax), self.amax)
        ff = 0.0 if self.target is None else (target - self.target) / dt
        self.target = target
        e = target - self.angle
        v = ff + e / self.follow
        v = min(max(v, -self.vmax), self.vmax)
        if math.isfinite(self.acc):
            brake = math.sqrt(2.0 * self.acc * abs(e))
            if v * e > 0 and abs(v) > brake:
                v = math.copysign(brake, v)
            a = self.acc * dt
            v = min(max(v, self.rate - a), self.rate + a)
        new = self.angle + 0.5 * (self.rate + v) * dt
        accel = (v - self.rate) / dt
        if abs(new) > self.amax:
            # (rounding, or no acceleration limit: the guard of the angle limit)
            new = math.copysign(self.amax, new)
            v = 2.0 * (new - self.angle) / dt - self.rate
            accel = (v - self.rate) / dt
        self.angle, self.rate = new, v
        return new, v, accel


#: Time constant (s) with which the tilt limiter closes the remaining error to its target
#: (on top of following the target's own rate): four control steps at 100 Hz, the fastest
#: first-order approach whose discrete steps (the angle advancing by the mean rate) do not
#: ring.
TILT_FOLLOW_TIME = 0.04


#: Specific-force perception threshold (Reid & Nahon 1985, x and y), m/s^2: the tilt's
#: angular acceleration times the head's lever arm is kept below it.
SPECIFIC_FORCE_THRESHOLD = 0.17


def tilt_acceleration_limit(platform: Platform, j: int) -> float:
    """Angular-acceleration bound of the tilt about pose axis ``j`` (3 roll, 4 pitch), rad/s^2.

    Tilting about the platform origin accelerates the head, ``alpha x r``: a false specific
    force. The bound keeps ``alpha |r|`` below the specific-force threshold
    (:data:`SPECIFIC_FORCE_THRESHOLD`, ``r`` the head position), and below half the platform's
    angular acceleration limit; ``inf`` for a head at the origin of an unlimited platform.

    Parameters
    ----------
    platform : Platform
        The platform (its head position and angular acceleration limits).
    j : int
        Pose index of the tilt axis: 3 roll, 4 pitch.

    Returns
    -------
    float
        The bound, rad/s^2.
    """
    r = float(np.linalg.norm(platform.head_position))
    a = SPECIFIC_FORCE_THRESHOLD / r if r > 1e-9 else math.inf
    lim = float(platform.limits.acceleration[j])
    return min(a, 0.5 * lim) if math.isfinite(lim) else a


def tilt_target(f_lp: float, axis: str, max_sin: float = 1.0) -> float:
    """Tilt angle whose gravity component gives a low-passed specific force.

    Pitch ``-asin(f_x / g)``, roll ``asin(f_y / g)`` (mpc_cueing/CONVENTIONS.md signs: a forward cue
    tilts nose up).

    Parameters
    ----------
    f_lp : float
        The low-passed specific force along the axis the tilt serves (x for pitch, y for
        roll), m/s^2.
    axis : {"pitch", "roll"}
        The tilt axis.
    max_sin : float
        The ``asin`` argument is clipped to ``+-max_sin``.

    Returns
    -------
    float
        The tilt angle, rad.
    """
    s = f_lp / G
    if s > max_sin:
        s = max_sin
    elif s < -max_sin:
        s = -max_sin
    return -math.asin(s) if axis == "pitch" else math.asin(s)
