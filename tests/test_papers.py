"""The four seed papers' controllers, each against what its paper claims."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from mpc_cueing.constants import G
from mpc_cueing.cueing import ConfigError, algorithm_names, make_algorithm
from mpc_cueing.cueing.papers import design_washout_filter, simulate_design_step
from mpc_cueing.cueing.papers.human_centred import canal_filter, otolith_filter
from mpc_cueing.cueing.papers.rail_yaw import YAW_MODES, visual_heading_of
from mpc_cueing.cueing.papers.rpz_washout import PITCH_RATE_THRESHOLD, ROLL_RATE_THRESHOLD
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import DofLimits
from mpc_cueing.platforms.ideal import IdealPlatform
from mpc_cueing.signals import Trajectory

DT = 0.01
PAPERS = ("human-centred-000", "rpz-washout-001", "rail-yaw-002", "bss-tilt-003")


def synthetic(n: int = 1500, with_extras: bool = True, yaw_rate: float = 0.3) -> Trajectory:
    """A braking-and-turning manoeuvre with every optional column."""
    t = np.arange(n) * DT
    ramp = np.clip((t - 1.0) / 0.5, 0, 1) - np.clip((t - 6.0) / 0.5, 0, 1)
    f = np.column_stack([-4.0 * ramp, 2.0 * np.sin(0.8 * t) * (t > 2), G + 0.3 * np.sin(7 * t)])
    r = yaw_rate * np.sin(0.5 * t)
    omega = np.column_stack([0.02 * np.sin(2 * t), 0.03 * np.sin(1.3 * t), r])
    yaw = np.cumsum(r) * DT
    att = np.column_stack([0.02 * np.sin(0.8 * t), 0.03 * ramp, yaw])
    extras = {}
    if with_extras:
        extras = {"attitude": att, "heave": -0.01 * ramp + 0.002 * np.sin(7 * t),
                  "beta": 0.02 * np.sin(0.8 * t), "v_x": np.full(n, 15.0)}
    return Trajectory(t, f, omega, name="synthetic", **extras)


def test_registered() -> None:
    names = algorithm_names()
    for n in ("classical", *PAPERS):
        assert n in names


# ---------------------------------------------------------------------- seeds/001
def test_design_for_0175_keeps_the_design_step_inside() -> None:
    """seeds/001 eq. 3-5 for +-0.175 m: the simulated design step stays inside +-0.175 m,
    and eq. 4 holds as printed."""
    d = design_washout_filter(0.175, 0.1, 0.01 * G, zeta=2.0, step=1.0)
    assert 0 < d.scale <= 1 and d.omega_n > 0
    for value, bound in d.constraints.values():
        assert value <= bound * (1 + 1e-9)
    x = simulate_design_step(d, dt=DT)
    assert np.abs(x[:, 0]).max() <= 0.175
    assert np.abs(x[-1, 0] - d.settled_excursion) < 1e-3
    # a bigger step gets a gentler design, still inside
    d2 = design_washout_filter(0.175, 0.1, 0.01 * G, zeta=2.0, step=5.0)
    assert d2.scale < d.scale
    assert np.abs(simulate_design_step(d2, dt=DT)[:, 0]).max() <= 0.175
    # the same with a continuous-time reference (scipy)
    t = np.linspace(0, 60, 60001)
    _, y = signal.step(([d.scale * d.step], [1, 2 * d.zeta * d.omega_n, d.omega_n ** 2]), T=t)
    assert y.max() <= 0.175


def test_design_rejects_bad_inputs() -> None:
    with pytest.raises(ValueError, match="w_max"):
        design_washout_filter(-0.1, 0.1, 0.1)
    with pytest.raises(ValueError, match="zeta"):
        design_washout_filter(0.1, 0.1, 0.1, zeta=0.5)


def test_rpz_washout_on_its_platform() -> None:
    """On rpz-3dof the tilt keeps the roll and pitch rate thresholds of Table 2 (the
    rotational high-pass channels switched off to isolate the tilt) and x, y, yaw stay 0."""
    from mpc_cueing.harness import simulate

    p = load_platform("rpz-3dof")
    traj = synthetic()
    alg = make_algorithm("rpz-washout-001", p, DT,
                         parameters={"roll": {"scale": 0.0}, "pitch": {"scale": 0.0}})
    res = simulate(alg, p, traj)
    assert res.violations == []
    np.testing.assert_allclose(res.pose[:, [0, 1, 5]], 0.0)
    rates = np.abs(np.diff(res.pose[:, 3:5], axis=0)) / DT
    assert rates[:, 0].max() <= ROLL_RATE_THRESHOLD * (1 + 1e-9)
    assert rates[:, 1].max() <= PITCH_RATE_THRESHOLD * (1 + 1e-9)
    assert res.pose[:, 4].max() > 0.01  # braking (f_x < 0): nose down, theta > 0
    full = make_algorithm("rpz-washout-001", p, DT)
    assert simulate(full, p, traj).violations == []


def test_rpz_washout_braking_sign() -> None:
    """A sustained deceleration (f_x < 0) tilts nose down (theta > 0): -asin(f_x / g)."""
    p = IdealPlatform()
    alg = make_algorithm("rpz-washout-001", p, DT)
    traj = synthetic()
    from mpc_cueing.harness import simulate

    res = simulate(alg, p, traj)
    assert res.pose[550, 4] > 0


# ---------------------------------------------------------------------- seeds/002
def test_rail_filter_is_eq22() -> None:
    """The rail block is X_p/a_x = s / ((s^2 + 2 zeta w1 s + w1^2)(s + w2)), the paper's
    numbers, and yaw is psi/r = s / (s^2 + 2 zeta w s + w^2)."""
    p = load_platform("rail-yaw-2dof")
    alg = make_algorithm("rail-yaw-002", p, DT)
    k = alg.parameters["x"]["scale"]
    assert 0 < k < 1
    num, den = alg.rail.continuous_tf("position")
    np.testing.assert_allclose(den, np.polymul([1, 2 * 2.0 * 0.5, 0.25], [1, 1.0]), atol=1e-12)
    np.testing.assert_allclose(np.trim_zeros(num, "f"), [k, 0.0], atol=1e-12)
    ynum, yden = alg.yaw_filter.continuous_tf("y")
    ky = alg.parameters["yaw"]["scale"]
    np.testing.assert_allclose(yden, [1, 2 * 2.0 * 0.5, 0.25], atol=1e-12)
    np.testing.assert_allclose(np.trim_zeros(ynum, "f"), [ky, 0.0], atol=1e-12)


def test_mode2_visual_heading_rule() -> None:
    """Mode 2 (heading 1:1): the platform yaw is the vehicle heading and the screens show
    visual heading = vehicle heading - platform yaw (constant: the image stays still)."""
    from mpc_cueing.harness import simulate

    p = load_platform("rail-yaw-2dof")
    traj = synthetic(1200, yaw_rate=0.14)  # heading up to 0.56 rad, inside the turret's range
    alg = make_algorithm("rail-yaw-002", p, DT, parameters={"yaw": {"mode": "heading"}})
    res = simulate(alg, p, traj)
    heading = traj.attitude[:, 2]
    lo, hi = p.limits.position[5]
    inside = (heading - heading[0] > lo) & (heading - heading[0] < hi)
    assert inside.all()
    # (the yaw follows the heading on a consistent path: the ramp's start, a jump of the
    # heading rate, is smoothed over a few steps)
    np.testing.assert_allclose(res.pose[inside, 5], heading[inside] - heading[0], atol=1e-4)
    vis = visual_heading_of(res, heading)
    np.testing.assert_allclose(vis, heading - res.pose[:, 5], atol=1e-9)
    np.testing.assert_allclose(vis[inside], heading[0], atol=1e-4)
    np.testing.assert_allclose(alg.visual_headings, heading - res.command[:, 5], atol=1e-9)


@pytest.mark.parametrize("mode", YAW_MODES)
def test_yaw_modes(mode: str) -> None:
    p = IdealPlatform(name="ry", dofs=("x", "yaw"), limits=DofLimits.unlimited(("x", "yaw")))
    traj = synthetic(600, with_extras=False)
    alg = make_algorithm("rail-yaw-002", p, DT, parameters={"yaw": {"mode": mode}})
    from mpc_cueing.harness import simulate

    res = simulate(alg, p, traj)
    yaw, r = res.pose[:, 5], traj.omega[:, 2]
    if mode == "none":
        np.testing.assert_allclose(yaw, 0.0)
    elif mode in ("rate", "heading"):
        # a consistent path follows the static map (to a small fraction after the start)
        target = (alg.rate_gain * r if mode == "rate"
                  else np.cumsum(r) * DT)  # no attitude column: the integrated yaw rate
        err = np.abs(yaw - target)[30:]
        assert err.max() <= 0.02 * np.abs(target).max()
    else:
        assert np.abs(yaw).max() > 0
    np.testing.assert_allclose(res.pose[:, 1:5], 0.0)


def test_rail_yaw_bad_mode() -> None:
    with pytest.raises(ConfigError, match=r"yaw\.mode"):
        make_algorithm("rail-yaw-002", IdealPlatform(), DT, parameters={"yaw": {"mode": "x"}})


# ---------------------------------------------------------------------- seeds/003
def test_bss_tilt_cues() -> None:
    """Yaw follows the side-slip angle, the car's own pitch and roll are added 1:1 to the
    tilt of gain 1/100, and x/y are the specific force over 750."""
    p = IdealPlatform()
    traj = synthetic(400)
    alg = make_algorithm("bss-tilt-003", p, DT, parameters={"input": {"lp_omega": 0.0}})
    from mpc_cueing.harness import simulate

    res = simulate(alg, p, traj)
    # the static map, followed on a consistent path (its steps smoothed over a few samples)
    maps = {5: traj.beta, 4: -np.arcsin(traj.f[:, 0] / 100) + traj.attitude[:, 1],
            3: np.arcsin(traj.f[:, 1] / 100) + traj.attitude[:, 0], 0: traj.f[:, 0] / 750}
    for j, target in maps.items():
        err = res.pose[:, j] - target
        assert np.sqrt(np.mean(err ** 2)) <= 0.1 * np.ptp(target) + 1e-9, j


def test_bss_tilt_on_the_scale_hexapod_with_leg_pid() -> None:
    from mpc_cueing.harness import simulate

    p = load_platform("hexapod-scale")
    traj = synthetic(500)
    alg = make_algorithm("bss-tilt-003", p, DT)
    res = simulate(alg, p, traj, actuator="pid")
    assert np.all(np.isfinite(res.pose))
    assert np.abs(res.pose[:, 5]).max() > 0


def test_bss_tilt_needs_its_columns() -> None:
    from mpc_cueing.harness import simulate
    from mpc_cueing.signals import TrajectoryError

    p = IdealPlatform()
    with pytest.raises(TrajectoryError, match="beta"):
        simulate(make_algorithm("bss-tilt-003", p, DT), p, synthetic(50, with_extras=False))


# ---------------------------------------------------------------------- seeds/000
def test_vestibular_prefilters_are_reid_nahon() -> None:
    c = canal_filter(6.1, 30.0, 0.1, DT)
    num, den = c.continuous_tf("y")
    np.testing.assert_allclose(den / den[0],
                               np.polymul(np.polymul([6.1, 1], [0.1, 1]), [30, 1]) / 18.3)
    w = np.array([0.5, 1.0, 2.0])
    _, h = signal.freqs(num, den, worN=w)
    assert np.all(np.abs(np.abs(h) - 1) < 0.2)  # flat in the mid band (seeds/000 Fig. 6)
    o = otolith_filter(0.4, 13.2, 5.33, 0.66, DT)
    num, den = o.continuous_tf("y")
    assert np.polyval(num, 0) / np.polyval(den, 0) == pytest.approx(0.4)


def _stroke_span(res) -> float:
    # the strokes that impose the achieved motion: the inverse vertical model (seeds/000
    # eq. 6-10), not the quasi-static strokes of the pose
    inv = res.platform.dynamic_strokes(res.t, res.pose, res.velocity, res.acceleration)
    return float(np.max(np.abs(inv.strokes - inv.strokes[0])))


def test_human_centred_needs_smaller_strokes_on_brake(record_property) -> None:
    """seeds/000's claim: the strokes computed from the perceived body motion by the inverse
    vertical model are smaller than those of the raw motion. The reduction on `brake` is
    reported."""
    from mpc_cueing.harness import simulate
    from mpc_cueing.vehicle import make_scenario

    p = load_platform("vehicle-4post")
    traj = make_scenario("brake", dt=DT)
    filt = simulate(make_algorithm("human-centred-000", p, DT), p, traj)
    raw = simulate(make_algorithm("human-centred-000", p, DT,
                                  parameters={"vestibular_prefilter": False}), p, traj)
    s_f, s_r = _stroke_span(filt), _stroke_span(raw)
    reduction = 1.0 - s_f / s_r
    record_property("stroke_reduction", reduction)
    print(f"\nseeds/000 on brake: peak stroke {s_r * 1e3:.2f} mm raw, {s_f * 1e3:.2f} mm "
          f"prefiltered: {100 * reduction:.1f} % smaller")
    assert s_f < s_r


@pytest.mark.parametrize("name,platform", [
    ("human-centred-000", "rail-yaw-2dof"), ("rpz-washout-001", "rail-yaw-2dof"),
    ("bss-tilt-003", "rail-yaw-2dof"), ("rail-yaw-002", "rpz-3dof"),
])
def test_refuses_platforms_it_cannot_drive(name: str, platform: str) -> None:
    with pytest.raises(ConfigError, match=platform):
        make_algorithm(name, load_platform(platform), DT)


@pytest.mark.parametrize("name,key,value,dotted", [
    ("rpz-washout-001", "heave", {"hp_zeta": 0.0}, "heave.hp_zeta"),
    ("rpz-washout-001", "tilt", {"lp_omega": -1.0}, "tilt.lp_omega"),
    ("rail-yaw-002", "x", {"omega_1": -0.5}, "x.omega_1"),
    ("rail-yaw-002", "yaw", {"zeta": 0.0}, "yaw.zeta"),
    ("bss-tilt-003", "tilt", {"rate_limit": -1.0}, "tilt.rate_limit"),
    ("human-centred-000", "canal", {"T_L_roll": -6.1}, "canal.T_L_roll"),
    ("human-centred-000", "otolith", {"nope": 1.0}, "otolith.nope"),
])
def test_bad_parameters_name_the_key(name: str, key: str, value: dict, dotted: str) -> None:
    with pytest.raises(ConfigError, match=dotted.replace(".", r"\.")):
        make_algorithm(name, IdealPlatform(), DT, parameters={key: value})


@pytest.mark.parametrize("name", PAPERS)
def test_papers_start_in_trim(name: str) -> None:
    """At rest nothing moves."""
    from mpc_cueing.harness import simulate

    n = 200
    t = np.arange(n) * DT
    z = np.zeros((n, 3))
    traj = Trajectory(t, np.tile([0.0, 0.0, G], (n, 1)), z, attitude=z, heave=np.zeros(n),
                      beta=np.zeros(n), name="rest")
    p = IdealPlatform()
    res = simulate(make_algorithm(name, p, DT), p, traj)
    np.testing.assert_allclose(res.pose, 0.0, atol=1e-12)
    assert math.isfinite(res.score)


@pytest.mark.parametrize("name,platform,actuator", [
    ("classical", "hexapod", "ideal"),
    ("human-centred-000", "vehicle-4post", "ideal"),
    ("rpz-washout-001", "rpz-3dof", "ideal"),
    ("rail-yaw-002", "rail-yaw-2dof", "ideal"),
    ("bss-tilt-003", "hexapod-scale", "pid"),
])
def test_runs_from_the_command_line(name: str, platform: str, actuator: str, tmp_path,
                                    capsys) -> None:
    """`mpc-cueing simulate --algorithm NAME` on the paper's platform."""
    from mpc_cueing.cli import main

    src = tmp_path / "in.csv"
    synthetic(300).to_csv(src)
    out = tmp_path / "out.csv"
    rc = main(["simulate", "--algorithm", name, "--platform", platform, "--input", str(src),
               "--actuator", actuator, "--output", str(out), "--quiet"])
    assert rc == 0
    assert out.exists()
    assert f"{name} on {platform}" in capsys.readouterr().out


def test_cli_refuses_a_platform_with_a_one_line_error(tmp_path, capsys) -> None:
    from mpc_cueing.cli import main

    src = tmp_path / "in.csv"
    synthetic(50).to_csv(src)
    rc = main(["simulate", "--algorithm", "rpz-washout-001", "--platform", "rail-yaw-2dof",
               "--input", str(src), "--output", str(tmp_path / "o.csv"), "--quiet"])
    assert rc == 2
    assert "rail-yaw-2dof" in capsys.readouterr().err
