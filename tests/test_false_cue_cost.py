"""The MPC's false-cue hinge (:mod:`mpc_cueing.cueing.mpc.false_cue`): zero below threshold,
linear above, the same on every backend, and fewer above-threshold rotation cues in closed
loop."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.false_cue import QUADRATIC, false_cue_points, tilt_band
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import load_platform
from mpc_cueing.qp import installed_backends, make_backend
from mpc_cueing.signals import Trajectory

DT = 0.01
SMALL = {"horizon": 0.6, "n_blocks": 6, "first_block": 0.05, "constraints": {"points": 4}}
EXACT = {"daqp": {}, "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 50000},
         "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 400}}


def _hinge_qp(y_d: float, w: float, band: tuple[float, float]):
    """The hinge on one perceived rate ``y`` (the decision variable itself), in the rows the
    controller uses: min (y - y_d)^2 / 2 + w (s + QUADRATIC s^2) with ``y - s <= hi``,
    ``y + s >= lo``, ``s >= 0``."""
    lo, hi = band
    P = np.diag([1.0, 2.0 * QUADRATIC * w])
    q = np.array([-y_d, w])
    A = np.array([[1.0, -1.0], [1.0, 1.0], [0.0, 1.0]])
    big = 1e30
    return P, q, A, np.array([-big, lo, 0.0]), np.array([hi, big, big])


def _closed_form(y_d: float, w: float, band: tuple[float, float]) -> tuple[float, float]:
    """Its optimum: ``y = y_d`` inside the band; beyond it the linear part shifts the optimum
    back by ``w`` (a subgradient step), the quadratic part by a factor, never past the
    band's edge."""
    lo, hi = band
    e = 2.0 * QUADRATIC * w
    if lo <= y_d <= hi:
        return y_d, 0.0
    if y_d > hi:
        y = max(hi, (y_d - w + e * hi) / (1.0 + e))
        return y, y - hi
    y = min(lo, (y_d + w + e * lo) / (1.0 + e))
    return y, lo - y


@pytest.mark.parametrize("backend", installed_backends())
@settings(max_examples=40, deadline=None)
@given(y_d=st.floats(-20, 20), w=st.floats(0.01, 10), lo=st.floats(-3, -0.1),
       hi=st.floats(0.1, 3))
def test_one_step_hinge_is_zero_below_threshold_and_linear_above(backend, y_d, w, lo, hi):
    P, q, A, l, u = _hinge_qp(y_d, w, (lo, hi))
    s = make_backend(backend, EXACT[backend])
    s.setup(P, q, A, l, u)
    res = s.solve()
    assert res.ok
    y, slack = _closed_form(y_d, w, (lo, hi))
    # (PIQP's interior point converges slowly at the kink y_d = hi, where complementarity
    # is not strict)
    tol = {"daqp": 1e-8, "osqp": 1e-5, "piqp": 1e-4}[backend] * max(1.0, abs(y_d))
    assert res.x[0] == pytest.approx(y, abs=tol)
    assert res.x[1] == pytest.approx(slack, abs=tol)


def _mpc(weight, **extra):
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    p = {**SMALL, "false_cue": {"weight": weight, "points": 6}, **extra}
    return MPCCueing(plat, DT, perc, p)


def _check_rows_against_the_step(alg, channels: list[int], seed: int):
    """The hinge rows' perceived values against the CasADi step function run sample by
    sample, and the band against the vehicle's perception (its own simulator) widened to
    +-threshold, on a random state, plan and preview; returns them for more checks."""
    qp, m, fc = alg.qp, alg.model, alg.qp.fc
    assert fc is not None and list(fc.channels) == channels
    rng = np.random.default_rng(seed)
    nd = m.nd
    s0 = np.concatenate([rng.uniform(-0.05, 0.05, nd), rng.uniform(-0.1, 0.1, nd)])
    z_sim, z_veh = rng.normal(0, 0.2, m.nz), rng.normal(0, 0.2, m.nz)
    preview = REST + rng.normal(0, 1.0, (alg.H, 6)) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
    x = np.zeros(qp.n)
    x[:qp.nu] = rng.uniform(-1, 1, qp.nu)
    acc = qp.accelerations(x)[alg.lifted.block_of_sample]
    ys, s, z = [], s0.copy(), z_sim.copy()
    for i in range(alg.H):
        s, z, y = (np.array(v).ravel() for v in m.step(s, z, acc[i]))
        ys.append(y)
    thr = alg.perception.perceived_thresholds
    y_sim = (np.array(ys)[fc.points][:, channels] / thr[channels]).ravel()
    np.testing.assert_allclose(fc.perceived(s0, z_sim, x[:qp.nu]), y_sim, atol=1e-9)
    y_ref = alg.perception.simulate(preview - REST, DT, x0=z_veh)
    y_ref = (y_ref[fc.points][:, channels] / thr[channels]).ravel()
    lo, hi = fc.band(z_veh, (preview - REST).ravel())
    np.testing.assert_allclose(hi, np.maximum(1.0, y_ref), atol=1e-9)
    np.testing.assert_allclose(lo, np.minimum(-1.0, y_ref), atol=1e-9)
    return s0, z_sim, z_veh, preview, x, y_sim, lo, hi


