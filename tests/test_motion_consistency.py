"""The achieved motion is one trajectory, for every algorithm on every platform.

Input like a 10 Hz phone log of a drive (piecewise-linear manoeuvres, jittered timestamps,
sensor noise, a gap), resampled to 100 Hz by the project's ``Trajectory.resample``. In the
harness's result the velocity is the derivative of the pose and the acceleration that of the
velocity, to the exact integration's own accuracy (one constant acceleration per step), and the
simulated specific force at the head equals the specific force of the pose history computed
independently: the head's world position by finite differences, rotated into the head frame
(no ``alpha x r`` formula involved), compared over 0.1 s means.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.registry import algorithm_names, make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.kinematics import rotation_matrix
from mpc_cueing.platforms import load_platform, platform_names
from mpc_cueing.platforms.safety import random_steps
from mpc_cueing.signals import Trajectory

DT = 0.01


def phone_log(seed: int, duration: float = 12.0, rate: float = 10.0) -> Trajectory:
    """A 10 Hz phone log of a drive resampled to 100 Hz: piecewise-linear longitudinal and
    lateral accelerations and yaw rate (a new segment every 0.5-2 s), timestamps jittered by
    up to 30 % of the period, accelerometer noise 0.3 m/s^2, gyro noise 0.02 rad/s, and a
    gap of 0.7 s with no samples."""
    rng = np.random.default_rng(seed)
    knots = np.cumsum(rng.uniform(0.5, 2.0, 40))
    knots = np.r_[0.0, knots[knots < duration], duration]
    fx_k = rng.uniform(-4.0, 3.0, knots.size)
    fy_k = rng.uniform(-4.0, 4.0, knots.size)
    fx_k[0] = fy_k[0] = 0.0
    period = 1.0 / rate
    t = np.arange(0.0, duration, period)
    t[1:] += rng.uniform(-0.3, 0.3, t.size - 1) * period
    gap = rng.uniform(0.25 * duration, 0.75 * duration - 0.7)
    t = t[(t < gap) | (t > gap + 0.7)]
    fx = np.interp(t, knots, fx_k)
    fy = np.interp(t, knots, fy_k)
    v_x = 8.0 + np.cumsum(np.r_[0.0, np.diff(t)] * fx)
    v_x = np.maximum(v_x, 1.0)
    r = fy / v_x
    f = np.column_stack([fx, fy, np.full(t.size, G)]) + rng.normal(0, 0.3, (t.size, 3))
    omega = np.column_stack([0.02 * fy, -0.01 * fx, r]) + rng.normal(0, 0.02, (t.size, 3))
    attitude = np.column_stack([0.01 * fy, -0.01 * fx, np.cumsum(np.r_[0.0, np.diff(t)] * r)])
    log = Trajectory(t, f, omega, attitude=attitude, heave=0.002 * rng.normal(size=t.size),
                     v_x=v_x, beta=0.02 * np.tanh(fy / 4.0), road=np.zeros((t.size, 4)),
                     name=f"phone-{seed}")
    return log.resample(DT)


@functools.cache
def _log(seed: int, duration: float) -> Trajectory:
    return phone_log(seed, duration)


def pose_history_motion(platform, poses: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """Specific force and angular velocity at the head (N-2, 3 each; samples 1..N-2) of a
    pose history, by central differences: the head's world position and the rotation
    matrices, nothing else."""
    rot = rotation_matrix(poses[:, 3:])
    head = platform.origin_position(poses) + np.einsum("nij,j->ni", rot,
                                                       platform.head_position)
    acc = (head[2:] - 2 * head[1:-1] + head[:-2]) / dt ** 2
    f = np.einsum("nji,nj->ni", rot[1:-1], acc + np.array([0.0, 0.0, G]))
    # omega: R^T dR/dt is skew(omega)
    w = np.einsum("nji,njk->nik", rot[1:-1], (rot[2:] - rot[:-2]) / (2 * dt))
    omega = np.column_stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]])
    return f, omega


def _block_means(x: np.ndarray, n: int = 10) -> np.ndarray:
    m = x.shape[0] // n
    return x[:m * n].reshape(m, n, -1).mean(axis=1)


PAIRS = [(a, p) for a in algorithm_names() for p in platform_names()]


@pytest.mark.parametrize("alg_name,plat_name", PAIRS, ids=[f"{a}-{p}" for a, p in PAIRS])
def test_achieved_motion_is_one_trajectory(alg_name: str, plat_name: str) -> None:
    platform = load_platform(plat_name)
    duration = 3.0 if alg_name == "mpc" else 12.0
    traj = _log(7, duration)
    try:
        alg = make_algorithm(alg_name, platform, DT)
    except ConfigError as exc:
        pytest.skip(f"{alg_name} does not run on {plat_name}: {exc}")
    res = simulate(alg, platform, traj, preview="hold")
    p, v, a = res.pose, res.velocity, res.acceleration
    # exact integration of one acceleration per step, from rest at neutral
    p_prev = np.vstack([np.zeros((1, 6)), p[:-1]])
    v_prev = np.vstack([np.zeros((1, 6)), v[:-1]])
    scale_v = 1e-9 * (1.0 + np.abs(v).max())
    np.testing.assert_allclose((v - v_prev) / DT, a, atol=scale_v / DT)
    resid = p - (p_prev + v_prev * DT + 0.5 * DT * DT * a)
    assert np.abs(resid).max() <= 1e-10 * (1.0 + np.abs(p).max())
    assert res.violations == []
    # the head's motion of the pose history, independently
    f_fd, w_fd = pose_history_motion(platform, p, DT)
    # the second difference at sample k is the mean of the accelerations of the steps on
    # either side of it (k and k + 1): compare with the mean of the harness's forces there;
    # the central difference of the attitude is the rate at k itself
    f_sim = 0.5 * (res.simulated[1:-1, :3] + res.simulated[2:, :3])
    w_sim = res.simulated[1:-1, 3:]
    for sim, fd, name in ((f_sim, f_fd, "f"), (w_sim, w_fd, "omega")):
        spread = np.ptp(res.reference[:, :3] if name == "f" else res.reference[:, 3:], axis=0)
        err = np.abs(_block_means(sim) - _block_means(fd)).max(axis=0)
        assert np.all(err <= 0.01 * spread + 2e-3), (name, err, spread)


@pytest.mark.parametrize("name", platform_names())
@settings(max_examples=2, deadline=None, derandomize=False)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_ten_thousand_random_steps_keep_every_limit(name: str, seed: int) -> None:
    """10^4 steps (100 walks of 100) of large random commands through the safety layer: no
    limit of any kind is exceeded (the 10^6-step run is ``benchmarks/safety_random_steps.py``)."""
    platform = load_platform(name)
    r = random_steps(platform, 100, 100, seed=seed)
    assert r["steps"] == 10_000
    assert r["violations"] == 0, r["by_quantity"]
    if platform.actuator_limits is not None:
        assert r["clamped"] > 0  # the commands did push against the limits
