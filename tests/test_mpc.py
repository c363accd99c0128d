"""The MPC cueing controller: QP assembly, tracking, constraints, tilt coordination, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing, PredictionModel, solve_offline
from mpc_cueing.cueing.registry import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.perception import IdentityPerception, get_perception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import IdealPlatform, load_platform
from mpc_cueing.signals import Trajectory
from mpc_cueing.vehicle import make_scenario

DT = 0.01


def _smooth_reference(n: int, amp: np.ndarray, freq: np.ndarray, phase: np.ndarray) -> Trajectory:
    t = np.arange(n) * DT
    ramp = np.clip(t / 0.5, 0, 1)
    sig = ramp[:, None] * amp * np.sin(2 * np.pi * np.outer(t, freq) + phase)
    f = sig[:, :3] + np.array([0, 0, G])
    return Trajectory(t, f, sig[:, 3:], name="smooth")


def _busy_reference(n: int) -> Trajectory:
    """Every channel moving (forces of 0.3-2 m/s^2, rates of 0.05-0.1 rad/s, 0.2-0.5 Hz):
    the reference of the controller-level tests on the hexapod."""
    return _smooth_reference(n, np.array([2.0, 1.5, 0.3, 0.05, 0.05, 0.1]),
                             np.array([0.3, 0.4, 0.5, 0.3, 0.4, 0.2]), np.zeros(6))


def _direct_cost(alg: MPCCueing, x: np.ndarray, s0: np.ndarray, z_sim: np.ndarray,
                 z_veh: np.ndarray, preview: np.ndarray, a_prev: np.ndarray) -> float:
    """The cost of ``x`` built directly: the CasADi step function sample by sample, the
    vehicle through the perception model's own simulator, the weights as documented."""
    qp, m = alg.qp, alg.model
    p = alg.parameters["weights"]
    nd = m.nd
    dofs = m.dofs
    acc = qp.accelerations(x)[alg.lifted.block_of_sample]  # (H, nd)
    thr = alg.perception.perceived_thresholds
    We = np.asarray(p["perceived"]) / thr ** 2
    lim = alg.platform.limits
    half = 0.5 * (lim.position[dofs, 1] - lim.position[dofs, 0])
    vmax, amax = lim.velocity[dofs], lim.acceleration[dofs]
    ws = np.concatenate([p["position"] / half ** 2, np.full(nd, p["velocity"]) / vmax ** 2])
    wt = np.concatenate([p["terminal_position"] / half ** 2,
                         np.full(nd, p["terminal_velocity"]) / vmax ** 2])
    y_ref = alg.perception.simulate(preview - REST, DT, x0=z_veh)
    s, z = s0.copy(), z_sim.copy()
    cost = 0.0
    for i in range(alg.H):
        s_new, z_next, y = (np.array(v).ravel() for v in m.step(s, z, acc[i]))
        e = y - y_ref[i]
        cost += DT * (e @ (We * e) + s_new @ (ws * s_new)
                      + acc[i] @ (p["acceleration"] / amax ** 2 * acc[i]))
        s, z = s_new, z_next
    cost += s @ (wt * s)
    blen = np.asarray(alg.blocks, float)
    U = qp.accelerations(x)
    prev = a_prev
    for b in range(alg.lifted.nb):
        dtb = DT if b == 0 else 0.5 * (blen[b] + blen[b - 1]) * DT
        d = U[b] - prev
        cost += d @ (p["jerk"] / amax ** 2 * d) / dtb
        prev = U[b]
    return float(cost)


