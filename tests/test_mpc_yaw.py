"""The MPC linearised about the platform's yaw, its leg-speed rows and its verified fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpc_cueing.constants import G
from mpc_cueing.cueing.mpc import MPCCueing, PredictionModel
from mpc_cueing.cueing.mpc.model import LiftedModel
from mpc_cueing.cueing.mpc.qp import CondensedQP, OSQPSolver, PIQPSolver
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import IdealPlatform, load_platform
from mpc_cueing.platforms.safety import braking_limits
from mpc_cueing.signals import Trajectory

DT = 0.01


def _fd_jacobians(m: PredictionModel, yaw: float, h: float = 1e-6) -> tuple[np.ndarray, ...]:
    """Central differences of the exact sensed motion about rest at ``yaw``: an independent
    construction of ``(Cs, Ds)`` (the DOF state is position then velocity)."""
    dofs = m.dofs
    nd = dofs.size
    base = np.zeros(6)
    base[5] = yaw

    def dev(s: np.ndarray, a: np.ndarray) -> np.ndarray:
        p, v, acc = base.copy(), np.zeros(6), np.zeros(6)
        p[dofs] += s[:nd]
        v[dofs] = s[nd:]
        acc[dofs] = a
        return m.sensed_exact(p, v, acc)

    C = np.zeros((6, 2 * nd))
    D = np.zeros((6, nd))
    for i in range(2 * nd):
        e = np.zeros(2 * nd)
        e[i] = h
        C[:, i] = (dev(e, np.zeros(nd)) - dev(-e, np.zeros(nd))) / (2 * h)
    for i in range(nd):
        e = np.zeros(nd)
        e[i] = h
        D[:, i] = (dev(np.zeros(2 * nd), e) - dev(np.zeros(2 * nd), -e)) / (2 * h)
    return C, D


@pytest.mark.parametrize("yaw", [0.0, 0.4, -1.3, 2.5])
def test_linearisation_about_a_yaw_is_the_jacobian_there(yaw):
    m = PredictionModel.build(load_platform("hexapod"), get_perception("reid-nahon"), DT)
    assert m.yaw_dependent
    C, D = m.linearisation(yaw)
    C_fd, D_fd = _fd_jacobians(m, yaw)
    np.testing.assert_allclose(C, C_fd, atol=1e-6)
    np.testing.assert_allclose(D, D_fd, atol=1e-6)
    # a world-x acceleration is felt along the yawed body axes: f = Rz(yaw)^T a
    np.testing.assert_allclose(D[:2, 0], [np.cos(yaw), -np.sin(yaw)], atol=1e-12)


def test_no_yaw_dependence_without_yaw_or_with_a_rail_that_turns_with_it():
    perc = get_perception("reid-nahon")
    assert not PredictionModel.build(load_platform("rpz-3dof"), perc, DT).yaw_dependent
    # the rail-yaw platform's x is measured along the turret (translations_follow_yaw)
    rail = load_platform("rail-yaw-2dof")
    assert rail.translations_follow_yaw
    assert not PredictionModel.build(rail, perc, DT).yaw_dependent


@pytest.mark.parametrize("yaw", [0.6, -2.3, 3.0])
def test_relinearised_qp_equals_one_built_about_that_yaw(yaw):
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), {"horizon": 0.5, "n_blocks": 5})
    qp, m = alg.qp, alg.model
    qp.set_yaw(yaw)
    C, D = m.linearisation(yaw)
    m_direct = dataclasses.replace(m, Cs=C, Ds=D, yaw_parts=None)
    lifted = LiftedModel.build(m_direct, alg.blocks)
    cfg = {"weights": alg.parameters["weights"],
           "constraints": {**alg.parameters["constraints"], "tilt_rate_limit": None}}
    direct = CondensedQP(m_direct, lifted, plat, cfg, qp_thresholds(alg))
    scale = np.abs(direct.P).max()
    np.testing.assert_allclose(qp.P, direct.P, atol=1e-10 * scale)
    for name in ("Q_s", "Q_z", "Q_r", "Q_a"):
        a, b = getattr(qp, name), getattr(direct, name)
        np.testing.assert_allclose(a, b, atol=1e-10 * max(np.abs(b).max(), 1.0), err_msg=name)
    np.testing.assert_array_equal(qp.A, direct.A)
    # the P structure the solvers were set up with covers the new values
    assert np.all(qp.P_mask | (np.triu(qp.P) == 0))


def qp_thresholds(alg: MPCCueing) -> np.ndarray:
    from mpc_cueing.cueing.mpc.problem import six_thresholds as _six_thresholds

    return _six_thresholds(alg.perception)


@pytest.mark.parametrize("solver_cls", [OSQPSolver, PIQPSolver])
def test_a_p_update_gives_the_solution_of_a_fresh_setup(solver_cls):
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), {"horizon": 0.5, "n_blocks": 5})
    qp = alg.qp
    rng = np.random.default_rng(3)
    s0 = np.zeros(2 * qp.nd)
    r = np.tile([0.8, -0.5, 0.0, 0.0, 0.0, 0.1], alg.H) * 1.0
    q0 = qp.linear_cost(s0, np.zeros(qp.nz), r, np.zeros(qp.nd))
    l, u = qp.bounds(s0)
    l, u = np.clip(l, -1e30, 1e30), np.clip(u, -1e30, 1e30)
    settings = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000} if solver_cls is OSQPSolver \
        else {}
    updated = solver_cls(settings)
    updated.setup(qp.P, q0, alg.constraint_matrix, l, u, A_mask=qp.A_mask, P_mask=qp.P_mask)
    updated.solve()
    qp.set_yaw(float(rng.uniform(-1, 1)))
    q1 = qp.linear_cost(s0, np.zeros(qp.nz), r, np.zeros(qp.nd))
    updated.update(q=q1, P=qp.P)
    fresh = solver_cls(settings)
    fresh.setup(qp.P, q1, alg.constraint_matrix, l, u, A_mask=qp.A_mask, P_mask=qp.P_mask)
    a, b = updated.solve(), fresh.solve()
    assert a.ok and b.ok
    np.testing.assert_allclose(a.x[:qp.nu], b.x[:qp.nu], atol=1e-5)


def _turning_reference(n: int, yaw_rate: float) -> Trajectory:
    """A car that turns at a constant rate (its yaw passes 90 deg) while braking and
    accelerating: the case a model linearised about neutral gets wrong."""
    t = np.arange(n) * DT
    ramp = np.clip(t / 0.5, 0, 1)
    f = np.zeros((n, 3))
    f[:, 0] = 1.5 * ramp * np.sin(2 * np.pi * 0.4 * t)
    f[:, 1] = 0.8 * ramp * np.sin(2 * np.pi * 0.25 * t + 1.0)
    f[:, 2] = G
    w = np.zeros((n, 3))
    w[:, 2] = yaw_rate * ramp
    return Trajectory(t, f, w, name="turning")


def test_unlimited_yaw_is_followed_without_diverging():
    """On the unlimited platform the yaw follows the car through 180 deg; the MPC must keep
    rendering the forces in the yawed body frame (it diverged when linearised at neutral)."""
    plat = IdealPlatform()
    perc = get_perception("reid-nahon")
    traj = _turning_reference(700, 0.5)
    params = {"horizon": 0.5, "n_blocks": 6, "first_block": 0.05}
    res = simulate(MPCCueing(plat, DT, perc, params), plat, traj, perc, preview="oracle")
    assert np.abs(res.pose[:, 5]).max() > 0.5 * np.pi
    assert res.diagnostics["yaw_relinearisations"] > 10
    assert res.diagnostics["fallbacks"] == 0

    def force_error(r):  # RMS perceived f_x, f_y error, thresholds
        ch = r.metrics()["channels"]
        return max(ch["f_x"]["rms_error_thresholds"], ch["f_y"]["rms_error_thresholds"])

    assert force_error(res) < 1.0
    # the model about neutral only: the forces come out rotated by the yaw
    frozen = MPCCueing(plat, DT, perc, {**params, "linearisation": {"yaw_step": 0.0}})
    res0 = simulate(frozen, plat, traj, perc, preview="oracle")
    assert force_error(res0) > 5 * force_error(res)


def test_speed_rows_are_exact_at_the_prediction():
    """The actuator speed rows, evaluated at the plan they were linearised about, give the
    exact leg speeds J(p) v there, whatever the age of the rows' slopes."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _turning_reference(120, 0.3)
    alg = MPCCueing(plat, DT, perc, {"constraints": {"relinearise_every": 50}})
    res = simulate(alg, plat, traj, perc, preview="oracle")
    assert res.violations == []
    qp = alg.qp
    state = plat.neutral_state()
    state = dataclasses.replace(state, pose=res.pose[-1], velocity=res.velocity[-1],
                                acceleration=res.acceleration[-1])
    dofs = alg.model.dofs
    s0 = np.concatenate([state.pose[dofs], state.velocity[dofs]])
    l, u = qp.bounds(s0)
    alg._actuators.update(s0, alg.last_solution, l, u)
    x = alg.last_solution
    g = qp.groups["actuator_speed"]
    row = alg.constraint_matrix[g.start:g.stop, :qp.nu] @ x[:qp.nu]
    # the row reads J_v v / spd in [-1 - sv, 1 - sv]: add back sv = -1 - l
    speed_model = (row + (-1.0 - l[g.start:g.stop])) * np.tile(qp.spd, qp.points.size)
    px, vx = qp.predicted_positions(s0, x), qp.predicted_velocities(s0, x)
    full = np.zeros((px.shape[0], 6))
    full[:, dofs] = px
    vfull = np.zeros_like(full)
    vfull[:, dofs] = vx
    exact = np.einsum("kad,kd->ka", plat.jacobian(full), vfull).ravel()
    np.testing.assert_allclose(speed_model, exact, atol=1e-9)


