"""The runtime's pieces without sockets: telemetry parsing (OutSim on physical invariants),
input checks, resampling, set-point packets, the park path and the fade-in."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.platforms import load_platform
from mpc_cueing.runtime.park import ParkPath, fade_weight
from mpc_cueing.runtime.setpoints import SETPOINT_FORMATS, decode_setpoint, encode_setpoint
from mpc_cueing.runtime.telemetry import (
    OUTSIM_STRUCT,
    InputGate,
    Resampler,
    Telemetry,
    TelemetryFormatError,
    TelemetryParser,
    encode_csv,
    encode_json,
    encode_outsim,
)
from mpc_cueing.runtime.worker import platform_step


def _lfs_packet(time_ms=1000, angvel=(0, 0, 0), hpr=(0, 0, 0), accel=(0, 0, 0),
                vel=(0, 0, 0), pos=(0, 0, 0)) -> bytes:
    """An OutSimPack written field by field in LFS's own axes (X right, Y forward, Z up)."""
    return OUTSIM_STRUCT.pack(time_ms, *angvel, *hpr, *accel, *vel,
                              *(int(p * 65536) for p in pos))


def _parse_outsim(data: bytes) -> Telemetry:
    return TelemetryParser("outsim").parse(data)[0]


# ---------------------------------------------------------------------- OutSim
def test_outsim_at_rest_level_reads_gravity_up():
    s = _parse_outsim(_lfs_packet(time_ms=1234))
    assert s.t == pytest.approx(1.234)
    np.testing.assert_allclose(s.reference, [0, 0, G, 0, 0, 0], atol=1e-6)


@given(st.floats(-math.pi, math.pi))
def test_outsim_forward_acceleration_reads_positive_fx_at_any_heading(heading):
    # heading 0 faces LFS's +Y; anticlockwise from above, so the nose points (-sin h, cos h)
    a = 3.0
    s = _parse_outsim(_lfs_packet(hpr=(heading, 0, 0),
                                  accel=(-a * math.sin(heading), a * math.cos(heading), 0)))
    np.testing.assert_allclose(s.reference[:3], [a, 0, G], atol=1e-5)
    assert s.extras["attitude"][2] == pytest.approx(heading, abs=1e-6)


def test_outsim_left_turn_reads_positive_yaw_rate_and_leftward_force():
    # turning left at speed: anticlockwise from above, centripetal acceleration to the left
    s = _parse_outsim(_lfs_packet(angvel=(0, 0, 0.5), accel=(-4.0, 0, 0), vel=(0, 8, 0)))
    assert s.reference[5] == pytest.approx(0.5, abs=1e-6)
    assert s.reference[1] == pytest.approx(4.0, abs=1e-5)  # f_y > 0: to the left
    assert s.extras["v_x"] == pytest.approx(8.0, abs=1e-5)


def test_outsim_nose_up_at_rest_feels_like_forward_acceleration():
    # LFS pitch is anticlockwise about X (right): positive is nose up; ISO pitch is then < 0
    s = _parse_outsim(_lfs_packet(hpr=(0, 0.1, 0)))
    assert s.extras["attitude"][1] == pytest.approx(-0.1, abs=1e-6)
    np.testing.assert_allclose(s.reference[:3], [G * math.sin(0.1), 0, G * math.cos(0.1)],
                               atol=1e-5)


def test_outsim_roll_right_side_down_reads_positive_roll():
    # LFS roll is anticlockwise seen from the front: the right side goes down, as ISO's
    s = _parse_outsim(_lfs_packet(hpr=(0, 0, 0.1)))
    assert s.extras["attitude"][0] == pytest.approx(0.1, abs=1e-6)
    assert s.reference[1] == pytest.approx(G * math.sin(0.1), abs=1e-5)


@settings(max_examples=50)
@given(st.lists(st.floats(-30, 30), min_size=6, max_size=6),
       st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3))
def test_outsim_encoder_and_parser_are_inverse(ref, att):
    ref = np.array(ref) + np.array([0, 0, G, 0, 0, 0])
    ref[3:] /= 10
    data = encode_outsim(2.5, ref, np.array(att), ident=7)
    assert len(data) == 68
    s = _parse_outsim(data)
    np.testing.assert_allclose(s.reference, ref, atol=2e-5 * (1 + np.abs(ref)).max())
    np.testing.assert_allclose(s.extras["attitude"], att, atol=1e-6)


def test_outsim_wrong_size_is_a_format_error():
    with pytest.raises(TelemetryFormatError, match="64 or 68"):
        TelemetryParser("outsim").parse(b"\x00" * 63)