def test_assembled_qp_equals_a_direct_construction():
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    alg = MPCCueing(plat, DT, perc, {"horizon": 0.12, "n_blocks": 4, "first_block": 0.02,
                                      "constraints": {"points": 4}})
    rng = np.random.default_rng(1)
    nd = alg.model.nd
    s0 = np.concatenate([rng.uniform(-0.05, 0.05, nd), rng.uniform(-0.1, 0.1, nd)])
    z_sim = rng.normal(0, 0.2, alg.model.nz)
    z_veh = rng.normal(0, 0.2, alg.model.nz)
    preview = REST + rng.normal(0, 1.0, (alg.H, 6)) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
    a_prev = rng.normal(0, 0.5, nd)
    r = (preview - REST).ravel()
    q = alg.qp.linear_cost(s0, z_sim - z_veh, r, a_prev)
    c0 = _direct_cost(alg, np.zeros(alg.qp.n), s0, z_sim, z_veh, preview, a_prev)
    for _ in range(3):
        x = np.zeros(alg.qp.n)
        x[:alg.qp.nu] = rng.uniform(-1, 1, alg.qp.nu)
        direct = _direct_cost(alg, x, s0, z_sim, z_veh, preview, a_prev) - c0
        assembled = 0.5 * x @ alg.qp.P @ x + q @ x
        assert assembled == pytest.approx(direct, rel=1e-8, abs=1e-9)
    # the position rows: p + c v at the constraint points over the half range
    x = np.zeros(alg.qp.n)
    x[:alg.qp.nu] = rng.uniform(-1, 1, alg.qp.nu)
    acc = alg.qp.accelerations(x)[alg.lifted.block_of_sample]
    s, traj = s0.copy(), []
    for i in range(alg.H):
        s = alg.model.As @ s + alg.model.Bs @ acc[i]
        traj.append(s)
    traj = np.array(traj)
    l, _ = alg.qp.bounds(s0)
    g = alg.qp.groups["position"]
    rows = alg.qp.A[g.start:g.stop] @ x + alg.qp.F[g.start:g.stop] @ s0
    lim = plat.limits
    half = 0.5 * (lim.position[:, 1] - lim.position[:, 0])
    expect = ((traj[alg.qp.points, :nd] + alg.qp.brake_time * traj[alg.qp.points, nd:])
              / half).ravel()
    np.testing.assert_allclose(rows, expect, atol=1e-12)
    assert np.all(np.isfinite(l))


def test_linear_model_is_the_jacobian_of_the_exact_head_motion():
    plat = load_platform("hexapod")
    m = PredictionModel.build(plat, IdentityPerception(), DT)
    # pitch gives -g theta on f_x, roll +g phi on f_y; angular acceleration x head offset
    np.testing.assert_allclose(m.Cs[0, 4], -G)
    np.testing.assert_allclose(m.Cs[1, 3], G)
    r = plat.head_position
    np.testing.assert_allclose(m.Ds[:3, 3:], -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]],
                                                        [-r[1], r[0], 0]]), atol=1e-12)


def test_ideal_platform_reproduces_the_perceived_reference():
    plat = IdealPlatform()
    perc = get_perception("reid-nahon")
    traj = _smooth_reference(300, np.array([1.0, 0.8, 0.5, 0.05, 0.04, 0.06]),
                             np.array([0.4, 0.3, 0.7, 0.5, 0.6, 0.35]), np.zeros(6))
    params = {"horizon": 0.5, "n_blocks": 10, "first_block": 0.05,
              "weights": {"position": 0.0, "velocity": 0.0, "acceleration": 1e-6, "jerk": 1e-8,
                          "terminal_position": 0.0, "terminal_velocity": 0.0},
              "constraints": {"terminal": "none"},
              "solver": {"osqp": {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 4000}}}
    alg = MPCCueing(plat, DT, perc, params)
    res = simulate(alg, plat, traj, perc, preview="oracle")
    assert res.score < 0.05  # RMS perceived error in perceived thresholds
    assert res.diagnostics["fallbacks"] == 0


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
       st.lists(st.floats(0.1, 1.0), min_size=6, max_size=6),
       st.sampled_from(["oracle", "hold"]))
def test_constraints_hold_on_random_references(amp, freq, mode):
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    scale = np.array([4.0, 4.0, 2.0, 0.3, 0.3, 0.3])  # far beyond what the platform can follow
    traj = _smooth_reference(250, np.asarray(amp) * scale, np.asarray(freq), np.zeros(6))
    alg = MPCCueing(plat, DT, perc, {"horizon": 1.0, "n_blocks": 5})
    res = simulate(alg, plat, traj, perc, preview=mode)
    assert res.violations == []
    lim = plat.limits
    # the MPC's own commands stay inside the DOF limits (the safety layer barely acts)
    assert np.all(res.command <= lim.position[:, 1] + 1e-9)
    assert np.all(res.command >= lim.position[:, 0] - 1e-9)
    act = plat.actuator_limits
    assert np.all(res.lengths <= act.max_length + 1e-9)
    assert np.all(res.lengths >= act.min_length - 1e-9)
    # the safety layer acts on few steps (a clamp is recorded per DOF it changes)
    clamped_steps = {k for k, _ in res.clamps}
    assert len(clamped_steps) <= 0.02 * traj.n


