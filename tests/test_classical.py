"""The classical washout and its filter blocks, against independent references."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from mpc_cueing.constants import G
from mpc_cueing.cueing import ConfigError, make_algorithm
from mpc_cueing.cueing.classical import ClassicalWashout, classical_defaults
from mpc_cueing.cueing.filters import (
    FilterBank,
    from_transfer_function,
    overdamped_peak,
    rotational_washout,
    tilt_low_pass,
    translational_washout,
)
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import DofLimits, PlatformState
from mpc_cueing.platforms.ideal import IdealPlatform
from mpc_cueing.signals import Sample, Trajectory

DT = 0.01


def sample(k: int, f: tuple[float, float, float] = (0.0, 0.0, G),
           w: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Sample:
    return Sample(k, k * DT, np.array(f, float), np.array(w, float), {})


def neutral() -> PlatformState:
    z = np.zeros(6)
    return PlatformState(z.copy(), z.copy(), z.copy(), z.copy())


def run(alg: ClassicalWashout, fs: np.ndarray, ws: np.ndarray | None = None) -> np.ndarray:
    """Drive the algorithm open-loop (no platform) and return the (N, 3, 6) commands."""
    ws = np.zeros_like(fs) if ws is None else ws
    alg.reset(Sample(0, 0.0, fs[0], ws[0], {}), neutral())
    out = np.empty((fs.shape[0], 3, 6))
    st_ = neutral()
    for k in range(fs.shape[0]):
        c = alg.step(Sample(k, k * DT, fs[k], ws[k], {}), None, st_)
        out[k] = c.pose, c.velocity, c.acceleration
    return out


def only(**tables: dict) -> dict:
    """Parameters with every channel off except the given tables."""
    off = {ax: {"scale": 0.0} for ax in ("x", "y", "z", "roll", "pitch", "yaw")}
    off["tilt"] = {"scale": 0.0}
    for k, v in tables.items():
        off[k] = v
    return off


# ---------------------------------------------------------------------- filters vs scipy
BLOCKS = [
    ("translation 2nd", lambda: translational_washout(0.7, 2.5, 1.0, 0.0, DT)),
    ("translation 3rd", lambda: translational_washout(0.6, 2.0, 0.8, 0.4, DT)),
    ("eq22 seeds/002", lambda: translational_washout(0.3, 0.5, 2.0, 1.0, DT)),
    ("tilt low-pass", lambda: tilt_low_pass(3.0, 0.7, DT)),
    ("rotation", lambda: rotational_washout(0.8, 0.6, DT)),
    ("rotation integrator", lambda: rotational_washout(0.8, 0.0, DT)),
    ("from tf", lambda: from_transfer_function([6.1 * 30.0, 0.0, 0.0],
                                              np.polymul(np.polymul([6.1, 1], [0.1, 1]),
                                                         [30.0, 1]), DT)),
]


@pytest.mark.parametrize("name,make", BLOCKS, ids=[b[0] for b in BLOCKS])
def test_filter_matches_scipy_lsim(name: str, make) -> None:
    """Every output of every block equals the continuous system under a zero-order-hold
    input (scipy.signal.lsim, interp=False), sampled at the end of each hold, to 1e-9."""
    f = make()
    rng = np.random.default_rng(1)
    n = 600
    u = np.cumsum(rng.normal(size=n)) * 0.3 + 2.0 * (np.arange(n) > 50)
    y = f.simulate(u, u0=0.0)
    sys = signal.StateSpace(f.a, f.b.reshape(-1, 1), f.c, f.d.reshape(-1, 1))
    t = np.arange(n + 1) * DT
    _, _, x = signal.lsim(sys, np.r_[u, u[-1]], t, X0=np.zeros(f.n_states), interp=False)
    x = np.atleast_2d(x.T).T if x.ndim == 1 else x
    ref = (f.c @ x[1:].T).T + f.d[None, :] * u[:, None]
    scale = max(1.0, np.abs(ref).max())
    assert np.abs(y - ref).max() <= 1e-9 * scale


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
@pytest.mark.parametrize("name,make", BLOCKS, ids=[b[0] for b in BLOCKS])
def test_filter_sos_and_tf_match_scipy(name: str, make) -> None:
    """The exported SOS reproduce the block's step() to 1e-9, and the discrete transfer
    function equals scipy's ZOH discretisation (cont2discrete) advanced to the end of the
    hold, z (G(z) - D) + D, at every frequency."""
    f = make()
    rng = np.random.default_rng(2)
    u = rng.normal(size=400)
    y = f.simulate(u, u0=0.0)
    w = np.linspace(0.01, 3.1, 40)
    zz = np.exp(1j * w)
    for j, out in enumerate(f.outputs):
        sos = f.sos(out)
        assert sos.shape[1] == 6
        ys = signal.sosfilt(sos, u)
        assert np.abs(ys - y[:, j]).max() <= 1e-9 * max(1.0, np.abs(y[:, j]).max())
        num, den = f.continuous_tf(out)
        bd, ad, _ = signal.cont2discrete((num, den), DT, method="zoh")
        bd = np.atleast_1d(np.squeeze(bd))
        g = np.polyval(bd, zz) / np.polyval(ad, zz)
        dj = f.d[j]
        expected = zz * (g - dj) + dj
        _, h = signal.freqz(*f.tf(out), worN=w)
        assert np.abs(h - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max())


def test_filter_bank_equals_blocks() -> None:
    blocks = [translational_washout(0.5, 2.0, 1.0, 0.3, DT), tilt_low_pass(2.0, 1.0, DT),
              rotational_washout(0.5, 0.5, DT)]
    bank = FilterBank([translational_washout(0.5, 2.0, 1.0, 0.3, DT),
                       tilt_low_pass(2.0, 1.0, DT), rotational_washout(0.5, 0.5, DT)])
    rng = np.random.default_rng(3)
    u = rng.normal(size=(200, 3))
    bank.reset(u[0])
    for b, u0 in zip(blocks, u[0], strict=True):
        b.reset(u0)
    for k in range(200):
        y = bank.step(u[k])
        for b, s, uk in zip(blocks, bank.slices, u[k], strict=True):
            np.testing.assert_allclose(y[s], b.step(uk), atol=1e-12)


def test_eq5_xi_is_the_impulse_peak() -> None:
    """seeds/001 eq. 5: xi is the peak of the impulse response of 1/(s^2 + 2 zeta s + 1)."""
    for zeta in (1.0, 1.5, 2.0, 3.0):
        t = np.linspace(0, 30, 30001)
        _, h = signal.impulse(([1.0], [1.0, 2 * zeta, 1.0]), T=t)
        assert overdamped_peak(zeta) == pytest.approx(h.max(), rel=1e-6)
    assert overdamped_peak(2.0) == pytest.approx(0.2186, abs=1e-4)


# ---------------------------------------------------------------------- classical washout
def test_surge_step_settles_at_one_over_omega_squared() -> None:
    """A 1 m/s^2 surge step through the 2nd-order high-pass (omega_n 2.5, zeta 1), integrated
    twice, settles at 1 / omega_n^2 = 0.16 m; velocity and acceleration are exact."""
    p = IdealPlatform()
    alg = ClassicalWashout(p, DT, parameters=only(
        x={"scale": 1.0, "hp_omega": 2.5, "hp_zeta": 1.0, "hp_omega_b": 0.0}))
    n = 1500
    fs = np.tile([0.0, 0.0, G], (n, 1))
    fs[10:, 0] = 1.0
    out = run(alg, fs)
    assert out[-1, 0, 0] == pytest.approx(0.16, abs=1e-6)
    assert np.all(np.diff(out[:, 0, 0]) >= -1e-15)  # critically damped: no overshoot
    # velocity and acceleration are the exact derivatives: integrate them back
    x = out[:, 0, 0]
    np.testing.assert_allclose(np.gradient(x, DT)[20:-2], out[20:-2, 1, 0], atol=2e-3)
    assert out[10, 2, 0] == pytest.approx(1.0 - 2 * 2.5 * out[10, 1, 0] - 6.25 * x[10],
                                          abs=1e-12)
    np.testing.assert_allclose(out[:, 0, 1:], 0.0, atol=1e-15)


def test_third_order_returns_to_neutral() -> None:
    p = IdealPlatform()
    alg = ClassicalWashout(p, DT, parameters=only(
        x={"scale": 1.0, "hp_omega": 2.5, "hp_zeta": 1.0, "hp_omega_b": 0.5}))
    fs = np.tile([1.0, 0.0, G], (4000, 1))
    fs[0, 0] = 0.0
    out = run(alg, fs)
    assert abs(out[-1, 0, 0]) < 1e-4
    assert out[:, 0, 0].max() > 0.05


def test_tilt_follows_minus_asin_in_steady_state() -> None:
    """Pitch -> -asin(f_x / g), roll -> asin(f_y / g) (CONVENTIONS.md), through the rate
    limiter, which is never exceeded."""
    p = IdealPlatform()
    rl = math.radians(3.0)
    alg = ClassicalWashout(p, DT, parameters=only(
        tilt={"scale": 1.0, "lp_omega": 2.0, "lp_zeta": 1.0, "rate_limit": rl,
              "angle_limit": 0.5}))
    n = 2500
    fs = np.tile([0.0, 0.0, G], (n, 1))
    fs[5:, 0], fs[5:, 1] = 1.5, -1.0
    out = run(alg, fs)
    assert out[-1, 0, 4] == pytest.approx(-math.asin(1.5 / G), abs=1e-9)
    assert out[-1, 0, 3] == pytest.approx(math.asin(-1.0 / G), abs=1e-9)
    rates = np.diff(np.r_[np.zeros((1, 2)), out[:, 0, 3:5]], axis=0) / DT
    assert np.abs(rates).max() <= rl * (1 + 1e-9)
    assert np.abs(rates).max() >= rl * (1 - 1e-9)  # the limiter was active
    # one trajectory: the angle advances by the mean rate, the rate by the acceleration
    r = np.r_[np.zeros((1, 2)), out[:, 1, 3:5]]
    np.testing.assert_allclose(rates, 0.5 * (r[1:] + r[:-1]), atol=1e-12)
    np.testing.assert_allclose(np.diff(r, axis=0) / DT, out[:, 2, 3:5], atol=1e-9)


def test_tilt_sign_gives_the_cue() -> None:
    """The tilted platform at rest produces the cued specific force at the head."""
    from mpc_cueing.kinematics import specific_force_at_rest

    p = IdealPlatform()
    alg = ClassicalWashout(p, DT, parameters=only(
        tilt={"scale": 1.0, "lp_omega": 5.0, "lp_zeta": 1.0, "rate_limit": 0.0,
              "angle_limit": 0.0}))
    fs = np.tile([2.0, 1.0, G], (800, 1))
    fs[0, :2] = 0.0
    out = run(alg, fs)
    f = specific_force_at_rest(out[-1, 0, 3:])
    assert f[0] == pytest.approx(2.0, rel=1e-6)
    assert f[1] / math.cos(out[-1, 0, 4]) == pytest.approx(1.0, rel=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-9.0, 9.0), st.floats(-9.0, 9.0)), min_size=5,
                max_size=120),
       st.floats(0.005, 0.2), st.floats(0.02, 1.0), st.floats(0.3, 10.0))
def test_tilt_rate_never_exceeds_limit(forces, rate_limit, angle_limit, lp_omega) -> None:
    """On any input, each tilt axis moves at most rate_limit * dt per step and stays within
    its angle limit."""
    p = IdealPlatform()
    alg = ClassicalWashout(p, DT, parameters=only(
        tilt={"scale": 1.0, "lp_omega": lp_omega, "lp_zeta": 0.7, "rate_limit": rate_limit,
              "angle_limit": angle_limit}))
    fs = np.array([[fx, fy, G] for fx, fy in forces])
    fs = np.repeat(fs, 5, axis=0)
    out = run(alg, fs)
    ang = np.r_[np.zeros((1, 2)), out[:, 0, 3:5]]
    assert np.abs(np.diff(ang, axis=0)).max() <= rate_limit * DT * (1 + 1e-9)
    assert np.abs(ang).max() <= angle_limit * (1 + 1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.5, 0.5), min_size=2, max_size=60), st.floats(0.01, 0.3),
       st.floats(0.1, 20.0))
def test_tilt_limiter_rate_and_acceleration(targets, rate_limit, accel_limit) -> None:
    """The tilt limiter with an acceleration bound never exceeds its rate or acceleration
    limit, on any target sequence, and settles on a held target."""
    from mpc_cueing.cueing.classical import TiltLimiter

    lim = TiltLimiter(rate_limit, 1.0, DT, accel_limit)
    lim.reset(0.0)
    seq = np.repeat(np.array(targets), 20)
    out = np.array([lim.step(float(tg)) for tg in seq])
    assert np.abs(out[:, 1]).max() <= rate_limit * (1 + 1e-9)
    assert np.abs(out[:, 2]).max() <= accel_limit * (1 + 1e-9)
    for _ in range(int(2.0 / rate_limit / DT) + int(2 * rate_limit / accel_limit / DT) + 50):
        a, _, _ = lim.step(float(targets[-1]))
    assert a == pytest.approx(targets[-1], abs=1e-6)


def test_starts_in_trim() -> None:
    """At rest (f = (0, 0, g)) nothing moves: gravity gives no heave transient, also with the
    vehicle already turning at a constant rate."""
    p = IdealPlatform()
    alg = ClassicalWashout(p, DT)
    fs = np.tile([0.0, 0.0, G], (300, 1))
    ws = np.tile([0.0, 0.0, 0.3], (300, 1))
    out = run(alg, fs, ws)
    steady = out[0, 0]
    np.testing.assert_allclose(out[:, 0], np.tile(steady, (300, 1)), atol=1e-12)
    np.testing.assert_allclose(out[:, 0, :5], 0.0, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-12)


def test_maps_onto_the_platform_dofs() -> None:
    """A roll/pitch/heave platform gets no x, y, yaw; its defaults switch those channels off
    and keep the tilt; a rail/yaw platform gets no tilt."""
    lim = DofLimits.unlimited(("z", "roll", "pitch"))
    rpz = IdealPlatform(name="rpz-test", dofs=("z", "roll", "pitch"), limits=lim)
    d = classical_defaults(rpz)
    assert d["x"]["scale"] == d["y"]["scale"] == d["yaw"]["scale"] == 0.0
    assert d["tilt"]["scale"] > 0
    alg = ClassicalWashout(rpz, DT, parameters={"x": {"scale": 1.0}})
    fs = np.tile([2.0, 1.0, G], (500, 1))
    ws = np.tile([0.1, 0.1, 0.3], (500, 1))
    out = run(alg, fs, ws)
    np.testing.assert_allclose(out[:, :, [0, 1, 5]], 0.0)
    assert out[-1, 0, 4] < 0 and out[-1, 0, 3] > 0
    ry = IdealPlatform(name="ry-test", dofs=("x", "yaw"), limits=DofLimits.unlimited(("x",
                                                                                       "yaw")))
    assert classical_defaults(ry)["tilt"]["scale"] == 0.0


@pytest.mark.parametrize("key,value,dotted", [
    ("x", {"hp_omega": -1.0}, "x.hp_omega"),
    ("y", {"hp_zeta": 0.0}, "y.hp_zeta"),
    ("z", {"hp_zeta": -0.5}, "z.hp_zeta"),
    ("z", {"hp_omega_b": -0.1}, "z.hp_omega_b"),
    ("tilt", {"lp_omega": -2.0}, "tilt.lp_omega"),
    ("tilt", {"lp_zeta": 0.0}, "tilt.lp_zeta"),
    ("tilt", {"rate_limit": -0.1}, "tilt.rate_limit"),
    ("roll", {"hp_omega": -0.5}, "roll.hp_omega"),
    ("yaw", {"scale": "big"}, "yaw.scale"),
    ("x", {"bogus": 1.0}, "x.bogus"),
])
def test_bad_parameters_name_the_key(key: str, value: dict, dotted: str) -> None:
    with pytest.raises(ConfigError, match=dotted.replace(".", r"\.")):
        ClassicalWashout(IdealPlatform(), DT, parameters={key: value})


def test_config_file_unknown_key_and_export_roundtrip(tmp_path) -> None:
    p = IdealPlatform()
    bad = tmp_path / "bad.toml"
    bad.write_text("[tilt]\nlp_omega = 2.0\nsmoothing = 3\n")
    with pytest.raises(ConfigError, match=r"tilt\.smoothing"):
        make_algorithm("classical", p, DT, config=str(bad))
    neg = tmp_path / "neg.toml"
    neg.write_text("[x]\nhp_omega = -2.5\n")
    with pytest.raises(ConfigError, match=r"x\.hp_omega"):
        ClassicalWashout.from_config(neg, p, DT)
    alg = ClassicalWashout(p, DT, parameters={"x": {"hp_omega": 3.0}})
    export = tmp_path / "ideal-6dof-classical.json"
    export.write_text(json.dumps({**alg.to_dict(), "platform": p.name, "score": 1.0}))
    again = ClassicalWashout.from_config(export, p, DT)
    assert again.parameters == alg.parameters
    assert again.parameters["x"]["hp_omega"] == 3.0



def test_channel_filters_expose_sos() -> None:
    alg = ClassicalWashout(IdealPlatform(), DT)
    blocks = alg.channel_filters()
    assert {"x washout", "tilt low-pass x", "yaw washout"} <= set(blocks)
    for b in blocks.values():
        assert b.sos(0).shape[1] == 6


# ---------------------------------------------------------------------- presets, scenarios
PRESETS = ("hexapod", "rpz-3dof", "rail-yaw-2dof")
SCENARIOS = ("brake", "lane-change", "city")


#: Scenario slices (s) that keep the suite fast: the braking phase of `brake` (it
#: accelerates for 80 s, then brakes), the first 40 s of `city`, all of `lane-change`.
SLICES = {"brake": (76.0, 100.0), "lane-change": (0.0, None), "city": (0.0, 40.0)}


@functools.cache
def _scenario(name: str) -> Trajectory:
    from mpc_cueing.vehicle import make_scenario

    traj = make_scenario(name, dt=DT)
    start, stop = SLICES[name]
    return traj.slice(int(round(start / DT)), None if stop is None else int(round(stop / DT)))


@pytest.mark.parametrize("platform", PRESETS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_defaults_keep_every_limit(platform: str, scenario: str) -> None:
    """The per-platform defaults run every scenario without a limit violation or a clamp of
    the safety layer."""
    from mpc_cueing.harness import simulate

    p = load_platform(platform)
    traj = _scenario(scenario)
    alg = make_algorithm("classical", p, traj.dt)
    result = simulate(alg, p, traj)
    assert result.violations == []
    assert result.clamps == []
    assert math.isfinite(result.score)


def test_tuned_table_overrides_the_derived_defaults(monkeypatch) -> None:
    """A tuned table (package data mpc_cueing/tuned/<platform>-classical.json, the exporter's
    format) is merged over the derived defaults; an unknown key in it is rejected."""
    import mpc_cueing.cueing.classical as cl

    p = load_platform("hexapod")
    derived = classical_defaults(p, tuned=False)
    monkeypatch.setattr(cl, "_tuned_table", lambda platform: {"y": {"hp_omega": 1.7}})
    tuned = classical_defaults(p)
    assert tuned["y"]["hp_omega"] == 1.7
    assert tuned["x"] == derived["x"]
    assert ClassicalWashout(p, DT).parameters["y"]["hp_omega"] == 1.7
    monkeypatch.setattr(cl, "_tuned_table", lambda platform: {"y": {"hp_omgea": 1.7}})
    with pytest.raises(ConfigError, match=r"y\.hp_omgea"):
        classical_defaults(p)
