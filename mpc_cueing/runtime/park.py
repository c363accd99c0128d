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
    dt : float
        Control step, s.
    fraction : float
        Share of the velocity and acceleration limits the path uses (0 < fraction <= 1).
    tolerance : float
        Below this distance (m, rad) and speed (m/s, rad/s) on every DOF the rig is parked.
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
        """At neutral and at rest (within the tolerance)."""
        return bool(np.all(np.abs(state.pose) <= self.tolerance)
                    and np.all(np.abs(state.velocity) <= self.tolerance))

    def step(self, state: PlatformState) -> PlatformCommand:
        """The next park command from ``state`` (the achieved one, or the safety layer's
        reference for lagging actuators)."""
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
    """The fade-in's weight after ``elapsed`` s of ``duration``: a smoothstep from 0 to 1
    (zero slope at both ends, so the reference the algorithm sees has no kink)."""
    if duration <= 0 or elapsed >= duration:
        return 1.0
    if elapsed <= 0:
        return 0.0
    s = elapsed / duration
    return s * s * (3.0 - 2.0 * s)
