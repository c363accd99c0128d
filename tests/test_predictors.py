"""The vehicle-model predictor (mpc_cueing.prediction.vehicle), the driver-input columns and
the harness's real-time preview modes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cli import main
from mpc_cueing.cueing import make_algorithm
from mpc_cueing.harness import Previewer, default_preview, make_preview, simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.prediction.vehicle import DRIVER_COLUMNS, VehiclePredictor, has_driver_inputs
from mpc_cueing.signals import Sample, Trajectory, load_telemetry
from mpc_cueing.vehicle import (
    SpeedPlan,
    Straight,
    make_scenario,
    path_from_segments,
    simulate_vehicle,
)

DT = 0.01
N = 300


@pytest.fixture(scope="module")
def predictor() -> VehiclePredictor:
    return VehiclePredictor(DT, N)


def _held_run(duration: float = 8.0):
    """Open loop: the wheel and the pedals step at 1 s and are held after."""
    path = path_from_segments([Straight(2000.0)])
    return simulate_vehicle(path, SpeedPlan.constant(20.0, duration), duration,
                            steering=lambda t: 0.03 if t >= 1.0 else 0.0,
                            pedals=lambda t: (0.3, 0.0) if t >= 1.0 else (0.1, 0.0))


def test_scenarios_write_driver_inputs():
    tr = make_scenario("lane-change")
    assert has_driver_inputs(tr)
    assert np.all((tr.throttle >= 0) & (tr.throttle <= 1))
    assert np.all((tr.brake >= 0) & (tr.brake <= 1))
    # the road-wheel angle steers the car: left (positive) where the yaw rate is
    assert np.corrcoef(tr.steer, tr.omega[:, 2])[0, 1] > 0.8
    assert default_preview(tr) == "vehicle"
    assert default_preview(make_scenario("lap")) == "lap"
    assert default_preview(make_scenario("step:f_x")) == "hold"


def test_steady_turn_is_predicted_steady(predictor):
    """Constant inputs on a steady turn: the prediction is the steady state, a_y = v^2 / R
    with R = v / r (the closed form of a steady circle)."""
    path = path_from_segments([Straight(3000.0)])
    run = simulate_vehicle(path, SpeedPlan.constant(15.0, 25.0), 25.0,
                           steering=lambda t: 0.04)
    tr = run.trajectory
    predictor.reset()
    k0 = tr.n - 40
    for k in range(k0 - 200, k0 + 1):
        rows = predictor.predict(tr.sample(k))
    out = predictor.last_outputs
    v, r = run.v_x[k0], run.yaw_rate[k0]
    radius = v / r
    # the model's planar a_y and yaw rate stay at the steady values over the horizon
    np.testing.assert_allclose(out[1], v ** 2 / radius, rtol=2e-3)
    np.testing.assert_allclose(out[2], v / radius, rtol=2e-3)
    # and the predicted head channels are the current sample, held
    np.testing.assert_array_equal(rows[0], tr.reference[k0])
    assert np.max(np.abs(rows - tr.reference[k0])) < 5e-3


def test_held_inputs_prediction_is_the_future(predictor):
    tr = _held_run().trajectory
    ref = tr.reference
    predictor.reset()
    for k in range(0, 500):
        rows = predictor.predict(tr.sample(k))
        if k in (300, 450):
            fut = ref[k:k + N]
            err = np.max(np.abs(rows - fut), axis=0)
            # each channel within 3 % of its range over the horizon (or 2e-3 absolute)
            assert np.all(err <= 0.03 * np.ptp(fut, axis=0) + 2e-3), err
            hold_err = np.max(np.abs(fut - fut[0]), axis=0)
            assert err[1] < 0.2 * hold_err[1]


def test_stride_one_agrees_with_two():
    tr = _held_run(5.0).trajectory
    a, b = VehiclePredictor(DT, N, stride=1), VehiclePredictor(DT, N, stride=2)
    for k in range(200):
        ra, rb = a.predict(tr.sample(k)), b.predict(tr.sample(k))
    assert np.max(np.abs(ra - rb)) < 5e-3


def test_fallback_warns_once_and_holds():
    tr = make_scenario("step:f_y:2", dt=DT).slice(0, 200)
    assert not has_driver_inputs(tr)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pv = Previewer("vehicle", tr, 50)
        windows = [pv.window(k, tr.sample(k)) for k in range(tr.n)]
    msgs = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert len(msgs) == 1 and "hold" in msgs[0] and "steer" in msgs[0]
    assert pv.effective == "hold"
    for k in (0, 120, 199):
        np.testing.assert_array_equal(windows[k], make_preview(tr.reference, k, 50, "hold", DT))


def test_make_preview_refuses_stateful_modes():
    from mpc_cueing.cueing.base import ConfigError

    with pytest.raises(ConfigError, match="Previewer"):
        make_preview(np.zeros((10, 6)), 0, 5, "vehicle", DT)


def test_scenario_file_runs_as_the_builtin(tmp_path):
    """``mpc-cueing scenario NAME --output FILE`` and back: the same columns, bit for bit,
    and the same closed-loop run under the real-time default."""
    path = tmp_path / "ss.csv"
    assert main(["scenario", "step-steer", "--output", str(path)]) == 0
    built = make_scenario("step-steer")
    read, _ = load_telemetry(path, dt=DT)
    for key, a in built.optional().items():
        np.testing.assert_array_equal(getattr(read, key), a)
    np.testing.assert_array_equal(read.reference, built.reference)
    plat = load_platform("hexapod")
    perc = get_perception("reid-nahon")
    runs = []
    for tr in (built.slice(150, 350), read.slice(150, 350)):
        alg = make_algorithm("mpc", plat, DT, perc)
        runs.append(simulate(alg, plat, tr, perc, preview="auto", progress=False))
    assert runs[0].preview == runs[1].preview == "vehicle"
    np.testing.assert_allclose(runs[1].pose, runs[0].pose, atol=1e-12, rtol=0)
    np.testing.assert_allclose(runs[1].command, runs[0].command, atol=1e-12, rtol=0)


def test_noisy_telemetry_runs(tmp_path):
    """A 10-50 Hz log with jittered time and a gap, every column in it: read, resampled and
    predicted."""
    src = make_scenario("laps").slice(0, 9000)
    rng = np.random.default_rng(7)
    t, k = [], 0.0
    while k < src.t[-1] - 0.2:
        t.append(k)
        k += rng.uniform(0.02, 0.1)
        if 40.0 < k < 40.5:
            k += 0.6  # a gap
    t = np.asarray(t) + rng.normal(0.0, 0.002, len(t))
    t = np.sort(t)
    cols = src.columns()
    table = {"t": t}
    for name, a in cols.items():
        if name != "t":
            table[name] = np.interp(t, src.t, a)
    # a logger records the lap distance it has, not one between the line's two sides
    near = np.clip(np.searchsorted(src.t, t), 0, src.n - 1)
    table["lap_distance"] = src.lap_distance[near]
    table["f_y"] = table["f_y"] + rng.normal(0.0, 0.2, len(t))
    path = tmp_path / "noisy.csv"
    names = list(table)
    np.savetxt(path, np.column_stack([table[n] for n in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.9g")
    tr, report = load_telemetry(path, dt=DT)
    assert report.resampled and report.gaps
    assert has_driver_inputs(tr) and tr.lap_distance is not None
    assert np.all((tr.throttle >= 0) & (tr.throttle <= 1))
    # the lap restarts where the source's did, within a sample of the log
    starts = tr.t[np.flatnonzero(np.diff(tr.lap_distance) < -100.0) + 1]
    true = src.t[np.flatnonzero(np.diff(src.lap_distance) < -100.0) + 1]
    np.testing.assert_allclose(starts, true, atol=0.15)
    for mode in ("vehicle", "lap"):
        pv = Previewer(mode, tr, N)
        for k in range(0, tr.n, 7):
            w = pv.window(k, tr.sample(k))
            assert w.shape == (N, 6) and np.all(np.isfinite(w))


_STATE = st.tuples(st.floats(0.0, 45.0), st.floats(-0.1, 0.1), st.floats(-0.3, 0.3),
                   st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(-3.0, 3.0),
                   st.floats(-0.5, 0.5))


@settings(max_examples=30, deadline=None)
@given(_STATE)
def test_prediction_starts_at_the_sample(predictor, state):
    """Any state and inputs: row 0 is the sample, every row finite."""
    v, beta, steer, thr, brk, fy, wz = state
    predictor.reset()
    s = Sample(k=0, t=0.0, f=np.array([0.0, fy, 9.81]), omega=np.array([0.0, 0.0, wz]),
               extras={"v_x": v, "beta": beta, "steer": steer, "throttle": thr, "brake": brk})
    rows = predictor.predict(s)
    assert rows.shape == (N, 6)
    assert np.all(np.isfinite(rows))
    np.testing.assert_allclose(rows[0], s.reference, atol=1e-12)


def test_trajectory_refuses_bad_pedals():
    from mpc_cueing.signals import TrajectoryError

    t = np.arange(3) * DT
    f = np.tile([0.0, 0.0, 9.81], (3, 1))
    with pytest.raises(TrajectoryError, match="throttle"):
        Trajectory(t, f, np.zeros((3, 3)), throttle=np.array([0.0, 1.5, 0.0]))
    with pytest.raises(TrajectoryError, match="lap_distance"):
        Trajectory(t, f, np.zeros((3, 3)), lap_distance=np.array([0.0, -1.0, 0.0]))
    assert set(DRIVER_COLUMNS) <= set(Trajectory(t, f, np.zeros((3, 3)), v_x=np.ones(3),
                                                 beta=np.zeros(3), steer=np.zeros(3),
                                                 throttle=np.zeros(3),
                                                 brake=np.zeros(3)).optional())


def _with_force(tr: Trajectory, k: int, df: np.ndarray) -> Sample:
    """Sample ``k`` of ``tr`` with ``df`` (3,) added to its specific force (the model's state
    reads the driver's inputs, the speeds and the rotation rates, not the force)."""
    s = tr.sample(k)
    return Sample(k=s.k, t=s.t, f=s.f + df, omega=s.omega, extras=s.extras)


@settings(max_examples=8, deadline=None)
@given(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-2.0, 2.0)))
def test_constant_offset_is_held(bias):
    """A force the model does not know, constant over the run (the model's bias): the
    prediction carries it whole over the horizon."""
    tr = _held_run(2.0).trajectory
    a, b = VehiclePredictor(DT, N), VehiclePredictor(DT, N)
    c = np.array(bias)
    for k in range(0, 150, 3):
        ra, rb = a.predict(tr.sample(k)), b.predict(_with_force(tr, k, c))
        np.testing.assert_allclose(rb[:, :3] - ra[:, :3], np.tile(c, (N, 1)), atol=1e-9)
        np.testing.assert_allclose(rb[:, 3:], ra[:, 3:], atol=1e-12)


