"""Braking along the path, the safety layer's way to a stop (:mod:`mpc_cueing.platforms.safety`):
every DOF decelerates in proportion to its velocity so that all stop together, as fast as the
slowest DOF's braking limit allows (:func:`braking_limits`, :func:`braking_acceleration`), and
the closed-form samples of that braking to the stop (:func:`braking_samples`).
"""

from __future__ import annotations

import math

import numpy as np

from .types import PlatformInterface

__all__ = ["braking_limits", "braking_acceleration", "braking_samples", "braking_path"]


def _stop_time(v: np.ndarray, amax: np.ndarray) -> float:
    """Time (s) the slowest DOF needs to stop at its acceleration limit from ``v``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(np.isfinite(amax) & (amax > 0), np.abs(v) / amax, 0.0)
    return float(t.max(initial=0.0))


def braking_limits(platform: PlatformInterface) -> np.ndarray:
    """Per-DOF deceleration limits (6,) of the braking along the path: the acceleration
    limits, scaled down where the actuators' acceleration limits are smaller than what the
    DOFs at their limits ask of them (at neutral): for each actuator ``i``,
    ``s_i = min(1, amax_act_i / sum_j |J_ij| amax_j)``, and DOF ``j`` brakes at
    ``amax_j min_i s_i`` over the actuators it moves. Braking within these keeps every
    actuator's ``J a`` term within its limit at neutral (the viability check verifies the
    rest).

    Parameters
    ----------
    platform : Platform
        Its DOF and actuator acceleration limits and its Jacobian at neutral.
    """
    cached = getattr(platform, "_braking_limits", None)
    if cached is not None:
        return cached
    amax = np.array(platform.limits.acceleration, dtype=float)
    act = platform.actuator_limits
    out = amax.copy()
    if act is not None and np.any(np.isfinite(act.max_acceleration)):
        jac = np.abs(np.asarray(platform.jacobian(np.zeros(6)), dtype=float))
        fin = np.where(np.isfinite(amax), amax, 0.0)
        need = jac @ fin
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(need > 0, np.minimum(1.0, act.max_acceleration / need), 1.0)
        for j in range(6):
            touch = jac[:, j] > 1e-12
            if touch.any() and np.isfinite(amax[j]):
                out[j] = amax[j] * float(s[touch].min())
    out.setflags(write=False)
    try:
        object.__setattr__(platform, "_braking_limits", out)
    except AttributeError:
        pass
    return out


def braking_acceleration(v: np.ndarray, amax: np.ndarray, dt: float) -> np.ndarray:
    """Braking along the path: ``-v / max(T, dt)`` with ``T`` the slowest DOF's stopping
    time. Every DOF's deceleration is within its limit, the path is a straight line in pose
    space, and the braking from the state it leads to continues it.

    Parameters
    ----------
    v : ndarray, shape (..., 6)
        Velocity now, m/s and rad/s.
    amax : ndarray, shape (6,)
        Deceleration limits (:func:`braking_limits`).
    dt : float
        Step, s.
    """
    return -v / max(_stop_time(v, amax), dt)


def _stop_times(v: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Each DOF's time to stop from ``v`` at its deceleration limit ``amax``, s (0 where the
    DOF has no finite positive limit)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(amax) & (amax > 0), np.abs(v) / amax, 0.0)


def braking_samples(p: np.ndarray, v: np.ndarray, amax: np.ndarray,
                    dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples of braking along the path (:func:`braking_acceleration` applied step after
    step) from states ``(p, v)`` (each (B, 6)) to the stop, excluding the start: poses,
    velocities and accelerations, each (B, M, 6), padded at rest at the stop.

    While the stopping time ``T`` is at least a step the deceleration is the constant
    ``v / T`` (``T`` shrinks by ``dt`` a step), so the samples are closed-form points of one
    parabola; the remainder shorter than a step is one step of ``-v_m / dt``.

    Parameters
    ----------
    p, v : ndarray, shape (B, 6)
        The states braking starts from, m and rad and their rates.
    amax : ndarray, shape (6,)
        Deceleration limits (:func:`braking_limits`).
    dt : float
        Step, s.
    """
    ratio = _stop_times(v, amax)
    if p.shape[0] == 1:
        return _braking_one(p[0], v[0], float(ratio.max()), dt)
    T = ratio.max(axis=1)
    m = np.floor(T / dt).astype(int)
    M = int(m.max(initial=0)) + 1
    safe_T = np.where(T > 0, T, 1.0)[:, None]
    ab = np.where(T[:, None] > 0, -v / safe_T, 0.0)
    i = np.arange(1, M + 1)[None, :]
    t = (np.minimum(i, m[:, None]) * dt)[:, :, None]  # (B, M, 1)
    on = (i <= m[:, None])[:, :, None]
    par_p = p[:, None, :] + t * v[:, None, :] + 0.5 * t * t * ab[:, None, :]
    par_v = v[:, None, :] + t * ab[:, None, :]
    tm = (m * dt)[:, None]
    vm = v + tm * ab
    pm = p + tm * v + 0.5 * tm * tm * ab
    p_stop = pm + 0.5 * dt * vm
    final = (i == m[:, None] + 1)[:, :, None]
    poses = np.where(on, par_p, p_stop[:, None, :])
    vels = np.where(on, par_v, 0.0)
    accs = np.where(on, ab[:, None, :], np.where(final, (-vm / dt)[:, None, :], 0.0))
    return poses, vels, accs


def _braking_one(p: np.ndarray, v: np.ndarray, T: float, dt: float,
                 first: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`braking_samples` of one state (``p``, ``v`` (6,), stopping time ``T``): the
    same operations in the same order on the rows that are not padding (one state has
    none), so the same numbers, without the batch's masks. With ``first`` (a pose, velocity
    and acceleration), that sample is put before them (the safety layer's step)."""
    m = int(math.floor(T / dt))
    ab = -v / T if T > 0 else np.zeros(6)
    t = (np.arange(1, m + 1) * dt)[:, None]
    o = 0 if first is None else 1
    poses = np.empty((1, m + 1 + o, 6))
    vels = np.empty((1, m + 1 + o, 6))
    accs = np.empty((1, m + 1 + o, 6))
    if first is not None:
        poses[0, 0], vels[0, 0], accs[0, 0] = first
    poses[0, o:m + o] = p + t * v + 0.5 * t * t * ab
    vels[0, o:m + o] = v + t * ab
    accs[0, o:m + o] = ab
    if m:
        # (the parabola's last sample is at t = m dt: the same expression, the same numbers)
        vm, pm = vels[0, m + o - 1], poses[0, m + o - 1]
    else:
        tm = m * dt
        vm = v + tm * ab
        pm = p + tm * v + 0.5 * tm * tm * ab
    poses[0, m + o] = pm + 0.5 * dt * vm
    vels[0, m + o] = 0.0
    accs[0, m + o] = -vm / dt
    return poses, vels, accs


def braking_path(p: np.ndarray, v: np.ndarray, a: np.ndarray, amax: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples of one state's braking (:func:`braking_samples` from ``(p, v)``, each
    (6,)) after the sample ``(p, v, a)`` itself: poses, velocities and accelerations, each
    (1, M + 1, 6), the same numbers as that sample stacked before the braking samples.

    Parameters
    ----------
    p, v, a : ndarray, shape (6,)
        The state braking starts from and the acceleration that led to it (SI).
    amax : ndarray, shape (6,)
        Deceleration limits (:func:`braking_limits`).
    dt : float
        Step, s.
    """
    return _braking_one(p, v, float(_stop_times(v, amax).max()), dt, (p, v, a))
