"""The MPC's admissibility check tests the legs' speeds and accelerations as the safety layer
does: a move it declares admissible is one the layer leaves unchanged (no clamp), on the
platforms whose leg accelerations bind (hexapod-scale, rpz-3dof) and on the default hexapod;
the conservative bounds it decides most moves with hold against the exact kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.mpc.leg_acceleration import leg_motion_bound
from mpc_cueing.cueing.mpc.safety import MotionSafety
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import PlatformCommand, PlatformState
from mpc_cueing.platforms.safety import _viable

DT = 0.01
NAMES = ("hexapod", "hexapod-scale", "rpz-3dof", "vehicle-4post", "rail-yaw-2dof")


@pytest.fixture(scope="module")
def rigs():
    out = {}
    for name in NAMES:
        p = load_platform(name)
        out[name] = (p, MotionSafety(p, DT, p.dof_index, 0.2))
    return out


unit = st.floats(-1.0, 1.0, allow_nan=False)
vec6 = st.lists(unit, min_size=6, max_size=6).map(np.array)


def _state_and_move(platform, pose_frac, vel_frac, acc_frac):
    """A state inside the DOF limits and the consistent move of ``acc_frac`` of the
    acceleration limits from it (the MPC's kind: it integrates its own acceleration)."""
    lim = platform.limits
    mask = platform.dof_mask
    pose = np.where(mask, pose_frac * lim.position[:, 1], 0.0)
    vel = np.where(mask, vel_frac * lim.velocity, 0.0)
    acc = np.where(mask, acc_frac * lim.acceleration, 0.0)
    state = PlatformState(pose, vel, np.zeros(6), platform.inverse_kinematics(pose))
    p1 = pose + vel * DT + 0.5 * DT * DT * acc
    return state, PlatformCommand(p1, vel + acc * DT, acc)


@settings(max_examples=400, deadline=None)
@given(name=st.sampled_from(NAMES), pose=vec6, vel=vec6, acc=vec6,
       scale=st.sampled_from([0.3, 0.6, 0.8, 0.95, 1.0]))
def test_an_admissible_move_is_one_the_layer_leaves_unchanged(rigs, name, pose, vel, acc,
                                                              scale):
    platform, safety = rigs[name]
    state, cmd = _state_and_move(platform, scale * pose, vel, acc)
    # a state the layer can still stop from (the MPC's states are the layer's)
    zero = np.zeros(6)
    assume(_viable(platform, state.pose[None], state.velocity[None], zero[None], DT)[0] == 0
           or _viable(platform, state.pose[None] - state.velocity[None] * DT,
                      state.velocity[None], zero[None], DT)[0] == 0)
    if safety.admissible(cmd, state):
        assert platform.project(cmd, state, DT)[1] == []
        assert _viable(platform, state.pose[None], state.velocity[None],
                       cmd.acceleration[None], DT)[0] == 0
        assert safety.made_safe(cmd, state) is cmd
    else:
        safe = safety.made_safe(cmd, state)
        assert platform.project(safe, state, DT)[1] == []


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(NAMES), pose=vec6, vel=vec6, acc=vec6,
       scale=st.sampled_from([0.2, 0.5, 0.8, 1.0]))
def test_the_leg_bounds_never_pass_a_move_the_layer_rejects_for_its_legs(rigs, name, pose,
                                                                         vel, acc, scale):
    """Every tier of the bound (pose-independent, with the legs' speeds by a forward
    difference, and with the move's Jacobian) against the layer's own leg tests, on moves
    whose other limits hold (DOF limits, strokes along the braking: what the bound assumes,
    and what the check tests before it)."""
    platform, safety = rigs[name]
    state, cmd = _state_and_move(platform, scale * pose, scale * vel, acc)
    assume(safety._check(cmd, state) == 0 and safety.stoppable(cmd))
    b = safety._legs
    l0 = platform.inverse_kinematics(state.pose)
    l1 = platform.inverse_kinematics(cmd.pose)
    chord = float(np.abs(l1 - l0).max())
    v1 = cmd.velocity.tolist()
    fast = b.surely_fine(cmd.acceleration.tolist(), v1, b.stop_time(v1), chord)
    ahead = float(np.abs(platform.inverse_kinematics(cmd.pose + b.EPS * cmd.velocity)
                         - l1).max())
    fast = fast or b.surely_fine(cmd.acceleration.tolist(), v1, b.stop_time(v1), chord, ahead)
    at = b.surely_fine_at(np.asarray(platform.jacobian(cmd.pose)), cmd.acceleration,
                          state.velocity, cmd.velocity)
    if b.jacobian is not None:
        fast = fast or b.linear_fine(cmd.acceleration.tolist(), state.velocity.tolist(), v1,
                                     b.stop_time(v1))
    code = _viable(platform, state.pose[None], state.velocity[None], cmd.acceleration[None],
                   DT)[0]
    if fast or at:
        assert code not in (3, 4)


