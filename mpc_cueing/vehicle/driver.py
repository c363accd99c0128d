"""Driver model: a speed plan in time, a path-following steering controller and a speed
controller.

A scenario is a path (:mod:`mpc_cueing.vehicle.path`) plus a :class:`SpeedPlan`: the distance
the driver means to have covered, the speed and the acceleration at every instant. Plans come
from a speed profile in time (:meth:`SpeedPlan.from_speed`, e.g. the "accelerate for 80 s, then
brake" of Capustiac et al., *A Human Centered Control Strategy for a Driving Simulator*) or from
speed limits along the path (:func:`plan_speed`: curvature and comfort or grip limits,
traffic-light stops, a quasi-steady-state lap-time plan on a circuit).

The controllers themselves run inside the simulation loop of :mod:`mpc_cueing.vehicle.model`;
this module holds their gains and documents the laws:

* steering (:class:`SteeringGains`): preview feed-forward of the path curvature plus feedback
  of the lateral and course-angle errors of the CG,
  ``delta = L kappa_p + T(v^2 kappa_p) - k_y e_y - k_chi e_chi``, ``kappa_p = kappa(s + v T_p)``.
  ``T(a_y) = alpha_f - alpha_r`` is the driver's internal model of the car, the steady-state
  slip-angle difference of the nonlinear tyres at lateral acceleration ``a_y``
  (:func:`~mpc_cueing.vehicle.model.steady_state_slip_table`; ``K a_y`` in the linear range, so
  the feed-forward is then ``(L + K v^2) kappa_p``). The gains ``k_y = w^2 L' / v^2`` and
  ``k_chi = 2 zeta w L' / v`` (``L' = L + K v^2``) place the poles of the kinematic error
  dynamics at natural frequency ``w`` and damping ``zeta`` at any speed (a linear lane-keeping
  law, e.g. Rajamani, *Vehicle Dynamics and Control*, 2nd ed. 2012, ch. 3; the curvature
  preview is the classical single-point preview driver of MacAdam, 1981);
* speed (:class:`SpeedGains`): feed-forward of the planned acceleration and of the driving
  resistances plus feedback of the speed and distance errors,
  ``F = m (a_p + k_v (v_p - v) + k_s (s_p - s)) + F_aero + F_roll``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..constants import G
from .params import VehicleParams

__all__ = ["SteeringGains", "SpeedGains", "SpeedPlan", "plan_speed", "power_limited_acceleration"]


@dataclass(frozen=True)
class SteeringGains:
    """Gains of the path-following steering controller (see the module docstring).

    Attributes
    ----------
    preview_time : float
        Preview of the curvature feed-forward, s (compensates the steering and the vehicle's
        lateral lag).
    natural_frequency : float
        Natural frequency ``w`` of the lateral-error dynamics, rad/s.
    damping : float
        Damping ratio ``zeta`` of the lateral-error dynamics, -.
    min_speed : float
        Speed below which the gains are evaluated at this speed, m/s.
    """

    preview_time: float = 0.15
    natural_frequency: float = 3.0
    damping: float = 0.9
    min_speed: float = 3.0


@dataclass(frozen=True)
class SpeedGains:
    """Gains of the speed controller.

    Attributes
    ----------
    k_v : float
        Speed-error gain, 1/s.
    k_s : float
        Distance-error gain, 1/s^2.
    """

    k_v: float = 1.2
    k_s: float = 0.36


def _smooth(v: np.ndarray, width: int, passes: int = 2) -> np.ndarray:
    """Moving average of ``width`` samples applied ``passes`` times, ends held."""
    if width <= 1:
        return v
    kernel = np.ones(width) / width
    out = v
    for _ in range(passes):
        pad = width // 2
        padded = np.concatenate([np.full(pad, out[0]), out, np.full(width - 1 - pad, out[-1])])
        out = np.convolve(padded, kernel, mode="valid")
    return out


@dataclass(frozen=True, eq=False)
class SpeedPlan:
    """The driver's intended progress along the path, on a uniform time grid.

    Attributes
    ----------
    dt : float
        Time step of the plan, s.
    s : ndarray, shape (K,)
        Planned distance travelled, m.
    v : ndarray, shape (K,)
        Planned speed, m/s (>= 0).
    a : ndarray, shape (K,)
        Planned acceleration, m/s^2.
    """

    dt: float
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @property
    def duration(self) -> float:
        """Time covered by the plan, s."""
        return self.dt * (self.s.shape[0] - 1)

    @property
    def t(self) -> np.ndarray:
        """Time of each sample, s."""
        return self.dt * np.arange(self.s.shape[0])

    @classmethod
    def from_speed(cls, v: np.ndarray, dt: float, smooth: float = 0.0,
                   s0: float = 0.0) -> SpeedPlan:
        """A plan from a speed history sampled uniformly in time.

        Parameters
        ----------
        v : ndarray, shape (N,)
            Forward speed, m/s (negative values are clipped to 0 after smoothing).
        dt : float
            Sample step of ``v``, s.
        smooth : float
            Width of a moving average applied twice (a triangular kernel of twice that width),
            s: it bounds the jerk, like a real driver's pedal work; 0 leaves ``v`` as given.
        s0 : float
            Distance already covered at the first sample, m.
        """
        v = np.asarray(v, dtype=float)
        v = np.maximum(_smooth(v, int(round(smooth / dt))), 0.0)
        s = s0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
        a = np.gradient(v, dt)
        return cls(dt=dt, s=s, v=v, a=a)

    @classmethod
    def constant(cls, speed: float, duration: float, dt: float = 0.01) -> SpeedPlan:
        """A plan at constant speed.

        Parameters
        ----------
        speed : float
            Forward speed, m/s.
        duration : float
            Length of the plan, s.
        dt : float
            Sample step, s.
        """
        n = int(round(duration / dt)) + 1
        return cls.from_speed(np.full(n, float(speed)), dt)

    def extended(self, duration: float) -> SpeedPlan:
        """This plan continued at its final speed (zero acceleration), or cut.

        Parameters
        ----------
        duration : float
            Length of the result, s.
        """
        n = int(round(duration / self.dt)) + 1
        k = self.s.shape[0]
        if n <= k:
            return SpeedPlan(self.dt, self.s[:n], self.v[:n], self.a[:n])
        extra = self.dt * np.arange(1, n - k + 1)
        return SpeedPlan(self.dt, np.concatenate([self.s, self.s[-1] + self.v[-1] * extra]),
                         np.concatenate([self.v, np.full(n - k, self.v[-1])]),
                         np.concatenate([self.a, np.zeros(n - k)]))


def power_limited_acceleration(params: VehicleParams, a_max: float) -> Callable[[float], float]:
    """The largest forward acceleration as a function of speed.

    At speed ``v`` (m/s) the limit is the smallest of ``a_max`` and what the drive-force and the
    power limits leave after drag and rolling resistance (never below 0.05 m/s^2, so a plan
    always moves on).

    Parameters
    ----------
    params : VehicleParams
        The car (mass, drive force and power, resistances).
    a_max : float
        Comfort or grip limit of the acceleration, m/s^2.

    Returns
    -------
    callable
        ``limit(v) -> float``, m/s^2.
    """
    m = params.mass

    def limit(v: float) -> float:
        f = min(params.max_drive_force, params.max_drive_power / max(v, 1.0))
        f -= params.drag_force(v) + params.rolling_resistance * m * G
        return max(0.05, min(a_max, f / m))

    return limit


def plan_speed(kappa: np.ndarray, ds: float, *, v_max: float | np.ndarray, a_lat: float,
               a_acc: float | Callable[[float], float], a_dec: float,
               stops: Sequence[tuple[float, float]] = (), v_start: float = 0.0,
               v_end: float | None = 0.0, start_dwell: float = 0.0, closed: bool = False,
               combined: bool = False, dt: float = 0.01, smooth: float = 0.5) -> SpeedPlan:
    """A speed plan from limits along a path (forward-backward integration).

    Parameters
    ----------
    kappa : ndarray, shape (M,)
        Path curvature every ``ds`` m, 1/m.
    ds : float
        Arc-length step, m.
    v_max : float or ndarray
        Speed limit (road, traffic), m/s, scalar or per sample.
    a_lat : float
        Largest lateral acceleration the driver accepts, m/s^2 (sets the corner speeds
        ``sqrt(a_lat / |kappa|)``).
    a_acc : float or callable
        Largest forward acceleration, m/s^2, or a function of the speed
        (:func:`power_limited_acceleration`).
    a_dec : float
        Largest deceleration, m/s^2 (positive).
    stops : sequence of (s, dwell)
        Stops at distance ``s`` (m) for ``dwell`` s (traffic lights, junctions).
    v_start, v_end : float
        Speed at the start and (None: free) at the end, m/s.
    start_dwell : float
        Standing time before moving off, s (only with ``v_start = 0``).
    closed : bool
        A circuit: the plan is periodic (computed over three laps, the middle one kept), and
        ``v_start`` is ignored (the car starts at the speed the plan has there: a flying lap).
    combined : bool
        Share the grip between braking/accelerating and cornering (friction circle of radius
        ``a_lat``: ``a_x^2 + a_y^2 <= a_lat^2``), as in a quasi-steady-state lap-time plan.
    dt : float
        Time step of the plan, s.
    smooth : float
        Width of the moving average applied (twice) to the speed history, s.

    Returns
    -------
    SpeedPlan
        Covering the path once (and any dwell), starting at s = 0.
    """
    kappa = np.asarray(kappa, dtype=float)
    m = kappa.shape[0]
    acc = a_acc if callable(a_acc) else (lambda v, _a=float(a_acc): _a)
    reps = 3 if closed else 1
    k_all = np.tile(kappa, reps)
    vlim = np.minimum(np.broadcast_to(np.asarray(v_max, dtype=float), (m,)).copy(),
                      np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-9)))
    vlim = np.tile(vlim, reps)
    stop_idx = []
    for s_stop, _ in stops:
        i = int(round(s_stop / ds))
        if not 0 <= i < m:
            raise ValueError(f"stop at s = {s_stop} m is outside the path (0-{(m - 1) * ds} m)")
        stop_idx.append(i)
        vlim[i] = 0.0
    if not closed:
        vlim[0] = min(vlim[0], v_start)
        if v_end is not None:
            vlim[-1] = min(vlim[-1], v_end)
    ay2 = a_lat * a_lat

    def grip(v: float, k: float) -> float:
        if not combined:
            return 1.0
        ay = v * v * abs(k)
        return math.sqrt(max(0.0, 1.0 - (ay * ay) / ay2)) if ay < a_lat else 0.0

    v = vlim.tolist()
    kl = k_all.tolist()
    n_all = len(v)
    for i in range(n_all - 1):  # forward: acceleration limit
        vi = v[i]
        reach = math.sqrt(vi * vi + 2.0 * ds * max(acc(vi) * grip(vi, kl[i]), 0.02))
        if reach < v[i + 1]:
            v[i + 1] = reach
    for i in range(n_all - 1, 0, -1):  # backward: braking limit
        vi = v[i]
        reach = math.sqrt(vi * vi + 2.0 * ds * max(a_dec * grip(vi, kl[i]), 0.02))
        if reach < v[i - 1]:
            v[i - 1] = reach
    v_s = np.asarray(v[(reps // 2) * m:(reps // 2 + 1) * m]) if closed else np.asarray(v)
    if closed:
        v_s[-1] = v_s[0]
    # time along the path; stops add their dwell
    v_mid = 0.5 * (v_s[1:] + v_s[:-1])
    dt_seg = ds / np.maximum(v_mid, 1e-6)
    t_knots = [0.0]
    s_knots = [0.0]
    v_knots = [float(v_s[0])]
    if start_dwell > 0 and v_s[0] == 0.0:
        t_knots.append(start_dwell)
        s_knots.append(0.0)
        v_knots.append(0.0)
    dwell = {i: d for i, (_, d) in zip(stop_idx, stops, strict=True)}
    t_now = t_knots[-1]
    for i in range(m - 1):
        t_now += float(dt_seg[i])
        t_knots.append(t_now)
        s_knots.append((i + 1) * ds)
        v_knots.append(float(v_s[i + 1]))
        if i + 1 in dwell:
            t_now += dwell[i + 1]
            t_knots.append(t_now)
            s_knots.append((i + 1) * ds)
            v_knots.append(0.0)
    if not closed:
        # hold the final speed for twice the smoothing width, so that a final stop is complete
        t_knots.append(t_knots[-1] + 2.0 * smooth + dt)
        s_knots.append(s_knots[-1])
        v_knots.append(v_knots[-1])
    t_k = np.asarray(t_knots)
    n = int(math.floor(t_k[-1] / dt)) + 1
    tg = dt * np.arange(n)
    vg = np.interp(tg, t_k, np.asarray(v_knots))
    return SpeedPlan.from_speed(vg, dt, smooth=smooth)
