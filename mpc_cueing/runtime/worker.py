"""The algorithm's steps, run where the loop can stop waiting for them: a worker thread, so
that a step over its budget does not hold the set-point back, and the one sequence of the
harness (:func:`cueing_step` then :func:`platform_step`, the body of
:func:`mpc_cueing.harness.simulate`'s loop).
"""

from __future__ import annotations

import threading
import time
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
    """The algorithm's part of one harness step: ``algorithm.step(sample, preview, state)``."""
    return algorithm.step(sample, preview, state)


def platform_step(platform: Platform, model: ActuatorModel, command: PlatformCommand,
                  state: PlatformState, dt: float
                  ) -> tuple[PlatformCommand, list[Clamp], PlatformState]:
    """The platform's part of one harness step: the safety projection of ``command`` from
    ``state``, then the actuator model's step. Returns ``(safe, clamps, new_state)``."""
    safe, clamps = platform.project(command, state, dt)
    return safe, clamps, model.step(safe, dt)


@dataclass
class Plan:
    """The rest of the last plan an algorithm made (the MPC's fine-grid accelerations of its
    DOFs), to follow when a step overruns."""

    accelerations: np.ndarray
    dofs: np.ndarray
    position: int

    def next_command(self, state: PlatformState, dt: float) -> PlatformCommand | None:
        """The plan's next move from ``state`` (constant acceleration over the step), or None
        when the plan is used up."""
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
    and actuator strokes."""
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
    """Slow every DOF toward rest at its acceleration limit, from ``state``."""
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
    else a brake. Returns ``(command, kind, plan)``: ``kind`` is ``plan``, ``coast`` or
    ``brake``; the plan is dropped once a move of it fails the test."""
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
    """The algorithm's remaining plan, if it keeps one (the MPC's ``_plan``: its fine-grid
    DOF accelerations, next one at ``_plan_pos``; read only, after a step, in the thread that
    ran it)."""
    plan = getattr(algorithm, "_plan", None)
    model = getattr(algorithm, "model", None)
    dofs = getattr(model, "dofs", None)
    if plan is None or dofs is None:
        return None
    return Plan(np.array(plan, dtype=float), np.asarray(dofs), int(getattr(algorithm,
                                                                            "_plan_pos", 0)))


class StepWorker:
    """Runs ``algorithm.step`` in a thread, one step at a time.

    :meth:`submit` hands it a step; :meth:`wait` waits for the result up to a deadline. A
    result that comes too late is dropped (the loop has sent another move meanwhile) and the
    algorithm carries on from the state the loop passes it next.
    """

    def __init__(self, algorithm: CueingAlgorithm) -> None:
        self.algorithm = algorithm
        self._cv = threading.Condition()
        self._job: tuple[Sample, np.ndarray | None, PlatformState] | None = None
        self._result: tuple[PlatformCommand, float, Plan | None] | None = None
        self._error: BaseException | None = None
        self._busy = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="mpc-cueing-step", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        with self._cv:
            return self._busy

    def reset(self, sample: Sample, state: PlatformState, timeout: float = 10.0) -> bool:
        """``algorithm.reset`` once the worker is idle; False if it stayed busy."""
        with self._cv:
            if not self._cv.wait_for(lambda: not self._busy, timeout):
                return False
            self._result = None
            self.algorithm.reset(sample, state)
            return True

    def submit(self, sample: Sample, preview: np.ndarray | None, state: PlatformState) -> None:
        with self._cv:
            if self._busy:
                raise RuntimeError("a step is still running")
            self._job = (sample, preview, state.copy())
            self._result = None
            self._busy = True
            self._cv.notify_all()

    def wait(self, deadline: float) -> tuple[PlatformCommand, float, Plan | None] | None:
        """The step's ``(command, solve_ms, plan)`` if it finishes before ``deadline``
        (monotonic s), else None (the result will be dropped)."""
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
                cmd = cueing_step(self.algorithm, sample, preview, state)
                out: Any = (cmd, (time.perf_counter() - t0) * 1e3, _plan_of(self.algorithm))
                err = None
            except BaseException as exc:  # handed to the loop, which stops parked
                out, err = None, exc
            with self._cv:
                self._result, self._error = out, err
                self._busy = False
                self._cv.notify_all()
