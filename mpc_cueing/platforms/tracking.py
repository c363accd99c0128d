"""Tracking a command: the acceleration of one control step that follows a command's pose and
velocity (:func:`tracking_acceleration`, a critically damped correction of what the
feed-forward alone would miss, :func:`tracking_gains`; a pose-only command is approached,
:func:`approach_acceleration`), and the exact step of constant acceleration
(:func:`integrate`). The first part of the safety layer (:mod:`mpc_cueing.platforms.safety`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["TRACKING_BANDWIDTH", "tracking_gains", "approach_acceleration",
           "tracking_acceleration", "integrate"]

#: Natural frequency (rad/s) of the tracking error's critically damped double pole: stiff
#: enough that a consistent command's small rounding errors and an inconsistent one's velocity
#: steps are absorbed within a few control steps, soft enough that a velocity step does not
#: become a spike of acceleration (an acceleration the head feels).
TRACKING_BANDWIDTH = 30.0


@lru_cache(maxsize=64)
def tracking_gains(dt: float, omega: float = TRACKING_BANDWIDTH) -> tuple[float, float]:
    """Gains ``(k_p, k_v)`` (1/s^2, 1/s) of the tracking correction
    ``delta_a = k_p e_p + k_v e_v`` on the end-of-step errors ``(e_p, e_v)`` left by the
    feed-forward, placing both poles of the error dynamics ``e+ = (A - B K A) e`` of the exact
    double integrator at ``exp(-omega dt)`` (Ackermann's formula)."""
    a = np.array([[1.0, dt], [0.0, 1.0]])
    b = np.array([0.5 * dt * dt, dt])
    r = math.exp(-omega * dt)
    phi = a @ a - 2.0 * r * a + r * r * np.eye(2)
    ctrb = np.column_stack([b, a @ b])
    k_state = np.linalg.solve(ctrb.T, np.array([0.0, 1.0])) @ phi  # K' = [0 1] C^-1 phi(A)
    k = k_state @ np.linalg.inv(a)
    return float(k[0]), float(k[1])


def approach_acceleration(p0: np.ndarray, v0: np.ndarray, pose: np.ndarray,
                          amax: np.ndarray, dt: float,
                          omega: float = TRACKING_BANDWIDTH) -> np.ndarray:
    """The acceleration (6,) of a pose-only command, read as "go there and stop": per DOF,
    the velocity toward the pose is the smaller of ``omega |e| / 2`` (a first-order approach
    near it) and ``sqrt(1.6 amax |e|)`` (braking at 80 % of the acceleration limit far from
    it), reached within a step as far as the acceleration limit allows. A far target is then
    approached at the speed the limits allow and reached without overshoot.

    Parameters
    ----------
    p0, v0 : ndarray, shape (6,) or (B, 6)
        Pose and velocity now, m and rad and their rates.
    pose : ndarray, shape (6,) or (B, 6)
        The commanded pose.
    amax : ndarray, shape (6,)
        Acceleration limits, m/s^2 or rad/s^2.
    dt : float
        Step, s.
    omega : float
        Bandwidth of the approach near the pose, rad/s.
    """
    e = pose - p0
    dist = np.abs(e)
    with np.errstate(invalid="ignore"):
        v_brake = np.where(np.isfinite(amax), np.sqrt(1.6 * amax * dist), np.inf)
    v_des = np.sign(e) * np.minimum(0.5 * omega * dist, v_brake)
    return np.clip((v_des - v0) / dt, -amax, amax)


def tracking_acceleration(p0: np.ndarray, v0: np.ndarray, pose: np.ndarray,
                          velocity: np.ndarray | None, acceleration: np.ndarray | None,
                          dt: float, amax: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """The acceleration (6,) that tracks a command from the state ``(p0, v0)``.

    Parameters
    ----------
    p0, v0 : ndarray (6,)
        The state at the start of the step (pose relative to neutral and its rate).
    pose, velocity, acceleration : ndarray (6,)
        The command: pose and velocity at the end of the step, acceleration over it. Without
        a velocity the pose is approached and held (:func:`approach_acceleration`); a missing
        acceleration is the change of velocity ``(velocity - v0) / dt``.
    dt : float
        Step, s.
    amax : ndarray (6,), optional
        Acceleration limits for the approach of a pose-only command (default: none).

    Returns
    -------
    ndarray (6,)
        Feed-forward plus the critically damped correction (:func:`tracking_gains`).
    bool
        Whether the command was consistent: its acceleration integrated from the state reaches
        its pose and velocity (to rounding), so that it passes unchanged.
    """
    if velocity is None:
        lim = np.full(6, np.inf) if amax is None else amax
        return approach_acceleration(p0, v0, pose, lim, dt), False
    vel = velocity
    acc = (vel - v0) / dt if acceleration is None else acceleration
    e_p = pose - (p0 + v0 * dt + 0.5 * dt * dt * acc)
    e_v = vel - (v0 + dt * acc)
    scale_p = 1e-10 * (1.0 + np.abs(pose))
    scale_v = 1e-10 * (1.0 + np.abs(vel)) + 1e-12 / dt
    if (np.abs(e_p) <= scale_p).all() and (np.abs(e_v) <= scale_v).all():
        return np.array(acc, dtype=float), True
    kp, kv = tracking_gains(float(dt))
    return acc + kp * e_p + kv * e_v, False


def integrate(p0: np.ndarray, v0: np.ndarray, a: np.ndarray,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose and velocity after one step of constant acceleration ``a`` (exact).

    Parameters
    ----------
    p0, v0 : ndarray, shape (..., 6)
        Pose and velocity at the start, m and rad and their rates.
    a : ndarray, shape (..., 6)
        Acceleration over the step, m/s^2 and rad/s^2.
    dt : float
        Step, s.
    """
    return p0 + v0 * dt + (0.5 * dt * dt) * a, v0 + a * dt