def test_hinge_rows_measure_the_perceived_rate_beyond_the_band():
    """The rows' perceived rates are those of the CasADi step function run sample by sample,
    the band is the vehicle's perceived rate (its own simulator) widened to +-threshold."""
    alg = _mpc([1.0, 2.0, 0.0])
    qp, fc = alg.qp, alg.qp.fc
    s0, z_sim, z_veh, preview, x, y_sim, lo, hi = _check_rows_against_the_step(alg, [3, 4], 3)
    # the rows of the assembled QP, with the bounds the controller sets
    l, u = qp.bounds(s0)
    qp.false_cue_bounds(s0, z_sim, z_veh, (preview - REST).ravel(), l, u)
    gh, gl = qp.groups["false_cue_hi"], qp.groups["false_cue_lo"]
    sl = x.copy()
    sl[qp.nu:qp.nu + qp.n_fc] = np.maximum(0, np.maximum(y_sim - hi, lo - y_sim))
    assert np.all(qp.A[gh.start:gh.stop] @ sl <= u[gh.start:gh.stop] + 1e-9)
    assert np.all(qp.A[gl.start:gl.stop] @ sl >= l[gl.start:gl.stop] - 1e-9)
    # the slacks' cost: linear in thresholds times the time each instant stands for
    assert fc.q.sum() == pytest.approx(alg.H * DT * 3.0, rel=1e-12)


def test_force_hinge_rows_measure_the_perceived_force_beyond_the_band():
    """``force_weight`` puts the same rows on the specific force: the CasADi step's perceived
    f_x and f_z deviations from rest at the hinge instants, in thresholds, and the band from
    the vehicle's perceived force."""
    alg = _mpc([0.0, 0.0, 0.0], false_cue={"weight": 0.0, "force_weight": [2.0, 0.0, 1.0],
                                            "points": 6})
    fc = alg.qp.fc
    _check_rows_against_the_step(alg, [0, 2], 11)
    # the slacks' cost: each channel's weight times the horizon's time
    assert fc.q.sum() == pytest.approx(alg.H * DT * 3.0, rel=1e-12)


