"""The algorithm's steps, run where the loop can stop waiting for them: a worker thread, so
that a step over its budget does not hold the set-point back, and the one sequence of the
harness (:func:`cueing_step` then :func:`platform_step`, the body of
:func:`mpc_cueing.harness.simulate`'s loop).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..cueing.base import CueingAlgorithm
from ..platforms.base import ActuatorModel, Clamp, Platform, PlatformCommand, PlatformState
from ..signals import Sample

__all__ = ["cueing_step", "platform_step", "StepWorker", "Plan", "fallback_command",
           "stoppable", "brake_command"]


def cueing_step(algorithm: CueingAlgorithm, sample: Sample, preview: np.ndarray | None,
                state: PlatformState) -> PlatformCommand:
    """The algorithm's part of one harness step: ``algorithm.step(sample, preview, state)``.

    Parameters
    ----------
    algorithm : CueingAlgorithm
        The cueing algorithm, reset before its first step.
    sample : Sample
        The vehicle's motion at the head for this step (specific force, m/s^2, and angular
        velocity, rad/s, body frame).
    preview : ndarray, shape (n, 6), optional
        The reference ahead (row 0 is this step), for a previewing algorithm; else None.
    state : PlatformState
        The platform's achieved state before the step.

    Returns
    -------
    PlatformCommand
        The algorithm's command (pose relative to neutral, m and rad, and its derivatives).
    """
    return algorithm.step(sample, preview, state)


def platform_step(platform: Platform, model: ActuatorModel, command: PlatformCommand,
                  state: PlatformState, dt: float
                  ) -> tuple[PlatformCommand, list[Clamp], PlatformState]:
    """The platform's part of one harness step: the safety projection, then the actuators.

    Parameters
    ----------
    platform : Platform
        The rig whose safety projection bounds the command.
    model : ActuatorModel
        The actuator dynamics between the safe command and the achieved state.
    command : PlatformCommand
        The command of this step.
    state : PlatformState
        The achieved state before the step.
    dt : float
        Control step, s.

    Returns
    -------
    safe : PlatformCommand
        The command after the safety projection (inside the DOF and actuator limits).
    clamps : list of Clamp
        What the projection clamped (empty if nothing).
    new_state : PlatformState
        The achieved state after the step.
    """
    safe, clamps = platform.project(command, state, dt)
    return safe, clamps, model.step(safe, dt)


@dataclass
class Plan:
    """The rest of the last plan an algorithm made, to follow when a step overruns.

    Attributes
    ----------
    accelerations : ndarray, shape (N, m)
        The plan's accelerations of the algorithm's DOFs on the control grid, one row per
        step (m/s^2 for translations, rad/s^2 for rotations): the MPC's fine-grid plan.
    dofs : ndarray of int, shape (m,)
        The pose indices (0..5: x, y, z, roll, pitch, yaw) the columns belong to.
    position : int
        Row of the next move; the plan is used up past the last row.
    """

    accelerations: np.ndarray
    dofs: np.ndarray
    position: int

    def next_command(self, state: PlatformState, dt: float) -> PlatformCommand | None:
        """The plan's next move from ``state``, at constant acceleration over the step.

        Advances ``position`` by one.

        Parameters
        ----------
        state : PlatformState
            The achieved state the move starts from.
        dt : float
            Control step, s.

        Returns
        -------
        PlatformCommand or None
            The move (pose, velocity, acceleration), or None when the plan is used up.
        """
        if self.position >= self.accelerations.shape[0]:
            return None
        a = np.zeros(6)
        a[self.dofs] = self.accelerations[self.position]
        self.position += 1
        v = state.velocity + a * dt
        pose = state.pose + state.velocity * dt + 0.5 * a * dt * dt
        return PlatformCommand(pose, v, a)


def stoppable(platform: Platform, command: PlatformCommand, state: PlatformState, dt: float,
              fraction: float = 0.5, samples: int = 8) -> bool:
    """Whether ``command`` may be applied blind, on an overrun: the safety projection from
    ``state`` leaves it unchanged, and braking from it (all DOFs decelerating together at
    ``fraction`` of the acceleration limit of the slowest to stop: a margin, since the
    actuators' own braking bounds may ask for more) keeps the platform inside its DOF limits
    and actuator strokes.

    Parameters
    ----------
    platform : Platform
        The rig.
    command : PlatformCommand
        The move to test (pose relative to neutral, m and rad, and its velocity).
    state : PlatformState
        The achieved state the move starts from.
    dt : float
        Control step, s.
    fraction : float
        Share of the DOF acceleration limits the braking test assumes.
    samples : int
        Poses checked along the braking path, both ends included.

    Returns
    -------
    bool
        True if the move passes the projection unchanged and the braking path stays inside
        the workspace.
    """
    _, clamps = platform.project(command, state, dt)
    if clamps:
        return False
    v = np.zeros(6) if command.velocity is None else np.asarray(command.velocity, float)
    amax = platform.limits.acceleration * fraction
    with np.errstate(divide="ignore", invalid="ignore"):
        times = np.where((amax > 0) & np.isfinite(amax), np.abs(v) / amax, 0.0)
    stop = float(times.max())
    if stop <= 0:
        return bool(platform.in_workspace(command.pose))
    t = np.linspace(0.0, stop, samples)[:, None]
    poses = command.pose + v * t - 0.5 * (v / stop) * t * t
    return bool(np.all(platform.in_workspace(poses)))


def brake_command(platform: Platform, state: PlatformState, dt: float) -> PlatformCommand:
    """One step slowing every DOF toward rest at its acceleration limit.

    A DOF without a finite acceleration limit stops in the one step.

    Parameters
    ----------
    platform : Platform
        The rig; its DOF acceleration limits (m/s^2, rad/s^2) bound the deceleration.
    state : PlatformState
        The achieved state to brake from.
    dt : float
        Control step, s.

    Returns
    -------
    PlatformCommand
        The braking move (pose, velocity, acceleration).
    """
    amax = platform.limits.acceleration
    v0 = state.velocity
    dv = np.where(np.isfinite(amax), np.minimum(np.abs(v0), amax * dt), np.abs(v0))
    v1 = v0 - np.sign(v0) * dv
    return PlatformCommand(state.pose + v1 * dt, v1, (v1 - v0) / dt)


def fallback_command(platform: Platform, plan: Plan | None, state: PlatformState,
                     dt: float) -> tuple[PlatformCommand, str, Plan | None]:
    """The move for a step whose algorithm result is not there in time: the previous plan's
    next move, or for an algorithm without a plan the present motion for one more step;
    either only if the platform can still brake inside its limits from it (:func:`stoppable`),
    else a brake.

    Parameters
    ----------
    platform : Platform
        The rig.
    plan : Plan, optional
        The rest of the algorithm's last plan, or None for an algorithm without one.
    state : PlatformState
        The achieved state before the step.
    dt : float
        Control step, s.

    Returns
    -------
    command : PlatformCommand
        The move to apply.
    kind : {"plan", "coast", "brake"}
        Which move it is.
    plan : Plan or None
        The plan to follow at the next overrun; dropped (None) once a move of it fails the
        test.
    """
    if plan is not None:
        cmd = plan.next_command(state, dt)
        if cmd is not None and stoppable(platform, cmd, state, dt):
            return cmd, "plan", plan
        plan = None
    else:
        v = state.velocity
        cmd = PlatformCommand(state.pose + v * dt, v.copy(), np.zeros(6))
        if stoppable(platform, cmd, state, dt):
            return cmd, "coast", None
    return brake_command(platform, state, dt), "brake", plan


def _plan_of(algorithm: CueingAlgorithm) -> Plan | None:
    """The algorithm's remaining plan (:meth:`~mpc_cueing.cueing.base.CueingAlgorithm.
    remaining_plan`), if it keeps one; read after a step, in the thread that ran it."""
    remaining = algorithm.remaining_plan()
    if remaining is None:
        return None
    accelerations, dofs = remaining
    return Plan(np.asarray(accelerations, dtype=float), np.asarray(dofs), 0)


class StepWorker:
    """Runs ``algorithm.step`` in a thread, one step at a time.

    :meth:`submit` hands it a step; :meth:`wait` waits for the result up to a deadline. A
    result that comes too late is dropped (the loop has sent another move meanwhile) and the
    algorithm carries on from the state the loop passes it next.

    Parameters
    ----------
    algorithm : CueingAlgorithm
        The algorithm whose steps the thread runs; the thread starts at construction.
    """

    def __init__(self, algorithm: CueingAlgorithm) -> None:
        self.algorithm = algorithm
        self._cv = threading.Condition()
        self._job: tuple[Sample, Any, PlatformState] | None = None
        self._result: tuple[PlatformCommand, float, Plan | None] | None = None
        self._error: BaseException | None = None
        self._busy = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="mpc-cueing-step", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        """Whether a step is running (a late one included)."""
        with self._cv:
            return self._busy

    def reset(self, sample: Sample, state: PlatformState, timeout: float = 10.0) -> bool:
        """Reset the algorithm (``algorithm.reset``) once the worker is idle.

        Parameters
        ----------
        sample : Sample
            The sample the algorithm's first step will get.
        state : PlatformState
            The platform's achieved state.
        timeout : float
            Longest wait for a running step to finish, s.

        Returns
        -------
        bool
            True if reset; False if the worker stayed busy for ``timeout``.
        """
        with self._cv:
            if not self._cv.wait_for(lambda: not self._busy, timeout):
                return False
            self._result = None
            self.algorithm.reset(sample, state)
            return True

    def submit(self, sample: Sample, preview: np.ndarray | Callable[[], np.ndarray] | None,
               state: PlatformState) -> None:
        """Hand the thread one step; it starts at once.

        Parameters
        ----------
        sample : Sample
            The vehicle's motion for the step.
        preview : ndarray, shape (n, 6), or callable, optional
            The preview window, for a previewing algorithm, or the call that predicts it
            (made in the thread, inside the step's time and budget).
        state : PlatformState
            The achieved state before the step (copied).

        Raises
        ------
        RuntimeError
            If a step is still running.
        """
        with self._cv:
            if self._busy:
                raise RuntimeError("a step is still running")
            self._job = (sample, preview, state.copy())
            self._result = None
            self._busy = True
            self._cv.notify_all()

    def wait(self, deadline: float) -> tuple[PlatformCommand, float, Plan | None] | None:
        """Wait for the step's result up to a deadline.

        Parameters
        ----------
        deadline : float
            Monotonic time (``time.monotonic``, s) to wait until.

        Returns
        -------
        tuple of (PlatformCommand, float, Plan or None) or None
            The command, the step's time in ms and the algorithm's remaining plan, if the
            step finished in time; else None (the result will be dropped when it comes).

        Raises
        ------
        BaseException
            Whatever the algorithm's step raised.
        """
        with self._cv:
            while self._busy:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cv.wait(left)
            if self._error is not None:
                err, self._error = self._error, None
                raise err
            if self._busy:
                return None
            res, self._result = self._result, None
            return res

    def close(self) -> None:
        """Stop the thread (after the step it is running, waiting up to 5 s)."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._job is not None or self._closed)
                if self._closed:
                    return
                assert self._job is not None
                sample, preview, state = self._job
                self._job = None
            t0 = time.perf_counter()
            try:
                if callable(preview):
                    preview = preview()
                cmd = cueing_step(self.algorithm, sample, preview, state)
                out: Any = (cmd, (time.perf_counter() - t0) * 1e3, _plan_of(self.algorithm))
                err = None
            except BaseException as exc:  # handed to the loop, which stops parked
                out, err = None, exc
            with self._cv:
                self._result, self._error = out, err
                self._busy = False
                self._cv.notify_all()