def test_the_shifted_plan_stops_while_the_washout_can_still_brake():
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), {"horizon": 0.5, "n_blocks": 5})
    from mpc_cueing.platforms.base import PlatformCommand

    # moving at 0.4 m/s toward the +x limit: stoppable from 0.3 m, not from 0.49 m
    v = np.array([0.4, 0, 0, 0, 0, 0])
    near = PlatformCommand(np.array([0.49, 0, 0, 0, 0, 0]), v, np.zeros(6))
    far = PlatformCommand(np.array([0.3, 0, 0, 0, 0, 0]), v, np.zeros(6))
    assert alg.safety.stoppable(far)
    assert not alg.safety.stoppable(near)
    # the washout brakes first, at the safety layer's braking limit (below the DOF's
    # acceleration limit where the actuators' acceleration limits are the tighter)
    state = dataclasses.replace(plat.neutral_state(), pose=far.pose, velocity=v)
    a = alg.safety.washout_acceleration(state)
    assert a[0] == pytest.approx(-braking_limits(plat)[0])
    assert braking_limits(plat)[0] <= plat.limits.acceleration[0]


def test_the_washout_brakes_along_the_path():
    """The state a lap's hold run reached with legs 3 and 4 within 3.5 mm of their full stroke
    while surge and pitch moved tangent to it: braking every DOF at its own limit bends the
    path and runs those legs 9 mm past their end; braking along the path (all DOFs stop
    together) keeps them inside, and the check accepts the state."""
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), {"horizon": 0.5, "n_blocks": 5})
    from mpc_cueing.platforms.base import PlatformCommand

    pose = np.array([-0.270, 0.0, 0.139, 0.0, 0.456, 0.0])
    vel = np.array([-0.774, 0.001, -0.301, 0.012, 0.677, 0.002])
    amax = plat.limits.acceleration
    p, v, over = pose.copy(), vel.copy(), []
    while np.any(v):  # each DOF at its own limit
        a = np.clip(-v / DT, -amax, amax)
        p, v = p + v * DT + 0.5 * a * DT ** 2, v + a * DT
        v[np.abs(v) < 1e-12] = 0.0
        over.append(np.max(plat.inverse_kinematics(p) - plat.actuator_limits.max_length))
    assert max(over) > 0.005
    assert alg.safety.stoppable(PlatformCommand(pose, vel, np.zeros(6)))
    a = alg.safety.braking(vel, amax)
    t = np.abs(vel) / amax
    assert np.all(np.abs(a) <= amax * (1 + 1e-12))
    assert np.allclose(a, -vel / t.max())  # all stop together, the slowest at its limit


