"""The way home: a park path to neutral inside the platform's limits, and the fade-in that
engages from park.

The park path brings every DOF to rest at neutral with a time-optimal profile (accelerate,
cruise, brake) at a fraction of the platform's velocity and acceleration limits, from
whatever pose and velocity the rig has when the park starts (mid-manoeuvre); a DOF moving
away from neutral (toward its limit) is first stopped with the whole acceleration limit. The
braking law plans with a smaller deceleration than it may use, so the discrete steps never
overshoot. The loop passes every park step through the platform's safety projection too,
which keeps the actuator lengths and speeds inside their limits whatever the DOF profile
asks.
"""

from __future__ import annotations

import math

import numpy as np

from ..platforms.base import Platform, PlatformCommand, PlatformState

__all__ = ["ParkPath", "fade_weight"]

#: Limits used where a platform has none (the ideal platform), m/s, m/s^2 (rad for angles).
_FALLBACK_VELOCITY = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
_FALLBACK_ACCELERATION = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0])


class ParkPath:
    """Steps toward neutral from the achieved state.

    Parameters
    ----------
    platform : Platform
        The rig; its DOF velocity and acceleration limits bound the path (where a limit is
        infinite, a fallback of 0.5 m/s or rad/s and 2 m/s^2 or rad/s^2 stands in).
    dt : float
        Control step, s.
    fraction : float
        Share of the velocity and acceleration limits the path uses (0 < fraction <= 1).
    tolerance : float
        Below this distance (m, rad) and speed (m/s, rad/s) on every DOF the rig is parked.

    Raises
    ------
    ValueError
        If ``fraction`` is not in (0, 1].
    """

    def __init__(self, platform: Platform, dt: float, fraction: float = 0.5,
                 tolerance: float = 1e-6) -> None:
        if not 0 < fraction <= 1:
            raise ValueError(f"park fraction must be in (0, 1], got {fraction}")
        lim = platform.limits
        mask = platform.dof_mask
        self.vmax = np.where(np.isfinite(lim.velocity), lim.velocity,
                             _FALLBACK_VELOCITY) * fraction * mask
        self.brake = np.where(np.isfinite(lim.acceleration), lim.acceleration,
                              _FALLBACK_ACCELERATION) * mask
        self.amax = self.brake * fraction
        self.dt = dt
        self.tolerance = tolerance

    def parked(self, state: PlatformState) -> bool:
        """Whether the rig is at neutral and at rest, within the tolerance on every DOF.

        Parameters
        ----------
        state : PlatformState
            The achieved state (pose relative to neutral, m and rad; velocity, m/s and rad/s).

        Returns
        -------
        bool
            True when every DOF's distance and speed are within ``tolerance``.
        """
        return bool(np.all(np.abs(state.pose) <= self.tolerance)
                    and np.all(np.abs(state.velocity) <= self.tolerance))

    def step(self, state: PlatformState) -> PlatformCommand:
        """The next park command: one step of the accelerate-cruise-brake profile per DOF.

        Parameters
        ----------
        state : PlatformState
            The achieved state; when it carries the safety layer's ``reference`` (lagging
            actuators), the path continues from that reference instead, so that it plans
            from what was commanded.

        Returns
        -------
        PlatformCommand
            Pose (m, rad, relative to neutral), velocity and acceleration of the next step,
            which the loop passes through the platform's safety projection.
        """
        ref = state.reference if state.reference is not None else state
        p0 = np.asarray(ref.pose, float)
        v0 = np.asarray(ref.velocity, float)
        dt = self.dt
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        for j in range(6):
            amax, vmax = float(self.amax[j]), float(self.vmax[j])
            if amax <= 0:
                continue
            e = -p0[j]  # distance to go (neutral is 0)
            # brake with 80 % of the deceleration; cap so one step cannot pass neutral
            v_goal = math.copysign(min(vmax, math.sqrt(2 * 0.8 * amax * abs(e)),
                                       abs(e) / dt), e)
            # speeding up uses the fraction; slowing down (a rig caught moving toward a
            # limit at the cut) may use the whole acceleration limit
            brake = float(self.brake[j])
            up = amax if v0[j] >= 0 else brake  # raising v: faster if v >= 0, slower if not
            down = amax if v0[j] <= 0 else brake
            v1 = min(max(v_goal, v0[j] - down * dt), v0[j] + up * dt)
            vel[j] = v1
            acc[j] = (v1 - v0[j]) / dt
            pose[j] = p0[j] + v1 * dt
        return PlatformCommand(pose, vel, acc)


def fade_weight(elapsed: float, duration: float) -> float:
    """The fade-in's weight: a smoothstep from 0 to 1 over the fade's duration.

    Zero slope at both ends, so the reference the algorithm sees has no kink when the fade
    starts or ends.

    Parameters
    ----------
    elapsed : float
        Time since the fade began, s.
    duration : float
        Length of the fade, s; 0 or less means no fade (weight 1 at once).

    Returns
    -------
    float
        The weight ``3 s^2 - 2 s^3`` of ``s = elapsed / duration``, 0 before the fade and 1
        after it.
    """
    if duration <= 0 or elapsed >= duration:
        return 1.0
    if elapsed <= 0:
        return 0.0
    s = elapsed / duration
    return s * s * (3.0 - 2.0 * s)
