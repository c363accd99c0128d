"""The band limit of the blend prediction of held previews (``hold.band_time``): its state
is the first-order low-pass of the reference deviation (the continuous filter's step
response at the samples; scipy's frequency response of the recursion on a sine), the
prediction is ``lp + decay (band - lp)`` plus ``dev - band`` on horizon sample 0 only, and
the cost takes it from three horizon sums exactly as from the full product."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import signal

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.perception import get_perception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Sample

DT = 0.01
SMALL = {"horizon": 0.3, "n_blocks": 3, "first_block": 0.05}


@pytest.fixture(scope="module")
def rig():
    return load_platform("rpz-3dof"), get_perception("reid-nahon")


def _drive(alg, plat, dev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step ``alg`` in hold (no preview) through the deviations ``dev`` (n, 6); return the
    band and low-pass states after every step."""
    band, lp = [], []
    state = plat.neutral_state()
    for k, d in enumerate(dev):
        ref = REST + d
        alg.step(Sample(k=k, t=k * DT, f=ref[:3], omega=ref[3:]), None, state)
        band.append(alg._reference.blend.band.copy())
        lp.append(alg._reference.blend.lp.copy())
    return np.array(band), np.array(lp)


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tau=st.floats(0.05, 0.5), amp=st.floats(-2.0, 2.0).filter(lambda a: abs(a) > 1e-3),
       ch=st.sampled_from([0, 1, 3]))
def test_the_band_state_is_the_filters_step_response(rig, tau, amp, ch):
    """A step of the deviation on one channel: the rest over the low-pass (``T_l``) decays as
    ``a^k``, and its band limit (``T_b``) is the discrete cascade's closed form
    ``g_b A a (a^k - b^k) / (a - b)``, within ``A dt / T_b`` of the continuous one
    ``A T_l / (T_l - T_b) (exp(-t / T_l) - exp(-t / T_b))``; a channel without a band limit
    is the rest itself, exactly."""
    plat, per = rig
    bt = [0.0] * 6
    bt[ch] = tau
    tl = 2.0
    alg = MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": bt, "lowpass_time": tl}})
    n = 60
    dev = np.zeros((n, 6))
    dev[1:, ch] = amp
    dev[1:, 2] = 0.3 * amp  # f_z: no band limit
    band, lp = _drive(alg, plat, dev)
    k = np.arange(n)
    a, b = np.exp(-DT / tl), np.exp(-DT / tau)
    want = (1 - b) * amp * a * (a ** k - b ** k) / (a - b)
    np.testing.assert_allclose(band[:, ch], want, rtol=1e-9, atol=1e-14)
    t = k * DT
    cont = amp * tl / (tl - tau) * (np.exp(-t / tl) - np.exp(-t / tau))
    assert np.max(np.abs(band[:, ch] - cont)) <= abs(amp) * DT / tau
    assert np.array_equal(band[:, 2], ((REST + dev) - REST)[:, 2] - lp[:, 2])