def test_an_unlimited_tilt_stays_inside_the_models_domain():
    """On the unlimited platform a sustained lateral force held in the preview must not be
    tilted for beyond the linear model's domain (constraints.model_tilt_limit)."""
    plat = IdealPlatform()
    perc = get_perception("reid-nahon")
    n = 800
    t = np.arange(n) * DT
    f = np.zeros((n, 3))
    f[:, 1] = 3.0 * np.clip((t - 0.5) / 0.5, 0, 1)
    f[:, 2] = G
    traj = Trajectory(t, f, np.zeros((n, 3)), name="sustained f_y")
    alg = MPCCueing(plat, DT, perc, {})
    res = simulate(alg, plat, traj, perc, preview="hold")
    limit = alg.parameters["constraints"]["model_tilt_limit"]
    assert np.abs(res.pose[:, 3:5]).max() <= 1.05 * limit
    assert np.abs(res.pose[:, :3]).max() < 20.0  # no runaway translation
    assert res.diagnostics["fallbacks"] == 0


def test_actuator_check_with_braking_refuses_a_leg_that_cannot_stop():
    plat = load_platform("hexapod")
    act = plat.actuator_limits
    dt = 0.01
    # a leg 2 mm from its stroke end, moving toward it at 0.4 m/s: within stroke and speed,
    # but the braking distance 0.4^2 / (2 * 10) = 8 mm is not there
    prev = np.full(act.n, 1.5)
    prev[0] = act.max_length[0] - 0.006
    lengths = prev.copy()
    lengths[0] += 0.4 * dt
    assert plat.actuators_ok(lengths, prev, dt)
    assert not plat.actuators_ok(lengths, prev, dt, braking=True)
    # far from the end the same speed is fine
    prev[0], lengths[0] = 1.5, 1.5 + 0.4 * dt
    assert plat.actuators_ok(lengths, prev, dt, braking=True)


