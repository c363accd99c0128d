"""The live loop over real sockets on loopback (and a real pseudo-terminal for serial): the
same set-points as ``simulate``, parking on a telemetry cut and on bad telemetry, the control
socket, overruns, the record."""

from __future__ import annotations

import csv
import math
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mpc_cueing.constants import G
from mpc_cueing.cueing import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import load_platform
from mpc_cueing.runtime.loop import PARKED, Runtime, RuntimeOptions
from mpc_cueing.runtime.record import Recorder
from mpc_cueing.runtime.replay import packets, replay
from mpc_cueing.runtime.setpoints import decode_setpoint
from mpc_cueing.runtime.telemetry import TelemetryParser, encode_csv
from mpc_cueing.runtime.transport import SerialSender, UdpReceiver, UdpSender
from mpc_cueing.signals import Trajectory
from mpc_cueing.vehicle import make_scenario

DT = 0.01


@pytest.fixture(scope="module")
def lane_change() -> Trajectory:
    """1.8 s of the lane change, in the middle of the manoeuvre."""
    return make_scenario("lane-change", dt=DT).slice(300, 480)


class Session:
    """A runtime on loopback sockets, run in a thread; its set-points collected."""

    def __init__(self, tmp_path: Path, algorithm: str = "classical", *,
                 platform: str = "hexapod", send_format: str = "pose-text",
                 sender: Any = None, control: bool = False, **options: Any) -> None:
        self.platform = load_platform(platform)
        self.algorithm = make_algorithm(algorithm, self.platform, DT,
                                        get_perception("reid-nahon"))
        self.rx = UdpReceiver("127.0.0.1", 0)
        self.sink = UdpReceiver("127.0.0.1", 0)
        self.sender = sender or UdpSender("127.0.0.1", self.sink.port)
        self.record_path = tmp_path / "record.csv"
        # the record's columns: those of the first valid telemetry, as `mpc-cueing run` does
        rec = Recorder(self.record_path, self.platform.n_actuators, None)
        self.control = UdpReceiver("127.0.0.1", 0, loopback_only=True) if control else None
        options.setdefault("status_interval_s", None)
        # a loaded machine can hold a replay thread back past the 100 ms default: the tests
        # not about the watchdog give it more room
        options.setdefault("timeout_s", 0.5)
        self.rt = Runtime(self.algorithm, self.platform, self.rx, TelemetryParser("csv"),
                          self.sender, send_format, rec, self.control,
                          RuntimeOptions(**options))
        self.summary: dict[str, Any] | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        self.summary = self.rt.run()

    def __enter__(self) -> Session:
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.rt.request("stop")
        self.thread.join(timeout=60)
        assert not self.thread.is_alive(), "the runtime did not stop"
        # every set-point the runtime sent and no one read yet (loopback has delivered them
        # all once the runtime has stopped)
        self.drained = self.sink.read_all(limit=1_000_000)
        for s in (self.rx, self.sink, self.control):
            if s is not None:
                s.close()

    @property
    def port(self) -> int:
        return self.rx.port

    def record(self) -> dict[str, np.ndarray]:
        with self.record_path.open() as fh:
            rows = list(csv.DictReader(fh))
        out: dict[str, np.ndarray] = {}
        for key in rows[0]:
            vals = [r[key] for r in rows]
            try:
                out[key] = np.array([float(v) for v in vals])
            except ValueError:
                out[key] = np.array(vals, dtype=object)
        return out

    def check_limits(self, rec: dict[str, np.ndarray]) -> None:
        """Every recorded set-point inside every position, velocity, acceleration, actuator
        length and actuator speed limit."""
        names = ("x", "y", "z", "roll", "pitch", "yaw")
        pose = np.column_stack([rec[f"sp_{n}"] for n in names])
        vel = np.column_stack([rec[f"sp_d{n}"] for n in names])
        acc = np.column_stack([rec[f"sp_dd{n}"] for n in names])
        assert self.platform.check(pose, vel, acc) == [], "a set-point beyond a limit"
        # and the rig, which sees poses, moves within the velocity limits; the difference
        # of two poses is the mean velocity over the step, and an actuator's speed from it
        # (the Jacobian at the step's end) is off by O(dt) of its curvature: 1e-4 relative
        # covers that where the park path or the projection runs an actuator at its limit
        seen = self.platform.check(pose, np.diff(pose, axis=0, prepend=pose[:1]) / DT)
        assert [v for v in seen if abs(v.value) > abs(v.limit) * (1 + 1e-4)] == [], seen