def test_sustained_acceleration_is_rendered_by_tilt_within_the_rate_limit():
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    n = 800
    t = np.arange(n) * DT
    fx = 1.5 * np.clip((t - 0.5) / 0.5, 0, 1)
    traj = Trajectory(t, np.column_stack([fx, np.zeros(n), np.full(n, G)]), np.zeros((n, 3)))
    rate = 0.06  # rad/s, about the pitch-rate threshold
    alg = MPCCueing(plat, DT, perc, {"horizon": 1.0, "n_blocks": 5,
                                      "constraints": {"tilt_rate_limit": rate}})
    res = simulate(alg, plat, traj, perc, preview="hold")
    pitch = res.pose[:, 4]
    # nose up (negative pitch) toward asin(1.5 / g), the surge back near neutral
    assert pitch[-1] < -0.6 * np.arcsin(1.5 / G)
    assert abs(res.pose[-1, 0]) < 0.5 * plat.limits.position[0, 1]
    assert np.max(np.abs(res.velocity[:, 4])) <= rate * 1.05
    assert res.violations == []
    assert res.perceived_simulated[-1, 0] == pytest.approx(res.perceived_reference[-1, 0],
                                                           rel=0.25)


class _FailingMPC(MPCCueing):
    """Injects solver failures from step ``start`` on, ``count`` of them."""

    def __init__(self, *a, start: int = 0, count: int = 0, **kw):
        super().__init__(*a, **kw)
        self._start, self._count = start, count

    def step(self, sample, preview, state):
        if sample.k == self._start:
            self.fail_next = self._count
        return super().step(sample, preview, state)


@pytest.mark.parametrize("count", [5, 200])
def test_injected_solver_failure_falls_back_and_stays_feasible(count):
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _smooth_reference(400, np.array([3.0, 2.0, 0.5, 0.1, 0.1, 0.2]),
                             np.array([0.3, 0.4, 0.5, 0.3, 0.4, 0.2]), np.zeros(6))
    alg = _FailingMPC(plat, DT, perc, {"horizon": 1.0, "n_blocks": 5}, start=100, count=count)
    res = simulate(alg, plat, traj, perc, preview="oracle")
    d = res.diagnostics
    assert d["status"]["failed"] == count
    assert d["fallback_shifted_plan"] >= min(count, 50)
    if count > alg.H:
        assert d["fallback_washout"] > 0
    assert res.violations == []
    assert plat.check(res.command, res.velocity, res.acceleration) == []


