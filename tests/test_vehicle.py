"""Tests of the vehicle model and the scenario library (mpc_cueing.vehicle)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mpc_cueing.constants import CHANNELS, G
from mpc_cueing.signals import Trajectory
from mpc_cueing.vehicle import (
    MID_SIZE_CAR,
    SCENARIOS,
    RideModel,
    SpeedPlan,
    Straight,
    Turn,
    closed_circuit,
    head_motion,
    iso3888_1_lanes,
    lap_circuit,
    make_scenario,
    path_from_segments,
    run_scenario,
    scenario_names,
    simulate_vehicle,
    test_signal,
    test_signal_names,
)

EXPECTED = ["brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road"]


@pytest.fixture(scope="module")
def runs() -> dict:
    """Every scenario, simulated once for the module."""
    return {name: run_scenario(name) for name in SCENARIOS}


def circle_run(radius: float, speed: float, duration: float = 18.0, params=MID_SIZE_CAR):
    """Straight, clothoid, then a long circle (ISO 4138 constant-radius test)."""
    path = path_from_segments([Straight(30.0), Turn(6.0 * math.pi, radius, 30.0)])
    return simulate_vehicle(path, SpeedPlan.constant(speed, duration), duration, params=params)


# ---------------------------------------------------------------------- steady cornering
def test_steady_cornering_gives_v2_over_r():
    radius, speed = 60.0, 15.0
    run = circle_run(radius, speed)
    late = slice(-300, None)
    # the car is on the circle, at the planned speed, with the lateral acceleration v^2 / R
    assert np.max(np.abs(run.lateral_error[late])) < 0.05
    assert np.mean(run.v_x[late]) == pytest.approx(speed, rel=0.01)
    assert np.mean(run.a_y[late]) == pytest.approx(speed ** 2 / radius, rel=0.01)
    assert np.mean(run.v_x[late] * run.yaw_rate[late]) == pytest.approx(speed ** 2 / radius,
                                                                        rel=0.01)
    # the head's specific force, taken back to the horizontal frame through the attitude,
    # shows the same (to the head offset's share: its radius differs by ~0.4 m of 60 m)
    traj = run.trajectory
    roll, pitch = traj.attitude[late, 0], traj.attitude[late, 1]
    f = traj.f[late]
    f_y_h = np.cos(roll) * f[:, 1] - np.sin(roll) * f[:, 2]
    assert np.mean(f_y_h) == pytest.approx(speed ** 2 / radius, rel=0.02)
    f_z_h = (-np.sin(pitch) * f[:, 0] + np.cos(pitch) * (np.sin(roll) * f[:, 1]
                                                         + np.cos(roll) * f[:, 2]))
    assert np.mean(f_z_h) == pytest.approx(G, rel=0.005)
    # in a left turn the body rolls to the right (positive roll), by the roll gradient
    assert np.mean(roll) == pytest.approx(MID_SIZE_CAR.roll_gradient() * speed ** 2 / radius,
                                          rel=0.05)
    assert np.mean(traj.omega[late, 2]) == pytest.approx(speed / radius, rel=0.01)


def test_understeer_gradient_matches_model():
    """ISO 4138 constant radius: delta = L / R + K a_y in the linear range."""
    p = MID_SIZE_CAR
    radius = 100.0
    ay, excess = [], []
    for a_target in (0.5, 1.0, 1.5, 2.0):
        run = circle_run(radius, math.sqrt(a_target * radius))
        late = slice(-300, None)
        r_actual = np.mean(run.v_x[late] / run.yaw_rate[late])
        ay.append(np.mean(run.a_y[late]))
        excess.append(np.mean(run.steer[late]) - p.wheelbase / r_actual)
    slope, intercept = np.polyfit(ay, excess, 1)
    k = p.understeer_gradient()
    assert k > 0  # the car understeers
    assert math.degrees(k * G) == pytest.approx(2.07, abs=0.05)  # deg/g, documented value
    assert slope == pytest.approx(k, rel=0.05)
    assert abs(intercept) < 2e-4


# ---------------------------------------------------------------------- braking
@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_braking_deceleration_stays_below_mu_g(mu):
    """An emergency stop demanding 1.5 g: the tyres give no more than mu g (ABS at the peak)."""
    p = MID_SIZE_CAR.with_friction(mu)
    v0, dt = 25.0, 0.01
    t = dt * np.arange(801)
    v = np.where(t < 1.0, v0, np.maximum(v0 - 1.5 * G * (t - 1.0), 0.0))
    run = simulate_vehicle(path_from_segments([Straight(300.0)]), SpeedPlan.from_speed(v, dt),
                           8.0, params=p)
    tyre_decel = -run.tyre_force_x / p.mass
    assert tyre_decel.max() <= mu * G
    assert tyre_decel.max() > 0.9 * mu * G  # the grip is used
    resist = (np.array([p.drag_force(v) for v in run.v_x]) + p.rolling_resistance * p.mass * G)
    assert np.all(-run.a_x <= mu * G + resist / p.mass + 1e-6)
    assert -run.a_x.min() > 0.9 * mu * G
    assert run.v_x[-1] == 0.0 and np.all(run.v_x >= 0.0)
    # the stopping distance is at least the friction-limited v^2 / (2 mu g)
    assert run.distance[-1] - v0 * 1.0 > v0 ** 2 / (2.0 * (mu * G + resist.max() / p.mass))


def test_brake_scenario(runs):
    run = runs["brake"]
    p = run.params
    k80 = int(round(80.0 / 0.01))
    assert run.v_x[k80] == pytest.approx(100.0 / 3.6, rel=0.03)  # accelerated for 80 s
    assert np.all(np.diff(run.v_x[100:k80 - 100]) >= -1e-9)
    assert run.v_x[-1] == 0.0 and np.all(run.v_x[int(90.0 / 0.01):] == 0.0)  # stopped
    decel = -run.a_x.min()
    assert 3.5 < decel < p.tyre_front.mu0 * G
    # braking pitches the nose down (positive pitch), and f_x at the head is negative
    k = int(np.argmin(run.a_x))
    assert run.pitch[k] > 0.01
    assert run.trajectory.f[k, 0] < -3.5


# ---------------------------------------------------------------------- lane change
def test_lane_change_stays_inside_the_iso_cone_lanes(runs):
    run = runs["lane-change"]
    p = run.params
    lanes = iso3888_1_lanes(p.width, 60.0)
    assert [round(ln.width, 3) for ln in lanes] == [2.23, 2.41, 2.59, 2.59]
    assert lanes[1].y_right - lanes[0].y_right == pytest.approx(3.5)
    pts = run.wheel_positions()  # body corners at the axles, +- half the body width
    worst = np.inf
    for lane in lanes:
        for k in range(4):
            inside = (pts[:, k, 0] >= lane.x_start) & (pts[:, k, 0] <= lane.x_end)
            assert inside.any()
            y = pts[inside, k, 1]
            worst = min(worst, float(np.min(lane.y_left - y)), float(np.min(y - lane.y_right)))
    assert worst > 0.0, f"a corner of the car crosses a cone line by {-worst:.3f} m"
    assert np.mean(run.v_x) == pytest.approx(80.0 / 3.6, rel=0.02)
    # a severe manoeuvre: about 0.5-0.8 g and a yaw rate of about 20 deg/s
    assert 5.0 < np.max(np.abs(run.a_y)) < 8.0
    assert 0.25 < np.max(np.abs(run.trajectory.omega[:, 2])) < 0.5


# ---------------------------------------------------------------------- sanity of every scenario
def test_scenario_list():
    assert scenario_names() == EXPECTED
    assert list(SCENARIOS) == EXPECTED
    for name, spec in SCENARIOS.items():
        assert spec.name == name
        assert spec.description and "\n" not in spec.description and len(spec.description) < 120
        assert spec.duration > 0 and isinstance(spec.seed, int)
        with pytest.raises(dataclasses.FrozenInstanceError):
            spec.seed = 1  # type: ignore[misc]
    assert SCENARIOS["brake"].duration == 105.0
    assert 110.0 <= SCENARIOS["city"].duration <= 130.0
    assert 60.0 <= SCENARIOS["lap"].duration <= 120.0
    assert SCENARIOS["bumpy-road"].road_class == "C"


@pytest.mark.parametrize("name", EXPECTED)
def test_every_scenario_is_a_valid_plausible_trajectory(runs, name):
    run = runs[name]
    traj = run.trajectory
    spec = SCENARIOS[name]
    assert isinstance(traj, Trajectory) and traj.name == name
    assert traj.is_uniform() and traj.dt == pytest.approx(0.01)
    assert traj.duration == pytest.approx(spec.duration)
    expected = {"attitude", "heave", "v_x", "beta", "road", "steer", "throttle", "brake"}
    if name == "lap":  # a circuit: the distance along the lap too
        expected.add("lap_distance")
    assert set(traj.optional()) == expected
    f, w = traj.f, traj.omega
    assert np.max(np.abs(f[:, :2])) < 12.0          # a car: well below 1.3 g horizontally
    assert 5.0 < f[:, 2].min() and f[:, 2].max() < 15.0
    assert np.max(np.abs(w)) < 1.0                 # rad/s
    assert np.max(np.abs(traj.attitude[:, :2])) < 0.12
    assert np.max(np.abs(traj.heave)) < 0.1
    assert np.max(np.abs(traj.beta)) < 0.2
    assert np.all(traj.v_x >= 0.0) and traj.v_x.max() < 45.0
    assert np.max(np.abs(traj.road)) < 0.2
    assert np.all(np.abs(traj.attitude[:, 2]) <= math.pi)
    # at rest (first sample of a standing start) the head feels exactly gravity
    if traj.v_x[0] == 0.0:
        assert traj.v_x[0] == 0.0
        assert abs(f[0, 2] - G) < 0.5


def test_scenario_specific_shapes(runs):
    city = runs["city"]
    standing = city.v_x == 0.0
    starts = np.flatnonzero(np.diff(standing.astype(int)) == -1)  # moving off
    assert city.v_x[0] == 0.0 and city.v_x[-1] == 0.0
    assert len(starts) >= 3  # start, after the traffic light, after the stop sign
    assert city.v_x.max() == pytest.approx(50.0 / 3.6, rel=0.05)
    turn = np.cumsum(city.yaw_rate) * 0.01
    assert turn[-1] == pytest.approx(math.radians(90.0), abs=0.05)  # right, left, roundabout
    assert np.max(np.abs(city.lateral_error)) < 0.3

    lap = runs["lap"]
    circuit = lap_circuit()
    assert lap.distance[-1] >= circuit.length  # one full lap
    assert lap.yaw[-1] - lap.yaw[0] > 2.0 * math.pi - 0.2
    assert np.max(np.abs(lap.a_y)) > 0.7 * G  # high lateral acceleration
    assert np.max(np.abs(lap.lateral_error)) < 1.0

    slalom = runs["slalom"]
    assert np.mean(slalom.v_x) == pytest.approx(60.0 / 3.6, rel=0.03)
    cones = 40.0 + 18.0 * np.arange(8)
    y_at = np.interp(cones, slalom.x, slalom.y)
    assert np.all(np.sign(y_at) == np.array([1, -1] * 4))  # alternating sides
    assert np.all(np.abs(y_at) > 0.75)

    step = runs["step-steer"]
    late = (step.t > 5.0) & (step.t < 7.0)
    assert np.mean(step.a_y[late]) == pytest.approx(4.0, rel=0.1)  # ISO 7401: 4 m/s^2
    rise = step.t[np.argmax(step.a_y > 0.9 * np.mean(step.a_y[late]))] - 2.0
    assert 0.1 < rise < 1.0  # lateral-acceleration response time

    bumpy = runs["bumpy-road"]
    smooth = runs["lane-change"]
    rms = np.std(bumpy.trajectory.f[:, 2])
    assert 0.5 < rms < 2.0  # class C at 72 km/h: vertical vibration of about 1 m/s^2 rms
    assert rms > 4.0 * np.std(smooth.trajectory.f[:100, 2])
    assert np.mean(bumpy.v_x) == pytest.approx(20.0, rel=0.01)


def test_optional_columns_are_consistent(runs):
    run = runs["step-steer"]
    traj = run.trajectory
    dt = traj.dt
    # yaw angle integrates the yaw rate (small roll and pitch)
    yaw = np.unwrap(traj.attitude[:, 2])
    assert np.allclose(np.gradient(yaw, dt)[5:-5], traj.omega[5:-5, 2], atol=5e-3)
    # roll rate is the derivative of the roll angle
    assert np.allclose(np.gradient(traj.attitude[:, 0], dt)[5:-5], traj.omega[5:-5, 0],
                       atol=5e-3)
    assert np.array_equal(traj.v_x, run.v_x)
    assert np.allclose(np.tan(traj.beta), run.v_y / run.v_x)
    # the road under the rear wheels repeats the front, one wheelbase later
    bumpy = runs["bumpy-road"]
    p = bumpy.params
    s = bumpy.distance
    valid = s - p.l_r > s[0] + p.l_f
    front_there = np.interp(s[valid] - p.l_r, s + p.l_f, bumpy.road[:, 0])
    assert np.max(np.abs(front_there - bumpy.road[valid, 2])) < 3e-3
    assert np.corrcoef(front_there, bumpy.road[valid, 2])[0, 1] > 0.99
    # ... and the left and right tracks are correlated but not equal
    corr = np.corrcoef(bumpy.road[:, 0], bumpy.road[:, 1])[0, 1]
    assert 0.3 < corr < 0.99


# ---------------------------------------------------------------------- reproducibility
def test_same_seed_is_bit_identical():
    spec = SCENARIOS["bumpy-road"]
    a = spec.trajectory()  # two independent simulations
    b = spec.trajectory()
    assert a is not b
    for key, col in a.columns().items():
        assert np.array_equal(col, b.columns()[key]), key
    other = dataclasses.replace(SCENARIOS["bumpy-road"], seed=SCENARIOS["bumpy-road"].seed + 1)
    c = other.trajectory()
    assert not np.array_equal(a.road, c.road)
    assert not np.array_equal(a.f, c.f)
    # make_scenario keeps what it made (read-only arrays) and gives it back
    assert make_scenario("step-steer") is make_scenario("step-steer")
    assert not make_scenario("step-steer").f.flags.writeable


def test_other_sample_times():
    for dt in (0.005, 0.02, 0.025):
        traj = make_scenario("step-steer", dt=dt)
        assert traj.n == int(round(10.0 / dt)) + 1 and traj.dt == pytest.approx(dt)
        assert np.max(np.abs(traj.f[:, 1])) == pytest.approx(4.7, abs=0.3)
    with pytest.raises(ValueError):
        make_scenario("brake", dt=0.0)


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ValueError, match="lane-change") as err:
        make_scenario("moose-test")
    assert all(n in str(err.value) for n in EXPECTED)
    with pytest.raises(ValueError, match="brake"):
        run_scenario("nope")


# ---------------------------------------------------------------------- head kinematics
def test_head_motion_at_rest_and_tilted():
    n = 3
    zero = np.zeros(n)
    roll, pitch = np.full(n, 0.1), np.full(n, -0.05)
    f, w = head_motion(np.zeros((n, 3)), roll, pitch, zero, zero, zero, zero, zero, zero,
                       (-0.5, 0.37, 0.65))
    expect = [-G * math.sin(-0.05), G * math.sin(0.1) * math.cos(-0.05),
              G * math.cos(0.1) * math.cos(-0.05)]
    assert np.allclose(f, expect) and np.allclose(w, 0.0)


def test_head_motion_rotation_terms():
    n = 1
    zero = np.zeros(n)
    r, rdot = 0.5, 2.0
    head = (-0.5, 0.37, 0.65)
    f, w = head_motion(np.zeros((n, 3)), zero, zero, zero, zero, np.full(n, r), zero, zero,
                       np.full(n, rdot), head)
    # omega x (omega x r_h) = -r^2 (x, y, 0); alpha x r_h = rdot (-y, x, 0)
    assert np.allclose(f[0], [-r * r * head[0] - rdot * head[1],
                              -r * r * head[1] + rdot * head[0], G])
    assert np.allclose(w[0], [0.0, 0.0, r])


def test_standing_car_feels_only_gravity():
    run = simulate_vehicle(path_from_segments([Straight(50.0)]), SpeedPlan.constant(0.0, 3.0),
                           3.0)
    traj = run.trajectory
    assert np.allclose(traj.f, [0.0, 0.0, G], atol=1e-9)
    assert np.allclose(traj.omega, 0.0, atol=1e-12)
    assert np.all(traj.v_x == 0.0)


# ---------------------------------------------------------------------- parts
def test_ride_model_static_gradients_and_modes():
    p = MID_SIZE_CAR
    ride = RideModel.from_params(p)
    x = ride.equilibrium([0, 0, 0, 0, 0, 4.0])
    assert x[1] == pytest.approx(p.roll_gradient() * 4.0, rel=1e-9)
    x = ride.equilibrium([0, 0, 0, 0, -5.0, 0])
    assert x[2] == pytest.approx(p.pitch_gradient() * 5.0, rel=0.05)
    freq = ride.natural_frequencies()
    assert 1.0 < freq[0] < 1.5 and 10.0 < freq[-1] < 15.0  # body bounce, wheel hop
    x = ride.equilibrium([0.01] * 4 + [0.0, 0.0])
    assert x[0] == pytest.approx(0.01) and abs(x[1]) < 1e-12  # a raised road lifts the body
    # a step of road height under all wheels settles on it
    u = np.zeros((500, 6))
    u[50:, :4] = 0.02
    q, _, qdd = ride.simulate(u, 0.01)
    assert q[-1, 0] == pytest.approx(0.02, abs=1e-4)
    assert abs(qdd[-1, 0]) < 1e-2


def test_closed_circuit_closes():
    path = lap_circuit()
    assert path.closed
    assert path.x[-1] == pytest.approx(path.x[0], abs=1e-9)
    assert path.y[-1] == pytest.approx(path.y[0], abs=1e-9)
    assert path.psi[-1] - path.psi[0] == pytest.approx(2.0 * math.pi, abs=1e-6)
    assert 1500.0 < path.length < 2500.0
    with pytest.raises(ValueError, match="add up"):
        closed_circuit([Straight(10.0), Turn(math.pi, 20.0), Straight(10.0)], (0, 2))


def test_arc_geometry():
    path = path_from_segments([Straight(10.0), Turn(math.pi / 2, 20.0, 5.0), Straight(10.0)])
    assert path.psi[-1] == pytest.approx(math.pi / 2, abs=1e-5)
    assert np.max(path.kappa) == pytest.approx(1.0 / 20.0)
    assert path.length == pytest.approx(10.0 + math.pi / 2 * 20.0 + 5.0 + 10.0, abs=1e-6)
    assert path.lateral_offset([5.0, 5.0], [0.3, -0.2]) == pytest.approx([0.3, -0.2])
    x, y, psi, kappa = path.at(np.array([5.0, path.length + 5.0]))
    assert x[0] == pytest.approx(5.0) and psi[1] == pytest.approx(math.pi / 2, abs=1e-5)
    assert kappa[0] == 0.0
    circuit = lap_circuit()
    x0, y0, psi0, _ = circuit.at(np.array([3.0, circuit.length + 3.0]))
    assert x0[0] == pytest.approx(x0[1]) and y0[0] == pytest.approx(y0[1])
    assert psi0[1] - psi0[0] == pytest.approx(2.0 * math.pi, abs=1e-6)


# ---------------------------------------------------------------------- test signals
def test_signal_names_and_kinds():
    names = test_signal_names()
    assert len(names) == 4 * 6 and "step:f_x" in names and "chirp:omega_z" in names
    for name in names:
        traj = make_scenario(name)
        assert set(traj.optional()) == {"attitude", "heave", "v_x", "beta", "road"}
        assert traj.name == name


@pytest.mark.parametrize("channel", CHANNELS)
def test_step_and_pulse(channel):
    j = CHANNELS.index(channel)
    rest = np.array([0.0, 0.0, G, 0.0, 0.0, 0.0])
    traj = make_scenario(f"step:{channel}:0.5")
    ref = traj.reference
    assert traj.duration == pytest.approx(10.0)
    assert np.allclose(ref[traj.t < 1.0], rest)
    assert np.allclose(ref[traj.t >= 1.0, j], rest[j] + 0.5)
    others = [i for i in range(6) if i != j]
    assert np.allclose(ref[:, others], rest[others])
    pulse = make_scenario(f"pulse:{channel}:2:0.5")
    on = np.abs(pulse.reference[:, j] - rest[j]) > 0
    assert on.sum() == 50 and pulse.t[on][0] == pytest.approx(1.0)
    if j >= 3:  # attitude is the (trapezoidal) integral of the rate; yaw is wrapped
        angle = 0.5 * (9.0 + 0.5 * traj.dt)
        if j == 5:
            angle = float(np.angle(np.exp(1j * angle)))
        assert traj.attitude[-1, j - 3] == pytest.approx(angle)


def test_sine_and_chirp():
    traj = make_scenario("sine:omega_z:0.5")
    sig = traj.omega[:, 2]
    assert np.max(sig) == pytest.approx(0.1, rel=1e-3)
    spec = np.abs(np.fft.rfft(sig[traj.t >= 1.0]))
    freqs = np.fft.rfftfreq(int(np.sum(traj.t >= 1.0)), traj.dt)
    assert freqs[np.argmax(spec)] == pytest.approx(0.5, abs=0.06)
    traj = make_scenario("sine:f_y:frequency=0.2,amplitude=2,duration=30")
    assert traj.duration == pytest.approx(30.0) and np.max(traj.f[:, 1]) == pytest.approx(2.0)
    chirp = test_signal("chirp", "f_x", 1.0, 60.0, f0=0.05, f1=2.0)
    x = chirp.f[:, 0]
    # instantaneous frequency from zero crossings rises from about f0 to about f1
    cross = chirp.t[1:][np.diff(np.signbit(x)) & (chirp.t[1:] > 1.0)]
    inst = 0.5 / np.diff(cross)
    assert inst[0] < 0.1 and inst[-1] > 1.5
    assert np.all(np.abs(x) <= 1.0 + 1e-12)
    assert chirp.v_x[-1] == pytest.approx(np.trapezoid(x, chirp.t), abs=1e-9)


def test_test_signal_errors():
    for bad in ("step", "step:f_w", "wave:f_x", "sine:f_x:abc", "step:f_x:1:2:3",
                "sine:f_x:bogus=1"):
        with pytest.raises(ValueError):
            make_scenario(bad)
    with pytest.raises(ValueError):
        test_signal("sine", "f_x", frequency=-1.0)


def test_head_motion_against_finite_differences():
    """f and omega at the head agree with differentiating the head's world position and the
    rotation matrix R = Rz Ry Rx numerically."""
    dt = 1e-3
    t = np.arange(0.0, 4.0, dt)
    roll, pitch = 0.05 * np.sin(2.0 * t), 0.03 * np.cos(3.0 * t)
    yaw = 0.4 * np.sin(0.5 * t) + 0.1 * t
    pos = np.column_stack([10.0 * t + np.sin(t), 2.0 * np.sin(0.3 * t), 0.02 * np.sin(5.0 * t)])
    head = np.array([-0.5, 0.37, 0.65])

    def rot(a, b, c):
        ca, sa, cb, sb, cc, sc = (np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c),
                                  np.sin(c))
        rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
        ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
        rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
        return rz @ ry @ rx

    R = np.stack([rot(a, b, c) for a, b, c in zip(roll, pitch, yaw, strict=True)])
    head_world = pos + R @ head
    acc_head = np.gradient(np.gradient(head_world, dt, axis=0), dt, axis=0)
    f_ref = np.einsum("nji,nj->ni", R, acc_head + [0.0, 0.0, G])
    rdot = np.gradient(R, dt, axis=0)
    skew = np.einsum("nji,njk->nik", R, rdot)  # R^T R' = [omega]x
    w_ref = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])

    acc_cg = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
    cy, sy = np.cos(yaw), np.sin(yaw)
    a_h = np.column_stack([cy * acc_cg[:, 0] + sy * acc_cg[:, 1],
                           -sy * acc_cg[:, 0] + cy * acc_cg[:, 1], acc_cg[:, 2]])
    d1 = [np.gradient(x, dt) for x in (roll, pitch, yaw)]
    d2 = [np.gradient(x, dt) for x in d1]
    f, w = head_motion(a_h, roll, pitch, *d1, *d2, tuple(head))
    inner = slice(10, -10)
    assert np.allclose(w[inner], w_ref[inner], atol=1e-5)
    assert np.allclose(f[inner], f_ref[inner], atol=1e-3)