def _large_tilt_runs(f_y: float, seconds: float, false_cues: dict[float, dict]
                     ) -> dict[float, tuple[float, float]]:
    """A sustained lateral force ``f_y`` (m/s^2) from 0.5 s, which tilt coordination follows
    with a large tilt, run with oracle preview for each ``false_cue`` table: per key, the
    simulator's perceived f_z off rest (the vehicle's at its first, resting sample, whose
    f_z it keeps) beyond threshold integrated over the run (m/s^2 s), and the largest roll
    (deg)."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    t = np.arange(int(round(seconds / DT))) * DT
    f = np.tile([0.0, 0.0, G], (t.size, 1))
    f[:, 1] = np.where(t >= 0.5, f_y, 0.0)
    traj = Trajectory(t, f, np.zeros((t.size, 3)), name="large-tilt")
    thr = perc.perceived_thresholds[2]
    base = {"horizon": 1.5, "n_blocks": 8, "first_block": 0.02}
    out = {}
    for key, fc in false_cues.items():
        alg = MPCCueing(plat, DT, perc, {**base, "false_cue": fc})
        res = simulate(alg, plat, traj, perc, preview="oracle")
        assert not res.violations
        dev = np.abs(res.perceived_simulated[:, 2] - res.perceived_reference[0, 2])
        assert np.ptp(res.perceived_reference[:, 2]) < 1e-9
        out[key] = (float(np.maximum(dev - thr, 0.0).sum() * DT),
                    float(np.degrees(np.max(np.abs(res.pose[:, 3])))))
    return out


def test_force_hinge_lowers_the_f_z_dip_of_a_large_tilt():
    """A sustained lateral force tilts the platform; the tilt lowers f_z below the otoliths'
    threshold (a cue the vehicle does not have). The f_z hinge keeps more of it inside."""
    runs = _large_tilt_runs(4.0, 6.0, {w: {"force_weight": [0, 0, w]} for w in (0.0, 20.0)})
    over = {w: r[0] for w, r in runs.items()}
    assert over[0.0] > 0
    assert over[20.0] < 0.5 * over[0.0]


@settings(max_examples=60, deadline=None)
@given(theta=st.floats(0.05, 3.0), thr=st.floats(0.02, 1.0), gain=st.floats(0.1, 2.0))
def test_tilt_band_is_where_a_held_tilt_reaches_the_f_z_band(theta, thr, gain):
    """``phi_band``: the held tilt whose perceived f_z deviation ``gain g (1 - cos phi)`` is
    ``theta`` thresholds (pi/2 when none reaches it); the slope: that deviation's
    derivative there in thresholds per unit of ``y = theta phi / phi_band`` (numerically)."""
    phi, slope = tilt_band(theta, thr, gain)
    dev = lambda a: gain * G * (1.0 - np.cos(a)) / thr  # noqa: E731
    if theta * thr < gain * G:
        assert dev(phi) == pytest.approx(theta, rel=1e-9)
        h = 1e-6 * phi
        num = (dev(phi + h) - dev(phi - h)) / (2 * h) * phi / theta
        assert slope == pytest.approx(num, rel=1e-5)
        assert 0 < phi < np.pi / 2
    else:
        assert phi == pytest.approx(np.pi / 2)


def test_tilt_rows_are_the_predicted_tilt_over_its_band_angle():
    """``tilt_weight`` adds rows on roll and pitch: ``theta phi / phi_band`` of the CasADi
    step's predicted pose at the hinge instants, a band of +-theta that no perception state
    moves, and the slope of the f_z deviation as their cost; the otoliths' peak gain (0.891
    in the Reid-Nahon model) sets the angle, 13.7 deg."""
    alg = _mpc([0.0, 0.0, 0.0], false_cue={"tilt_weight": 3.0, "threshold": 1.0, "points": 6})
    qp, m, fc = alg.qp, alg.model, alg.qp.fc
    assert fc is not None and fc.channels.size == 0
    roll, pitch = list(m.dofs).index(3), list(m.dofs).index(4)
    assert list(fc.tilt_states) == [roll, pitch]
    thr = alg.perception.perceived_thresholds[2]
    phi, slope = tilt_band(1.0, thr, float(alg.perception.peak_gain[2]))
    assert fc.tilt_angle == pytest.approx(phi, rel=1e-9)
    assert np.degrees(phi) == pytest.approx(13.7, abs=0.1)
    rng = np.random.default_rng(2)
    nd = m.nd
    s0 = np.concatenate([rng.uniform(-0.2, 0.2, nd), rng.uniform(-0.3, 0.3, nd)])
    x = np.zeros(qp.n)
    x[:qp.nu] = rng.uniform(-1, 1, qp.nu)
    acc = qp.accelerations(x)[alg.lifted.block_of_sample]
    poses, s, z = [], s0.copy(), np.zeros(m.nz)
    for i in range(alg.H):
        s, z, _ = (np.array(v).ravel() for v in m.step(s, z, acc[i]))
        poses.append(s[[roll, pitch]])
    want = (np.array(poses)[fc.points] / phi).ravel()
    z_sim, z_veh = rng.normal(0, 0.2, m.nz), rng.normal(0, 0.2, m.nz)
    np.testing.assert_allclose(fc.perceived(s0, z_sim, x[:qp.nu]), want, atol=1e-9)
    lo, hi = fc.band(z_veh, rng.normal(0, 1.0, alg.H * 6))
    np.testing.assert_array_equal(hi, 1.0)
    np.testing.assert_array_equal(lo, -1.0)
    assert fc.q.sum() == pytest.approx(alg.H * DT * 3.0 * slope * 2, rel=1e-12)


def test_tilt_hinge_lowers_the_f_z_dip_the_rest_linearisation_misses():
    """A sustained lateral force of 4.5 m/s^2 asks for a 27 deg tilt, whose perceived f_z dip
    is beyond the otoliths' threshold; the level linearisation sees no dip (its f_z does not
    depend on the tilt), so without the tilt rows the plan tilts beyond 20 deg. With them
    it tilts less and the achieved motion's perceived f_z (the harness's nonlinear
    kinematics) goes less beyond the threshold, at a price in f_y."""
    runs = _large_tilt_runs(4.5, 8.0, {w: {"tilt_weight": w} for w in (0.0, 20.0)})
    over = {w: r[0] for w, r in runs.items()}
    tilt = {w: r[1] for w, r in runs.items()}
    assert over[0.0] > 0 and tilt[0.0] > 20.0
    assert over[20.0] < 0.7 * over[0.0]
    assert tilt[20.0] < tilt[0.0]


def test_false_cue_points_cover_the_horizon():
    pts = false_cue_points([1, 2, 4, 8, 16], 3)
    assert pts[0] == 0 and pts[-1] == 30 and np.all(np.diff(pts) > 0)
    assert list(false_cue_points([5, 5], 16)) == [0, 4, 9]


@pytest.mark.parametrize("backend", [b for b in ("daqp", "osqp") if b in installed_backends()])
def test_backends_solve_the_hinge_qp_alike(backend):
    """The closed-loop QP of a tilt-coordination step with the hinge on, DAQP and OSQP
    against PIQP at a tight tolerance."""
    alg = _mpc(5.0)
    qp = alg.qp
    rng = np.random.default_rng(5)
    nd = alg.model.nd
    s0 = np.concatenate([rng.uniform(-0.02, 0.02, nd), rng.uniform(-0.05, 0.05, nd)])
    z_sim = alg.model.steady_state(np.zeros(6))
    z_veh = alg.model.steady_state(np.zeros(6))
    preview = np.repeat((REST + np.array([0, 2.0, 0, 0, 0, 0]))[None, :], alg.H, axis=0)
    r = (preview - REST).ravel()
    q = qp.linear_cost(s0, z_sim - z_veh, r, np.zeros(nd))
    l, u = qp.bounds(s0)
    qp.false_cue_bounds(s0, z_sim, z_veh, r, l, u)
    alg._actuators.update(s0, alg.last_solution, l, u)
    l, u = np.clip(l, -1e30, 1e30), np.clip(u, -1e30, 1e30)
    out = {}
    for name in ("piqp", backend):
        s = make_backend(name, EXACT[name])
        s.setup(qp.P, q, alg.constraint_matrix, l, u)
        res = s.solve()
        assert res.ok, (name, res.status)
        out[name] = res.x
    obj = {k: 0.5 * x @ qp.P @ x + q @ x for k, x in out.items()}
    assert obj[backend] == pytest.approx(obj["piqp"], rel=1e-6, abs=1e-8)
    np.testing.assert_allclose(out[backend][:nd], out["piqp"][:nd], atol=1e-4)


def _tilt_step(seconds: float = 6.0) -> Trajectory:
    """A sustained lateral force of 1.5 m/s^2 from 0.5 s: tilt coordination's input."""
    t = np.arange(int(seconds / DT)) * DT
    f = np.tile([0.0, 0.0, G], (t.size, 1))
    f[:, 1] = np.where(t >= 0.5, 1.5, 0.0)
    return Trajectory(t, f, np.zeros((t.size, 3)), name="tilt-step")