def test_a_jolt_is_not_predicted_to_last():
    """One sample's jolt of 2 m/s^2 in f_y (a bump): it is row 0 of that step's prediction
    and is gone from the rows after 20 ``offset_decay_time``, but for what the bias low-pass took
    of it (1 - exp(-dt / offset_time)); with the offset held whole (both times 0) it lasts
    the horizon, as before this split."""
    tr = _held_run(3.0).trajectory
    kj, jolt = 200, np.array([0.0, 2.0, 0.0])
    for times, far in (((0.3, 0.03), 2.0 * (1.0 - np.exp(-DT / 0.3))), ((0.0, 0.0), 2.0)):
        a = VehiclePredictor(DT, N, offset_time=times[0], offset_decay_time=times[1])
        b = VehiclePredictor(DT, N, offset_time=times[0], offset_decay_time=times[1])
        for k in range(kj + 1):
            ra = a.predict(tr.sample(k))
            rb = b.predict(_with_force(tr, k, jolt) if k == kj else tr.sample(k))
        d = rb[:, 1] - ra[:, 1]
        assert d[0] == pytest.approx(2.0, abs=1e-9)
        np.testing.assert_allclose(d[60:], far, atol=1e-8)  # (2 exp(-20) = 4e-9)
        np.testing.assert_allclose(rb[0], _with_force(tr, kj, jolt).reference, atol=0)


@pytest.mark.parametrize("key", ["offset_time", "offset_decay_time"])
def test_offset_times_are_checked(key):
    with pytest.raises(ValueError, match=key):
        VehiclePredictor(DT, N, **{key: -0.1})
