"""A conservative, cheap bound of the legs' speeds and accelerations over a move and the safety
layer's braking after it, so that the MPC's admissibility check
(:meth:`~.safety.MotionSafety.admissible`) tests what the layer tests
(:mod:`mpc_cueing.platforms.safety`: ``J v`` and ``J a`` plus the curvature of the lengths along
``v`` at the move and at every braking sample, and the chord speeds between the samples) without
the kinematics of the braking samples on almost every step.

The bound (:meth:`LegMotionBound.surely_fine`) is True only when the layer's test passes too.
Where it cannot decide, the same bound with the legs' speeds at the move from a forward
difference of their lengths (one pose's kinematics), then with the move's Jacobian
(:meth:`LegMotionBound.surely_fine_at`), then the layer itself decide.

**Hexapod** (leg ``i``: ``l_i = |c_i + t + R(e) p_i|``, ``r = max |p_i|``). Along a pose
direction ``w`` (translation ``w_t``, Euler-angle rates ``w_e``; ``sigma(w) = sum |w_e|``) the
leg vector moves by ``d' = w_t + (dR/ds) p_i``, with ``|d'| <= |w_t| + r sigma(w) =: B(w)``
(each elementary rotation moves a point by at most its angle times its distance from the axis,
``length_change_bound``'s argument), and ``|d''| <= r sigma(w)^2`` (the second derivative of
the product of three elementary rotations has at most ``sigma^2`` in norm). So

    |J_i w| = |u . d'| <= B(w),
    |d^2 l_i / ds^2| = |(|d'|^2 - (u . d')^2) / l + u . d''| <= B(w)^2 / l + r sigma(w)^2,

and the mixed second derivative along ``w`` and ``w'`` is at most
``B(w) B(w') / l + r sigma(w) sigma(w')``. ``l`` is at least ``1 - REACH`` times the shortest
stroke end at every pose the test reads (the start, the move and the braking samples are within
the strokes, checked before; the test requires the step's reach ``B dt`` to be under
``REACH`` of it, less the layer's central-difference step).

**RPZ** (stroke ``s_i = z + [R(roll, pitch) a_i]_z - h_i``, ``r = max |a_i|``): the same with no
``1 / l`` term (the stroke is linear in ``z``). **Linear kinematics** (four-post, rail-yaw: a
constant Jacobian ``J``): ``|J_i w| <= sum_j |J_ij| |w_j|`` and no curvature.

Over the step (constant ``a``; ``v`` between ``v0`` and ``v1`` componentwise) a leg's
acceleration is at most ``A_step = B(|a|) + K(vs)`` with ``vs = max(|v0|, |v1|)`` and
``K(w) = B(w)^2 / l + r sigma(w)^2``; at the braking samples (constant deceleration
``v1 / T``, the stopping time ``T`` at least a step, velocities shrinking from ``v1``) at most
``B(|v1|) / T + K(v1)``. The speed at the move is within ``A_step dt / 2`` of the step's
chord speed ``|l1 - l0| / dt`` (the mean of the speed over the step); along the braking
``J(p(s)) v1`` moves from it by at most ``K(v1) s`` (the mixed second derivative), so the speed
``(1 - s / T) J(p(s)) v1`` stays within the bound :meth:`LegMotionBound.surely_fine` writes out,
the chord speeds between samples are means of it, and the braking's Jacobian term
``J(p(s)) v1 / T`` is also at most ``(g + K(v1) (T + dt)) / T`` with ``g`` the move's speed
bound. The layer's curvature is a central difference over a pose step of
``1e-4`` along ``v``: in exact arithmetic it is the second derivative at a point of that step,
and its rounding is below :attr:`LegMotionBound.ROUNDING` times ``(1 + |l|max) (1 + |v|inf^2)``.
"""

from __future__ import annotations

import math

import numpy as np

from ...platforms.base import Platform
from ...platforms.braking import braking_limits
from ...platforms.hexapod import HexapodPlatform
from ...platforms.railyaw import RailYawPlatform
from ...platforms.rpz import RPZPlatform
from ...platforms.vehicle4post import FourPostPlatform

__all__ = ["LegMotionBound", "leg_motion_bound"]

_sqrt = math.sqrt