def _wait_for(cond: Any, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


def _lockstep(rt: Runtime, traj: Trajectory, port: int) -> None:
    """Send ``traj`` as CSV datagrams, one per cycle of the loop (sample ``k`` once the loop
    has run ``k`` cycles since the first): real sockets at the loop's own rate, which a
    loaded machine that stalls the process for a while cannot put out of step."""
    data = packets(traj, "csv")
    c0 = rt.count.cycles
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for k, pkt in enumerate(data):
            end = time.monotonic() + 60
            while rt.count.cycles < c0 + k:
                assert time.monotonic() < end, "the loop stopped cycling"
                time.sleep(0.0005)
            sock.sendto(pkt, ("127.0.0.1", port))


def _engaged_segment(rec: dict[str, np.ndarray]) -> slice:
    state = rec["state"]
    active = np.flatnonzero((state == "engaging") | (state == "running"))
    start = int(active[0])
    stop = start
    while stop < state.size and state[stop] in ("engaging", "running"):
        stop += 1
    return slice(start, stop)


def _with_laps(traj: Trajectory, period: float = 0.3, length: float = 12.0) -> Trajectory:
    """``traj`` with a ``lap_distance`` column: a short lap every ``period`` s, so that the
    lap memory has laps to read within a short test."""
    phase = ((traj.t - traj.t[0]) % period) / period
    return traj.replace(lap_distance=length * phase, name="laps")


@pytest.mark.parametrize("algorithm,preview", [("classical", "auto"), ("mpc", "hold"),
                                               ("mpc", "vehicle"), ("mpc", "lap")])
def test_replayed_scenario_gives_the_set_points_of_simulate(tmp_path, lane_change, algorithm,
                                                            preview):
    """The record's fed reference through ``harness.simulate`` with the preview mode the
    loop used gives the set-points the loop sent, and the telemetry arrived bit for bit: the
    live loop runs the harness's own predictors (the vehicle model on the driver inputs, the
    lap memory on ``lap_distance``) on the same samples."""
    traj = lane_change if algorithm == "classical" else lane_change.slice(0, 110)
    if preview == "lap":
        traj = _with_laps(traj)
    # telemetry in lock step with the loop, and a watchdog of 5 s (not what this tests): a
    # loaded machine stalling the process does not cut the session short
    with Session(tmp_path, algorithm, fade_s=0.3, budget_s=5.0, buffer_s=0.05,
                 timeout_s=5.0, preview_mode=preview) as s:
        if preview in ("vehicle", "lap"):
            # one early sample makes the loop choose and compile the predictor (parked)
            # before the scenario starts
            first = traj.sample(0)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                sock.sendto(encode_csv(first.t - 1.0, first.reference, first.extras,
                                       header=True), ("127.0.0.1", s.port))
            _wait_for(lambda: s.rt.preview.ready, timeout=60)
        _lockstep(s.rt, traj, s.port)
        s.rt.request("park")
        _wait_for(lambda: s.rt.state_name == PARKED)
    assert s.summary is not None and s.summary["error"] is None
    assert s.summary["overruns"] == 0, s.summary
    if algorithm == "mpc":  # live, every preview is a guess: the hold weights
        d = s.algorithm.diagnostics()
        assert d["hold_solves"] == d["steps"] > 0, d
    used = s.summary["preview"]
    assert used == {"classical": "none", "hold": "hold"}.get(
        algorithm if algorithm == "classical" else preview, preview)
    rec = s.record()
    seg = _engaged_segment(rec)
    # fewer when a loaded machine makes the loop skip ticks
    assert seg.stop - seg.start > 25, (seg, s.summary)
    rtraj = Trajectory.from_csv(s.record_path).slice(seg.start, seg.stop)
    # the record carries the columns the telemetry carried
    assert set(rtraj.optional()) == set(traj.optional())
    # the fade-in: the algorithm starts on the vehicle at rest, then the telemetry blends in
    np.testing.assert_array_equal(rtraj.reference[0], REST)
    assert np.abs(rtraj.reference[-1] - REST).max() > 0.1
    fresh = make_algorithm(algorithm, s.platform, DT, get_perception("reid-nahon"))
    result = simulate(fresh, s.platform, rtraj, preview="hold" if used == "none" else used,
                      progress=False)
    names = ("x", "y", "z", "roll", "pitch", "yaw")
    sent = np.column_stack([rec[f"sp_{n}"][seg] for n in names])
    assert np.abs(sent).max() > 1e-3  # the rig did move
    np.testing.assert_allclose(sent, result.pose, rtol=0, atol=1e-9)
    if used in ("vehicle", "lap"):
        # and the predictor mattered: the present sample held moves the rig otherwise
        held = simulate(make_algorithm(algorithm, s.platform, DT, get_perception("reid-nahon")),
                        s.platform, rtraj, preview="hold", progress=False)
        assert np.abs(sent - held.pose).max() > 1e-5
    # telemetry read at a sample's own time is that sample, exactly
    exact = np.flatnonzero(rec["tel_how"][seg] == "exact")
    assert exact.size > 0.5 * (seg.stop - seg.start), (exact.size, seg, s.summary)
    k = np.rint((rec["tel_t"][seg][exact] - traj.t[0]) / DT).astype(int)
    tel = np.column_stack([rec[f"tel_{c}"][seg][exact] for c in
                           ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")])
    np.testing.assert_array_equal(tel, traj.reference[k])
    s.check_limits(rec)
    if preview == "lap":
        # the lap memory did preview from recorded laps, live as in simulate
        pv = s.rt.preview.previewer
        assert pv is not None and pv.predictor.memory_steps > 10


def test_telemetry_cut_mid_manoeuvre_parks_inside_every_limit(tmp_path):
    traj = make_scenario("slalom", dt=DT).slice(200, 500)
    # the watchdog under test, a little longer than its default so that a loaded machine
    # holding the replay thread back does not park it before the cut
    with Session(tmp_path, "classical", fade_s=0.3, timeout_s=0.25) as s:
        replay(traj, "127.0.0.1", s.port, "csv", cut_at=float(traj.t[0]) + 1.5)
        cut = time.monotonic()
        _wait_for(lambda: s.rt.state_name == PARKED and s.rt.count.parks >= 1)
        parked_after = time.monotonic() - cut
        # the telemetry comes back: it engages again by itself
        replay(traj.slice(150, 200), "127.0.0.1", s.port, "csv")
        assert s.rt.count.engages == 2
    rec = s.record()
    events = ";".join(rec["events"])
    assert "park:timeout" in events and "parked" in events
    names = ("x", "y", "z", "roll", "pitch", "yaw")
    at_cut = np.column_stack([rec[f"sp_{n}"] for n in names])[
        int(np.flatnonzero(np.char.find(rec["events"].astype(str), "park:timeout") >= 0)[0])]
    assert np.abs(at_cut).max() > 1e-3  # it was away from neutral when the telemetry stopped
    s.check_limits(rec)
    assert s.summary is not None and s.summary["park_times_s"]
    assert parked_after < 30  # it does get home (the time itself is in the benchmark)
    last = rec["state"] == "parked"
    assert np.all(np.abs(rec["sp_x"][last]) < 1e-6)


def test_garbage_nan_duplicated_and_reordered_packets_are_rejected_and_counted(tmp_path):
    traj = make_scenario("slalom", dt=DT).slice(200, 400)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with Session(tmp_path, "classical", fade_s=0.2) as s:
        addr = ("127.0.0.1", s.port)
        start = time.monotonic()
        pending = None
        for k in range(traj.n):
            while time.monotonic() < start + k * DT:
                time.sleep(0.001)
            pkt = encode_csv(float(traj.t[k]), traj.reference[k], header=(k == 0))
            if k % 13 == 5:
                pending = pkt  # held back: sent after the next one (reordered)
                continue
            sock.sendto(pkt, addr)
            if pending is not None:
                sock.sendto(pending, addr)
                pending = None
            if k % 7 == 3:
                sock.sendto(b"\x00\xffgarbage\x13", addr)
            if k % 11 == 4:
                sock.sendto(encode_csv(float(traj.t[k]) + 0.001,
                                       np.array([math.nan, 0, G, 0, 0, 0])), addr)
            if k % 9 == 2:
                sock.sendto(pkt, addr)  # duplicated
            if k % 17 == 8:
                sock.sendto(b"1,2,3\n", addr)  # wrong number of fields
        sock.close()
        s.rt.request("park")
        _wait_for(lambda: s.rt.state_name == PARKED)
    assert s.summary is not None and s.summary["error"] is None
    counts = s.summary["rejected"]
    for reason in ("garbage", "nonfinite", "duplicate"):
        assert counts.get(reason, 0) > 0, reason
    # a packet overtaken by the next one is slotted back in (or, if already passed, late)
    assert s.summary["reordered"] + counts.get("late", 0) >= traj.n // 13 - 1
    assert counts["garbage"] >= traj.n // 7
    rec = s.record()
    # isolated bad packets never park the rig: one engagement, parked only on the command
    assert s.summary["engages"] == 1
    assert ";".join(rec["events"]).count("park:") == 1
    s.check_limits(rec)


def test_persistent_rejection_parks(tmp_path):
    traj = make_scenario("slalom", dt=DT).slice(200, 300)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with Session(tmp_path, "classical", fade_s=0.2, reject_limit=3, timeout_s=0.5) as s:
        replay(traj, "127.0.0.1", s.port, "csv")
        t_end = float(traj.t[-1])
        for k in range(30):  # the game restarted: time went back to 0
            extras = {key: a[-1] for key, a in traj.optional().items()}
            sock.sendto(encode_csv(0.01 * k, traj.reference[-1], extras),
                        ("127.0.0.1", s.port))
            time.sleep(DT)
        _wait_for(lambda: s.rt.state_name == PARKED and s.rt.count.parks >= 1)
    sock.close()
    assert t_end > 0.3
    rec = s.record()
    assert "park:rejected" in ";".join(rec["events"])
    assert s.summary is not None and s.summary["rejected"].get("backwards", 0) >= 3, s.summary
    s.check_limits(rec)


def test_control_socket_parks_engages_and_stops(tmp_path):
    traj = make_scenario("slalom", dt=DT).slice(200, 600)
    with Session(tmp_path, "classical", fade_s=0.2, control=True) as s:
        assert s.control is not None
        feeder = threading.Thread(target=replay, args=(traj, "127.0.0.1", s.port, "csv"))
        feeder.start()
        ctl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        ctl.settimeout(5)
        where = ("127.0.0.1", s.control.port)
        _wait_for(lambda: s.rt.state_name == "running")
        ctl.sendto(b"park\n", where)
        assert ctl.recv(100) == b"ok park\n"
        _wait_for(lambda: s.rt.state_name == PARKED)
        time.sleep(0.3)
        assert s.rt.state_name == PARKED  # telemetry flows, but it stays parked
        ctl.sendto(b"dance", where)
        assert ctl.recv(100).startswith(b"error: unknown command")
        ctl.sendto(b"engage", where)
        assert ctl.recv(100) == b"ok engage\n"
        _wait_for(lambda: s.rt.state_name in ("engaging", "running"))
        ctl.sendto(b"stop", where)
        assert ctl.recv(100) == b"ok stop\n"
        s.thread.join(timeout=30)
        assert not s.thread.is_alive()
        ctl.close()
        feeder.join()
    assert s.summary is not None
    assert s.summary["state"] == PARKED and s.summary["engages"] == 2
    assert s.summary["control"] == {"park": 1, "engage": 1, "stop": 1, "unknown": 1}
    s.check_limits(s.record())


def test_mpc_overrunning_its_budget_falls_back_inside_the_limits(tmp_path, lane_change):
    with Session(tmp_path, "mpc", fade_s=0.2, budget_s=1e-6, preview_mode="hold") as s:
        replay(lane_change.slice(0, 80), "127.0.0.1", s.port, "csv")
        s.rt.request("park")
        _wait_for(lambda: s.rt.state_name == PARKED)
    assert s.summary is not None and s.summary["error"] is None
    assert s.summary["overruns"] > 30
    rec = s.record()
    assert "overrun" in ";".join(rec["events"])
    s.check_limits(rec)


def test_serial_set_points_through_a_pseudo_terminal(tmp_path, lane_change):
    master, slave = os.openpty()
    got = bytearray()
    done = threading.Event()

    def drain() -> None:
        os.set_blocking(master, False)
        while not done.is_set():
            try:
                got.extend(os.read(master, 65536))
            except BlockingIOError:
                time.sleep(0.002)
            except OSError:
                break

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    sender = SerialSender(os.ttyname(slave), 115200)
    try:
        with Session(tmp_path, "classical", fade_s=0.2, send_format="legs-text",
                     sender=sender) as s:
            replay(lane_change.slice(0, 100), "127.0.0.1", s.port, "csv")
            s.rt.request("park")
            _wait_for(lambda: s.rt.state_name == PARKED)
        time.sleep(0.2)
    finally:
        done.set()
        reader.join()
        sender.close()
        os.close(slave)
        os.close(master)
    lines = [ln for ln in bytes(got).split(b"\n") if ln]
    rec = s.record()
    assert len(lines) == rec["seq"].size
    for ln in (lines[0], lines[len(lines) // 2], lines[-1]):
        seq, t, legs = decode_setpoint("legs-text", ln)
        i = int(np.flatnonzero(rec["seq"] == seq)[0])
        np.testing.assert_array_equal(legs, [rec[f"act_{j + 1}"][i] for j in range(6)])
        assert t == pytest.approx(rec["t"][i])


def test_udp_set_points_in_binary_match_the_record(tmp_path, lane_change):
    with Session(tmp_path, "classical", fade_s=0.2, send_format="pose-binary") as s:
        replay(lane_change.slice(0, 80), "127.0.0.1", s.port, "csv")
        s.rt.request("park")
        _wait_for(lambda: s.rt.state_name == PARKED)
    # read once the runtime has stopped: it goes on sending while parked, and the record has
    # a row for each of those set-points too
    packets = s.drained
    rec = s.record()
    assert len(packets) == rec["seq"].size  # loopback drops nothing at this rate
    decoded = [decode_setpoint("pose-binary", p) for p in packets]
    seqs = np.array([d[0] for d in decoded])
    np.testing.assert_array_equal(seqs, np.arange(seqs.size))
    pose = np.array([d[2] for d in decoded])
    np.testing.assert_allclose(pose[:, 1], rec["sp_y"], atol=1e-7)
    assert np.abs(pose).max() > 1e-3