def test_the_c_export_warns_that_it_keeps_the_neutral_yaw_linearisation(tmp_path):
    from mpc_cueing.export.mpc_codegen import export_mpc_c

    plat = load_platform("rpz-3dof")  # no yaw: nothing to warn about
    per = get_perception("reid-nahon")
    params = {"horizon": 0.5, "n_blocks": 5, "constraints": {"actuators": False}}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        export_mpc_c(MPCCueing(plat, DT, per, params), tmp_path / "a")
    with pytest.warns(UserWarning, match="neutral yaw"):
        export_mpc_c(MPCCueing(load_platform("hexapod"), DT, per, params), tmp_path / "b")


def test_the_blend_predictor_takes_one_time_per_channel():
    """Per channel: a long low-pass with a short decay is a pure decay; a short low-pass with
    a long decay holds the sample (the prediction the controller hands its QP)."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    params = {"horizon": 0.5, "n_blocks": 5,
              "predictor": {"kind": "blend", "lowpass_time": [1e-3, 1e3, 1.0, 1.0, 1.0, 1.0],
                            "decay_time": [1e3, 0.1, 1.0, 1.0, 1.0, 1.0],
                            # (the rest unlimited: the sample's own decay is the point)
                            "band_time": 0.0}}
    alg = MPCCueing(plat, DT, perc, params)
    seen = {}
    orig = alg.qp.linear_cost

    def linear_cost(s0, dz, r, a_prev, **kw):
        # the held and blended predictions reach the cost as Q_r r, from the horizon sums
        seen["qr"] = kw["qr"]
        return orig(s0, dz, r, a_prev, **kw)

    alg.qp.linear_cost = linear_cost
    from mpc_cueing.signals import Sample

    # the low-pass starts in the steady state of the first sample (rest), then the step
    rest = Sample(k=0, t=0.0, f=np.array([0.0, 0.0, G]), omega=np.zeros(3))
    cmd = alg.step(rest, None, plat.neutral_state())
    sample = Sample(k=1, t=DT, f=np.array([1.0, 1.0, G]), omega=np.zeros(3))
    alg.step(sample, None, dataclasses.replace(plat.neutral_state(), pose=cmd.pose))
    r = alg._reference.blend(sample.reference - REST)
    Q_r = alg.qp.Q_r
    np.testing.assert_allclose(seen["qr"], Q_r @ r, rtol=0,
                               atol=1e-12 * np.abs(Q_r).sum(axis=1).max())
    r = r.reshape(alg.H, 6)
    t = np.arange(alg.H) * DT
    np.testing.assert_allclose(r[:, 0], 1.0, rtol=1e-6)  # f_x held
    # f_y: the low-pass has barely moved, the rest decays over 0.1 s
    np.testing.assert_allclose(r[:, 1], np.exp(-t / 0.1), atol=2e-5)
    with pytest.raises(Exception, match="predictor.decay_time"):
        MPCCueing(plat, DT, perc, {"predictor": {"kind": "blend", "decay_time": [1.0, 2.0]}})