# ---------------------------------------------------------------------- text formats
def test_csv_default_order_header_and_optional_columns():
    p = TelemetryParser("csv")
    (s,) = p.parse(b"0.5,1,2,9.81,0.1,0.2,0.3\n")
    assert s.t == 0.5 and s.reference.tolist() == [1, 2, 9.81, 0.1, 0.2, 0.3]
    out = p.parse(b"omega_z,t,f_x,f_y,f_z,omega_x,omega_y,v_x,roll,pitch,yaw\n"
                  b"0.3,0.6,1,2,9.81,0.1,0.2,12,0.01,0.02,0.03\n")
    assert len(out) == 1
    assert out[0].t == 0.6 and out[0].reference[5] == 0.3
    assert out[0].extras["v_x"] == 12
    np.testing.assert_array_equal(out[0].extras["attitude"], [0.01, 0.02, 0.03])
    with pytest.raises(TelemetryFormatError, match="fields"):
        p.parse(b"1,2,3\n")
    with pytest.raises(TelemetryFormatError, match="lacks"):
        p.parse(b"t,f_x\n")


def test_csv_and_json_encoders_round_trip_exactly():
    ref = np.array([0.1234567890123, -2.5, 9.81, 1e-9, -0.3, 0.7])
    extras = {"attitude": np.array([0.1, 0.2, 0.3]), "v_x": 17.25}
    for fmt, data in (("csv", encode_csv(1.01, ref, extras, header=True)),
                      ("json", encode_json(1.01, ref, extras))):
        (s,) = TelemetryParser(fmt).parse(data)
        assert s.t == 1.01
        np.testing.assert_array_equal(s.reference, ref)
        np.testing.assert_array_equal(s.extras["attitude"], extras["attitude"])
        assert s.extras["v_x"] == 17.25


@pytest.mark.parametrize("data", [b"\xff\xfe", b"hello", b'{"t": 1}', b"[1,2]",
                                  b'{"t":0,"f_x":"a","f_y":0,"f_z":0,"omega_x":0,'
                                  b'"omega_y":0,"omega_z":0}'])
def test_json_garbage_is_a_format_error(data):
    with pytest.raises(TelemetryFormatError):
        TelemetryParser("json").parse(data)


# ---------------------------------------------------------------------- input checks
def _tel(t, ref=(0, 0, G, 0, 0, 0), **kw):
    return Telemetry(t, np.array(ref, float), **kw)


def test_gate_rejects_each_kind_of_bad_sample_and_counts_it():
    g = InputGate()
    assert g.check(_tel(0.0)) is None
    assert g.check(_tel(0.01, (math.nan, 0, G, 0, 0, 0))) == "nonfinite"
    assert g.check(_tel(math.inf)) == "nonfinite"
    assert g.check(_tel(0.01, (0, 0, 500, 0, 0, 0))) == "implausible"
    assert g.check(_tel(0.0)) == "duplicate"
    assert g.check(_tel(-0.5)) == "backwards"
    assert g.check(_tel(-0.01)) == "reordered" and g.consecutive == 5
    assert g.check(_tel(0.01, (70, 0, G, 0, 0, 0))) == "jump"
    assert g.consecutive == 6
    assert g.check(_tel(0.01)) is None and g.consecutive == 0
    assert g.last is not None and g.last.t == 0.01
    p0, v = np.zeros(3), np.array([10.0, 0, 0])
    g2 = InputGate()
    assert g2.check(_tel(0.0, position=p0, velocity=v)) is None
    assert g2.check(_tel(0.01, position=p0 + v * 0.01, velocity=v)) is None
    assert g2.check(_tel(0.02, position=np.array([300.0, 0, 0]), velocity=v)) == "teleport"
    assert g.counts == {"nonfinite": 2, "implausible": 1, "duplicate": 1, "backwards": 1,
                        "jump": 1}
    assert g.rejected == 6


def test_resampler_reads_exact_interpolated_and_held_samples():
    r = Resampler()
    for k in range(3):
        r.push(_tel(0.01 * k, (k, 0, G, 0, 0, 0)))
    ref, _, how, src = r.at(0.01)
    assert how == "exact" and ref[0] == 1 and src.t == pytest.approx(0.02)
    ref, _, how, _ = r.at(0.015)
    assert how == "interp" and ref[0] == pytest.approx(1.5)
    ref, _, how, _ = r.at(0.05)
    assert how == "held" and ref[0] == 2
    # an overtaken sample is slotted in ahead of the playhead, never behind it
    r2 = Resampler()
    for k in (0, 1, 3):
        r2.push(_tel(0.01 * k, (k, 0, G, 0, 0, 0)))
    assert not r2.insert(_tel(0.02, (2, 0, G, 0, 0, 0)), after=0.025)
    assert r2.insert(_tel(0.02, (2, 0, G, 0, 0, 0)), after=0.01)
    assert not r2.insert(_tel(0.02, (2, 0, G, 0, 0, 0)), after=0.01)  # held already
    assert [r2.at(0.01 * k)[0][0] for k in range(4)] == [0, 1, 2, 3]


# ---------------------------------------------------------------------- set-points
@pytest.mark.parametrize("fmt", SETPOINT_FORMATS)
def test_setpoint_packets_round_trip(fmt):
    pose = np.array([0.01, -0.02, 0.03, 0.04, -0.05, 0.06])
    legs = np.array([1.4, 1.5, 1.6, 1.45, 1.55, 1.65])
    data = encode_setpoint(fmt, 41, 1.23, pose, legs)
    seq, t, values = decode_setpoint(fmt, data)
    want = pose if fmt.startswith("pose") else legs
    assert seq == 41 and t == 1.23
    if fmt.endswith("text"):
        assert data.endswith(b"\n") and data.count(b",") == 1 + want.size
        np.testing.assert_array_equal(values, want)
    else:
        assert len(data) == 14 + 4 * want.size
        assert struct.unpack_from("<I", data)[0] == 41  # little-endian seq first
        np.testing.assert_allclose(values, want, rtol=1e-7)


