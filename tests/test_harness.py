"""The closed loop on an ideal platform with identity perception, outputs and metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpc_cueing.constants import CHANNELS, POSE_NAMES, G
from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.simple import Neutral, Replay
from mpc_cueing.harness import make_preview, simulate
from mpc_cueing.kinematics import head_motion
from mpc_cueing.metrics import false_cue_events, lag_and_correlation, score
from mpc_cueing.perception import IdentityPerception
from mpc_cueing.perception.base import REST
from mpc_cueing.platforms import IdealPlatform
from mpc_cueing.signals import Trajectory, TrajectoryError

DT = 0.01


def _pose_history(n: int):
    """A smooth pose history from rest at neutral that is one trajectory: its acceleration
    held over each step and integrated exactly gives its pose and velocity."""
    t = np.arange(n) * DT
    w = np.array([0.7, 1.1, 1.9, 0.5, 1.3, 0.9])
    a = np.array([0.2, 0.15, 0.05, 0.08, 0.06, 0.1])
    ddq = a * w ** 2 * np.cos(np.outer(t, w))
    q, dq = np.zeros((n, 6)), np.zeros((n, 6))
    p0, v0 = np.zeros(6), np.zeros(6)
    for k in range(n):
        p0, v0 = p0 + v0 * DT + 0.5 * DT * DT * ddq[k], v0 + ddq[k] * DT
        q[k], dq[k] = p0, v0
    return t, q, dq, ddq


def test_passthrough_on_ideal_platform_reproduces_the_input():
    plat = IdealPlatform(head_position=np.array([0.3, 0.1, 0.9]))
    t, q, dq, ddq = _pose_history(800)
    f, om = head_motion(q[:, :3], dq[:, :3], ddq[:, :3], q[:, 3:], dq[:, 3:], ddq[:, 3:],
                        plat.head_position)
    traj = Trajectory(t, f, om, name="designed")
    res = simulate(Replay(plat, DT, q, dq, ddq), plat, traj)
    np.testing.assert_allclose(res.simulated, traj.reference, atol=1e-12)
    np.testing.assert_allclose(res.perceived_simulated, res.perceived_reference, atol=1e-12)
    assert res.score == pytest.approx(0.0, abs=1e-10)
    assert res.clamps == [] and res.violations == []
    m = res.metrics()
    for c in CHANNELS:
        assert m["channels"][c]["correlation"] == pytest.approx(1.0)
        assert m["channels"][c]["lag_s"] == 0.0
        assert m["channels"][c]["false_cues"] == 0


def test_neutral_platform_scores_the_reference_in_thresholds():
    plat = IdealPlatform()
    n = 500
    t = np.arange(n) * DT
    f = np.tile([1.7, 0.0, G], (n, 1))
    traj = Trajectory(t, f, np.zeros((n, 3)))
    res = simulate(Neutral(plat, DT), plat, traj)
    # only f_x has an error: 1.7 m/s^2 = 10 thresholds of 0.17; RMS over 6 channels
    assert res.score == pytest.approx(np.sqrt(10.0 ** 2 / 6))


def test_outputs_written_in_convention_format(tmp_path):
    plat = IdealPlatform()
    traj = Trajectory.at_rest(1.0)
    res = simulate(Neutral(plat, DT), plat, traj)
    res.to_csv(tmp_path / "o.csv")
    res.write_metrics(tmp_path / "m.json")
    header = (tmp_path / "o.csv").read_text().splitlines()[0].split(",")
    expected = (["t"] + [f"ref_{c}" for c in CHANNELS] + list(POSE_NAMES)
                + [f"d{n}" for n in POSE_NAMES] + [f"act_{i}" for i in range(1, 7)]
                + [f"sim_{c}" for c in CHANNELS] + [f"perc_ref_{c}" for c in CHANNELS]
                + [f"perc_sim_{c}" for c in CHANNELS] + ["solve_ms"])
    assert header == expected
    m = json.loads((tmp_path / "m.json").read_text())
    for key in ("algorithm", "platform", "scenario", "score", "channels", "workspace_use",
                "actuator_use", "violations", "clamps", "solve_ms", "false_cues_total"):
        assert key in m
    assert m["score"] == 0.0
    fig = res.plot(tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 10_000
    assert fig is not None


def test_preview_modes():
    ref = np.tile([0.0, 0.0, G, 0, 0, 0], (10, 1))
    ref[:, 0] = np.arange(10.0)
    o = make_preview(ref, 7, 5, "oracle", DT)
    np.testing.assert_array_equal(o[:, 0], [7, 8, 9, 0, 0])
    np.testing.assert_array_equal(o[3:], np.tile(REST, (2, 1)))  # past the end: at rest
    np.testing.assert_array_equal(make_preview(ref, 3, 4, "hold", DT)[:, 0], [3, 3, 3, 3])
    d = make_preview(ref, 4, 101, "decay", DT, decay_time=1.0)
    assert d[0, 0] == 4 and d[100, 0] == pytest.approx(4 * np.exp(-1))
    np.testing.assert_allclose(d[:, 2], G)
    with pytest.raises(ConfigError, match="preview mode"):
        make_preview(ref, 0, 3, "crystal-ball", DT)


def test_safety_layer_clamps_are_recorded_and_limits_hold():
    from mpc_cueing.platforms.base import DofLimits

    lim = DofLimits(np.array([[-0.1, 0.1]] * 3 + [[-0.1, 0.1]] * 3), np.full(6, 0.5),
                    np.full(6, 5.0))
    plat = IdealPlatform(limits=lim)
    t, q, dq, ddq = _pose_history(600)
    traj = Trajectory.at_rest(5.99)
    res = simulate(Replay(plat, DT, 3 * q, 3 * dq, 3 * ddq), plat, traj)
    assert len(res.clamps) > 0
    assert np.all(np.abs(res.pose) <= 0.1 + 1e-12)
    assert np.all(np.abs(res.velocity) <= 0.5 + 1e-9)
    assert res.metrics()["clamps"] == len(res.clamps)


def test_algorithm_needing_a_missing_column_is_refused():
    class NeedsBeta(Neutral):
        name = "needs-beta"
        requires = ("beta",)

    plat = IdealPlatform()
    with pytest.raises(TrajectoryError, match="needs the trajectory column"):
        simulate(NeedsBeta(plat, DT), plat, Trajectory.at_rest(0.5))


def test_dt_mismatch_is_refused():
    plat = IdealPlatform()
    with pytest.raises(ConfigError, match="dt"):
        simulate(Neutral(plat, 0.02), plat, Trajectory.at_rest(0.5))


def test_metric_primitives():
    dt = 0.01
    t = np.arange(0, 20, dt)
    a = np.sin(t)
    lag, corr = lag_and_correlation(a, np.sin(t - 0.25), dt)
    assert lag == pytest.approx(0.25, abs=dt)
    assert corr == pytest.approx(np.cos(0.25), abs=0.01)
    assert lag_and_correlation(a, np.zeros_like(a), dt) == (None, None)
    # opposite-sign cue above threshold, and a spurious cue while the vehicle is quiet
    pv = np.zeros(1000)
    ps = np.zeros(1000)
    pv[100:200] = 1.0
    ps[100:200] = -1.0
    ps[500:520] = 1.0
    ps[700:702] = 1.0  # shorter than 50 ms: not an event
    assert false_cue_events(pv, ps, 0.5, dt) == (1, 1)
    thr = IdentityPerception().perceived_thresholds
    assert score(np.zeros((5, 6)), np.tile(thr, (5, 1)), thr) == pytest.approx(1.0)