def test_the_backends_agree_on_the_first_move():
    """DAQP, OSQP finished by DAQP and PIQP in closed loop: the same moves (without a time
    budget, which a busy machine could hit)."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(120)
    out = {}
    for backend in ("daqp", "osqp", "piqp"):
        alg = MPCCueing(plat, DT, perc, {"solver": {"backend": backend, "max_time_ms": 0.0}})
        res = simulate(alg, plat, traj, perc, preview="oracle")
        out[backend] = res.acceleration
    for backend in ("daqp", "osqp"):
        err = np.abs(out[backend] - out["piqp"]) / plat.limits.acceleration
        assert err.max() < 1e-3, backend


@pytest.mark.parametrize("name", ["rpz-3dof", "rail-yaw-2dof", "vehicle-4post", "hexapod-scale",
                                  "ideal-6dof"])
def test_every_platform_and_identity_perception(name):
    plat = load_platform(name)
    traj = _smooth_reference(150, np.array([1.0, 1.0, 0.3, 0.05, 0.05, 0.1]),
                             np.array([0.3, 0.4, 0.5, 0.3, 0.4, 0.2]), np.zeros(6))
    for perc in (get_perception("reid-nahon"), IdentityPerception()):
        alg = make_algorithm("mpc", plat, DT, perc, {"horizon": 0.5, "n_blocks": 5,
                                                     "first_block": 0.1})
        res = simulate(alg, plat, traj, perc, preview="hold")
        assert res.violations == []
        assert np.all(res.command[:, ~plat.dof_mask] == 0)


def test_offline_design_is_feasible_and_beats_the_neutral_platform():
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(300)
    plan = solve_offline(plat, perc, traj, interval=0.1)
    res = simulate(plan, plat, traj, perc)
    neutral = simulate(make_algorithm("neutral", plat, DT, perc), plat, traj, perc)
    assert res.violations == []
    assert res.score < 0.5 * neutral.score


def test_offline_design_says_when_piqp_fails(monkeypatch):
    """A first pass PIQP does not solve is an error that names it; a later one keeps the last
    solved pass's design (here the first's, linearised about neutral), with a warning and
    ``info["status"] == "partial"``."""
    import piqp

    from mpc_cueing.cueing.mpc import offline

    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(200)
    monkeypatch.setitem(offline.OFFLINE_PIQP_SETTINGS, "max_iter", 1)
    with pytest.raises(RuntimeError, match="PIQP stopped with .* on pass 1"):
        solve_offline(plat, perc, traj, interval=0.1)
    monkeypatch.setitem(offline.OFFLINE_PIQP_SETTINGS, "max_iter", 200)
    calls = []
    real = piqp.SparseSolver

    class SecondFails:  # the real solver, with the second pass's solve cut to one iteration
        def __init__(self):
            self._s = real()
            self.settings, calls[:] = self._s.settings, calls + [1]

        def __getattr__(self, name):
            return getattr(self._s, name)

        def setup(self, *args):
            if len(calls) == 2:
                self._s.settings.max_iter = 1
            return self._s.setup(*args)

    monkeypatch.setattr(piqp, "SparseSolver", SecondFails)
    with pytest.warns(UserWarning, match="on pass 2 .*: the design is the previous pass's"):
        plan = solve_offline(plat, perc, traj, interval=0.1)
    assert plan.info["status"] == "partial" and len(plan.info["passes"]) == 2
    monkeypatch.setattr(piqp, "SparseSolver", real)
    first = solve_offline(plat, perc, traj, interval=0.1, passes=1)
    assert first.info["status"] == "solved"
    np.testing.assert_allclose(plan.poses, first.poses)  # the first pass's design


@pytest.mark.parametrize("params, key", [
    ({"horizon": 0.015}, "horizon"),
    ({"n_blocks": 0}, "n_blocks"),
    ({"weights": {"perceived": [1, 1]}}, "weights.perceived"),
    ({"constraints": {"terminal": "box"}}, "constraints.terminal"),
    ({"solver": {"backend": "cvx"}}, "solver.backend"),
    ({"solver": {"osqp": {"bogus": 1}}}, "solver.osqp"),
    ({"predictor": {"kind": "psychic"}}, "predictor.kind"),
    ({"constraints": {"relinearise_every": 0}}, "constraints.relinearise_every"),
    ({"nonsense": 1}, "nonsense"),
    ({"hold": {"perceived": [1, 1, 1]}}, "hold.perceived"),
    ({"hold": {"perceived_decay_time": -1.0}}, "hold.perceived_decay_time"),
    ({"hold": {"predictor": "crystal-ball"}}, "hold.predictor"),
    ({"hold": {"decay_time": 0.0}}, "hold.decay_time"),
    ({"hold": {"lowpass_time": [1.0, 2.0]}}, "hold.lowpass_time"),
    ({"solver": {"whiten": "yes"}}, "solver.whiten"),
    ({"solver": {"accept_inaccurate": 0}}, "solver.accept_inaccurate"),
    ({"weights": {"perceived_decay_time": [1.0, 2.0]}}, "weights.perceived_decay_time"),
])
def test_bad_parameters_name_the_key(params, key):
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        MPCCueing(IdealPlatform(), DT, IdentityPerception(), params)


def test_perceived_discount_is_per_channel():
    from mpc_cueing.cueing.mpc.qp import perceived_discount

    d = perceived_discount([1.0, 0.5, 0.0, 0.25, 0.25, 2.0], 50, DT)
    t = np.arange(50) * DT
    np.testing.assert_allclose(d[:, 0], np.exp(-t))
    np.testing.assert_allclose(d[:, 1], np.exp(-t / 0.5))
    np.testing.assert_allclose(d[:, 2], 1.0)  # 0 = no discount
    np.testing.assert_allclose(perceived_discount(0.5, 50, DT), np.repeat(d[:, 1:2], 6, axis=1))
    # the QP with a per-channel discount equals the direct construction of its cost
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    tau = [0.05, 0.03, 0.02, 0.04, 0.04, 0.0]
    base = {"horizon": 0.12, "n_blocks": 4, "first_block": 0.02, "constraints": {"points": 4}}
    alg = MPCCueing(plat, DT, perc, {**base, "weights": {"perceived_decay_time": tau}})
    ref = MPCCueing(plat, DT, perc, base)
    Ge = alg.lifted.Gam_e.reshape(alg.H * 6, alg.qp.nu) * alg.qp.sa
    We = np.asarray(alg.parameters["weights"]["perceived"]) / perc.perceived_thresholds ** 2
    dW = ((perceived_discount(tau, alg.H, DT) - 1.0) * We).ravel() * DT
    nu = alg.qp.nu
    np.testing.assert_allclose(alg.qp.P[:nu, :nu] - ref.qp.P[:nu, :nu],
                               2.0 * Ge.T @ (Ge * dW[:, None]), atol=1e-9 * np.abs(ref.qp.P).max())


def test_a_held_preview_is_solved_with_the_hold_weights():
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(150)
    params = {"horizon": 1.0, "n_blocks": 5}
    runs = {}
    for mode in ("hold", "oracle"):
        alg = MPCCueing(plat, DT, perc, params)
        assert alg.qp_hold is not None
        res = simulate(alg, plat, traj, perc, preview=mode)
        runs[mode] = res
        assert res.violations == []
    # hold: every step (the preview is the current sample held); oracle: only steps where the
    # true future is constant (none in this reference after its first sample)
    assert runs["hold"].diagnostics["hold_solves"] == traj.n
    assert runs["oracle"].diagnostics["hold_solves"] <= 1
    # the hold QP discounts the far horizon: its perceived weight is smaller, the rows equal
    alg = MPCCueing(plat, DT, perc, params)
    assert np.all(np.diag(alg.qp_hold.P) <= np.diag(alg.qp.P) + 1e-12)
    assert np.array_equal(alg.qp_hold.A, alg.qp.A)
    # with detection off (or hold weights equal to the base ones) there is one QP
    off = MPCCueing(plat, DT, perc, {**params, "hold": {"detect": False}})
    assert off.qp_hold is None
    same = MPCCueing(plat, DT, perc, {**params, "hold": {"perceived_decay_time": 0.0}})
    assert same.qp_hold is None
    res = simulate(off, plat, traj, perc, preview="hold")
    assert res.diagnostics["hold_solves"] == 0
    assert res.score != pytest.approx(runs["hold"].score, rel=1e-6)


def test_a_guessed_preview_is_solved_with_the_hold_weights():
    """A preview the harness marks as a real-time guess is solved with the hold QP's weights:
    a model's prediction (``vehicle``, ``lap``) under ``hold.guesses`` (the default), else
    with the base ones like the true future; a decaying sample (``decay``) always, as a held
    one is."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    params = {"horizon": 1.0, "n_blocks": 5}
    off = {**params, "hold": {"guesses": False}}
    traj = _busy_reference(120)
    runs = {key: simulate(MPCCueing(plat, DT, perc, p), plat, traj, perc, preview="decay")
            for key, p in (("on", params), ("off", off))}
    for r in runs.values():
        assert r.diagnostics["hold_solves"] == traj.n and r.violations == []
    np.testing.assert_allclose(runs["off"].pose, runs["on"].pose, rtol=0, atol=1e-12)
    car = make_scenario("lane-change", DT).slice(200, 320)
    model = {key: simulate(MPCCueing(plat, DT, perc, p), plat, car, perc, preview="vehicle")
             for key, p in (("on", params), ("off", off))}
    assert model["on"].diagnostics["hold_solves"] == car.n
    assert model["off"].diagnostics["hold_solves"] <= 1
    assert model["on"].violations == [] and model["off"].violations == []
    assert np.abs(model["on"].pose - model["off"].pose).max() > 1e-6
    # called directly, a window is taken for the true future until the caller says otherwise
    state = plat.neutral_state()
    for guesses, mode, solves in ((True, None, 1), (True, "vehicle", 1), (False, "vehicle", 0),
                                  (False, None, 0), (False, "decay", 1)):
        alg = MPCCueing(plat, DT, perc, {**params, "hold": {"guesses": guesses}})
        alg.reset(traj.sample(0), state)
        window = np.repeat(traj.reference[:1], alg.preview_samples, axis=0) * np.linspace(
            1.0, 0.5, alg.preview_samples)[:, None]
        alg.step(traj.sample(0), window, state)
        alg.set_preview_guessed(True, mode)
        alg.step(traj.sample(1), window, state)
        assert alg.diagnostics()["hold_solves"] == solves, (guesses, mode)