def _above(result) -> float:
    """Perceived roll-rate beyond threshold, integrated over the run (rad)."""
    thr = result.perception.perceived_thresholds[3]
    over = np.maximum(np.abs(result.perceived_simulated[:, 3]) - thr, 0.0)
    return float(over.sum() * result.dt)


def test_weight_reduces_the_above_threshold_rotation_of_a_tilt_step():
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _tilt_step()
    base = {"horizon": 1.5, "n_blocks": 8, "first_block": 0.02}
    runs = {}
    for w in (0.0, 20.0):
        alg = MPCCueing(plat, DT, perc, {**base, "false_cue": {"weight": w}})
        res = simulate(alg, plat, traj, perc, preview="oracle")
        assert not res.violations
        runs[w] = _above(res)
    assert runs[0.0] > 0  # without the hinge the tilt is felt
    assert runs[20.0] < 0.5 * runs[0.0]


def test_hinge_is_off_by_default_and_its_slacks_follow_the_inputs():
    """Off by default; on, its slacks are the variables right after the inputs (before the
    soft rows' slacks, which DAQP takes as soft rows and its C export needs last)."""
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), SMALL)
    assert alg.qp.fc is None and alg.qp.n_fc == 0
    qp = _mpc(1.0).qp
    nu, K = qp.nu, qp.n_fc
    assert K > 0 and qp.n == nu + K + qp.n_soft
    cols = np.flatnonzero(np.any(qp.A[qp.groups["false_cue_slack"].start:
                                      qp.groups["false_cue_slack"].stop] != 0, axis=0))
    assert list(cols) == list(range(nu, nu + K))
    np.testing.assert_array_equal(np.diag(qp.P)[nu:nu + K], qp.fc.p_diag)


@pytest.mark.parametrize("bad", [{"weight": -1.0}, {"weight": [1.0, 2.0]}, {"weight": True},
                                 {"weight": "heavy"},
                                 {"force_weight": -2.0}, {"force_weight": [1.0]},
                                 {"points": 0}, {"threshold": -0.5}, {"threshold": "one"},
                                 {"tilt_weight": -1.0}, {"tilt_weight": [1.0, 2.0]},
                                 {"tilt_weight": 2.0, "threshold": 0.0}])
def test_bad_false_cue_parameters_are_refused_by_name(bad):
    key = next(iter(bad))
    with pytest.raises(ConfigError, match=f"false_cue.{key}"):
        MPCCueing(load_platform("hexapod"), DT, get_perception("reid-nahon"),
                  {**SMALL, "false_cue": bad})
