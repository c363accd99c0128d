"""Reference algorithms with no cueing logic: stay at neutral, or replay given poses.

``neutral`` is the floor every cueing algorithm must beat (the score of a motionless simulator);
``replay`` drives the platform through a recorded or designed pose history, to evaluate it in the
harness exactly like any algorithm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..platforms.base import PlatformCommand, PlatformState
from ..signals import Sample
from .base import ConfigError, CueingAlgorithm


class Neutral(CueingAlgorithm):
    """The platform stays at neutral: no motion cues at all."""

    name = "neutral"
    description = "motionless platform (the floor every algorithm must beat)"

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        return {}

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        return PlatformCommand.neutral()


class Replay(CueingAlgorithm):
    """Replay a pose history (N, 6) with its derivatives, one row per step.

    Parameters
    ----------
    platform : Platform
        The platform the poses are for.
    dt : float
        Control step, s (the rows' spacing).
    poses, velocities, accelerations : ndarray, shape (N, 6)
        Pose relative to neutral (m, rad) and its first and second time derivatives. Past the
        last row the last pose is held at rest. Without velocities or accelerations they are
        the numerical derivatives (``numpy.gradient``) of the poses or velocities.

    Raises
    ------
    ConfigError
        If an array is not of shape (N, 6).
    """

    name = "replay"
    description = "replays a given pose history"

    def __init__(self, platform: Any, dt: float, poses: np.ndarray,
                 velocities: np.ndarray | None = None,
                 accelerations: np.ndarray | None = None) -> None:
        super().__init__(platform, dt)
        self.poses = np.asarray(poses, dtype=float)
        if self.poses.ndim != 2 or self.poses.shape[1] != 6:
            raise ConfigError(f"replay: poses must have shape (N, 6), got {self.poses.shape}")
        n = self.poses.shape[0]
        self.velocities = (np.gradient(self.poses, dt, axis=0) if velocities is None
                           else np.asarray(velocities, float))
        self.accelerations = (np.gradient(self.velocities, dt, axis=0) if accelerations is None
                              else np.asarray(accelerations, float))
        for nm in ("velocities", "accelerations"):
            if getattr(self, nm).shape != (n, 6):
                raise ConfigError(f"replay: {nm} must have shape ({n}, 6)")

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        return {}

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        k = sample.k
        if k >= self.poses.shape[0]:
            return PlatformCommand(self.poses[-1], np.zeros(6), np.zeros(6))
        return PlatformCommand(self.poses[k], self.velocities[k], self.accelerations[k])
