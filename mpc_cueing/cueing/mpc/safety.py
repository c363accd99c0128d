"""The MPC's safety checks and fallbacks: whether a move may be applied as it is, what is
applied instead, and what when no solution may be.

A solution's first move is applied as it is when the platform's safety projection would leave
it essentially unchanged (:meth:`MotionSafety.check`) and the safety layer's own braking could
still stop the platform from where it leads (:meth:`MotionSafety.stoppable`); otherwise the move
the layer makes of it (:meth:`MotionSafety.made_safe`), so that the controller does not leave
its corrections to the platform. After a failed solve the previous plan's next move is applied
while it is admissible, else the safe washout (:meth:`MotionSafety.washout_acceleration`): every
DOF decelerates in proportion to its velocity, at the layer's braking limits, so the path does
not bend; then a critically damped return to neutral.

The braking these checks assume is the layer's (:func:`~mpc_cueing.platforms.safety.braking_limits`,
:func:`~mpc_cueing.platforms.safety.braking_samples`): a faster braking than the layer's lets
moves through that the layer then has to change.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...platforms.safety import braking_limits, braking_samples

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
            self._half_inv_bmax = np.where(np.isfinite(self.brake_max) & (self.brake_max > 0),
                                           0.5 / self.brake_max, 0.0)
        self._omega_w = 2 * math.pi * float(washout_frequency)

    def admissible(self, cmd: PlatformCommand, state: PlatformState) -> bool:
        """Whether ``cmd`` may be applied from ``state``: the safety projection leaves it
        essentially unchanged (:meth:`check`) and the washout can stop the platform from where
        it leads (:meth:`stoppable`). One leg-kinematics call serves both (the start, the
        command and the braking poses): it is most of their cost, and they run every step.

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
        brake = self.braking_poses(cmd)
        lengths = None
        if self.platform.actuator_limits is not None:
            lengths = np.atleast_2d(self.platform.inverse_kinematics(
                np.vstack([state.pose, cmd.pose, brake])))
        return (self.check(cmd, state, None if lengths is None else lengths[:2])
                and self.stoppable(cmd, brake, None if lengths is None else lengths[2:]))

    def made_safe(self, cmd: PlatformCommand, state: PlatformState) -> PlatformCommand:
        """``cmd`` itself when it is admissible (:meth:`admissible`), else the move the
        platform's safety layer makes of it (:meth:`~mpc_cueing.platforms.base.Platform.project`:
        the acceleration nearest to the command's from which the layer can still brake to a stop
        within every limit).

        The QP holds the strokes through a linearisation and does not model the braking that
        must stay possible after the move, so near the strokes a first move can ask a little more
        than the layer allows. Applying the layer's move here keeps the plan the QP solved for
        (the next solve starts from where the move led) instead of dropping it for the washout,
        and keeps the controller's output within the limits it knows; the controller counts these
        moves (``projected_moves`` in its diagnostics).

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
        lengths : ndarray, shape (2, na), optional
            The leg lengths at ``state.pose`` and ``cmd.pose`` (m), when known.

        Returns
        -------
        bool
        """
        dofs = self.dofs
        lo, hi = self._pos_lo, self._pos_hi
        p, v = cmd.pose[dofs], cmd.velocity[dofs] if cmd.velocity is not None else None
        ok = bool(np.all((p >= lo) & (p <= hi)))
        if ok and v is not None:
            brake = np.abs(v) * self.dt + v * v * self._half_inv_bmax
            p0 = state.pose[dofs]
            room = np.where(v > 0, hi - p0, p0 - lo)
            ok = bool(np.all((np.abs(v) <= self._vmax) & (brake <= room + 1e-12)))
        if ok and self.platform.actuator_limits is not None:
            if lengths is None:
                lengths = self.platform.inverse_kinematics(np.vstack([state.pose, cmd.pose]))
            ok = self.platform.actuators_ok(lengths[1], lengths[0], self.dt, braking=True)
        if ok:
            return True
        safe, clamps = self.platform.project(cmd, state, self.dt)
        if not clamps:
            return True
        step = np.abs(cmd.pose - state.pose)
        return bool(np.all(np.abs(safe.pose - cmd.pose) <= 0.02 * step + 1e-6))

    def braking_poses(self, cmd: PlatformCommand) -> np.ndarray:
        """The poses of the safety layer's braking from the state ``cmd`` reaches
        (:func:`~mpc_cueing.platforms.safety.braking_samples` at the layer's braking limits).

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
