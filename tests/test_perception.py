"""Vestibular models against independent references: closed-form frequency responses, the
published gains, scipy.signal.lsim step responses, control.c2d, Young & Meiry, held tilt, and
the discrete models' sampled-sine responses against the published transfer functions."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from mpc_cueing.bench.omct import OMCT_FREQUENCIES
from mpc_cueing.constants import CHANNELS, G
from mpc_cueing.perception import (
    DEFAULT_HOLD,
    REST,
    VestibularModel,
    get_perception,
    perception_names,
)
from mpc_cueing.signals import Trajectory

OMEGA = np.logspace(-2, 2, 401)  # rad/s, the band of the issue
DT = 0.01
MODELS = ("reid-nahon", "telban-cardullo", "telban-cardullo-simplified")

# ---------------------------------------------------------------------------- references
# Published parameters, typed here independently of the package.
RN_OTO = dict(K=0.4, tau_a=13.2, tau_L=5.33, tau_s=0.66)
RN_CANAL_TL = (6.1, 5.3, 10.2)  # roll, pitch, yaw
RN_CANAL = dict(T_s=0.1, T_a=30.0)
TC_OTO = dict(K=0.4, tau_L=10.0, tau_1=5.0, tau_2=0.016)
TC_CANAL = dict(tau_1=5.73, tau_2=0.005, tau_a=80.0, tau_L=0.06)
SIMPLE_CANAL = dict(tau_a=80.0, tau_1=5.73)


def _hyp(w: np.ndarray, *taus: float) -> np.ndarray:
    """prod sqrt(1 + (tau w)^2)."""
    out = np.ones_like(w)
    for t in taus:
        out = out * np.sqrt(1.0 + (t * w) ** 2)
    return out


def _atan(w: np.ndarray, *taus: float) -> np.ndarray:
    return sum(np.arctan(t * w) for t in taus)


def closed_form(model: str, channel: int, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|H(j w)| and phase (rad) of the published transfer function, in closed form."""
    if channel < 3:
        p = RN_OTO if model == "reid-nahon" else TC_OTO
        if model == "reid-nahon":
            lead, lags = p["tau_a"], (p["tau_L"], p["tau_s"])
        else:
            lead, lags = p["tau_L"], (p["tau_1"], p["tau_2"])
        mag = p["K"] * _hyp(w, lead) / _hyp(w, *lags)
        return mag, _atan(w, lead) - _atan(w, *lags)
    if model == "reid-nahon":
        tl = RN_CANAL_TL[channel - 3]
        ts, ta = RN_CANAL["T_s"], RN_CANAL["T_a"]
        return tl * ta * w**2 / _hyp(w, tl, ts, ta), np.pi - _atan(w, tl, ts, ta)
    if model == "telban-cardullo":
        p = TC_CANAL
        mag = p["tau_a"] * p["tau_1"] * w**2 * _hyp(w, p["tau_L"]) / _hyp(
            w, p["tau_a"], p["tau_1"], p["tau_2"])
        return mag, np.pi + _atan(w, p["tau_L"]) - _atan(w, p["tau_a"], p["tau_1"], p["tau_2"])
    p = SIMPLE_CANAL
    return (p["tau_a"] * p["tau_1"] * w**2 / _hyp(w, p["tau_a"], p["tau_1"]),
            np.pi - _atan(w, p["tau_a"], p["tau_1"]))


