"""The limits of a platform: workspace and limit checks, and the safety projection.

:class:`SafetyLayer` holds the methods of :class:`~mpc_cueing.platforms.base.Platform` that
read its limits: :meth:`~SafetyLayer.in_workspace`, :meth:`~SafetyLayer.check`,
:meth:`~SafetyLayer.actuator_accelerations`, :meth:`~SafetyLayer.actuators_ok` and the
safety layer itself, :meth:`~SafetyLayer.project` (built on :mod:`.safety`). The platform
supplies the DOFs, the limits and the kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..constants import POSE_NAMES
from .safety import _lacking, integrate, safe_acceleration, tracking_acceleration
from .types import ActuatorLimits, Clamp, DofLimits, PlatformCommand, PlatformState, Violation

__all__ = ["SafetyLayer"]


class SafetyLayer:
    """Limit checks and the safety projection of a platform (a base of
    :class:`~mpc_cueing.platforms.base.Platform`, which provides what is declared here)."""

    limits: DofLimits
    actuator_limits: ActuatorLimits | None
    dof_mask: np.ndarray
    dof_index: np.ndarray

    inverse_kinematics: Callable[[np.ndarray], np.ndarray]
    jacobian: Callable[[np.ndarray], np.ndarray]

    def in_workspace(self, poses: np.ndarray, tol: float = 1e-9,
                     dof_limits: bool = True) -> np.ndarray:
        """Whether each pose (6,) or (N, 6) is inside the actuator strokes (the workspace in
        actuator space) and, with ``dof_limits``, the DOF position limits: a bool or a bool
        array (N,).

        Parameters
        ----------
        poses : ndarray, shape (6,) or (N, 6)
            Poses relative to neutral, m and rad.
        tol : float
            Allowance on every limit, m or rad.
        dof_limits : bool
            Also check the DOF position limits.
        """
        p = np.asarray(poses, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        lim = self.limits.position
        if dof_limits:
            ok = np.all((p >= lim[:, 0] - tol) & (p <= lim[:, 1] + tol), axis=1)
        else:
            ok = np.all((p == 0) | self._mask, axis=1)
        act = self.actuator_limits
        if act is not None:
            ln = self.inverse_kinematics(p)
            ok &= np.all((ln >= act.min_length - tol) & (ln <= act.max_length + tol), axis=1)
        return bool(ok[0]) if single else ok

    def check(self, poses: np.ndarray, velocities: np.ndarray | None = None,
              accelerations: np.ndarray | None = None, tol: float = 1e-9) -> list[Violation]:
        """Every limit a pose history exceeds.

        Checks DOF position, velocity and acceleration limits; actuator lengths; actuator
        speeds ``jacobian(pose) @ velocity``; and, given both derivatives, actuator
        accelerations (:meth:`actuator_accelerations`). A value passes within ``tol``
        (absolute) and a relative ``1e-9`` of a speed limit.

        Parameters
        ----------
        poses : array_like, shape (N, 6) or (6,)
            Poses relative to neutral, m and rad.
        velocities, accelerations : array_like, shape (N, 6), optional
            Their first two time derivatives.
        tol : float
            Absolute allowance on every limit.

        Returns
        -------
        list of Violation
            Ordered by quantity, then sample.
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        vel = None if velocities is None else np.atleast_2d(np.asarray(velocities, float))
        acc = None if accelerations is None else np.atleast_2d(np.asarray(accelerations, float))
        out: list[Violation] = []
        lim = self.limits
        for j, n in enumerate(POSE_NAMES):
            lo, hi = lim.position[j]
            for k in np.flatnonzero((poses[:, j] < lo - tol) | (poses[:, j] > hi + tol)):
                v = poses[k, j]
                out.append(Violation(int(k), n, "position", float(v), float(lo if v < lo else hi)))
            for arr, q, bound in ((vel, "velocity", lim.velocity[j]),
                                  (acc, "acceleration", lim.acceleration[j])):
                if arr is None:
                    continue
                a = arr[:, j]
                for k in np.flatnonzero(np.abs(a) > bound * (1 + 1e-9) + tol):
                    out.append(Violation(int(k), n, q, float(a[k]), float(bound)))
        act = self.actuator_limits
        if act is not None:
            lengths = self.inverse_kinematics(poses)
            for i in range(act.n):
                li = lengths[:, i]
                for k in np.flatnonzero((li < act.min_length[i] - tol)
                                        | (li > act.max_length[i] + tol)):
                    bound = act.min_length[i] if li[k] < act.min_length[i] else act.max_length[i]
                    out.append(Violation(int(k), f"actuator {i + 1}", "length", float(li[k]),
                                         float(bound)))
            if vel is not None:
                jac = self.jacobian(poses)
                ldot = np.einsum("kij,kj->ki", jac, vel)
                bad = np.abs(ldot) > act.max_velocity * (1 + 1e-9) + tol
                for k, i in zip(*np.nonzero(bad), strict=True):
                    out.append(Violation(int(k), f"actuator {i + 1}", "velocity",
                                         float(ldot[k, i]), float(act.max_velocity[i])))
                if acc is not None and np.any(np.isfinite(act.max_acceleration)):
                    # (the curvature term is a central difference: a relative 1e-6 of slack)
                    ldd = self.actuator_accelerations(poses, vel, acc, jac=jac, lengths=lengths)
                    bad = np.abs(ldd) > act.max_acceleration * (1 + 1e-6) + tol
                    for k, i in zip(*np.nonzero(bad), strict=True):
                        out.append(Violation(int(k), f"actuator {i + 1}", "acceleration",
                                             float(ldd[k, i]), float(act.max_acceleration[i])))
        return out

    def actuator_accelerations(self, poses: np.ndarray, velocities: np.ndarray,
                               accelerations: np.ndarray, jac: np.ndarray | None = None,
                               lengths: np.ndarray | None = None) -> np.ndarray:
        """Actuator accelerations ``J(p) a + d^2 l / ds^2 (p + s v)`` (m/s^2) for (N, 6)
        histories -> (N, n): the Jacobian term and the curvature of the actuator lengths
        along the velocity, the latter by a central second difference over a pose step of
        1e-4 (m or rad) along ``v`` (relative accuracy about 1e-7 at 1 m/s).

        ``jac`` (N, n, 6) and ``lengths`` (N, n) at ``poses``, when known, save the work.

        Parameters
        ----------
        poses, velocities, accelerations : ndarray, shape (N, 6)
            Pose history and its first two time derivatives (m, rad and their rates).
        jac : ndarray, shape (N, n, 6), optional
            The Jacobians at ``poses``.
        lengths : ndarray, shape (N, n), optional
            The actuator lengths at ``poses``, m.
        """
        p = np.atleast_2d(np.asarray(poses, dtype=float))
        v = np.atleast_2d(np.asarray(velocities, dtype=float))
        a = np.atleast_2d(np.asarray(accelerations, dtype=float))
        if jac is None:
            jac = self.jacobian(p)
        if lengths is None:
            lengths = self.inverse_kinematics(p)
        out = np.einsum("kij,kj->ki", jac, a)
        speed = np.max(np.abs(v), axis=1)
        # the curvature term is quadratic in the speed: below 1e-9 it is under 1e-17 of the
        # Jacobian's, and the difference step 1e-4 / speed would overflow
        moving = speed > 1e-9
        if np.any(moving):
            h = np.where(moving, 1e-4 / np.where(moving, speed, 1.0), 0.0)[:, None]
            pm, vm, hm = p[moving], v[moving], h[moving]
            both = self.inverse_kinematics(np.vstack([pm + hm * vm, pm - hm * vm]))
            n = pm.shape[0]
            curv = (both[:n] - 2.0 * lengths[moving] + both[n:]) / (hm * hm)
            out[moving] += curv
        return out

    def actuators_ok(self, lengths: np.ndarray, previous: np.ndarray, dt: float,
                     tol: float = 1e-12, braking: bool = False) -> bool:
        """Whether lengths are within stroke and reached from ``previous`` within speed; with
        ``braking``, also whether each actuator can still stop before its stroke end at its
        acceleration limit (the chord speed within the braking bound :meth:`project` uses).

        Parameters
        ----------
        lengths : ndarray, shape (n,)
            Actuator lengths of the step's end, m.
        previous : ndarray, shape (n,)
            Those of its start, m.
        dt : float
            Step, s.
        tol : float
            Allowance on every limit (relative for the speeds).
        braking : bool
            Also require that each actuator can stop before its stroke end.
        """
        act = self.actuator_limits
        if act is None:
            return True
        chord = np.abs(lengths - previous)
        ok = bool(np.all(lengths >= act.min_length - tol)
                  and np.all(lengths <= act.max_length + tol)
                  and np.all(chord <= act.max_velocity * dt + tol))
        if ok and braking and np.any(np.isfinite(act.max_acceleration)):
            speed = (lengths - previous) / dt
            up = _braking_speeds(act.max_length - previous, act.max_acceleration, dt)
            down = _braking_speeds(previous - act.min_length, act.max_acceleration, dt)
            ok = bool(np.all(speed <= up + tol / dt) and np.all(-speed <= down + tol / dt))
        return ok

    def project(self, command: PlatformCommand, state: PlatformState,
                dt: float) -> tuple[PlatformCommand, list[Clamp]]:
        """The safety layer: map any command to the consistent, feasible step that tracks it,
        and report every change the limits made.

        The step is one constant pose acceleration from the state, integrated exactly
        (:mod:`mpc_cueing.platforms.safety`): the tracking acceleration (the command's own
        acceleration plus a critically damped correction of the pose and velocity it would
        miss; exactly the command's when it is consistent) is limited so that the state it
        leads to can still brake to a stop within every limit (DOF position, velocity and
        acceleration, actuator length, speed and acceleration), at every sample. From a
        viable state (neutral at rest, or any state this method produced) the result is
        always viable, so no limit is ever exceeded, whatever the commands.

        Parameters
        ----------
        command : PlatformCommand
            Target pose and velocity at the end of the step, and the acceleration over it (a
            missing acceleration: the change of velocity over the step; a pose alone is
            approached and held, :func:`~mpc_cueing.platforms.safety.approach_acceleration`).
        state : PlatformState
            The state the step starts from: the achieved state, or, when it carries one, its
            ``reference`` (the last safe command a lagging actuator model is tracking). Its
            pose and velocity are used.
        dt : float
            Step, s.

        Returns
        -------
        PlatformCommand
            The safe step: pose and velocity at its end and its constant acceleration, with
            ``pose = p0 + v0 dt + a dt^2 / 2`` and ``velocity = v0 + a dt``. A consistent
            command that needed no change is returned as it is.
        list of Clamp
            Every change the limits made (the tracking of an inconsistent command is not one):
            per DOF, the tracking acceleration requested and the one applied, with the limit
            that bound (``acceleration``, ``velocity``, ``position``, or the actuator or
            braking constraint that stopped the step).
        """
        clamps: list[Clamp] = []
        ref = state.reference if state.reference is not None else state
        p0 = np.asarray(ref.pose, dtype=float)
        v0 = np.asarray(ref.velocity, dtype=float)
        pose = np.array(command.pose, dtype=float)
        vel = None if command.velocity is None else np.array(command.velocity, dtype=float)
        acc = (None if command.acceleration is None
               else np.array(command.acceleration, dtype=float))
        for name, arr in (("position", pose), ("velocity", vel), ("acceleration", acc)):
            if arr is None or np.isfinite(arr).all():
                continue
            for j in np.flatnonzero(~np.isfinite(arr)):
                clamps.append(Clamp(POSE_NAMES[j], name, float(arr[j]), math.nan, math.nan))
        if clamps:
            # a command with a non-finite entry says nothing reliable: hold the pose
            pose, vel, acc = p0.copy(), np.zeros(6), None
        lacks = _lacking(self)
        if lacks is not None:
            for j in np.flatnonzero(lacks & (pose != 0.0)):
                clamps.append(Clamp(POSE_NAMES[j], "position", float(pose[j]), 0.0, 0.0))
        if vel is None:
            # a pose to go to: one outside the position limits is approached at the limit
            lo, hi = self.limits.position[:, 0], self.limits.position[:, 1]
            for j in np.flatnonzero(self._mask & ((pose < lo) | (pose > hi))):
                bound = float(hi[j] if pose[j] > hi[j] else lo[j])
                clamps.append(Clamp(POSE_NAMES[j], "position", float(pose[j]), bound, bound))
            pose = np.clip(pose, lo, hi)
        requested, consistent = tracking_acceleration(p0, v0, pose, vel, acc, dt,
                                                      self.limits.acceleration)
        res = safe_acceleration(self, p0[None], v0[None], requested[None], dt)
        a = res.acceleration[0]
        box, fraction, binding = res.box[0], float(res.fraction[0]), res.binding[0]
        changed = np.abs(a - requested) > 1e-9 * (1.0 + np.abs(requested))
        if lacks is not None:
            changed &= self._mask
        if (consistent and not clamps and vel is not None and acc is not None
                and not changed.any()):
            return PlatformCommand(pose, vel, acc), []
        lim = self.limits
        for j in np.flatnonzero(changed):
            r, lo, hi = float(requested[j]), float(box[j, 0]), float(box[j, 1])
            if r > hi or r < lo:
                bound = hi if r > hi else lo
                amax = float(lim.acceleration[j])
                if abs(bound) >= amax * (1 - 1e-12):
                    what, limit = "acceleration", amax
                elif abs(v0[j] + bound * dt) >= lim.velocity[j] * (1 - 1e-9):
                    what, limit = "velocity", float(lim.velocity[j])
                else:
                    what = "position"
                    limit = float(lim.position[j, 1] if r > hi else lim.position[j, 0])
                if fraction < 1.0:
                    what = f"{what}+{binding}"
            else:
                what, limit = binding or "braking", math.nan
            clamps.append(Clamp(POSE_NAMES[j], what, r, float(a[j]), limit))
        p1, v1 = integrate(p0, v0, a, dt)
        return PlatformCommand(p1, v1, a.copy()), clamps


def _braking_speeds(distance: np.ndarray, amax: np.ndarray, dt: float) -> np.ndarray:
    """Vectorised :func:`_braking_speed` (``inf`` acceleration: ``distance / dt``)."""
    d = np.maximum(distance, 0.0)
    v = 2.0 * d / (dt + np.sqrt(dt * dt + 2.0 * d / amax))
    if not np.isfinite(v).all():
        v = np.where(np.isinf(d), np.inf, v)
    return v * (1.0 - 1e-12)
