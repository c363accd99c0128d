"""The safety projection, the limit check and the generic actuator models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_cueing.platforms import (
    PlatformCommand,
    PlatformError,
    PlatformState,
    load_platform,
    platform_names,
)

DT = 0.01
LIMITED = [n for n in platform_names() if n != "ideal-6dof"]
PLATFORMS = {n: load_platform(n) for n in platform_names()}


def _scale(p):
    """Per-coordinate command scale: the position limit (1 where unlimited or absent)."""
    s = np.maximum(np.abs(p.limits.position).max(axis=1), 0.0)
    s[~np.isfinite(s) | (s == 0)] = 1.0
    return s


def _commands(p, seed, style, amp, n):
    """A command stream: 'jump' (independent random poses), 'walk' (random walk, fast),
    'sine' (large, fast sines), 'edge' (pinned at and beyond the corners), each with random
    or absent velocity and acceleration fields."""
    rng = np.random.default_rng(seed)
    s = _scale(p)
    t = np.arange(n) * DT
    if style == "jump":
        poses = rng.uniform(-amp, amp, (n, 6)) * s
    elif style == "walk":
        poses = np.cumsum(rng.normal(0, 0.2 * amp, (n, 6)), axis=0) * s
    elif style == "sine":
        f = rng.uniform(0.2, 5.0, 6)
        ph = rng.uniform(0, 2 * np.pi, 6)
        poses = amp * s * np.sin(2 * np.pi * f * t[:, None] + ph)
    else:
        corner = rng.choice([-1.0, 1.0], 6)
        poses = np.tile(amp * corner * s, (n, 1))
        poses[n // 2:] *= -1
    out = []
    for k in range(n):
        kind = rng.integers(3)
        vel = acc = None
        if kind >= 1:
            vel = rng.normal(0, 1, 6) * s
        if kind == 2:
            acc = rng.normal(0, 10, 6) * s
        out.append(PlatformCommand(poses[k], vel, acc))
    return out


def _rollout(p, commands):
    state = p.neutral_state()
    model = p.actuator_model("ideal")
    model.reset(state)
    poses, vels, accs, lengths = [], [], [], []
    for cmd in commands:
        safe, _ = p.project(cmd, state, DT)
        state = model.step(safe, DT)
        poses.append(state.pose)
        vels.append(state.velocity)
        accs.append(state.acceleration)
        lengths.append(state.lengths)
    return np.array(poses), np.array(vels), np.array(accs), np.array(lengths)


@pytest.mark.parametrize("name", platform_names())
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), style=st.sampled_from(["jump", "walk", "sine", "edge"]),
       amp=st.floats(0.1, 3.0))
def test_random_commands_never_violate_limits(name, seed, style, amp):
    """Whatever the commands (poses far outside the workspace, jumps, bogus velocities), the
    projected rollout has no violation of any limit (positions, velocities, accelerations,
    actuator lengths, speeds and accelerations) and is one consistent trajectory; lacking
    DOFs stay at zero."""
    p = PLATFORMS[name]
    poses, vels, accs, lengths = _rollout(p, _commands(p, seed, style, amp, 60))
    violations = p.check(poses, vels, accs)
    assert violations == [], violations[:5]
    _assert_consistent(poses, vels, accs)
    assert np.all(poses[:, ~p.dof_mask] == 0) and np.all(vels[:, ~p.dof_mask] == 0)
    if p.actuator_limits is not None:
        act = p.actuator_limits
        # the chord speed of the actuators (what act_i columns show) is within limits too
        chord = np.diff(np.vstack([p.neutral_state().lengths, lengths]), axis=0) / DT
        assert np.all(np.abs(chord) <= act.max_velocity * (1 + 1e-9) + 1e-9)
        assert np.all(lengths >= act.min_length - 1e-9) and np.all(lengths <= act.max_length
                                                                    + 1e-9)


def _assert_consistent(poses, vels, accs, p0=None, v0=None):
    """One trajectory of constant acceleration per step, integrated exactly from rest at
    neutral (or from ``p0``, ``v0``)."""
    p_prev = np.vstack([np.zeros((1, 6)) if p0 is None else p0[None], poses[:-1]])
    v_prev = np.vstack([np.zeros((1, 6)) if v0 is None else v0[None], vels[:-1]])
    scale = 1.0 + np.abs(poses)
    np.testing.assert_allclose((vels - v_prev) / DT, accs, rtol=1e-9, atol=1e-6)
    np.testing.assert_array_less(np.abs(poses - (p_prev + v_prev * DT + 0.5 * DT * DT * accs)),
                                 1e-10 * scale)


def _feasible(p, n=300):
    """A smooth command well inside every limit, from rest at neutral, consistent: its
    acceleration held over each step and integrated exactly gives its pose and velocity."""
    t = np.arange(n) * DT
    s = _scale(p)
    amp = 0.3 * s * p.dof_mask
    w = np.array([1.1, 0.9, 1.3, 0.7, 1.2, 0.8])
    amp = np.minimum(amp, 0.3 * p.limits.velocity / w)
    amp = np.minimum(amp, 0.3 * p.limits.acceleration / w ** 2)
    if p.actuator_limits is not None:
        jac = np.abs(p.jacobian(np.zeros(6))).sum(axis=0)
        amp = np.minimum(amp, np.where(jac > 0, 0.3 * p.actuator_limits.max_velocity.min()
                                       / (w * np.maximum(jac, 1e-12) * 6), amp))
    acc = 0.5 * amp * w ** 2 * np.cos(w * t[:, None])
    pos, vel = np.zeros((n, 6)), np.zeros((n, 6))
    p0, v0 = np.zeros(6), np.zeros(6)
    for k in range(n):
        p0, v0 = p0 + v0 * DT + 0.5 * DT * DT * acc[k], v0 + acc[k] * DT
        pos[k], vel[k] = p0, v0
    return pos, vel, acc


@pytest.mark.parametrize("name", platform_names())
def test_feasible_command_passes_unchanged(name):
    p = PLATFORMS[name]
    pos, vel, acc = _feasible(p)
    assert p.check(pos, vel, acc) == []
    state = p.neutral_state()
    for k in range(pos.shape[0]):
        cmd = PlatformCommand(pos[k], vel[k], acc[k])
        safe, clamps = p.project(cmd, state, DT)
        assert clamps == []
        np.testing.assert_array_equal(safe.pose, pos[k])
        np.testing.assert_array_equal(safe.velocity, vel[k])
        np.testing.assert_array_equal(safe.acceleration, acc[k])
        state = PlatformState(safe.pose, safe.velocity, safe.acceleration,
                              p.inverse_kinematics(safe.pose))
    # without derivatives, the pose is tracked: one consistent step toward it
    safe, clamps = p.project(PlatformCommand(pos[10]), PlatformState(
        pos[9], vel[9], acc[9], p.inverse_kinematics(pos[9])), DT)
    assert clamps == []
    _assert_consistent(safe.pose[None], safe.velocity[None], safe.acceleration[None],
                       pos[9], vel[9])
    assert np.all(np.abs(safe.pose - pos[10]) <= np.abs(pos[10] - pos[9]) + 1e-15)


@pytest.mark.parametrize("name", LIMITED)
def test_a_smooth_command_is_tracked_closely(name):
    """The continuous derivatives of a smooth command are not one step of constant
    acceleration; the tracking follows it to a small fraction of its motion, without a
    clamp, and the result is consistent."""
    p = PLATFORMS[name]
    pos, vel, acc = _feasible(p)
    t = np.arange(pos.shape[0]) * DT
    amp = np.max(np.abs(pos), axis=0) / 2
    w = np.array([1.1, 0.9, 1.3, 0.7, 1.2, 0.8])
    pos = amp * (1 - np.cos(w * t[:, None]))
    vel, acc = amp * w * np.sin(w * t[:, None]), amp * w * w * np.cos(w * t[:, None])
    state = p.neutral_state()
    out = []
    for k in range(pos.shape[0]):
        safe, clamps = p.project(PlatformCommand(pos[k], vel[k], acc[k]), state, DT)
        assert clamps == []
        state = PlatformState(safe.pose, safe.velocity, safe.acceleration,
                              p.inverse_kinematics(safe.pose))
        out.append((safe.pose, safe.velocity, safe.acceleration))
    poses, vels, accs = (np.array(x) for x in zip(*out, strict=True))
    _assert_consistent(poses, vels, accs)
    assert np.all(np.abs(poses - pos) <= 1e-3 * np.max(np.abs(pos), axis=0) + 1e-12)


def test_projection_reports_what_it_changed():
    p = PLATFORMS["rpz-3dof"]
    state = p.neutral_state()
    cmd = PlatformCommand(np.array([0.1, 0, 0.5, 0, 0, 0.2]))
    safe, clamps = p.project(cmd, state, DT)
    targets = {(c.target, c.quantity) for c in clamps}
    assert ("x", "position") in targets and ("yaw", "position") in targets
    assert any(c.target == "z" for c in clamps)
    assert safe.pose[0] == 0 and safe.pose[5] == 0
    # a huge heave step is limited by the acceleration bound from rest
    assert safe.pose[2] <= 0.5 * p.limits.acceleration[2] * DT * DT * (1 + 1e-12)
    assert safe.acceleration[2] <= p.limits.acceleration[2]
    # non-finite commands are replaced by the current pose
    safe, clamps = p.project(PlatformCommand(np.array([0, 0, np.nan, 0, 0, 0])), state, DT)
    assert np.all(np.isfinite(safe.pose)) and clamps


def test_braking_stops_at_the_position_limit():
    """Driven at full speed toward a limit, the platform decelerates within its acceleration
    limit and stops at the limit without crossing it."""
    p = PLATFORMS["rail-yaw-2dof"]
    state = p.neutral_state()
    target = np.zeros(6)
    target[0] = 5.0
    acc = []
    for _ in range(200):
        safe, _ = p.project(PlatformCommand(target), state, DT)
        acc.append(safe.acceleration[0])
        state = PlatformState(safe.pose, safe.velocity, safe.acceleration,
                              p.inverse_kinematics(safe.pose))
    assert abs(state.pose[0] - 0.6) < 1e-6 and abs(state.velocity[0]) < 1e-3
    assert np.max(np.abs(acc)) <= p.limits.acceleration[0] * (1 + 1e-9)


def test_check_reports_each_limit():
    p = PLATFORMS["hexapod"]
    poses = np.zeros((3, 6))
    poses[1, 0] = 0.7
    vel = np.zeros((3, 6))
    vel[2, 2] = 0.6
    v = p.check(poses, vel)
    kinds = {(x.k, x.target, x.quantity) for x in v}
    assert (1, "x", "position") in kinds
    assert (2, "z", "velocity") in kinds
    assert any(x.quantity == "velocity" and x.target.startswith("actuator") for x in v)
    assert p.check(np.zeros(6)) == []


@pytest.mark.parametrize("kind", ["lag", "rate", "pid"])
@pytest.mark.parametrize("name", ["hexapod", "hexapod-scale", "rpz-3dof", "vehicle-4post"])
def test_lagging_models_in_the_harness_loop(name, kind):
    """As the harness runs them (the achieved state goes back into the projection): the
    lagging models carry the command they track as ``state.reference``, so a feasible command
    stream is not clamped although the platform lags; the achieved motion stays feasible and
    converges to a still target."""
    p = PLATFORMS[name]
    if kind not in p.actuator_models():
        pytest.skip(f"{name} has no {kind} model")
    model = p.actuator_model(kind)
    state = p.neutral_state()
    model.reset(state)
    pos, vel, acc = _feasible(p, 150)
    poses, vels, lags = [], [], []
    for k in range(pos.shape[0]):
        safe, clamps = p.project(PlatformCommand(pos[k], vel[k], acc[k]), state, DT)
        assert clamps == []
        state = model.step(safe, DT)
        assert state.reference is not None
        np.testing.assert_array_equal(state.reference.pose, pos[k])
        lags.append(np.max(np.abs(state.pose - pos[k])))
        poses.append(state.pose)
        vels.append(state.velocity)
    if kind != "rate":  # (the default rates are the limits: a feasible stream passes)
        assert max(lags) > 0  # it does lag
    target = 0.25 * p.limits.position[:, 1] * p.dof_mask
    assert p.in_workspace(target)
    for _ in range(400):
        safe, _ = p.project(PlatformCommand(target), state, DT)
        state = model.step(safe, DT)
        poses.append(state.pose)
        vels.append(state.velocity)
    violations = p.check(np.array(poses), np.array(vels))
    assert violations == [], violations[:3]
    tol = 1e-4 if kind != "pid" else 2e-3
    np.testing.assert_allclose(state.pose, target, atol=tol)
    if kind != "pid":
        np.testing.assert_allclose(state.lengths, p.inverse_kinematics(state.pose), atol=1e-12)


def test_lag_model_is_a_first_order_lag():
    p = PLATFORMS["ideal-6dof"]
    model = p.actuator_model("lag", tau=0.1)
    model.reset(p.neutral_state())
    cmd = PlatformCommand(np.ones(6), np.zeros(6), np.zeros(6))
    for _ in range(10):
        out = model.step(cmd, DT)
    # the lag's velocity jumps at the step; the achieved motion reaches it within a few
    # steps, so it follows the lag closely, later
    np.testing.assert_allclose(out.pose, 1 - math.exp(-0.1 / 0.1), atol=0.06)
    for _ in range(40):
        out = model.step(cmd, DT)
    np.testing.assert_allclose(out.pose, 1 - math.exp(-0.5 / 0.1), atol=3e-3)
    with pytest.raises(PlatformError, match="unknown actuator model"):
        p.actuator_model("magic")
    assert set(PLATFORMS["vehicle-4post"].actuator_models()) == {"ideal", "lag", "rate",
                                                                 "hydraulic"}
    assert "pid" in PLATFORMS["hexapod-scale"].actuator_models()
    assert "dynamics" in PLATFORMS["rail-yaw-2dof"].actuator_models()
