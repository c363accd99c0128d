"""Identification of the rail-yaw dynamics (seeds/002, section IV.C): the regressor against
the Lagrange model, the excitation against the limits, and the parameters recovered from a
simulated log with noise and a jittered clock."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cli import main
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import PlatformError
from mpc_cueing.platforms.railyaw import RailYawDynamics, RailYawParameters
from mpc_cueing.platforms.railyaw_identify import (
    THETA_NAMES,
    IdentificationLog,
    excitation,
    identify_rail_yaw,
    read_log,
    regressor,
    simulate_log,
    theta_of,
    write_log,
)

#: Known parameters away from the paper's (a cabin centre of mass off the axes, other friction).
TRUE = dataclasses.replace(RailYawParameters(), m2=340.0, x_g2=0.05, y_g2=0.02, inertia_zz=6.0,
                           yaw_dry_friction=25.0, rail_viscous_friction=70.0)


@pytest.fixture(scope="module")
def sim_log() -> IdentificationLog:
    return simulate_log(TRUE, excitation(quick=True), seed=1)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6),
       st.lists(st.floats(0, 2), min_size=4, max_size=4))
def test_regressor_is_the_lagrange_model(state: list[float], extra: list[float]) -> None:
    """``Y(q, q', q'') theta`` equals the model's inverse dynamics ``M q'' + C + tau_f`` at any
    state (speeds kept clear of zero, where the model's smoothed sign is not the sign)."""
    p = dataclasses.replace(RailYawParameters(), x_g2=extra[0] - 1, y_g2=0.3 * extra[1] - 0.3,
                            m2=100 + 200 * extra[2], inertia_zz=1 + extra[3])
    q = np.array([state[0], 0.6 * state[1]])
    qd = np.array([state[2], state[3]])
    qd = np.where(np.abs(qd) < 0.05, 0.05 + np.abs(qd), qd)
    qdd = np.array([5 * state[4], 10 * state[5]])
    y1, y2 = regressor(q[None], qd[None], qdd[None])
    th = theta_of(p)
    want = RailYawDynamics(p).inverse(q, qd, qdd)
    assert y1[0] @ th == pytest.approx(want[0], rel=1e-9, abs=1e-6)
    assert y2[0] @ th == pytest.approx(want[1], rel=1e-9, abs=1e-6)


def test_excitation_within_the_limits_and_at_rest_at_the_ends() -> None:
    plat = load_platform("rail-yaw-2dof")
    ex = excitation(plat)
    lim = plat.limits
    for j, dof in ((0, 5), (1, 0)):
        assert np.all(np.abs(ex.q[:, j]) <= lim.position[dof, 1] + 1e-12)
        assert np.max(np.abs(ex.qd[:, j])) <= lim.velocity[dof]
        assert np.max(np.abs(ex.qdd[:, j])) <= lim.acceleration[dof]
    assert set(ex.phase) == {"steps", "ramps", "chirp"}
    assert np.allclose(ex.q[[0, -1]], 0, atol=1e-4)
    assert np.allclose(ex.qd[[0, -1]], 0, atol=1e-2)
    # the ramps hold constant speeds: the viscous friction is seen apart from the inertia
    ramps = ex.phase == "ramps"
    cruise = ramps & (np.abs(ex.qdd).max(axis=1) == 0) & (np.abs(ex.qd).max(axis=1) > 0)
    assert cruise.sum() > 100


def test_parameters_recovered_from_a_noisy_jittered_log(sim_log: IdentificationLog) -> None:
    """Encoder and torque noise, a clock jittering by +-10 %, a drive with the paper's model
    (not the true one): the parameters come back within a few percent."""
    assert np.ptp(np.diff(sim_log.t)) > 0.0015  # the time base really jitters (+-10 %)
    r = identify_rail_yaw(sim_log)
    true = theta_of(TRUE)
    got = dict(zip(THETA_NAMES, r.theta, strict=True))
    want = dict(zip(THETA_NAMES, true, strict=True))
    assert got["J0"] == pytest.approx(want["J0"], rel=0.02)
    assert got["m2"] == pytest.approx(want["m2"], rel=0.01)
    assert r.params.x_g2 == pytest.approx(TRUE.x_g2, abs=3e-3)
    assert r.params.y_g2 == pytest.approx(TRUE.y_g2, abs=3e-3)
    for k in ("yaw_dry_friction", "yaw_viscous_friction", "rail_dry_friction",
              "rail_viscous_friction"):
        assert got[k] == pytest.approx(want[k], rel=0.15), k
    # what cannot be separated comes from the prior, the rest of J0 goes into inertia_zz
    assert r.params.m1 == RailYawParameters().m1
    j0 = r.params.m1 * r.params.r_g1_sq + r.params.inertia_zz + r.params.m2 * (
        r.params.x_g2 ** 2 + r.params.y_g2 ** 2)
    assert j0 == pytest.approx(got["J0"], rel=1e-9)
    assert r.fit["rail"]["r2"] > 0.99 and r.fit["yaw"]["r2"] > 0.98
    # the standard errors are honest: the true values within 5 of them, for the inertias
    for k in ("J0", "m2"):
        i = THETA_NAMES.index(k)
        assert abs(r.theta[i] - true[i]) < 5 * r.stderr[i] + 1e-3 * abs(true[i])


def test_half_sample_hold_matters(sim_log: IdentificationLog) -> None:
    """Taking the held effort at the sample instant biases the viscous friction by about
    ``-m2 w^2 h / 2``: the default (mid-interval) is the right reading of a command log."""
    good = identify_rail_yaw(sim_log)
    bad = identify_rail_yaw(sim_log, hold=False)
    i = THETA_NAMES.index("rail_viscous_friction")
    want = TRUE.rail_viscous_friction
    assert abs(good.theta[i] - want) < abs(bad.theta[i] - want)


def test_csv_round_trip_and_cli(sim_log: IdentificationLog, tmp_path, capsys) -> None:
    path = tmp_path / "log.csv"
    write_log(sim_log, path)
    back = read_log(path)
    np.testing.assert_allclose(back.effort, sim_log.effort, rtol=1e-12)
    np.testing.assert_allclose(back.q, sim_log.q)
    out = tmp_path / "identified.toml"
    assert main(["identify", str(path), "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "m2" in text and "r2" in text
    plat = load_platform(out)
    assert plat.dynamics_params.m2 == pytest.approx(TRUE.m2, rel=0.01)
    assert plat.limits.position[0, 1] == load_platform("rail-yaw-2dof").limits.position[0, 1]


def test_joint_effort_columns(sim_log: IdentificationLog, tmp_path) -> None:
    path = tmp_path / "efforts.csv"
    rows = ["t,yaw,x,effort_yaw,effort_rail,comment"]
    rows += [f"{t:.17g},{a:.17g},{b:.17g},{c:.17g},{d:.17g},x" for t, a, b, c, d in zip(
        sim_log.t, sim_log.q[:, 0], sim_log.q[:, 1], sim_log.effort[:, 0],
        sim_log.effort[:, 1], strict=True)]
    path.write_text("\n".join(rows) + "\n")
    np.testing.assert_allclose(read_log(path).effort, sim_log.effort)


@pytest.mark.parametrize("text, what", [
    ("t,yaw,torque_yaw,torque_rail\n0,0,0,0\n", "missing column 'x'"),
    ("t,yaw,x,torque_yaw\n0,0,0,1\n", "'torque_rail'"),
    ("t,yaw,x,torque_yaw,torque_rail\n0,0,0,1,a\n", "row 2, column 'torque_rail'"),
    ("t,yaw,x,torque_yaw,torque_rail\n0,0,0,1,nan\n", "row 2, column 'torque_rail'"),
    ("", "empty file"),
])
def test_bad_logs_name_the_column(tmp_path, capsys, text: str, what: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["identify", str(path)]) != 0
    err = capsys.readouterr().err
    assert str(path) in err and what in err


def test_too_short_or_unordered_logs() -> None:
    t = np.arange(100) * 0.01
    with pytest.raises(PlatformError, match="strictly increasing"):
        IdentificationLog(t[::-1], np.zeros((100, 2)), np.zeros((100, 2)), "x.csv")
    with pytest.raises(PlatformError, match="at least 50"):
        IdentificationLog(t[:10], np.zeros((10, 2)), np.zeros((10, 2)), "x.csv")
    still = IdentificationLog(t, np.zeros((100, 2)), np.zeros((100, 2)), "x.csv")
    with pytest.raises(PlatformError, match="joints move"):
        identify_rail_yaw(still)


def test_cli_writes_the_excitation(tmp_path, capsys) -> None:
    out = tmp_path / "ex.csv"
    assert main(["identify", "--write-excitation", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,yaw,x,phase"
    assert len(lines) - 1 == excitation().t.shape[0]
    assert math.isclose(float(lines[2].split(",")[0]), 0.01)