def test_setpoint_unknown_format_names_the_flag():
    with pytest.raises(ValueError, match="--send-format"):
        encode_setpoint("xml", 0, 0.0, np.zeros(6), np.zeros(6))


# ---------------------------------------------------------------------- park path
@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6),
       st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_park_path_reaches_neutral_inside_every_limit(frac_pose, frac_vel):
    """From a pose inside the workspace moving at up to the velocity limits, the park path
    (through the safety projection, as the loop runs it) ends at rest at neutral and never
    exceeds a position, velocity, acceleration, actuator length or speed limit."""
    plat = load_platform("hexapod")
    dt = 0.01
    pose = np.array(frac_pose) * 0.3 * np.array([plat.half_range(j) for j in range(6)])
    vel = np.array(frac_vel) * 0.3 * plat.limits.velocity
    if not plat.in_workspace(pose):
        return
    from mpc_cueing.platforms.base import PlatformCommand

    model = plat.actuator_model("ideal")
    state = plat.neutral_state()
    model.reset(state)
    # reach the start through the projection, so the start is a state the loop can be in
    safe, _, state = platform_step(plat, model, PlatformCommand(pose - vel * dt), state, dt)
    safe, _, state = platform_step(plat, model, PlatformCommand(pose, vel), state, dt)
    park = ParkPath(plat, dt)
    poses, vels, accs = [], [], []
    for _ in range(2000):
        safe, _, state = platform_step(plat, model, park.step(state), state, dt)
        poses.append(state.pose)
        vels.append(state.velocity)
        accs.append(state.acceleration)
        if park.parked(state):
            break
    assert park.parked(state)
    assert plat.check(np.array(poses), np.array(vels)) == []
    # the park path itself stays within its share of the acceleration limits
    assert np.all(np.abs(np.array(accs)[1:]) <= plat.limits.acceleration * (1 + 1e-9))


def test_fade_weight_is_a_smoothstep():
    w = [fade_weight(t, 1.0) for t in np.linspace(-0.1, 1.1, 50)]
    assert w[0] == 0 and w[-1] == 1 and all(b >= a for a, b in zip(w, w[1:], strict=False))
    assert fade_weight(0.5, 1.0) == pytest.approx(0.5)
    assert fade_weight(0.0, 0.0) == 1.0


# ---------------------------------------------------------------------- overrun fallback
def test_overrun_fallback_is_the_mpc_plans_next_move():
    """The fallback follows the MPC's last plan exactly as the MPC itself would (its model's
    step of the planned acceleration), and brakes instead when braking from the move would
    leave the workspace."""
    from mpc_cueing.cueing import make_algorithm
    from mpc_cueing.perception import get_perception
    from mpc_cueing.runtime.worker import _plan_of, fallback_command
    from mpc_cueing.vehicle import make_scenario

    plat = load_platform("hexapod")
    dt = 0.01
    alg = make_algorithm("mpc", plat, dt, get_perception("reid-nahon"))
    traj = make_scenario("lane-change", dt=dt).slice(300, 310)
    model = plat.actuator_model("ideal")
    state = plat.neutral_state()
    model.reset(state)
    alg.reset(traj.sample(0), state)
    for k in range(traj.n):
        cmd = alg.step(traj.sample(k), np.repeat(traj.reference[k][None], alg.preview_samples,
                                                 axis=0), state)
        _, _, state = platform_step(plat, model, cmd, state, dt)
    plan = _plan_of(alg)
    assert plan is not None
    ahead, dofs = alg.remaining_plan()
    a = np.zeros(6)
    a[dofs] = ahead[0]  # one step of the planned acceleration, integrated exactly
    got, kind, plan2 = fallback_command(plat, plan, state, dt)
    assert kind == "plan" and plan2 is plan and plan.position == 1
    np.testing.assert_allclose(got.pose, state.pose + state.velocity * dt + 0.5 * a * dt * dt,
                               atol=1e-12)
    np.testing.assert_allclose(got.velocity, state.velocity + a * dt, atol=1e-12)
    # at the edge of the workspace and moving out, the plan's move is refused: a brake
    from mpc_cueing.platforms.base import PlatformState

    edge = plat.limits.position[1, 1] * 0.999
    v = np.array([0.0, plat.limits.velocity[1], 0, 0, 0, 0])
    moving = PlatformState(np.array([0, edge, 0, 0, 0, 0.0]), v, np.zeros(6),
                           plat.inverse_kinematics(np.array([0, edge, 0, 0, 0, 0.0])))
    got, kind, plan3 = fallback_command(plat, None, moving, dt)
    assert kind == "brake" and plan3 is None
    assert abs(got.velocity[1]) < v[1]
