"""The hexapod's second-order bound of its legs' lengths along a pose segment
(:meth:`HexapodPlatform.chord_deviation_bound`) against the kinematics at many points of the
segment, and the MPC's stopping test built on it (:meth:`MotionSafety._chord_stoppable`)
against the exact test it short-cuts: it never passes a move the exact test rejects, and it
decides the moves near the strokes that the first-order segment test cannot."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_moves import limit_move as _move

from mpc_cueing.cueing.mpc.safety import MotionSafety
from mpc_cueing.platforms import load_platform


@pytest.fixture(scope="module")
def hexapods():
    return {name: load_platform(name) for name in ("hexapod", "hexapod-scale")}


unit = st.floats(-1.0, 1.0, allow_nan=False)
vec6 = st.lists(unit, min_size=6, max_size=6).map(np.array)


@settings(max_examples=200, deadline=None)
@given(pose=vec6, step=vec6, size=st.sampled_from([1e-4, 0.01, 0.05, 0.2, 0.5]),
       name=st.sampled_from(["hexapod", "hexapod-scale"]))
def test_legs_stay_within_the_chord_bound(hexapods, pose, step, size, name):
    platform = hexapods[name]
    lim = platform.limits.position
    p = 0.8 * pose * lim[:, 1]
    d = size * step * np.array([1.0, 1.0, 1.0, 0.5, 0.5, 0.5])
    s = np.linspace(0.0, 1.0, 401)
    lengths = platform.inverse_kinematics(p[None, :] + s[:, None] * d[None, :])
    start, end = lengths[0], lengths[-1]
    bound = platform.chord_deviation_bound(d, start, end)
    assert np.all(bound >= 0.0)
    tol = 1e-12
    assert np.all(lengths <= np.maximum(start, end) + bound + tol)
    assert np.all(lengths >= np.minimum(start, end) - bound - tol)


def test_chord_bound_is_second_order_and_near_the_true_deviation(hexapods):
    # the bound shrinks with the square of the step, and on a yaw and a heave segment it is
    # within a small factor of how far the legs really leave the straight line between
    # their end lengths (which it bounds too: the interval test above is its corollary)
    platform = hexapods["hexapod"]
    p = np.zeros(6)
    l0 = platform.inverse_kinematics(p)
    small, large = np.array([0.0, 0.0, 0.001, 0, 0, 0]), np.array([0.0, 0.0, 0.01, 0, 0, 0])
    b_small = platform.chord_deviation_bound(small, l0, platform.inverse_kinematics(small))
    b_large = platform.chord_deviation_bound(large, l0, platform.inverse_kinematics(large))
    np.testing.assert_allclose(b_large / b_small, 100.0, rtol=0.05)
    s = np.linspace(0.0, 1.0, 201)[:, None]
    for step in (np.array([0, 0, 0, 0, 0, 0.2]), np.array([0.0, 0.0, 0.1, 0, 0, 0])):
        lengths = platform.inverse_kinematics(-step / 2 + s * step[None, :])
        chord = (1 - s) * lengths[0] + s * lengths[-1]
        off = np.abs(lengths - chord).max(axis=0)
        bound = platform.chord_deviation_bound(step, lengths[0], lengths[-1])
        assert np.all(off > 1e-6) and np.all(off <= bound) and np.all(bound <= 10 * off), (
            off, bound)


def test_chord_bound_is_infinite_where_the_leg_may_pass_its_joint(hexapods):
    platform = hexapods["hexapod"]
    l0 = platform.inverse_kinematics(np.zeros(6))
    huge = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.all(np.isinf(platform.chord_deviation_bound(huge, l0, l0)))


@pytest.fixture(scope="module")
def hexapod_safety(hexapods):
    platform = hexapods["hexapod"]
    return platform, MotionSafety(platform, 0.01, np.arange(6), 0.2)


@settings(max_examples=300, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, scale=st.sampled_from([0.3, 0.6, 0.8, 1.0]))
def test_chord_stopping_test_is_conservative(hexapod_safety, pose, vel, acc, scale):
    platform, safety = hexapod_safety
    state, cmd = _move(platform, scale * pose, scale * vel, acc)
    length = platform.inverse_kinematics(cmd.pose)
    if safety._chord_stoppable(cmd, length):
        assert safety.stoppable(cmd)


def test_chord_test_decides_what_the_segment_bound_cannot(hexapod_safety):
    """Near the strokes the first-order bound of the whole segment cannot pass a move the
    exact test passes; the chord test is meant for those, and passes at least as many as
    the sampled test of four points."""
    platform, safety = hexapod_safety
    rng = np.random.default_rng(2)
    undecided = chord = sampled = 0
    while undecided < 100:
        state, cmd = _move(platform, 0.5 * rng.uniform(-1, 1, 6), 0.3 * rng.uniform(-1, 1, 6),
                           rng.uniform(-1, 1, 6))
        length = platform.inverse_kinematics(cmd.pose)
        if safety._surely_stoppable(cmd, length) or not safety.stoppable(cmd):
            continue
        undecided += 1
        chord += safety._chord_stoppable(cmd, length)
        sampled += safety._sampled_stoppable(cmd, length)
    assert chord >= 80 and chord >= sampled, (chord, sampled)
