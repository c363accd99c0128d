"""The MPC's safety checks and fallbacks: whether a move may be applied as it is, what is
applied instead, and what when no solution may be.

A solution's first move is applied as it is when the platform's safety layer would leave it
unchanged (:meth:`MotionSafety.admissible`: the DOF limits, strokes and chord speeds of
:meth:`MotionSafety.check`, the layer's braking within the DOF limits and strokes,
:meth:`MotionSafety.stoppable`, and the legs' speeds and accelerations at the move and along
that braking, :mod:`.leg_acceleration`); otherwise the move the layer makes of it
(:meth:`MotionSafety.made_safe`), so that the controller does not leave its corrections to the
platform (a clamp). After a failed solve the previous plan's next move is applied
while it is admissible, else the safe washout (:meth:`MotionSafety.washout_acceleration`): every
DOF decelerates in proportion to its velocity, at the layer's braking limits, so the path does
not bend; then a critically damped return to neutral.

The braking these checks assume is the layer's
(:func:`~mpc_cueing.platforms.braking.braking_limits`,
:func:`~mpc_cueing.platforms.braking.braking_samples`): a braking faster than the layer's lets
moves through that the layer then has to change.

One file over 500 lines: :class:`MotionSafety`'s exact tests and the conservative tiers
that short-cut them (checked against them in ``tests/test_mpc_safety_fast.py``) are one unit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...platforms.braking import braking_limits, braking_samples
from ...platforms.hexapod import HexapodPlatform
from .leg_acceleration import leg_motion_bound

__all__ = ["MotionSafety"]


class MotionSafety:
    """The admissibility checks and the safe washout of :class:`~.controller.MPCCueing`.

    Parameters
    ----------
    platform : Platform
        Its limits, kinematics and safety projection are what the checks use.
    dt : float
        Control step, s.
    dofs : ndarray of int
        The MPC's DOFs (indices into x, y, z, roll, pitch, yaw).
    washout_frequency : float
        Natural frequency of the critically damped return to neutral, Hz
        (``fallback.washout_frequency``).
    """

    def __init__(self, platform: Platform, dt: float, dofs: np.ndarray,
                 washout_frequency: float) -> None:
        self.platform = platform
        self.dt = dt
        self.dofs = dofs
        lim = platform.limits
        #: acceleration limits of the MPC's DOFs (m/s^2, rad/s^2)
        self.amax = lim.acceleration[dofs]
        #: the safety layer's braking limits, per pose DOF and of the MPC's DOFs (m/s^2,
        #: rad/s^2): the braking every check assumes and the washout applies
        self._layer_brake = braking_limits(platform)
        self.brake_max = self._layer_brake[dofs]
        self._pos_lo = lim.position[dofs, 0]
        self._pos_hi = lim.position[dofs, 1]
        self._vmax = lim.velocity[dofs]
        with np.errstate(divide="ignore"):
            # the braking distance v^2 / (2 a_brake); none without a braking limit
            self._half_inv_brake = np.where(np.isfinite(self.brake_max) & (self.brake_max > 0),
                                            0.5 / self.brake_max, 0.0)
        self._omega_w = 2 * math.pi * float(washout_frequency)
        # the fast path of admissible: all six DOFs (the command's pose is the braking
        # start) and a platform that bounds its legs' motion along a segment
        self._bound = (getattr(platform, "length_change_bound", None)
                       if np.array_equal(dofs, np.arange(6)) else None)
        # (and the second-order bound of the legs' lengths about their chord on a segment)
        self._deviation = (getattr(platform, "chord_deviation_bound", None)
                           if self._bound is not None else None)
        #: the hexapod's per-leg joint radii when the bound is its own (``|t| + r_i`` times
        #: the sum of the angles' magnitudes), for an evaluation in floats without an array
        self._bound_radii = (
            np.sqrt((platform.platform_joints ** 2).sum(axis=1)).tolist()
            if (self._bound is not None and isinstance(platform, HexapodPlatform)
                and type(platform).length_change_bound is HexapodPlatform.length_change_bound)
            else None)
        self._act = act = platform.actuator_limits
        self._own_actuators_ok = type(platform).actuators_ok is Platform.actuators_ok
        if act is not None:
            tol = 1e-12  # (Platform.actuators_ok's default)
            self._len_lo, self._len_hi = act.min_length, act.max_length
            self._len_lo_f, self._len_hi_f = act.min_length.tolist(), act.max_length.tolist()
            self._len_lo_tol, self._len_hi_tol = act.min_length - tol, act.max_length + tol
            self._chord_max = act.max_velocity * dt + tol
            self._act_braking = bool(np.any(np.isfinite(act.max_acceleration)))
            self._tol_dt = tol / dt
        amx = None if act is None else act.max_acceleration
        fl = act is not None and bool(np.all(np.isfinite(amx) & (amx > 0))) and bool(
            np.all(np.isfinite(act.min_length) & np.isfinite(act.max_length)))
        self._act_floats = (None if not fl else tuple(
            x.tolist() for x in (self._len_lo_tol, self._len_hi_tol, self._chord_max,
                                 act.min_length, act.max_length, amx)))
        self._last_pose: np.ndarray | None = None  # (admissible's last command and its legs)
        # the sampled stopping test's points (fractions of the segment, after its start), its
        # lengths' buffer and the strokes doubled (it compares sums of two lengths)
        k = self.SEGMENT_POINTS
        self._segment_steps = (np.arange(1, k + 1, dtype=float) / k)[:, None]
        if act is not None:
            self._segment_lengths = np.empty((k + 1, act.min_length.size))
            self._twice_len_lo, self._twice_len_hi = 2.0 * act.min_length, 2.0 * act.max_length
        self._last_lengths: np.ndarray | None = None
        #: the last projection check made: (command, state, safe move)
        self._projected: tuple[PlatformCommand, PlatformState, PlatformCommand] | None = None
        self._lim_lo_f = lim.position[:, 0].tolist()
        self._lim_hi_f = lim.position[:, 1].tolist()
        with np.errstate(divide="ignore"):
            # 1 / a_brake, 0 without a limit (stop_time's rule; on all six DOFs: the fast path)
            lb = self._layer_brake
            inv = np.where(np.isfinite(lb) & (lb > 0), 1.0 / lb, 0.0)
        self._inv_brake = inv.tolist()
        self._vmax_f = self._vmax.tolist()
        self._half_inv_f = self._half_inv_brake.tolist()
        #: the conservative bound of the legs' speeds and accelerations at the move and along
        #: the braking (None: the layer decides every move the other checks pass)
        self._legs = None if act is None else leg_motion_bound(platform, dt)
        self._chord: float | None = None  # (the last actuator check's max |l1 - l0|, m)
        # (the last braking reach's velocity as floats and its stopping time, s)
        self._reach_v: list[float] | None = None
        self._reach_T = self.dt

    def _dofs_ok(self, p: list[float], v: list[float], p0: list[float]) -> bool:
        """:meth:`check`'s DOF test (position, speed and braking room) on all six DOFs in
        plain floats: the same operations in the same order as the arrays', the same answer
        at a fraction of the calls."""
        dt = self.dt
        for pj, vj, p0j, lo, hi, vm, h in zip(p, v, p0, self._lim_lo_f, self._lim_hi_f,
                                              self._vmax_f, self._half_inv_f, strict=True):
            if not (pj >= lo and pj <= hi):
                return False
            brake = abs(vj) * dt + vj * vj * h
            room = hi - p0j if vj > 0 else p0j - lo
            if not (abs(vj) <= vm and brake <= room + 1e-12):
                return False
        return True

    def _actuators_ok(self, lengths: np.ndarray, previous: np.ndarray) -> bool:
        """:meth:`Platform.actuators_ok` with ``braking=True`` and its default tolerance, in
        plain floats where the limits allow (the same operations in the same order as the
        arrays': the same answer), else with the bounds formed once."""
        if self._act_floats is not None:
            return self._actuators_ok_floats(lengths.tolist(), previous.tolist())
        ok = bool((lengths >= self._len_lo_tol).all() and (lengths <= self._len_hi_tol).all()
                  and (np.abs(lengths - previous) <= self._chord_max).all())
        if ok and self._act_braking:
            speed = (lengths - previous) / self.dt
            dist = np.stack([self._len_hi - previous, previous - self._len_lo])
            np.maximum(dist, 0.0, out=dist)
            dt = self.dt
            v = 2.0 * dist / (dt + np.sqrt(dt * dt + 2.0 * dist / self._act.max_acceleration))
            if not np.isfinite(v).all():
                v = np.where(np.isinf(dist), np.inf, v)
            v *= 1.0 - 1e-12
            ok = bool((speed <= v[0] + self._tol_dt).all()
                      and (-speed <= v[1] + self._tol_dt).all())
        return ok

    def _actuators_ok_floats(self, L: list[float], P: list[float]) -> bool:
        """:meth:`_actuators_ok` leg by leg (finite, positive acceleration limits)."""
        lo_tol, hi_tol, chord_max, lo, hi, amax = self._act_floats
        top = 0.0
        for l_, p_, a, b, c in zip(L, P, lo_tol, hi_tol, chord_max, strict=True):
            d = abs(l_ - p_)
            if not (l_ >= a and l_ <= b and d <= c):
                return False
            if d > top:
                top = d
        self._chord = top
        dt, tol_dt = self.dt, self._tol_dt
        shrink = 1.0 - 1e-12
        for l_, p_, lmin, lmax, am in zip(L, P, lo, hi, amax, strict=True):
            speed = (l_ - p_) / dt
            d = max(lmax - p_, 0.0)
            up = 2.0 * d / (dt + math.sqrt(dt * dt + 2.0 * d / am)) * shrink
            d = max(p_ - lmin, 0.0)
            down = 2.0 * d / (dt + math.sqrt(dt * dt + 2.0 * d / am)) * shrink
            if not (speed <= up + tol_dt and -speed <= down + tol_dt):
                return False
        return True

    #: Allowance (m) on the leg lengths of the fast stopping test for the rounding of the
    #: kinematics: far above it, far below any stroke.
    FAST_MARGIN = 1e-9

    def _braking_reach(self, cmd: PlatformCommand) -> float | None:
        """``h`` (s) such that the braking poses lie on the segment from ``cmd.pose`` to
        ``cmd.pose + h v`` and both ends are within the DOF limits, else None (the segment
        tests cannot decide). The braking poses lie on that segment for ``h = T / 2 + dt / 8``
        (:meth:`braking_poses`: the layer's last step, shorter than ``dt``, ends at most
        ``v dt^2 / (8 T)`` beyond the continuous stop ``p + v T / 2``), and the DOF limits
        hold at all of them when they hold at both ends."""
        if self._bound is None or cmd.velocity is None:
            self._reach_v = None
            return None
        # in plain floats: six numbers each, where numpy's per-call cost is most of the work
        v = cmd.velocity.tolist()
        p = cmd.pose.tolist()
        # the stopping time, over by a relative 1e-12 (the exact one's rounding)
        T = self.dt
        for vj, ij in zip(v, self._inv_brake, strict=True):
            T = max(T, abs(vj) * ij)
        # (the legs' test reads them too)
        self._reach_v, self._reach_T = v, T
        h = (0.5 * T + 0.125 * self.dt) * (1.0 + 1e-12)
        for pj, vj, lo, hi in zip(p, v, self._lim_lo_f, self._lim_hi_f, strict=True):
            e = pj + h * vj
            if not (lo <= pj <= hi and lo <= e <= hi):
                return None
        return h

    def _surely_stoppable(self, cmd: PlatformCommand, length: np.ndarray,
                          h: float | None = None) -> bool:
        """A conservative :meth:`stoppable` without the braking poses' kinematics: True only
        when the exact test passes too. The braking poses lie on a segment within the DOF
        limits (:meth:`_braking_reach`), and every leg stays within the platform's bound of
        its length change along the segment of its length ``length`` at ``p``."""
        if h is None:
            h = self._braking_reach(cmd)
        if h is None:
            return False
        if self._act is None:
            return True
        radii = self._bound_radii
        if radii is None:
            d = (self._bound(cmd.velocity * h) + self.FAST_MARGIN).tolist()
        else:
            # the hexapod's bound |t| + r_i (|e_1| + |e_2| + |e_3|) of the step h v in plain
            # floats (its rounding differs from the arrays' by ulps, far below FAST_MARGIN:
            # conservative still, so admissible decides the same)
            vx, vy, vz, vr, vp, vw = self._reach_v if self._reach_v is not None else \
                cmd.velocity.tolist()
            tx, ty, tz = vx * h, vy * h, vz * h
            tn = math.sqrt(tx * tx + ty * ty + tz * tz) + self.FAST_MARGIN
            ang = abs(vr * h) + abs(vp * h) + abs(vw * h)
            d = [tn + r * ang for r in radii]
        for lj, dj, lo, hi in zip(length.tolist(), d, self._len_lo_f, self._len_hi_f,
                                  strict=True):
            if not (lj - dj >= lo and lj + dj <= hi):
                return False
        return True

    def _chord_stoppable(self, cmd: PlatformCommand, length: np.ndarray,
                         h: float | None = None) -> bool:
        """A conservative :meth:`stoppable` for where :meth:`_surely_stoppable` cannot decide
        (near a stroke end), from the legs' lengths at the braking segment's two ends: along
        the segment every leg stays within the platform's bound of its chord
        (``chord_deviation_bound``, second order), so True only when the exact test passes
        too, at one pose's kinematics."""
        if h is None:
            h = self._braking_reach(cmd)
        if h is None or self._act is None:
            return h is not None
        if self._deviation is None:
            return False
        step = cmd.velocity * h
        end = self.platform.inverse_kinematics(cmd.pose + step)
        dev = self._deviation(step, length, end) + self.FAST_MARGIN
        return bool((np.maximum(length, end) + dev <= self._len_hi).all()
                    and (np.minimum(length, end) - dev >= self._len_lo).all())

    #: Points of the braking segment (after its start) whose leg lengths the sampled
    #: stopping test computes: the bound between two of them is this many times tighter.
    SEGMENT_POINTS = 4

    def _sampled_stoppable(self, cmd: PlatformCommand, length: np.ndarray,
                           h: float | None = None) -> bool:
        """A conservative :meth:`stoppable` for where :meth:`_surely_stoppable` cannot decide
        (near a stroke end): the legs' lengths at :attr:`SEGMENT_POINTS` evenly spaced points
        of the braking segment instead of at every braking pose. Between two neighbouring
        points ``a``, ``b`` a leg moves by at most the bound ``d`` of their sub-segment from
        either, so it stays within ``(l_a + l_b -+ d) / 2``: True only when the exact test
        passes too, at a few poses' kinematics instead of the braking samples and theirs."""
        if h is None:
            h = self._braking_reach(cmd)
        if h is None or self._act is None:
            return h is not None
        v = cmd.velocity
        buf = self._segment_lengths
        buf[0] = length
        buf[1:] = self.platform.inverse_kinematics(cmd.pose + self._segment_steps * (h * v))
        twice_mid = buf[:-1] + buf[1:]
        d = self._bound(v * (h / self.SEGMENT_POINTS)) + self.FAST_MARGIN
        return bool((twice_mid.min(axis=0) - d >= self._twice_len_lo).all()
                    and (twice_mid.max(axis=0) + d <= self._twice_len_hi).all())

    def admissible(self, cmd: PlatformCommand, state: PlatformState) -> bool:
        """Whether ``cmd`` may be applied from ``state``: the safety layer leaves it unchanged
        (:meth:`check` without its allowance: a move the layer would change at all is not
        admissible) and the washout can stop the platform from where it leads
        (:meth:`stoppable`), with the legs' speeds and accelerations within their limits at
        the move and along that braking, as the layer tests them (:meth:`_legs_ok`). One
        leg-kinematics call serves the first two (the start, the command and the braking
        poses): it is most of their cost, and they run every step; the legs' test is a bound
        in a few float operations on almost every move.

        Parameters
        ----------
        cmd : PlatformCommand
            The move to test.
        state : PlatformState
            The achieved state it starts from.

        Returns
        -------
        bool
        """
        if self._act is None:
            return self._check(cmd, state) <= 1 and self.stoppable(cmd)
        if self._bound is None:
            brake = self.braking_poses(cmd)
            lengths = np.atleast_2d(self.platform.inverse_kinematics(
                np.vstack([state.pose, cmd.pose, brake])))
            code = self._check(cmd, state, lengths[:2])
            return (code <= 1 and self.stoppable(cmd, brake, lengths[2:])
                    and (code == 1 or self._legs_ok(cmd, state, lengths[0], lengths[1])))
        # the start and the command first; the braking poses' kinematics only when the
        # conservative test of their segment cannot decide (near a stroke end)
        # one pose at a time (a pose's own kinematics cost a third of a batch of two, with the
        # same numbers); the start is usually the pose of the last command tested
        ik = self.platform.inverse_kinematics
        if self._last_pose is not None and (state.pose == self._last_pose).all():
            l0 = self._last_lengths
        else:
            l0 = ik(state.pose)
        l1 = ik(cmd.pose)
        self._last_pose, self._last_lengths = cmd.pose.copy(), l1
        code = self._check(cmd, state, (l0, l1))
        if code > 1:
            return False
        self._reach_v = None
        h = self._braking_reach(cmd)
        if not (self._surely_stoppable(cmd, l1, h) or self._chord_stoppable(cmd, l1, h)
                or self._sampled_stoppable(cmd, l1, h) or self.stoppable(cmd)):
            return False
        if code == 1:
            return True
        # the legs' bound in floats first (the usual answer), without _legs_ok's call
        legs, v1, chord, a = self._legs, self._reach_v, self._chord, cmd.acceleration
        if (legs is not None and v1 is not None and chord is not None and a is not None
                and state.reference is None
                and legs.surely_fine(a.tolist(), v1, self._reach_T, chord)):
            return True
        return self._legs_ok(cmd, state, l0, l1, v1)

    def _legs_ok(self, cmd: PlatformCommand, state: PlatformState, l0: np.ndarray,
                 l1: np.ndarray, v1: list[float] | None = None) -> bool:
        """Whether the safety layer's leg speed and acceleration tests pass at the move and
        along its braking (:func:`~mpc_cueing.platforms.safety.safe_acceleration`'s
        viability), for a move the other checks passed without asking the layer.

        The conservative bound (:class:`~.leg_acceleration.LegMotionBound`) decides almost
        every move; the layer itself the rest (its projection is kept for
        :meth:`made_safe`). ``l0``, ``l1`` are the leg lengths at ``state.pose`` and
        ``cmd.pose`` (m); ``v1``, when given, ``cmd.velocity`` as floats with
        :meth:`_braking_reach`'s stopping time from it (``_reach_T``)."""
        b = self._legs
        if (b is not None and state.reference is None and cmd.velocity is not None
                and cmd.acceleration is not None):
            chord = self._chord
            if chord is None:
                chord = float(np.abs(np.asarray(l1) - np.asarray(l0)).max(initial=0.0))
            if v1 is None:
                v1 = cmd.velocity.tolist()
                T = b.stop_time(v1)
            else:
                T = self._reach_T
            jac = b.jacobian
            if jac is not None and b.linear_fine(cmd.acceleration.tolist(),
                                                 state.velocity.tolist(), v1, T):
                return True
            if jac is None:
                al = cmd.acceleration.tolist()
                if b.surely_fine(al, v1, T, chord):
                    return True
                # the legs' speeds at the move by a forward difference (one pose's lengths)
                ahead = np.asarray(self.platform.inverse_kinematics(
                    cmd.pose + b.EPS * cmd.velocity)) - l1
                if b.surely_fine(al, v1, T, chord, float(np.abs(ahead).max())):
                    return True
                jac = np.asarray(self.platform.jacobian(cmd.pose), dtype=float)
            if b.surely_fine_at(jac, cmd.acceleration, state.velocity, cmd.velocity):
                return True
        safe, clamps = self.platform.project(cmd, state, self.dt)
        self._projected = (cmd, state, safe)
        return not clamps

    def made_safe(self, cmd: PlatformCommand, state: PlatformState) -> PlatformCommand:
        """``cmd`` itself when it is admissible (:meth:`admissible`), else the move the
        platform's safety layer makes of it (:meth:`~mpc_cueing.platforms.base.Platform.project`:
        the acceleration nearest to the command's from which the layer can still brake to a
        stop within every limit).

        The QP holds the strokes through a linearisation and does not model the braking that
        must stay possible after the move, so near the strokes a first move can ask a little
        more than the layer allows. Applying the layer's move here keeps the plan the QP solved
        for (the next solve starts from where the move led) instead of dropping it for the
        washout, and keeps the controller's output within the limits it knows; the controller
        counts these moves (``projected_moves`` in its diagnostics).

        Parameters
        ----------
        cmd : PlatformCommand
            The move (consistent, as :meth:`~.controller.MPCCueing._command` makes them).
        state : PlatformState
            The achieved state it starts from.

        Returns
        -------
        PlatformCommand
            ``cmd``, or the layer's move (pose, velocity and acceleration consistent).
        """
        if self.admissible(cmd, state):
            return cmd
        last = self._projected
        if last is not None and last[0] is cmd and last[1] is state:
            return last[2]
        return self.platform.project(cmd, state, self.dt)[0]

    def check(self, cmd: PlatformCommand, state: PlatformState,
              lengths: np.ndarray | None = None) -> bool:
        """Whether the platform's safety projection would leave ``cmd`` essentially unchanged.

        A fast test first (DOF position and velocity limits, the braking bound, actuator
        strokes and chord speeds); only a command that fails it is projected, and it passes
        when the projection moves it by at most 2 % of the step's motion plus 1e-6.

        Parameters
        ----------
        cmd : PlatformCommand
            The move to test.
        state : PlatformState
            The achieved state it starts from.
        lengths : ndarray, shape (2, na), or a pair of (na,) arrays, optional
            The leg lengths at ``state.pose`` and ``cmd.pose`` (m), when known.

        Returns
        -------
        bool
        """
        return self._check(cmd, state, lengths) <= 2

    def _check(self, cmd: PlatformCommand, state: PlatformState,
               lengths: np.ndarray | None = None) -> int:
        """:meth:`check` with how it decided: 0 the fast test passed (the layer was not
        asked), 1 the layer leaves the move unchanged, 2 it changes it within the allowance,
        3 the move fails."""
        self._chord = None
        dofs = self.dofs
        lo, hi = self._pos_lo, self._pos_hi
        if self._bound is not None and cmd.velocity is not None:
            # (all six DOFs: the command's own vectors, no gather)
            p, v = cmd.pose, cmd.velocity
            ok = self._dofs_ok(p.tolist(), v.tolist(), state.pose.tolist())
        else:
            p, v = cmd.pose[dofs], cmd.velocity[dofs] if cmd.velocity is not None else None
            ok = bool(np.all((p >= lo) & (p <= hi)))
        if ok and v is not None and self._bound is None:
            brake = np.abs(v) * self.dt + v * v * self._half_inv_brake
            p0 = state.pose[dofs]
            room = np.where(v > 0, hi - p0, p0 - lo)
            ok = bool(np.all((np.abs(v) <= self._vmax) & (brake <= room + 1e-12)))
        if ok and self._act is not None:
            if lengths is None:
                lengths = self.platform.inverse_kinematics(np.vstack([state.pose, cmd.pose]))
            ok = (self._actuators_ok(lengths[1], lengths[0]) if self._own_actuators_ok else
                  self.platform.actuators_ok(lengths[1], lengths[0], self.dt, braking=True))
        if ok:
            return 0
        safe, clamps = self.platform.project(cmd, state, self.dt)
        # made_safe applies this projection when the check rejects the move: not twice
        self._projected = (cmd, state, safe)
        if not clamps:
            return 1
        step = np.abs(cmd.pose - state.pose)
        return 2 if bool(np.all(np.abs(safe.pose - cmd.pose) <= 0.02 * step + 1e-6)) else 3

    def braking_poses(self, cmd: PlatformCommand) -> np.ndarray:
        """The poses of the safety layer's braking from the state ``cmd`` reaches
        (:func:`~mpc_cueing.platforms.braking.braking_samples` at the layer's braking limits).

        Parameters
        ----------
        cmd : PlatformCommand
            The state braking starts from (its pose and velocity).

        Returns
        -------
        ndarray, shape (n, 6)
            One pose per control step until the stop (m, rad); empty (0, 6) at rest.
        """
        dofs = self.dofs
        v0 = np.zeros(6)
        if cmd.velocity is not None:
            v0[dofs] = cmd.velocity[dofs]
        if not np.any(v0):
            return np.zeros((0, 6))
        full = np.zeros(6)
        full[dofs] = cmd.pose[dofs]
        return braking_samples(full[None], v0[None], self._layer_brake, self.dt)[0][0]

    def stoppable(self, cmd: PlatformCommand, poses: np.ndarray | None = None,
                  lengths: np.ndarray | None = None) -> bool:
        """Whether the safety layer's braking (along the path, :meth:`braking_poses`)
        stops the platform from the state ``cmd`` reaches without leaving the DOF position
        limits or the actuator strokes. A solution's first move and the shifted plan are only
        applied while this holds, so the washout can always take over from where they lead.

        Parameters
        ----------
        cmd : PlatformCommand
            The state braking starts from.
        poses : ndarray, shape (n, 6), optional
            The braking poses (:meth:`braking_poses`), when known.
        lengths : ndarray, shape (n, na), optional
            Their leg lengths (m), when known.

        Returns
        -------
        bool
        """
        if poses is None:
            poses = self.braking_poses(cmd)
        if not poses.shape[0]:
            return True
        lim = self.platform.limits.position
        if np.any(poses < lim[:, 0] - 1e-12) or np.any(poses > lim[:, 1] + 1e-12):
            return False
        act = self.platform.actuator_limits
        if act is None:
            return True
        if lengths is None:
            lengths = np.atleast_2d(self.platform.inverse_kinematics(poses))
        return bool(np.all((lengths >= act.min_length) & (lengths <= act.max_length)))

    def fallback(self, state: PlatformState, plan: np.ndarray | None, plan_pos: int,
                 command: Callable[[PlatformState, np.ndarray], PlatformCommand]
                 ) -> tuple[PlatformCommand, bool]:
        """The move applied when no solution may be: the previous plan's next move while it is
        admissible (:meth:`admissible`), else the safe washout.

        Parameters
        ----------
        state : PlatformState
            The achieved state.
        plan : ndarray, shape (H, nd), or None
            The last accepted plan's fine-grid DOF accelerations.
        plan_pos : int
            The index of its next move.
        command : callable
            ``command(state, a)``: the command one step of DOF acceleration ``a`` reaches.

        Returns
        -------
        (PlatformCommand, bool)
            The move, and whether it is the plan's (false: the washout's).
        """
        if plan is not None and plan_pos < plan.shape[0]:
            cmd = command(state, plan[plan_pos])
            if self.admissible(cmd, state):
                return cmd, True
        return self.made_safe(command(state, self.washout_acceleration(state)), state), False

    def braking(self, v: np.ndarray, amax: np.ndarray) -> np.ndarray:
        """Braking along the current direction of motion: every DOF decelerates in proportion
        to its velocity so that all stop together, as fast as the slowest allows.

        The direction matters on a hexapod: the MPC works along the actuator strokes' boundary
        (legs at their end while the DOFs move tangent to it); braking each DOF at its own
        limit bends the path off that boundary and runs a leg past its end, braking along
        the path does not leave the tangent.

        Parameters
        ----------
        v : ndarray, shape (nd,)
            DOF velocities (m/s, rad/s).
        amax : ndarray, shape (nd,)
            DOF acceleration limits (m/s^2, rad/s^2).

        Returns
        -------
        ndarray, shape (nd,)
            The DOF accelerations.
        """
        return -v / self.stop_time(v, amax)

    def stop_time(self, v: np.ndarray, amax: np.ndarray) -> float:
        """Time for the slowest DOF to stop at its limit from ``v``.

        Parameters
        ----------
        v : ndarray, shape (nd,)
            DOF velocities (m/s, rad/s).
        amax : ndarray, shape (nd,)
            DOF acceleration limits (m/s^2, rad/s^2; not finite or 0: no limit).

        Returns
        -------
        float
            The time, s, at least one control step.
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            t_dof = np.where(np.isfinite(amax) & (amax > 0), np.abs(v) / amax, 0.0)
        return max(self.dt, float(t_dof.max(initial=0.0)))

    def washout_acceleration(self, state: PlatformState) -> np.ndarray:
        """The safe washout: stop first (braking along the path, :meth:`braking`), then a
        critically damped return to neutral within the limits.

        Stopping first matters because the washout takes over when a plan has failed, often
        near a limit and moving toward it: a gentle return from there would leave the braking
        to the safety layer, which keeps the position limits by exceeding the acceleration
        limits.

        Parameters
        ----------
        state : PlatformState
            The achieved state.

        Returns
        -------
        ndarray, shape (nd,)
            The DOF accelerations (m/s^2, rad/s^2).
        """
        dofs = self.dofs
        amax = self.platform.limits.acceleration[dofs]
        v = state.velocity[dofs]
        vmax = self.platform.limits.velocity[dofs]
        vscale = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0)
        if np.any(np.abs(v) > 0.02 * vscale):
            return self.braking(v, self.brake_max)
        w = self._omega_w
        a = -w * w * state.pose[dofs] - 2 * w * v
        return np.clip(a, -amax, amax)
