"""The 2-DOF rail-and-yaw platform of seeds/002: Lagrange dynamics, exact head motion, mode 2."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.kinematics import head_motion, rot_z
from mpc_cueing.platforms import (
    PlatformCommand,
    RailYawDynamics,
    RailYawParameters,
    load_platform,
    visual_heading,
)

RY = load_platform("rail-yaw-2dof")


def test_seeds_002_numbers():
    lim = RY.limits
    assert RY.dofs == ("x", "yaw")
    np.testing.assert_allclose(lim.position[0], [-0.6, 0.6])  # 1.2 m rail
    assert math.isclose(lim.velocity[0], 2.45)
    assert math.isclose(lim.acceleration[0], 1.224 * G)
    assert math.isclose(RY.steady_acceleration[0], 0.408 * G)
    assert math.isclose(lim.velocity[5], math.radians(29.075), rel_tol=1e-9)
    p = RY.dynamics_params
    assert (p.m1, p.m2, p.inertia_zz, p.r_g1_sq) == (415.98, 359.32, 4.69, 0.162)
    assert (p.yaw_reduction, p.rail_reduction) == (139.2, 45.0)


states = st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-1.0, 1.0),
                   st.floats(-2.5, 2.5))


@settings(max_examples=10, deadline=None)
@given(s=states, xg=st.floats(-0.2, 0.2), yg=st.floats(-0.2, 0.2))
def test_energy_conserved_without_friction(s, xg, yg):
    """Friction off and no torque: the kinetic energy 0.5 q'^T M(q) q' is an invariant of
    M q'' + C = 0 (RK4 at 1 ms keeps it to 1e-9 over 1.5 s)."""
    params = replace(RailYawParameters().without_friction(), x_g2=xg, y_g2=yg)
    dyn = RailYawDynamics(params)
    q, qd = np.array(s[:2]), np.array(s[2:])
    e0 = dyn.energy(q, qd)
    for _ in range(1500):
        q, qd = dyn.step(q, qd, np.zeros(2), 1e-3)
    assert abs(dyn.energy(q, qd) - e0) <= 1e-9 * max(e0, 1e-9)
    # the rail coordinate really moved (centrifugal push), so the test is not trivial
    if abs(s[2]) > 0.3 and abs(xg + s[1]) > 0.05:
        assert abs(q[1] - s[1]) > 1e-4


def test_power_balance_with_torque_and_friction():
    """dE/dt = q' . (tau - tau_f): integrated over a run with torques and friction."""
    dyn = RailYawDynamics()
    q, qd = np.array([0.0, -0.2]), np.array([0.3, 0.5])
    e0 = dyn.energy(q, qd)
    h = 1e-4
    work = 0.0
    for k in range(5000):
        tau = np.array([60.0 * math.sin(3 * k * h), 400.0 * math.cos(2 * k * h)])

        def power(qq, vv, tau=tau):
            return float(vv @ (tau - dyn.friction(vv)))

        p0 = power(q, qd)
        q, qd = dyn.step(q, qd, tau, h)
        work += 0.5 * h * (p0 + power(q, qd))
    assert abs(dyn.energy(q, qd) - e0 - work) < 1e-5 * max(abs(work), 1.0)
    assert dyn.energy(q, qd) != pytest.approx(e0)


def test_inverse_and_forward_dynamics_agree():
    dyn = RailYawDynamics(replace(RailYawParameters(), x_g2=0.05, y_g2=-0.03))
    q, qd, qdd = np.array([0.2, 0.4]), np.array([-0.3, 1.2]), np.array([2.0, -5.0])
    tau = dyn.inverse(q, qd, qdd)
    np.testing.assert_allclose(dyn.forward(q, qd, tau), qdd, atol=1e-10)
    m = dyn.mass_matrix(q)
    assert np.allclose(m, m.T) and np.all(np.linalg.eigvalsh(m) > 0)
    # the paper's entries
    p = dyn.params
    assert math.isclose(m[0, 1], -p.m2 * p.y_g2)
    assert math.isclose(m[0, 0], p.m1 * p.r_g1_sq + p.inertia_zz + p.m2 * p.y_g2 ** 2
                        + p.m2 * (p.x_g2 + q[1]) ** 2)
    np.testing.assert_allclose(dyn.joint_efforts([1.0, 1.0]), [139.2, 45.0])
    np.testing.assert_allclose(dyn.motor_torques(dyn.joint_efforts([0.3, -2.0])), [0.3, -2.0])