def test_the_hold_predictor_replaces_only_held_previews():
    """``hold.predictor = "blend"``: a held preview is replaced by the blend prediction (the
    same as ``predictor.kind = "blend"`` with those times), a true future is used as given."""
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(150)
    times = {"lowpass_time": [0.5, 10, 10, 10, 10, 10], "decay_time": [3, 0.4, 0.15, 0.3, 0.7,
                                                                      0.3],
             "band_time": [0.3, 0.05, 0.0, 0.03, 0.07, 0.0]}
    base = {"horizon": 1.0, "n_blocks": 5}
    # without a hold QP (hold weights = base weights), so both solve the base QP
    in_hold = {**base, "hold": {"predictor": "blend", "perceived_decay_time": 0.0, **times}}
    everywhere = {**base, "predictor": {"kind": "blend", **times}}
    a = simulate(MPCCueing(plat, DT, perc, in_hold), plat, traj, perc, preview="hold")
    b = simulate(MPCCueing(plat, DT, perc, everywhere), plat, traj, perc, preview="hold")
    assert a.diagnostics["hold_predictions"] == traj.n
    # (to rounding: the band-limited blend sums three small products, whose BLAS summation
    # order can depend on where each controller's arrays sit in memory)
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)
    plain = {**base, "hold": {"predictor": "held", "perceived_decay_time": 0.0}}
    c = simulate(MPCCueing(plat, DT, perc, plain), plat, traj, perc, preview="hold")
    assert not np.allclose(a.pose, c.pose)
    # oracle: the true future is used as is (past the trajectory's end, the vehicle at rest):
    # no preview is constant, so the hold predictor never runs
    o = simulate(MPCCueing(plat, DT, perc, in_hold), plat, traj, perc, preview="oracle")
    p = simulate(MPCCueing(plat, DT, perc, plain), plat, traj, perc, preview="oracle")
    assert o.diagnostics["hold_predictions"] == 0
    assert np.array_equal(o.pose, p.pose)