@pytest.mark.parametrize("name", ["hexapod", "hexapod-scale"])
def test_the_hexapod_bounds_hold_against_the_kinematics(name):
    """``|J w| <= B(w)``, and the legs' curvature along ``w`` (a central difference of the
    exact lengths) within ``B(w)^2 / l + r sigma(w)^2``, at random poses in the strokes."""
    platform = load_platform(name)
    b = leg_motion_bound(platform, DT)
    act = platform.actuator_limits
    rng = np.random.default_rng(1)
    lim = platform.limits.position
    checked = 0
    for _ in range(400):
        p = rng.uniform(lim[:, 0], lim[:, 1]) * rng.uniform(0.2, 1.0)
        ln = platform.inverse_kinematics(p)
        if np.any(ln < act.min_length) or np.any(ln > act.max_length):
            continue
        w = rng.normal(size=6) * np.array([1, 1, 1, 2, 2, 2])
        bw = b._b(np.abs(w).tolist())
        assert np.all(np.abs(platform.jacobian(p) @ w) <= bw * (1 + 1e-12))
        h = 1e-4
        both = platform.inverse_kinematics(np.array([p + h * w, p - h * w]))
        curv = (both[0] - 2.0 * ln + both[1]) / (h * h)
        sig = float(np.abs(w[3:]).sum())
        bound = bw * bw / ln + b.r * sig * sig
        assert np.all(np.abs(curv) <= bound + 1e-5 * (1 + sig * sig))
        # the bound's 1 / l: at least that of every leg in the strokes
        assert b.kappa * bw * bw >= np.max(bw * bw / ln)
        checked += 1
    assert checked > 100


def test_the_rpz_bound_holds_against_the_kinematics():
    platform = load_platform("rpz-3dof")
    b = leg_motion_bound(platform, DT)
    rng = np.random.default_rng(2)
    lim = np.where(np.isfinite(platform.limits.position), platform.limits.position, 0.0)
    for _ in range(300):
        p = rng.uniform(lim[:, 0], lim[:, 1]) * platform.dof_mask
        w = rng.normal(size=6) * platform.dof_mask * np.array([1, 1, 1, 3, 3, 3])
        bw = b._b(np.abs(w).tolist())
        assert np.all(np.abs(platform.jacobian(p) @ w) <= bw * (1 + 1e-12))
        h = 1e-4
        ln = platform.inverse_kinematics(np.array([p + h * w, p, p - h * w]))
        curv = (ln[0] - 2.0 * ln[1] + ln[2]) / (h * h)
        sig = float(np.abs(w[3:]).sum())
        assert np.all(np.abs(curv) <= b.r * sig * sig + 1e-5 * (1 + sig * sig))


def test_the_bound_decides_most_default_moves_without_the_layer(rigs):
    """The point of the bound: moves well inside the legs' limits need neither the
    Jacobian nor the layer (the default hexapod's step runs it every step)."""
    platform, safety = rigs["hexapod"]
    b = safety._legs
    rng = np.random.default_rng(0)
    fast = 0
    for _ in range(200):
        state, cmd = _state_and_move(platform, 0.3 * rng.uniform(-1, 1, 6),
                                     0.3 * rng.uniform(-1, 1, 6), 0.3 * rng.uniform(-1, 1, 6))
        chord = float(np.abs(platform.inverse_kinematics(cmd.pose) - state.lengths).max())
        v1 = cmd.velocity.tolist()
        fast += b.surely_fine(cmd.acceleration.tolist(), v1, b.stop_time(v1), chord)
    assert fast >= 160


def test_a_move_over_a_legs_acceleration_limit_is_the_layers():
    """hexapod-scale at rest at neutral: full surge and heave accelerations together ask
    about 1.24 m/s^2 of a leg limited to 1 m/s^2 (each alone is within it); the check
    rejects the move and made_safe applies the layer's, which the layer passes unchanged."""
    platform = load_platform("hexapod-scale")
    safety = MotionSafety(platform, DT, np.arange(6), 0.2)
    state = platform.neutral_state()
    acc = np.array([1.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    cmd = PlatformCommand(0.5 * DT * DT * acc, acc * DT, acc)
    assert platform.project(cmd, state, DT)[1] != []
    assert not safety.admissible(cmd, state)
    safe = safety.made_safe(cmd, state)
    assert platform.project(safe, state, DT)[1] == []
    # the layer's move: along the segment from braking (at rest: none) to the request
    frac = safe.acceleration[0] / acc[0]
    assert 0.0 <= frac < 1.0
    np.testing.assert_allclose(safe.acceleration, frac * acc, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["vehicle-4post", "rail-yaw-2dof"])
def test_linear_kinematics_decide_in_floats(rigs, name):
    """A constant Jacobian: moves within the DOF limits are decided leg by leg in floats, as
    the layer's own ``J a`` and ``J v`` decide them."""
    platform, safety = rigs[name]
    b = safety._legs
    rng = np.random.default_rng(3)
    for _ in range(50):
        state, cmd = _state_and_move(platform, 0.5 * rng.uniform(-1, 1, 6),
                                     0.5 * rng.uniform(-1, 1, 6), 0.5 * rng.uniform(-1, 1, 6))
        v1 = cmd.velocity.tolist()
        ok = b.linear_fine(cmd.acceleration.tolist(), state.velocity.tolist(), v1,
                           b.stop_time(v1))
        jac = platform.jacobian(cmd.pose)
        act = platform.actuator_limits
        within = bool(np.all(np.abs(jac @ cmd.acceleration) < 0.999 * act.max_acceleration)
                      and np.all(np.abs(jac @ cmd.velocity) < 0.999 * act.max_velocity)
                      and np.all(np.abs(jac @ cmd.velocity) / b.stop_time(v1)
                                 < 0.999 * act.max_acceleration))
        assert ok == within