class LegMotionBound:
    """The bound of the module docstring for one platform, in plain floats (it runs every
    step of the MPC).

    Parameters
    ----------
    platform : Platform
        A hexapod, an RPZ platform or a platform with a constant Jacobian (four-post,
        rail-yaw), with its own kinematics (:func:`leg_motion_bound` decides).
    dt : float
        Control step, s.
    radius : float
        ``r`` (m): the largest distance of a joint from the platform origin (0 for a
        constant Jacobian).
    inv_length : float
        ``1 / l`` bound (1/m) of the curvature's first term (0 where the lengths are linear in
        the translation).
    weights : ndarray, shape (n, 6), or None
        ``|J|`` of a constant Jacobian (then ``radius`` and ``inv_length`` are 0).
    """

    #: Allowance (m/s^2 per unit of ``(1 + |l|max) (1 + |v|inf^2)``) for the rounding of the
    #: layer's central difference (lengths to a few ulp over a pose step ``1e-4 / |v|inf``):
    #: far above it, far below any limit.
    ROUNDING = 1e-6

    #: The share of the shortest stroke end (a hexapod's leg length) the poses the test
    #: reads may lie below it (they are within one step's reach of poses within the strokes):
    #: its curvature bound is for legs of ``(1 - REACH)`` times that length.
    REACH = 0.02

    def __init__(self, platform: Platform, dt: float, radius: float, inv_length: float,
                 weights: np.ndarray | None = None) -> None:
        act = platform.actuator_limits
        assert act is not None
        self.dt = float(dt)
        self.r = float(radius)
        self.kappa = float(inv_length)
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        self.amax = float(np.min(act.max_acceleration))
        self.vmax = float(np.min(act.max_velocity))
        # per-leg limits where they differ (surely_fine_at compares leg by leg then)
        self._per_leg = None if (np.all(act.max_acceleration == self.amax)
                                 and np.all(act.max_velocity == self.vmax)) else (
            np.asarray(act.max_acceleration, float), np.asarray(act.max_velocity, float))
        lmax = float(np.max(np.maximum(np.abs(act.min_length), np.abs(act.max_length))))
        self._noise = self.ROUNDING * (1.0 + lmax)
        # (twice the lengths' rounding, a few ulp of the longest, generously)
        self._len_round = 1e-14 * (1.0 + lmax)
        # the step's reach under which the lengths stay above 1 / kappa (kappa is for the
        # shortest stroke end less REACH of it; the allowance 1e-3 m covers the layer's
        # central-difference poses)
        self._reach = (self.REACH * float(np.min(act.min_length)) - 1e-3 if self.kappa > 0
                       else math.inf)
        with np.errstate(divide="ignore"):
            lb = braking_limits(platform)
            self._inv_brake = np.where(np.isfinite(lb) & (lb > 0), 1.0 / lb, 0.0).tolist()
        # a DOF with no braking limit may not move: its braking is not bounded by T
        self._free = [i for i, x in enumerate(self._inv_brake) if x == 0.0]
        # (surely_fine's constants, read at once; it is for the B and K forms only)
        self._float_off = self.weights is not None
        #: the constant Jacobian of linear kinematics (None otherwise), for surely_fine_at
        self.jacobian = (None if weights is None else
                         np.asarray(platform.jacobian(np.zeros(6)), dtype=float))
        # (linear_fine's rows: each leg's nonzero Jacobian entries and its limits)
        self._linear = [] if self.jacobian is None else [
            ([(j, float(x)) for j, x in enumerate(row) if x != 0.0], float(am), float(vm))
            for row, am, vm in zip(self.jacobian, act.max_acceleration, act.max_velocity,
                                   strict=True)]
        self._consts = (self.dt, self.r, self.kappa, None, self.amax, self.vmax, self._reach,
                        self._noise)

    def _b(self, w: list[float]) -> float:
        """``B(w)`` for the magnitudes ``w`` (6 floats)."""
        if self.weights is not None:
            return float((self.weights @ np.asarray(w)).max())
        return math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) + self.r * (w[3] + w[4] + w[5])

    def stop_time(self, v: list[float]) -> float:
        """The layer's stopping time from ``v``, at least a step, s.

        Parameters
        ----------
        v : list of float
            The velocity braking starts from (6 floats, SI).
        """
        T = self.dt
        for x, ib in zip(v, self._inv_brake, strict=True):
            T = max(T, abs(x) * ib)
        return T

    #: Time step (s) of the forward difference along ``v1`` that bounds the legs' speeds at
    #: the move (:meth:`surely_fine`'s ``ahead``): its error is at most ``EPS / 2 K(v1)``.
    EPS = 1e-3

    def surely_fine(self, a: list[float], v1: list[float], T: float, chord: float,
                    ahead: float | None = None) -> bool:
        """Whether every leg's speed and acceleration are surely within the limits at the
        move (constant acceleration ``a`` to the velocity ``v1``) and along the layer's
        braking from ``v1``.

        The step's velocities are bounded through ``v1`` and ``a`` (``|v0| <= |v1| + |a| dt``
        componentwise, and ``B``, ``sigma`` are subadditive), so the start's velocity is not
        needed: a few dozen float operations.

        Parameters
        ----------
        a, v1 : list of float
            The move's pose acceleration and its end velocity (6 each, SI).
        T : float
            The layer's stopping time from ``v1``, at least a step (:meth:`stop_time`), s.
        chord : float
            The largest leg length change over the move, ``max |l1 - l0|`` (m).
        ahead : float, optional
            ``max |l(p1 + EPS v1) - l(p1)|`` (m), when known: the legs' speeds at the move
            are then within ``EPS K(v1) / 2`` (and the lengths' rounding) of it over ``EPS``,
            far tighter than the chord's bound.

        Returns
        -------
        bool
            True only when the safety layer's leg speed and acceleration tests pass too.
        """
        if self._float_off:
            return False
        for i in self._free:
            if v1[i] != 0.0:
                return False
        dt, r, kappa, _, amax, vmax, reach, noise0 = self._consts
        ax, ay, az, ar, ap, aw = a
        vx, vy, vz, vr, vp, vw = v1
        ta = _sqrt(ax * ax + ay * ay + az * az)
        sa = abs(ar) + abs(ap) + abs(aw)
        tv = _sqrt(vx * vx + vy * vy + vz * vz)
        sv = abs(vr) + abs(vp) + abs(vw)
        ba = ta + r * sa
        b1 = tv + r * sv
        # the step's velocities: within |v1| + |a| dt
        bs = b1 + dt * ba
        if bs * dt > reach:
            return False
        ss = sv + dt * sa
        k1 = kappa * b1 * b1 + r * sv * sv
        ks = kappa * bs * bs + r * ss * ss
        vinf = (tv if tv > sv else sv) + dt * (ta if ta > sa else sa)
        # the speed at the move: the step's mean speed, plus at most half the step's
        # acceleration bound times the step
        g = chord / dt + 0.5 * dt * (ba + ks)
        if ahead is not None:
            eps = self.EPS
            g2 = ahead / eps + 0.5 * eps * k1 + self._len_round / eps
            if g2 < g:
                g = g2
        # the layer's accelerations: at the move, and at the braking samples, whose
        # Jacobian term is J(p(s)) v1 / T: at most B(v1) / T, and at most the speed bound
        # (g + k1 s) / T with s <= T + dt (T a relative 1e-7 over for its rounding)
        tu = T * 1.0000001
        brake = b1 / T
        by_speed = (g + k1 * (tu + dt)) / T
        if by_speed < brake:
            brake = by_speed
        if (ba if ba > brake else brake) + k1 + noise0 * (1.0 + vinf * vinf) > amax:
            return False
        # along the braking: (1 - s / T) (g + k1 s) at most, on the last (shorter) step
        # (dt / T) (g + k1 (T + dt))
        kt = k1 * tu
        top = g if kt <= g else (g + kt) * (g + kt) / (4.0 * kt)
        last = g + k1 * (tu + dt)
        if T > dt:
            last *= dt / T * 1.0000001
        return (top if top > last else last) + 1e-12 <= vmax

    def linear_fine(self, a: list[float], v0: list[float], v1: list[float],
                    T: float) -> bool:
        """:meth:`surely_fine_at` of linear kinematics (the constant Jacobian), leg by leg in
        plain floats: the legs' accelerations are ``J a`` at the move and ``J v1 / T`` (or
        less) braking, their speeds at most ``|J v1|``, and the layer's curvature is its
        rounding alone.

        Parameters
        ----------
        a, v0, v1 : list of float
            The move's acceleration and its start and end velocities (6 each, SI).
        T : float
            The layer's stopping time from ``v1``, at least a step (:meth:`stop_time`), s.

        Returns
        -------
        bool
            True only when the safety layer's leg speed and acceleration tests pass too.
        """
        vinf = 0.0
        for x, y in zip(v0, v1, strict=True):
            vinf = max(vinf, abs(x), abs(y))
        noise = self._noise * (1.0 + vinf * vinf)
        for terms, amax, vmax in self._linear:
            sv = sa = 0.0
            for j, w in terms:
                sv += w * v1[j]
                sa += w * a[j]
            sv, sa = abs(sv), abs(sa)
            if sv + 1e-12 > vmax or max(sa, sv / T) + noise > amax:
                return False
        return True

    def surely_fine_at(self, jac: np.ndarray, a: np.ndarray, v0: np.ndarray,
                       v1: np.ndarray) -> bool:
        """:meth:`surely_fine` with the legs' exact Jacobian at the move's pose instead of
        its bound ``B``: the speeds ``|J v1|`` and the Jacobian term ``|J a|`` at the move
        exactly, the braking samples' Jacobian terms within ``K(v1) s`` of the move's (the
        mixed second derivative along the braking), for the moves near a leg's limit that
        the pose-independent bound cannot decide.

        Parameters
        ----------
        jac : ndarray, shape (n, 6)
            The legs' Jacobian at the move's pose (the platform's own).
        a, v0, v1 : ndarray, shape (6,)
            The move's acceleration and its start and end velocities (SI).

        Returns
        -------
        bool
            True only when the safety layer's leg speed and acceleration tests pass too.
        """
        dt = self.dt
        w1 = [abs(x) for x in v1.tolist()]
        if self._free and any(w1[i] > 0.0 for i in self._free):
            return False
        ws = [max(abs(x), y) for x, y in zip(v0.tolist(), w1, strict=True)]
        T = dt
        for x, ib in zip(w1, self._inv_brake, strict=True):
            T = max(T, x * ib)
        b1, bs = self._b(w1), self._b(ws)
        if bs * dt > self._reach:
            return False
        s1 = w1[3] + w1[4] + w1[5]
        k1 = self.kappa * b1 * b1 + self.r * s1 * s1
        vinf = max(ws)
        noise = self._noise * (1.0 + vinf * vinf)
        tu = T * 1.0000001
        if self._per_leg is not None:
            amax, vmax = self._per_leg
            sp = np.abs(jac @ v1)
            if bool((np.maximum(np.abs(jac @ a), (sp + k1 * (tu + dt)) / T) + k1 + noise
                     > amax).any()):
                return False
            kt = k1 * tu
            top = np.where(sp >= kt, sp, (sp + kt) ** 2 / (4.0 * max(kt, 1e-300)))
            top = np.maximum(top, min(1.0, dt / T * 1.0000001) * (sp + k1 * (tu + dt)))
            return bool((top + 1e-12 <= vmax).all())
        # (every leg's terms are monotone in |J v1|_i and |J a|_i: their largest decide)
        g = max(map(abs, (jac @ v1).tolist()))
        ja = max(map(abs, (jac @ a).tolist()))
        if max(ja, (g + k1 * (tu + dt)) / T) + k1 + noise > self.amax:
            return False
        kt = k1 * tu
        top = g if kt <= g else (g + kt) * (g + kt) / (4.0 * kt)
        top = max(top, min(1.0, dt / T * 1.0000001) * (g + k1 * (tu + dt)))
        return top + 1e-12 <= self.vmax