def test_an_inaccurate_solve_falls_back_unless_accepted():
    from mpc_cueing.cueing.mpc.qp import QPResult

    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    traj = _busy_reference(60)
    out = {}
    for accept in (False, True):
        alg = MPCCueing(plat, DT, perc, {"horizon": 1.0, "n_blocks": 5,
                                         "solver": {"accept_inaccurate": accept}})
        for mode in ("preview", "hold")[:1 + (alg.qp_hold is not None)]:
            solver = alg.solver(mode)
            inner = solver.solve

            def solve(_inner=inner, _alg=alg):
                r = _inner()
                if _alg._k % 7 == 3:  # an every-seventh-step solve stopped short
                    return QPResult(r.x, "solved_inaccurate", r.iterations, r.solve_time)
                return r
            solver.solve = solve
        res = simulate(alg, plat, traj, perc, preview="oracle")
        assert res.violations == []
        out[accept] = res.diagnostics
    assert out[False]["status"]["solved_inaccurate"] == out[True]["status"]["solved_inaccurate"]
    assert out[False]["fallbacks"] >= out[False]["status"]["solved_inaccurate"] - 1
    assert out[True]["fallbacks"] == 0


def test_the_real_time_path_runs_on_one_blas_thread():
    """The controller pins the process's BLAS to one thread when a run starts, and the
    harness keeps one thread inside its loop."""
    from threadpoolctl import threadpool_limits

    from mpc_cueing._threads import blas_threads

    plat = load_platform("rpz-3dof")
    seen = []
    alg = MPCCueing(plat, DT, None, {"horizon": 0.5, "n_blocks": 5, "first_block": 0.05})
    step = alg.step

    def watching_step(*args):
        seen.append(max(blas_threads(), default=1))
        return step(*args)

    alg.step = watching_step
    with threadpool_limits(limits=2, user_api="blas"):
        simulate(alg, plat, _busy_reference(20), None, preview="hold")
    assert seen and max(seen) == 1


def test_the_cli_passes_the_solver_backend(tmp_path, capsys):
    """``simulate --solver`` sets the MPC's backend (the metrics name it); for an algorithm
    without a QP it is a one-line error."""
    import json

    from mpc_cueing.cli import main

    n = 60
    t = np.arange(n) * DT
    f = np.column_stack([0.5 * np.sin(t), np.zeros(n), np.full(n, 9.81)])
    path = tmp_path / "in.csv"
    Trajectory(t, f, np.zeros((n, 3))).to_csv(path)
    met = tmp_path / "m.json"
    args = ["simulate", "--input", str(path), "--platform", "rpz-3dof", "--quiet",
            "--output", str(tmp_path / "o.csv"), "--metrics", str(met)]
    assert main([*args, "--algorithm", "mpc", "--solver", "osqp"]) == 0
    assert json.loads(met.read_text())["diagnostics"]["backend"] == "osqp"
    assert main([*args, "--algorithm", "classical", "--solver", "osqp"]) == 2
    err = capsys.readouterr().err
    assert "--solver" in err and len(err.strip().splitlines()) == 1