def reference_tf(model: str, channel: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator, denominator polynomials of the published transfer function (order <= 3)."""
    pm = np.polymul
    if channel < 3:
        if model == "reid-nahon":
            p = RN_OTO
            return (p["K"] * np.array([p["tau_a"], 1.0]),
                    pm([p["tau_L"], 1.0], [p["tau_s"], 1.0]))
        p = TC_OTO
        return p["K"] * np.array([p["tau_L"], 1.0]), pm([p["tau_1"], 1.0], [p["tau_2"], 1.0])
    if model == "reid-nahon":
        tl, ts, ta = RN_CANAL_TL[channel - 3], RN_CANAL["T_s"], RN_CANAL["T_a"]
        return np.array([tl * ta, 0.0, 0.0]), pm(pm([tl, 1.0], [ts, 1.0]), [ta, 1.0])
    if model == "telban-cardullo":
        p = TC_CANAL
        num = p["tau_a"] * p["tau_1"] * np.array([p["tau_L"], 1.0, 0.0, 0.0])
        return num, pm(pm([p["tau_a"], 1.0], [p["tau_1"], 1.0]), [p["tau_2"], 1.0])
    p = SIMPLE_CANAL
    return (np.array([p["tau_a"] * p["tau_1"], 0.0, 0.0]),
            pm([p["tau_a"], 1.0], [p["tau_1"], 1.0]))


def _phase_error(h: np.ndarray, phase: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(h * np.exp(-1j * phase)))


@pytest.fixture(scope="module", params=MODELS)
def model(request: pytest.FixtureRequest) -> VestibularModel:
    m = get_perception(request.param)
    assert isinstance(m, VestibularModel)
    return m


# ---------------------------------------------------------------------------- registry
def test_registry_names() -> None:
    assert set(MODELS) | {"identity"} <= set(perception_names())
    for name in MODELS:
        m = get_perception(name)
        assert m.name == name
        assert m.thresholds.shape == (6,) and m.peak_gain.shape == (6,)


def test_thresholds_in_si() -> None:
    for name in MODELS:
        m = get_perception(name)
        np.testing.assert_allclose(m.thresholds[:3], [0.17, 0.17, 0.28], rtol=0, atol=0)
        np.testing.assert_allclose(m.thresholds[3:], np.array([3.0, 3.6, 2.6]) * np.pi / 180,
                                   rtol=1e-15)


# ---------------------------------------------------------------------------- frequency domain
@pytest.mark.parametrize("source", ["factors", "state_space", "control"])
def test_frequency_response_closed_form(model: VestibularModel, source: str) -> None:
    if source == "factors":
        h = model.frequency_response(OMEGA)
    elif source == "state_space":
        h = model.state_space("continuous").frequency_response(OMEGA)
    else:
        sys = model.to_control("ss")
        h = np.column_stack([sys[j, j](1j * OMEGA) for j in range(6)])
    assert h.shape == (OMEGA.size, 6) and np.iscomplexobj(h)
    for j in range(6):
        mag, phase = closed_form(model.name, j, OMEGA)
        rel = np.abs(np.abs(h[:, j]) - mag) / mag
        assert rel.max() <= 1e-9, (model.name, CHANNELS[j], source, rel.max())
        assert _phase_error(h[:, j], phase).max() <= 1e-9, (model.name, CHANNELS[j], source)


def test_control_tf_form_matches_closed_form(model: VestibularModel) -> None:
    tf = model.to_control("tf")
    for j in range(6):
        h = tf[j, j](1j * OMEGA)
        mag, phase = closed_form(model.name, j, OMEGA)
        assert (np.abs(np.abs(h) - mag) / mag).max() <= 1e-9
        assert _phase_error(h, phase).max() <= 1e-9
    assert np.all(tf[0, 1](1j * OMEGA) == 0)


def test_dc_and_hf_gains(model: VestibularModel) -> None:
    hf_canal = {"reid-nahon": 0.0, "telban-cardullo": 0.06 / 0.005,
                "telban-cardullo-simplified": 1.0}[model.name]
    np.testing.assert_allclose(model.dc_gain, [0.4, 0.4, 0.4, 0, 0, 0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(model.hf_gain, [0, 0, 0, hf_canal, hf_canal, hf_canal],
                               rtol=1e-14, atol=0)
    ss = model.state_space()
    dc = np.diag(ss.D - ss.C @ np.linalg.solve(ss.A, ss.B))
    np.testing.assert_allclose(dc, model.dc_gain, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.diag(ss.D), model.hf_gain, rtol=1e-14, atol=0)
    # the closed forms at the ends of a wide band approach the same limits
    lo, hi = closed_form(model.name, 0, np.array([1e-7, 1e7]))[0]
    assert abs(lo - 0.4) < 1e-6 and hi < 1e-5
    lo, hi = closed_form(model.name, 3, np.array([1e-7, 1e7]))[0]
    assert lo < 1e-9 and abs(hi - hf_canal) < 1e-4 * max(hf_canal, 1.0)


def test_peak_gain_against_dense_grid(model: VestibularModel) -> None:
    w = np.logspace(-4, 4, 400001)
    for j in range(6):
        mag = closed_form(model.name, j, w)[0]
        if model.name != "reid-nahon" and j >= 3:
            # monotone rising gain: the supremum is the high-frequency limit
            assert np.all(np.diff(mag) > 0)
            assert model.peak_gain[j] == pytest.approx(model.hf_gain[j], rel=1e-14)
        else:
            assert model.peak_gain[j] == pytest.approx(mag.max(), rel=1e-9)
            assert model.peak_gain[j] >= mag.max()
    # the band version over the test band
    wb = np.logspace(-2, 2, 100001)
    band = np.array([closed_form(model.name, j, wb)[0].max() for j in range(6)])
    mine = model.peak_gain_in_band(0.01, 100.0)
    np.testing.assert_allclose(mine, band, rtol=1e-8)
    assert np.all(mine >= band * (1 - 1e-14))


def test_otolith_mid_band_gains() -> None:
    # issue: static gain 0.4, mid-band near 0.9 (Reid & Nahon) and 0.8 (Telban & Cardullo)
    assert get_perception("reid-nahon").peak_gain[0] == pytest.approx(0.891, abs=1e-3)
    assert get_perception("telban-cardullo").peak_gain[0] == pytest.approx(0.798, abs=1e-3)


def test_reid_nahon_canal_flat_band() -> None:
    m = get_perception("reid-nahon")
    f_hz = np.linspace(0.1, 1.5, 141)
    db = 20 * np.log10(np.abs(m.frequency_response(2 * np.pi * f_hz)[:, 3:]))
    assert np.all(np.abs(db) <= 3.0), np.abs(db).max()
    db3 = 20 * np.log10(np.abs(m.frequency_response(np.array([2 * np.pi * 3.0]))[0, 3:]))
    np.testing.assert_allclose(db3, -6.6, atol=0.05)


def test_reid_nahon_otolith_is_young_meiry() -> None:
    m = get_perception("reid-nahon")
    s = 1j * OMEGA
    ym = 1.5 * (s + 0.076) / ((s + 0.19) * (s + 1.5))
    h = m.frequency_response(OMEGA)
    for j in range(3):
        rel = np.abs(h[:, j] - ym) / np.abs(ym)
        assert rel.max() <= 0.03, rel.max()
    assert 0.4 == pytest.approx(1.5 * 0.076 / (0.19 * 1.5), rel=1e-12)


# ---------------------------------------------------------------------------- time domain
@pytest.mark.parametrize(("hold", "interp"), [(0, False), (1, True)])
def test_step_responses_against_lsim(model: VestibularModel, hold: int, interp: bool) -> None:
    # lsim holds (interp=False) or linearly interpolates (interp=True) the samples: the
    # zero- and first-order holds are exact for those inputs
    m = get_perception(model.name, hold=hold)
    n = 4001  # 40 s
    t = np.arange(n) * DT
    amp = np.array([1.0, -0.5, 2.0, 0.1, -0.2, 0.05])
    step = (t >= 1.0)[:, None] * amp
    y = m.perceive_array(REST + step, DT)
    for j in range(6):
        num, den = reference_tf(model.name, j)
        _, yl, _ = signal.lsim((num, den), step[:, j], t, interp=interp)
        scale = abs(amp[j]) * max(model.peak_gain[j], 1.0)
        err = np.abs(y[:, j] - yl).max() / scale
        assert err <= 1e-9, (model.name, CHANNELS[j], err)
    # the steps start from rest: nothing before the step
    assert np.all(y[t < 1.0] == 0.0)


@pytest.mark.parametrize(("hold", "interp"), [(0, False), (1, True)])
def test_exact_hold_with_coarse_step(model: VestibularModel, hold: int, interp: bool) -> None:
    # exact discretisation: a piecewise-constant (hold 0) or piecewise-linear (hold 1) input
    # gives the continuous response at the samples whatever dt (against lsim on a 10x finer
    # grid of the same input)
    m = get_perception(model.name, hold=hold)
    dt = 0.1
    n = 301
    u = np.random.default_rng(1).standard_normal(n)[:, None] * np.ones(6)
    u[0] = 0.0  # from rest: the zero state of both the discrete and the continuous model
    y = m.simulate(u, dt, x0=np.zeros(m.n_discrete_states))
    tf_ = np.arange((n - 1) * 10 + 1) * dt / 10
    if interp:
        uf = np.interp(tf_, np.arange(n) * dt, u[:, 0])
    else:
        uf = np.repeat(u[:, 0], 10)[: tf_.size]
    for j in (0, 3):
        num, den = reference_tf(model.name, j)
        _, yl, _ = signal.lsim((num, den), uf, tf_, interp=interp)
        np.testing.assert_allclose(y[:, j], yl[::10], atol=1e-9 * max(model.peak_gain[j], 1))


@pytest.mark.parametrize("method", ["zoh", "foh"])
def test_discretisation_against_c2d(model: VestibularModel, method: str) -> None:
    m = get_perception(model.name, hold={"zoh": 0, "foh": 1}[method])
    for dt in (0.001, 0.01, 0.05):
        c = m.state_space("continuous")
        d = m.state_space("discrete", dt)
        ref = control.c2d(control.ss(np.array(c.A), np.array(c.B), np.array(c.C),
                                     np.array(c.D)), dt, method=method)
        for mine, theirs in ((d.A, ref.A), (d.B, ref.B), (d.C, ref.C), (d.D, ref.D)):
            np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-14)
        assert d.dt == dt
    # basis-independent: c2d of the published polynomials, compared on the unit circle
    dt = 0.01
    d = m.state_space("discrete", dt)
    w = np.logspace(-1, np.log10(0.9 * np.pi / dt), 60)
    h = d.frequency_response(w)
    for j in range(6):
        num, den = reference_tf(model.name, j)
        sysd = control.c2d(control.tf(num, den), dt, method=method)
        hr = sysd(np.exp(1j * w * dt))
        np.testing.assert_allclose(h[:, j], hr, rtol=1e-6)


def test_perceive_at_rest_is_zero(model: VestibularModel) -> None:
    traj = Trajectory.at_rest(20.0)
    y = model.perceive(traj)
    assert y.shape == (traj.n, 6)
    assert np.all(y == 0.0)


@pytest.mark.parametrize("name", MODELS)
def test_held_tilt_settles_at_static_gain(name: str) -> None:
    m = get_perception(name)
    dt = 0.01
    t = np.arange(0, 120.0 + dt / 2, dt)
    ramp = np.clip((t - 1.0) / 2.0, 0.0, 1.0)
    dramp = ((t >= 1.0) & (t < 3.0)) / 2.0
    theta_end, phi_end = np.deg2rad(-5.0), np.deg2rad(3.0)
    theta, phi = theta_end * ramp, phi_end * ramp
    f = np.column_stack([-G * np.sin(theta), G * np.sin(phi) * np.cos(theta),
                         G * np.cos(phi) * np.cos(theta)])
    omega = np.column_stack([phi_end * dramp, theta_end * dramp, np.zeros_like(t)])
    y = m.perceive(Trajectory(t, f, omega))
    expected = 0.4 * (f[-1] - np.array([0.0, 0.0, G]))
    np.testing.assert_allclose(y[-1, :3], expected, rtol=1e-8, atol=1e-12)
    assert expected[0] > 0 and expected[1] > 0 and expected[2] < 0


def test_steady_state_start_with_initial_tilt(model: VestibularModel) -> None:
    # a trajectory that starts tilted and turning: no start-up transient
    f0 = np.array([1.2, -0.8, G - 0.3])
    w0 = np.array([0.05, -0.02, 0.3])
    ref = np.tile(np.concatenate([f0, w0]), (500, 1))
    y = model.perceive_array(ref, DT)
    expected = model.dc_gain * (ref[0] - REST)
    np.testing.assert_allclose(y, np.tile(expected, (500, 1)), rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------------------- hold accuracy
def _sampled_sine_response(m: VestibularModel, omega: float, dt: float) -> np.ndarray:
    """Complex gain per channel of the discrete model, measured on a sampled sine.

    Simulated from rest; after the hold's earlier samples have been shifted in, the output at
    the samples is exactly ``a sin(omega t) + b cos(omega t) + sum_i c_i lambda_i^k`` with
    ``lambda_i`` the discrete poles (the diagonal of the lower-triangular ``Ad``), so a least
    squares fit on that basis gives the steady-state response without waiting for the slow
    modes (80 s) to die out.
    """
    d = m.state_space("discrete", dt)
    k0 = int(np.ceil(1.0 / dt))
    n = k0 + int(np.ceil(max(2 * 2 * np.pi / omega, 30.0) / dt))
    t = np.arange(n) * dt
    y = m.simulate(np.sin(omega * t)[:, None] * np.ones(6), dt)
    k = np.arange(k0, n)
    out = np.empty(6, dtype=complex)
    for j in range(6):
        lam = np.diag(d.A)[d.channel_states[m.channel_names[j]]]
        lam = lam[lam ** k0 > 1e-12]  # modes still present in the window
        basis = np.column_stack([np.sin(omega * t[k]), np.cos(omega * t[k]),
                                 *(lam[None, :] ** (k - k0)[:, None]).T])
        coef, *_ = np.linalg.lstsq(basis, y[k, j], rcond=None)
        resid = np.abs(basis @ coef - y[k, j]).max() / np.abs(coef[:2]).max()
        assert resid < 1e-8, (m.name, j, omega, resid)  # the basis is exact
        out[j] = coef[0] + 1j * coef[1]  # a sin + b cos = Im((a + j b) e^(j omega t))
    return out


def _hold_errors(name: str, hold: int, dt: float) -> np.ndarray:
    """|H_measured / H_published - 1|, shape (12 OMCT frequencies, 6 channels)."""
    m = get_perception(name, hold=hold)
    href = np.column_stack([signal.freqresp(reference_tf(name, j), OMCT_FREQUENCIES)[1]
                            for j in range(6)])
    meas = np.array([_sampled_sine_response(m, w, dt) for w in OMCT_FREQUENCIES])
    return np.abs(meas / href - 1.0)


@pytest.mark.parametrize("dt", [0.01, 0.02])
@pytest.mark.parametrize("name", MODELS)
def test_sampled_sines_follow_the_published_transfer_functions(name: str, dt: float) -> None:
    # the default (cubic) hold: within 0.5 % of the literature's transfer function at every
    # OMCT frequency, otoliths and canals, at 100 and 50 Hz
    err = _hold_errors(name, DEFAULT_HOLD, dt)
    assert err.max() <= 5e-3, (name, dt, err.max(axis=0))


def test_the_first_order_hold_meets_the_tolerance_at_100_hz_only_without_a_lead() -> None:
    # linear interpolation loses about (omega dt)^2 / 12 of a sine: 0.2 % at 100 Hz, 0.8 % at
    # 50 Hz at 15.85 rad/s; the Telban & Cardullo canal's lead multiplies it
    rn100 = _hold_errors("reid-nahon", 1, 0.01)
    assert rn100.max() <= 5e-3
    w_top = OMCT_FREQUENCIES[-1]
    np.testing.assert_allclose(rn100[-1, :3], (w_top * 0.01) ** 2 / 12, rtol=0.05)
    assert _hold_errors("reid-nahon", 1, 0.02).max() > 5e-3
    assert _hold_errors("telban-cardullo", 1, 0.01)[:, 3:].max() > 5e-3


def test_the_zero_order_hold_lags_by_half_a_sample() -> None:
    # the former discretisation: a half-sample delay, exp(-j omega dt / 2), on top of the
    # published response (the otolith's -76.5 deg against -74.8 deg at 6 rad/s, 100 Hz)
    m = get_perception("reid-nahon", hold=0)
    h = _sampled_sine_response(m, 6.0, 0.01)
    href = signal.freqresp(reference_tf("reid-nahon", 0), [6.0])[1][0]
    dphi = np.degrees(np.angle(h[0] / href))
    assert dphi == pytest.approx(-np.degrees(6.0 * 0.01 / 2), abs=0.05)


@pytest.mark.parametrize("name", MODELS)
def test_cubic_hold_is_the_response_to_the_cubic_interpolant(name: str) -> None:
    # on each step [k, k+1] the input is the cubic through the samples k-2 .. k+1; lsim of
    # that interpolant on a 100x finer grid (linear between the fine points) is the reference
    m = get_perception(name, hold=3)
    dt, n, fine = 0.05, 120, 100
    u = np.random.default_rng(7).standard_normal(n)
    u[:3] = 0.0  # from rest: zero history, zero state
    tf_ = np.arange((n - 1) * fine + 1) * dt / fine
    uf = np.empty(tf_.size)
    uf[0] = u[0]
    s = np.arange(1, fine + 1) / fine  # within the step, in steps
    for k in range(n - 1):
        nodes = np.arange(k - 2, k + 2)
        vals = u[np.clip(nodes, 0, None)]
        uf[k * fine + 1:(k + 1) * fine + 1] = np.polyval(np.polyfit(nodes - k, vals, 3), s)
    y = m.simulate(u[:, None] * np.ones(6), dt, x0=np.zeros(m.n_discrete_states))
    for j in (0, 3):
        _, yl, _ = signal.lsim(reference_tf(name, j), uf, tf_, interp=True)
        scale = np.abs(yl).max()
        np.testing.assert_allclose(y[:, j], yl[::fine], atol=2e-4 * scale)