def leg_motion_bound(platform: Platform, dt: float) -> LegMotionBound | None:
    """The bound for ``platform`` when its kinematics are ones the module docstring bounds
    (the class's own, not overridden), else None (the MPC then asks the layer every step).

    Parameters
    ----------
    platform : Platform
    dt : float
        Control step, s.
    """
    act = platform.actuator_limits
    if act is None or not (np.all(np.isfinite(act.max_acceleration))
                           and np.all(np.isfinite(act.max_velocity))
                           and np.all(np.isfinite(act.min_length))
                           and np.all(np.isfinite(act.max_length))):
        return None
    cls = type(platform)

    def own(base: type, *names: str) -> bool:
        return isinstance(platform, base) and all(
            getattr(cls, n) is getattr(base, n) for n in names)

    if own(HexapodPlatform, "inverse_kinematics", "leg_vectors", "jacobian",
           "lengths_with_jacobians", "actuator_accelerations"):
        lmin = float(np.min(act.min_length))
        if not lmin > 0:
            return None
        # the platform joints' largest distance from the platform origin
        radius = float(np.max(np.linalg.norm(platform.platform_joints, axis=1)))
        return LegMotionBound(platform, dt, radius,
                              1.0 / ((1.0 - LegMotionBound.REACH) * lmin))
    if own(RPZPlatform, "inverse_kinematics", "jacobian", "actuator_accelerations"):
        radius = float(np.max(np.linalg.norm(platform.attachment_points, axis=1)))
        return LegMotionBound(platform, dt, radius, 0.0)
    for base in (FourPostPlatform, RailYawPlatform):
        if own(base, "inverse_kinematics", "jacobian", "actuator_accelerations"):
            jac = np.abs(np.asarray(platform.jacobian(np.zeros(6)), dtype=float))
            return LegMotionBound(platform, dt, 0.0, 0.0, jac)
    return None