def test_visual_heading_mode_2():
    """Visual heading = vehicle heading - platform yaw; a pure 1:1 rotation leaves the image
    still."""
    heading = np.linspace(0.0, 0.5, 11)
    assert np.allclose(visual_heading(heading, heading), 0.0)
    assert math.isclose(visual_heading(1.0, 0.25), 0.75)
    assert math.isclose(visual_heading(3.0, -1.0), 4.0 - 2 * math.pi)
    assert math.isclose(visual_heading(3.0, -1.0, wrap=False), 4.0)
    assert math.isclose(RY.visual_heading(0.4, 0.1), 0.3)


def test_head_motion_exact_for_a_rotating_rail():
    """The specific force at the head from RailYawPlatform.head_motion equals the one from the
    world trajectory of the cabin (rail rotating with the turret), differentiated
    numerically."""
    dt = 1e-3
    t = np.arange(0.0, 2.0, dt)
    x = 0.3 * np.sin(2.0 * t)
    xd = 0.6 * np.cos(2.0 * t)
    xdd = -1.2 * np.sin(2.0 * t)
    psi = 0.4 * np.sin(1.5 * t)
    r = 0.6 * np.cos(1.5 * t)
    rd = -0.9 * np.sin(1.5 * t)
    poses = np.zeros((t.size, 6))
    vel = np.zeros_like(poses)
    acc = np.zeros_like(poses)
    poses[:, 0], vel[:, 0], acc[:, 0] = x, xd, xdd
    poses[:, 5], vel[:, 5], acc[:, 5] = psi, r, rd
    f, w = RY.head_motion(poses, vel, acc)
    pos = RY.origin_position(poses)
    a_num = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
    eul = np.zeros((t.size, 3))
    eul[:, 2] = psi
    er = np.zeros_like(eul)
    er[:, 2] = r
    ea = np.zeros_like(eul)
    ea[:, 2] = rd
    f_ref, _ = head_motion(pos, pos, a_num, eul, er, ea, RY.head_position)
    np.testing.assert_allclose(f[5:-5], f_ref[5:-5], atol=2e-5)
    np.testing.assert_allclose(w[:, 2], r)
    # the cabin-frame decomposition: centripetal and Coriolis terms show in f_y
    a_cab = np.einsum("nji,nj->ni", rot_z(psi), a_num)
    assert np.max(np.abs(a_cab[5:-5, 1])) > 0.1


def test_torque_actuator_model_tracks_within_effort_limits():
    am = RY.actuator_model("dynamics")
    am.reset(RY.neutral_state())
    dt = 0.01
    state = RY.neutral_state()
    errs = []
    for k in range(300):
        t = k * dt
        w1, w2 = math.pi, 0.6 * math.pi
        pose = np.zeros(6)
        vel = np.zeros(6)
        acc = np.zeros(6)
        # (from rest: a command whose velocity jumps at the start is not one trajectory)
        pose[0], vel[0], acc[0] = 0.15 * (1 - math.cos(w1 * t)), 0.15 * w1 * math.sin(w1 * t), \
            0.15 * w1 ** 2 * math.cos(w1 * t)
        pose[5], vel[5], acc[5] = 0.1 * (1 - math.cos(w2 * t)), 0.1 * w2 * math.sin(w2 * t), \
            0.1 * w2 ** 2 * math.cos(w2 * t)
        safe, clamps = RY.project(PlatformCommand(pose, vel, acc), state, dt)
        assert not clamps
        out = state = am.step(safe, dt)
        assert np.all(np.abs(am.last_effort) <= RY.max_effort + 1e-9)
        if k > 100:
            errs.append(out.pose - pose)
    assert np.max(np.abs(errs)) < 2e-3
    assert np.all(out.pose[[1, 2, 3, 4]] == 0)


def test_rail_actuators_are_the_joints():
    pose = np.array([0.2, 0, 0, 0, 0, -0.3])
    np.testing.assert_array_equal(RY.inverse_kinematics(pose), [0.2, -0.3])
    np.testing.assert_array_equal(RY.forward_kinematics([0.2, -0.3]), pose)
    np.testing.assert_array_equal(RY.joints_from_pose(pose), [-0.3, 0.2])
    np.testing.assert_array_equal(RY.pose_from_joints([-0.3, 0.2]), pose)
