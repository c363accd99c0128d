"""Moves for the property tests of the MPC's stopping tests: a state and a constant-acceleration
command built from fractions of a platform's DOF limits."""

from __future__ import annotations

import numpy as np

from mpc_cueing.platforms.base import Platform, PlatformCommand, PlatformState


def limit_move(platform: Platform, pose_frac: np.ndarray, vel_frac: np.ndarray,
               acc_frac: np.ndarray, dt: float = 0.01) -> tuple[PlatformState, PlatformCommand]:
    """A state at ``pose_frac`` of the DOF position limits moving at ``2 vel_frac`` of the
    velocity limits, and the command one step ``dt`` (s) of ``acc_frac`` of the acceleration
    limits from it. Poses up to the DOF limits (single-DOF extremes are far outside the
    strokes together) and velocities up to twice their limit give many moves near and beyond
    a stroke end."""
    lim = platform.limits
    pose = pose_frac * lim.position[:, 1]
    vel = 2.0 * vel_frac * lim.velocity
    acc = acc_frac * lim.acceleration
    state = PlatformState(pose, vel, np.zeros(6), platform.inverse_kinematics(pose))
    p1 = pose + vel * dt + 0.5 * dt * dt * acc
    return state, PlatformCommand(p1, vel + acc * dt, acc)
