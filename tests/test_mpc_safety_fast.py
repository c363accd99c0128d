"""The MPC's fast admissibility test against the exact one it short-cuts: the conservative
test of the braking segment (:meth:`MotionSafety._surely_stoppable`) never passes a move the
exact test (the braking poses' leg kinematics, :meth:`MotionSafety.stoppable`) rejects, nor
does the sampled test of that segment (:meth:`MotionSafety._sampled_stoppable`), and
:meth:`MotionSafety.admissible` decides as ``check and stoppable`` and the layer's leg tests do."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_moves import limit_move as _move

from mpc_cueing.cueing.mpc.safety import MotionSafety
from mpc_cueing.platforms import load_platform


@pytest.fixture(scope="module")
def hexapod_safety():
    platform = load_platform("hexapod")
    return platform, MotionSafety(platform, 0.01, np.arange(6), 0.2)


unit = st.floats(-1.0, 1.0, allow_nan=False)
vec6 = st.lists(unit, min_size=6, max_size=6).map(np.array)


@settings(max_examples=300, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, scale=st.sampled_from([0.05, 0.3, 0.6, 1.0]))
def test_fast_stopping_test_is_conservative(hexapod_safety, pose, vel, acc, scale):
    platform, safety = hexapod_safety
    state, cmd = _move(platform, scale * pose, scale * vel, acc)
    length = platform.inverse_kinematics(cmd.pose)
    if safety._surely_stoppable(cmd, length):
        assert safety.stoppable(cmd)


@settings(max_examples=300, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, scale=st.sampled_from([0.3, 0.6, 0.8, 1.0]))
def test_sampled_stopping_test_is_conservative(hexapod_safety, pose, vel, acc, scale):
    platform, safety = hexapod_safety
    state, cmd = _move(platform, scale * pose, scale * vel, acc)
    length = platform.inverse_kinematics(cmd.pose)
    if safety._sampled_stoppable(cmd, length):
        assert safety.stoppable(cmd)


def test_sampled_test_decides_most_moves_the_segment_bound_cannot(hexapod_safety):
    """Near the strokes the segment's bound is too loose to pass a move the exact test
    passes; the sampled test is meant for those: most of them pass it."""
    platform, safety = hexapod_safety
    rng = np.random.default_rng(2)
    undecided = passed = 0
    while undecided < 100:
        state, cmd = _move(platform, 0.5 * rng.uniform(-1, 1, 6), 0.3 * rng.uniform(-1, 1, 6),
                           rng.uniform(-1, 1, 6))
        length = platform.inverse_kinematics(cmd.pose)
        if safety._surely_stoppable(cmd, length) or not safety.stoppable(cmd):
            continue
        undecided += 1
        passed += safety._sampled_stoppable(cmd, length)
    assert passed >= 60, passed


@settings(max_examples=300, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, scale=st.sampled_from([0.05, 0.3, 0.6, 1.0]))
def test_admissible_is_check_and_stoppable(hexapod_safety, pose, vel, acc, scale):
    # the check passes with the layer asked only when the layer changes nothing; a move the
    # check passes without asking it, when the layer's leg speed and acceleration tests pass
    platform, safety = hexapod_safety
    state, cmd = _move(platform, scale * pose, scale * vel, acc)
    code = safety._check(cmd, state)
    legs = code == 1 or (code == 0 and platform.project(cmd, state, 0.01)[1] == [])
    assert safety.admissible(cmd, state) == (code <= 1 and safety.stoppable(cmd) and legs)


def test_fast_test_decides_most_moves_inside_the_workspace(hexapod_safety):
    # the point of the fast test: a move well inside the strokes needs no braking kinematics
    platform, safety = hexapod_safety
    rng = np.random.default_rng(0)
    passed = 0
    for _ in range(200):
        state, cmd = _move(platform, 0.2 * rng.uniform(-1, 1, 6), 0.2 * rng.uniform(-1, 1, 6),
                           rng.uniform(-1, 1, 6))
        passed += safety._surely_stoppable(cmd, platform.inverse_kinematics(cmd.pose))
    assert passed >= 150


def test_leg_bound_holds_along_segments():
    # the bound against the kinematics at many points of random segments
    platform = load_platform("hexapod")
    rng = np.random.default_rng(1)
    lim = platform.limits.position
    for _ in range(200):
        p = rng.uniform(0.5 * lim[:, 0], 0.5 * lim[:, 1])
        step = rng.normal(0.0, 0.1, 6)
        s = np.linspace(0.0, 1.0, 21)
        lengths = platform.inverse_kinematics(p[None, :] + s[:, None] * step[None, :])
        moved = np.abs(lengths - lengths[0]).max(axis=0)
        assert np.all(moved <= platform.length_change_bound(step) + 1e-12)


@settings(max_examples=300, deadline=None)
@given(prev=st.lists(st.floats(1.1, 1.85), min_size=6, max_size=6).map(np.array),
       move=st.lists(st.floats(-0.01, 0.01), min_size=6, max_size=6).map(np.array))
def test_actuator_check_is_the_platforms(hexapod_safety, prev, move):
    platform, safety = hexapod_safety
    lengths = prev + move
    assert safety._actuators_ok(lengths, prev) == platform.actuators_ok(lengths, prev, 0.01,
                                                                        braking=True)


@settings(max_examples=50, deadline=None)
@given(poses=st.lists(vec6, min_size=1, max_size=20).map(np.array))
def test_lengths_and_jacobians_are_the_kinematics(hexapod_safety, poses):
    # the controller's one-pass kinematics against the platform's own at the same poses
    platform, _ = hexapod_safety
    poses = 0.3 * poses * np.array([1, 1, 1, 0.5, 0.5, 0.5])
    ln, jac = platform.lengths_and_jacobians(poses)
    np.testing.assert_allclose(ln, platform.inverse_kinematics(poses), rtol=0, atol=1e-14)
    np.testing.assert_allclose(jac, platform.jacobian(poses), rtol=0, atol=1e-14)


@settings(max_examples=300, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, scale=st.sampled_from([0.05, 0.3, 0.6, 1.0, 1.2]))
def test_float_checks_are_the_array_checks(hexapod_safety, pose, vel, acc, scale):
    # the plain-float DOF and actuator tests against the array forms they replace
    platform, safety = hexapod_safety
    arrays = MotionSafety(platform, 0.01, np.arange(6), 0.2)
    arrays._bound = None
    arrays._act_floats = None
    state, cmd = _move(platform, scale * pose, scale * vel, acc)
    assert safety.check(cmd, state) == arrays.check(cmd, state)
    assert safety.admissible(cmd, state) == arrays.admissible(cmd, state)