@pytest.mark.parametrize("freq_over_corner", [0.2, 5.0])
def test_a_sine_below_and_above_the_corner(rig, freq_over_corner):
    """A sine on f_y: in the steady state the band state's amplitude and phase are the
    frequency response (``scipy.signal.freqz``) of the low-pass's rest band-limited, near
    the continuous ``|j w T_l / (1 + j w T_l)| / sqrt(1 + (w T_b)^2)``: a sine below the
    corner is predicted to persist (decaying), one above it almost only in horizon
    sample 0."""
    plat, per = rig
    tau, tl = 0.1, 10.0
    alg = MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": [0.0, tau, 0, 0, 0, 0],
                                                       "lowpass_time": tl}})
    w = freq_over_corner / tau  # rad/s
    n = 400
    t = np.arange(n) * DT
    dev = np.zeros((n, 6))
    dev[:, 1] = np.sin(w * t)
    band, lp = _drive(alg, plat, dev)
    a, b = np.exp(-DT / tl), np.exp(-DT / tau)
    # lp_k = a lp_(k-1) + (1 - a) dev_k; rest = a (1 - z^-1) / (1 - a z^-1) dev; band =
    # (1 - b) / (1 - b z^-1) rest
    num, den = (1 - b) * a * np.array([1.0, -1.0]), np.convolve([1, -b], [1, -a])
    np.testing.assert_allclose(band[:, 1], signal.lfilter(num, den, dev[:, 1]), rtol=1e-9,
                               atol=1e-12)
    _, h = signal.freqz(num, den, worN=[w * DT])
    # the steady state's amplitude (plus what is left of the low-pass's slow start, under
    # 1 / (w T_l))
    tail = band[n // 2:, 1]
    assert abs(np.abs(tail).max() - np.abs(h[0])) <= 1.2 / (w * tl) + 1e-3
    cont = abs(1j * w * tl / (1 + 1j * w * tl)) / np.sqrt(1 + (w * tau) ** 2)
    assert abs(np.abs(h[0]) - cont) < 0.05
    # the prediction of the last step: horizon sample 0 is the sample, the rest the decaying
    # band-limited rest over the held low-pass
    r = alg._reference.blend(dev[-1]).reshape(alg.H, 6)
    decay = alg.hold_prediction()[1]
    np.testing.assert_allclose(r[0, 1], dev[-1, 1], atol=1e-12)
    np.testing.assert_allclose(r[1:, 1], lp[-1, 1] + decay[1:, 1] * band[-1, 1], atol=1e-12)
    assert np.abs(r[1:, 1] - lp[-1, 1]).max() <= np.abs(h[0]) + 1.2 / (w * tl) + 1e-3


def test_the_cost_takes_the_prediction_from_the_horizon_sums(rig):
    """``Q_r r`` of the band-limited blend, from the three (nu, 6) sums, equals the product
    with the whole prediction; the C export's matrices are those sums."""
    plat, per = rig
    alg = MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": 0.1}})
    seen = {}
    qc = alg.qp_hold if alg.qp_hold is not None else alg.qp
    orig = qc.linear_cost

    def linear_cost(s0, dz, r, a_prev, **kw):
        seen["qr"] = kw["qr"]
        return orig(s0, dz, r, a_prev, **kw)

    qc.linear_cost = linear_cost
    rng = np.random.default_rng(3)
    dev = 0.5 * rng.standard_normal((30, 6))
    _drive(alg, plat, dev)
    r = alg._reference.blend(dev[-1])
    np.testing.assert_allclose(seen["qr"], qc.Q_r @ r, rtol=0,
                               atol=1e-12 * np.abs(qc.Q_r).sum(axis=1).max())
    assert not np.allclose(alg._reference.blend.band, dev[-1])  # the band limit did something


def test_no_band_limit_is_the_old_prediction(rig):
    """``band_time = 0`` everywhere: no band state enters, the prediction is
    ``lp + decay (dev - lp)`` (the old blend); the accessor reports unit gains."""
    plat, per = rig
    alg = MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": 0.0}})
    assert alg._reference.blend.band_gain is None
    lp_gain, decay, band_gain = alg.hold_prediction()
    assert np.array_equal(band_gain, np.ones(6))
    dev = np.zeros((3, 6))
    dev[1:, 0] = 1.0
    _, lp = _drive(alg, plat, dev)
    np.testing.assert_array_equal(alg._reference.blend(dev[-1]),
                                  (lp[-1] + decay * (dev[-1] - lp[-1])).ravel())


@pytest.mark.parametrize("value", [-0.1, [0.1, 0.1], float("nan")])
def test_bad_band_time_names_the_parameter(rig, value):
    plat, per = rig
    with pytest.raises(ConfigError, match=r"hold\.band_time must be >= 0 s"):
        MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": value}})
    with pytest.raises(ConfigError, match=r"predictor\.band_time must be >= 0 s"):
        MPCCueing(plat, DT, per, {**SMALL, "predictor": {"kind": "blend", "band_time": value}})


def test_a_rest_sample_stays_at_rest(rig):
    """At rest the band and the low-pass are zero deviations, and so is the prediction."""
    plat, per = rig
    alg = MPCCueing(plat, DT, per, {**SMALL, "hold": {"band_time": 0.2}})
    band, lp = _drive(alg, plat, np.zeros((5, 6)))
    assert not band.any() and not lp.any()
    assert not alg._reference.blend(np.zeros(6)).any()


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                    reason="gcc/make not installed")
def test_the_generated_c_band_limits_as_python(tmp_path, rig):
    """The generated C (OSQP, ``hold``) with a band limit on some channels: the same
    iterations and first moves (to 1e-9) as the Python controller on a moving reference."""
    from mpc_cueing.export.mpc_codegen import MPC_TEST_PROGRAM, export_mpc_c
    from mpc_cueing.export.mpc_verify import build_and_run, moving_reference, record_python_run

    plat, per = rig
    params = {"horizon": 1.0, "n_blocks": 10, "first_block": 0.05,
              "constraints": {"actuators": False, "points": 6},
              "linearisation": {"yaw_step": 0.0},
              "hold": {"band_time": [0.3, 0.05, 0.0, 0.1, 0.1, 0.0]},
              "solver": {"backend": "osqp", "max_time_ms": 0.0, "osqp": {"finish": "none"}}}
    out = export_mpc_c(MPCCueing(plat, DT, per, params), tmp_path / "gen", mode="hold")
    assert "MC_MPC_BAND_GAIN" in (out / "mc_mpc.h").read_text()
    n = 120
    ref = moving_reference(n)
    alg = MPCCueing(plat, DT, per, params)
    py = record_python_run(alg, plat, ref, per, "hold")
    rows = build_and_run(out, MPC_TEST_PROGRAM,
                         [out, out / "osqp", out / "osqp/inc/public", out / "osqp/inc/private"],
                         ref, py.state, hold=True)
    c_moves = np.array([[float(v) for v in r[4:]] for r in rows])
    assert [int(r[1]) for r in rows] == py.iterations[:n]
    scale = max(1.0, float(np.max(np.abs(py.moves[:n]))))
    assert np.max(np.abs(c_moves - np.array(py.moves[:n]))) <= 1e-9 * scale
    blend = alg._reference.blend
    assert not np.allclose(blend.band, blend.lp)  # the band state is not the low-pass
