"""The vestibular models' interface for the MPC and the harness: state-space structure, steady
state, CasADi, python-control, sub-models, dead zone, invariants and bad input."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mpc_cueing.constants import CHANNELS, G
from mpc_cueing.perception import (
    REST,
    IdentityPerception,
    VestibularModel,
    canal_reid_nahon,
    deadzone,
    get_perception,
    otolith_telban_cardullo,
    reid_nahon,
    telban_cardullo,
)
from mpc_cueing.signals import Trajectory

MODELS = ("reid-nahon", "telban-cardullo", "telban-cardullo-simplified")
_CACHE: dict[str, VestibularModel] = {}


def _model(name: str) -> VestibularModel:
    if name not in _CACHE:
        m = get_perception(name)
        assert isinstance(m, VestibularModel)
        _CACHE[name] = m
    return _CACHE[name]


# ---------------------------------------------------------------------------- structure
@pytest.mark.parametrize("name", MODELS)
def test_state_space_structure(name: str) -> None:
    m = _model(name)
    c = m.state_space("continuous")
    assert c.dt is None and c.kind == "continuous"
    assert c.input_names == CHANNELS
    assert c.output_names == tuple(f"perc_{ch}" for ch in CHANNELS)
    assert len(c.state_names) == c.A.shape[0] == m.n_states
    assert len(set(c.state_names)) == len(c.state_names)
    mask = np.zeros_like(c.A, dtype=bool)
    for j, ch in enumerate(CHANNELS):
        sl = c.channel_states[ch]
        mask[sl, sl] = True
        assert all(s.startswith(ch + ".") for s in c.state_names[sl])
        assert np.any(c.B[sl, j] != 0)
        others = [k for k in range(6) if k != j]
        assert np.all(c.B[sl][:, others] == 0) and np.all(c.C[others][:, sl] == 0)
    assert np.all(c.A[~mask] == 0), "block diagonal"
    assert np.all(np.triu(c.A, 1) == 0), "lower triangular chains"
    assert np.all(c.D == np.diag(np.diag(c.D)))
    # poles are exactly the published time constants
    poles = np.sort(-1.0 / np.diag(c.A))
    assert np.all(poles > 0)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(c.A).real), np.sort(np.diag(c.A)))
    d = m.state_space("discrete", 0.01)
    assert d.dt == 0.01 and d.kind == "discrete"
    assert len(d.state_names) == d.A.shape[0] == m.n_discrete_states
    lags = m.hold - 1  # the cubic hold keeps two earlier samples per channel
    dmask = np.zeros_like(d.A, dtype=bool)
    for ch in CHANNELS:
        sl, csl = d.channel_states[ch], c.channel_states[ch]
        dmask[sl, sl] = True
        names = d.state_names[sl]
        assert names == tuple(f"{ch}.input_lag{i + 1}" for i in range(lags)) + c.state_names[csl]
        # the block's own poles, then exact zeros for the delays
        np.testing.assert_allclose(np.diag(d.A[sl, sl])[lags:],
                                   np.exp(np.diag(c.A[csl, csl]) * 0.01), rtol=1e-14)
        assert np.all(np.diag(d.A[sl, sl])[:lags] == 0)
    assert np.all(d.A[~dmask] == 0) and np.all(np.triu(d.A, 1) == 0)
    assert m.state_space("discrete", 0.01) is d  # cached
    with pytest.raises(ValueError, match="read-only|not writeable"):
        c.A[0, 0] = 1.0


def test_reid_nahon_time_constants_in_state_space() -> None:
    c = _model("reid-nahon").state_space()
    tau = -1.0 / np.diag(c.A)
    names = dict(zip(c.state_names, tau, strict=True))
    assert names["omega_x.cupula"] == pytest.approx(6.1)
    assert names["omega_y.cupula"] == pytest.approx(5.3)
    assert names["omega_z.cupula"] == pytest.approx(10.2)
    assert names["omega_z.adaptation"] == pytest.approx(30.0)
    assert names["omega_z.cupula_short"] == pytest.approx(0.1)
    assert names["f_z.otolith_lag"] == pytest.approx(5.33)
    assert names["f_z.otolith_short"] == pytest.approx(0.66)


@pytest.mark.parametrize("name", MODELS)
def test_steady_state(name: str) -> None:
    m = _model(name)
    u = np.array([0.7, -1.1, 0.3, 0.2, -0.05, 0.4])
    x = m.steady_state(u)
    c = m.state_space()
    np.testing.assert_allclose(c.A @ x + c.B @ u, 0.0, atol=1e-15)
    np.testing.assert_allclose(c.C @ x + c.D @ u, m.dc_gain * u, atol=1e-15)
    d = m.state_space("discrete", 0.02)
    xd = m.steady_state(u, 0.02)
    assert xd.shape == (m.n_discrete_states,)
    np.testing.assert_allclose(d.A @ xd + d.B @ u, xd, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(d.C @ xd + d.D @ u, m.dc_gain * u, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_casadi_model_matches_numpy(name: str, kind: str) -> None:
    m = _model(name)
    dt = None if kind == "continuous" else 0.01
    cm = m.casadi_model(kind, dt)
    ss = m.state_space(kind, dt)
    assert cm.kind == kind and cm.state_names == ss.state_names
    assert cm.input_names == CHANNELS
    assert cm.function.name_in() == ["x", "u"]
    assert cm.function.name_out() == ["xdot" if kind == "continuous" else "x_next", "y"]
    rng = np.random.default_rng(3)
    nx = ss.n_states
    for _ in range(3):
        x, u = rng.standard_normal(nx), rng.standard_normal(6)
        rhs, y = cm.function(x, u)
        np.testing.assert_allclose(np.array(rhs).ravel(), ss.A @ x + ss.B @ u, rtol=1e-14,
                                   atol=1e-14)
        np.testing.assert_allclose(np.array(y).ravel(), ss.C @ x + ss.D @ u, rtol=1e-14,
                                   atol=1e-14)
    # usable with MX (Opti) and the Jacobians are the matrices
    jac = ca.Function("j", [cm.x, cm.u], [ca.jacobian(cm.rhs, cm.x), ca.jacobian(cm.y, cm.u)])
    ja, jd = jac(np.zeros(nx), np.zeros(6))
    np.testing.assert_allclose(np.array(ja), ss.A, atol=1e-15)
    np.testing.assert_allclose(np.array(jd), ss.D, atol=1e-15)
    xm, um = ca.MX.sym("x", nx), ca.MX.sym("u", 6)
    assert cm.function(xm, um)[0].shape == (nx, 1)


@pytest.mark.parametrize("name", MODELS)
def test_discrete_casadi_rollout_equals_perceive(name: str) -> None:
    m = _model(name)
    rng = np.random.default_rng(5)
    u = np.cumsum(rng.standard_normal((200, 6)), axis=0) * 0.05
    y_ref = m.simulate(u, 0.01)
    cm = m.casadi_model("discrete", 0.01)
    x = m.steady_state(u[0], 0.01)
    out = []
    for k in range(u.shape[0]):
        xn, y = cm.function(x, u[k])
        out.append(np.array(y).ravel())
        x = np.array(xn).ravel()
    np.testing.assert_allclose(np.array(out), y_ref, rtol=1e-10, atol=1e-12)


def test_to_control_objects() -> None:
    import control

    m = _model("reid-nahon")
    sys = m.to_control("ss")
    assert isinstance(sys, control.StateSpace) and sys.dt in (0, None)
    assert list(sys.input_labels) == list(CHANNELS)
    assert list(sys.output_labels) == [f"perc_{c}" for c in CHANNELS]
    assert list(sys.state_labels) == list(m.state_space().state_names)
    sysd = m.to_control("ss", dt=0.01)
    assert sysd.dt == 0.01
    np.testing.assert_array_equal(sysd.A, m.state_space("discrete", 0.01).A)
    tf = m.to_control("tf")
    assert isinstance(tf, control.TransferFunction) and tf.ninputs == tf.noutputs == 6
    tfd = m.to_control("tf", dt=0.01)
    z = np.exp(1j * np.array([0.5, 5.0]) * 0.01)
    for j in (0, 4):
        np.testing.assert_allclose(tfd[j, j](z), sysd[j, j](z), rtol=1e-6)
    with pytest.raises(ValueError, match="form"):
        m.to_control("zpk")


# ---------------------------------------------------------------------------- sub-models
def test_channel_subset() -> None:
    m = _model("telban-cardullo")
    sub = m.channels([0, 4])
    assert sub.channel_names == ("f_x", "omega_y")
    assert m.channels(["omega_y", "f_x"]).channel_names == ("f_x", "omega_y")
    np.testing.assert_array_equal(sub.thresholds, m.thresholds[[0, 4]])
    np.testing.assert_array_equal(sub.peak_gain, m.peak_gain[[0, 4]])
    rng = np.random.default_rng(2)
    ref = REST + rng.standard_normal((300, 6))
    full = m.perceive_array(ref, 0.01)
    # the same arithmetic up to the order of the sums over the (zero) other channels' states
    tol = {"rtol": 1e-12, "atol": 1e-13}
    np.testing.assert_allclose(sub.perceive_array(ref, 0.01), full[:, [0, 4]], **tol)
    np.testing.assert_allclose(sub.perceive_array(ref[:, [0, 4]], 0.01), full[:, [0, 4]], **tol)
    ss = m.state_space("discrete", 0.01, channels=["f_x", "omega_y"])
    n_sub = 2 + 3 + 2 * (m.hold - 1)  # otolith 2, canal 3 states, the hold's earlier samples
    assert ss.input_names == ("f_x", "omega_y") and ss.A.shape == (n_sub, n_sub)
    assert sub.hold == m.hold
    full_ss = m.state_space("discrete", 0.01)
    idx = np.r_[full_ss.channel_states["f_x"], full_ss.channel_states["omega_y"]]
    np.testing.assert_array_equal(ss.A, full_ss.A[np.ix_(idx, idx)])
    np.testing.assert_array_equal(sub.casadi_model().function.size1_in(1), 2)
    with pytest.raises(ValueError, match="omega_w"):
        m.channels(["omega_w"])
    with pytest.raises(ValueError, match="index 9"):
        m.channels([9])


# ---------------------------------------------------------------------------- dead zone
def test_deadzone_function() -> None:
    y = np.array([[-0.3, 0.05, 0.2], [0.1, -0.1, 0.0]])
    np.testing.assert_allclose(deadzone(y, 0.1), [[-0.2, 0.0, 0.1], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(deadzone(y, 0.1, mode="gate"), [[-0.3, 0.0, 0.2], [0, 0, 0]])
    with pytest.raises(ValueError, match="mode"):
        deadzone(y, 0.1, mode="soft")
    with pytest.raises(ValueError, match="width"):
        deadzone(y, -0.1)


def test_perceive_with_deadzone() -> None:
    m = _model("reid-nahon")
    t = np.arange(0, 20, 0.01)
    w = 0.5  # rad/s, near the otolith's peak
    ref = np.tile(REST, (t.size, 1))
    ref[:, 0] += 0.9 * m.thresholds[0] * np.sin(w * t)  # below threshold
    ref[:, 3] += 3.0 * m.thresholds[3] * np.sin(2.0 * t)  # above
    lin = m.perceive_array(ref, 0.01)
    dz = m.perceive_array(ref, 0.01, deadzone=True)
    assert np.all(dz[:, 0] == 0.0) and np.abs(lin[:, 0]).max() > 0
    np.testing.assert_allclose(dz, deadzone(lin, m.perceived_thresholds))
    assert np.abs(dz[:, 3]).max() > m.thresholds[3]
    custom = m.perceive_array(ref, 0.01, deadzone=np.full(6, 1e-3))
    np.testing.assert_allclose(custom, deadzone(lin, 1e-3))


# ---------------------------------------------------------------------------- invariants
_refs = hnp.arrays(np.float64, (40, 6), elements=st.floats(-5, 5, allow_nan=False))


@settings(max_examples=25, deadline=None)
@given(a=_refs, b=_refs, alpha=st.floats(-3, 3), beta=st.floats(-3, 3),
       name=st.sampled_from(MODELS), dt=st.sampled_from([0.002, 0.01, 0.05]))
def test_superposition(a: np.ndarray, b: np.ndarray, alpha: float, beta: float, name: str,
                       dt: float) -> None:
    m = _model(name)
    ya = m.perceive_array(REST + a, dt)
    yb = m.perceive_array(REST + b, dt)
    yab = m.perceive_array(REST + alpha * a + beta * b, dt)
    scale = (abs(alpha) + abs(beta) + 1) * 5 * m.peak_gain.max()
    np.testing.assert_allclose(yab, alpha * ya + beta * yb, rtol=0, atol=1e-11 * scale)


@settings(max_examples=25, deadline=None)
@given(u=hnp.arrays(np.float64, (6,), elements=st.floats(-8, 8, allow_nan=False)),
       name=st.sampled_from(MODELS), dt=st.floats(1e-3, 0.1), n=st.integers(1, 300))
def test_constant_input_constant_output(u: np.ndarray, name: str, dt: float, n: int) -> None:
    m = _model(name)
    y = m.perceive_array(np.tile(REST + u, (n, 1)), dt)
    np.testing.assert_allclose(y, np.tile(m.dc_gain * u, (n, 1)), rtol=1e-12, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(a=_refs, shift=st.integers(1, 30), name=st.sampled_from(MODELS))
def test_time_invariance(a: np.ndarray, shift: int, name: str) -> None:
    m = _model(name)
    delayed = np.vstack([np.zeros((shift, 6)), a])
    y = m.simulate(a, 0.01, x0=np.zeros(m.n_discrete_states))
    yd = m.simulate(delayed, 0.01, x0=np.zeros(m.n_discrete_states))
    np.testing.assert_allclose(yd[shift:], y, atol=1e-12 * (1 + np.abs(y).max()))


# ---------------------------------------------------------------------------- bad input
def test_unknown_model_name() -> None:
    with pytest.raises(ValueError, match="'reid_nahon'.*reid-nahon"):
        get_perception("reid_nahon")


@pytest.mark.parametrize(("builder", "kw", "param"), [
    (reid_nahon, {"otolith": {"tau_s": -0.66}}, "tau_s"),
    (reid_nahon, {"otolith": {"tau_L": 0.0}}, "tau_L"),
    (reid_nahon, {"otolith": {"K": -0.4}}, "K"),
    (reid_nahon, {"canal": {"T_L": (6.1, -5.3, 10.2)}}, "T_L"),
    (reid_nahon, {"canal": {"T_L": (6.1, 5.3)}}, "T_L"),
    (reid_nahon, {"canal": {"T_a": float("nan")}}, "T_a"),
    (reid_nahon, {"canal": {"T_q": 1.0}}, "T_q"),
    (telban_cardullo, {"canal": {"tau_2": -0.005}}, "tau_2"),
    (telban_cardullo, {"otolith": {"tau_1": "five"}}, "tau_1"),
    (reid_nahon, {"thresholds": [0.17, 0.17, 0.28]}, "thresholds"),
    (reid_nahon, {"thresholds": [0.17, 0.17, 0.28, 0.05, -0.06, 0.04]}, "thresholds"),
])
def test_bad_parameters_are_named(builder: Callable[..., VestibularModel], kw: dict[str, Any],
                                  param: str) -> None:
    with pytest.raises(ValueError, match=param):
        builder(**kw)


def test_bad_parameters_through_registry() -> None:
    with pytest.raises(ValueError, match="tau_s"):
        get_perception("reid-nahon", otolith={"tau_s": -1.0})
    with pytest.raises(ValueError, match="colour"):
        get_perception("reid-nahon", colour="red")
    with pytest.raises(ValueError, match="T_s"):
        canal_reid_nahon(T_s=-0.1)
    with pytest.raises(ValueError, match="tau_2"):
        otolith_telban_cardullo(tau_2=float("inf"))


def test_bad_arrays() -> None:
    m = _model("reid-nahon")
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        m.perceive_array(np.zeros((10, 5)), 0.01)
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        m.perceive_array(np.zeros(6), 0.01)
    with pytest.raises(ValueError, match="dt"):
        m.perceive_array(np.tile(REST, (10, 1)), -0.01)
    with pytest.raises(ValueError, match="dt"):
        m.state_space("discrete")
    with pytest.raises(ValueError, match="kind"):
        m.state_space("hybrid")
    with pytest.raises(ValueError, match="x0"):
        m.simulate(np.zeros((5, 6)), 0.01, x0=np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        m.simulate(np.full((5, 6), np.nan), 0.01)
    with pytest.raises(ValueError, match="steady_state"):
        m.steady_state(np.zeros(5))
    with pytest.raises(ValueError, match="omega"):
        m.frequency_response(np.array([[1.0, 2.0]]))
    with pytest.raises(ValueError, match="organ|otolith"):
        VestibularModel([canal_reid_nahon()] * 6, name="bad")
    with pytest.raises(ValueError, match="deadzone"):
        m.perceive_array(np.tile(REST, (10, 1)), 0.01, deadzone=np.ones(4))


def test_identity_perception_still_works() -> None:
    ident = get_perception("identity")
    assert isinstance(ident, IdentityPerception)
    traj = Trajectory.at_rest(1.0)
    assert np.all(ident.perceive(traj) == 0)
    np.testing.assert_array_equal(ident.thresholds, _model("reid-nahon").thresholds)
    ref = traj.reference.copy()
    ref[:, 2] += 1.0
    np.testing.assert_allclose(ident.perceive_array(ref, 0.01)[:, 2], 1.0)
    assert G == 9.81
