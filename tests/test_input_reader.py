"""The one reader of ``--input``: every unit flag, the optional columns, repeated timestamps,
and the refusal of data that is not what ``CONVENTIONS.md`` says (with the overriding flag).

The realistic logs here imitate a 10-50 Hz phone or logger IMU: jittered timestamps, sensor
noise, dropouts, and the usual wrong units (g, deg/s, milliseconds).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cli import build_parser, load_input, main
from mpc_cueing.constants import OPTIONAL_COLUMNS, G
from mpc_cueing.signals import Trajectory, TrajectoryError, load_telemetry


def _truth(n: int = 301, dt: float = 0.01) -> dict[str, np.ndarray]:
    """Smooth SI columns of every name of CONVENTIONS.md."""
    t = np.arange(n) * dt
    cols = {"t": t, "f_x": 0.8 * np.sin(t), "f_y": 0.4 * np.cos(2 * t),
            "f_z": G + 0.2 * np.sin(3 * t), "omega_x": 0.05 * np.sin(t),
            "omega_y": 0.02 * np.cos(t), "omega_z": 0.1 * np.sin(0.5 * t),
            "roll": 0.05 * np.sin(t), "pitch": 0.03 * np.cos(t), "yaw": 0.2 * t,
            "heave": 0.01 * np.sin(2 * t), "v_x": 10 + t, "beta": 0.01 * np.sin(t),
            "steer": 0.02 * np.sin(t), "throttle": 0.5 + 0.3 * np.sin(t),
            "brake": 0.2 + 0.1 * np.cos(t), "lap_distance": 5.0 + t}
    for j, nm in enumerate(("road_fl", "road_fr", "road_rl", "road_rr")):
        cols[nm] = 0.002 * (j + 1) * np.sin(4 * t)
    return cols


def _write(path, cols: dict[str, np.ndarray], fmt: str = "%.17g"):
    names = list(cols)
    data = np.column_stack([cols[c] for c in names])
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt=fmt)
    return path


def _load(path, *flags: str):
    args = build_parser().parse_args(["simulate", "--input", str(path), "--output", "o.csv",
                                      *flags])
    return load_input(args)


def _check_optional(traj: Trajectory, truth: dict[str, np.ndarray], atol: float) -> None:
    for key, names in OPTIONAL_COLUMNS.items():
        a = getattr(traj, key)
        assert a is not None, f"{key} dropped"
        want = np.column_stack([np.interp(traj.t, truth["t"] - truth["t"][0], truth[nm])
                                for nm in names])
        np.testing.assert_allclose(a.reshape(want.shape), want, atol=atol, err_msg=key)


# ---------------------------------------------------------------------- flag by flag
@pytest.mark.parametrize("flag", ["none", "force-unit", "rate-unit", "angle-unit", "time-scale",
                                  "force-is-acceleration", "columns", "resampled"])
def test_every_flag_keeps_and_converts_the_optional_columns(tmp_path, flag):
    truth = _truth()
    cols = dict(truth)
    flags: list[str] = []
    if flag == "force-unit":
        cols.update({c: truth[c] / G for c in ("f_x", "f_y", "f_z")})
        flags = ["--force-unit", "g"]
    elif flag == "rate-unit":
        cols.update({c: np.rad2deg(truth[c]) for c in ("omega_x", "omega_y", "omega_z")})
        flags = ["--rate-unit", "deg/s"]
    elif flag == "angle-unit":
        cols.update({c: np.rad2deg(truth[c]) for c in ("roll", "pitch", "yaw", "beta", "steer")})
        flags = ["--angle-unit", "deg"]
    elif flag == "time-scale":
        cols["t"] = truth["t"] * 1000.0
        flags = ["--time-scale", "0.001"]
    elif flag == "force-is-acceleration":
        cols["f_z"] = truth["f_z"] - G
        flags = ["--force-is-acceleration"]
    elif flag == "columns":
        cols = {("time" if c == "t" else "ay_right" if c == "f_y" else c):
                (-v if c == "f_y" else v) for c, v in truth.items()}
        flags = ["--columns", "t=time,f_x=f_x,f_y=-ay_right,f_z=f_z,omega_x=omega_x,"
                              "omega_y=omega_y,omega_z=omega_z"]
    elif flag == "resampled":
        cols = _truth(n=1201, dt=0.0025)
        truth = cols
    p = _write(tmp_path / "in.csv", cols)
    traj = _load(p, *flags)
    assert traj.dt == pytest.approx(0.01)
    assert traj.duration == pytest.approx(3.0)
    np.testing.assert_allclose(traj.f[:, 2], np.interp(traj.t, truth["t"], truth["f_z"]),
                               atol=2e-3 if flag == "resampled" else 1e-9)
    np.testing.assert_allclose(traj.f[:, 1], np.interp(traj.t, truth["t"], truth["f_y"]),
                               atol=2e-3 if flag == "resampled" else 1e-9)
    _check_optional(traj, truth, atol=2e-3 if flag == "resampled" else 1e-9)


def test_angle_unit_deg_reads_degrees(tmp_path):
    cols = _truth()
    cols["roll"] = np.full_like(cols["t"], 5.0)
    traj = _load(_write(tmp_path / "deg.csv", cols), "--angle-unit", "deg")
    np.testing.assert_allclose(traj.attitude[:, 0], np.deg2rad(5.0), rtol=1e-12)


def test_time_scale_applies_to_a_file_already_at_dt(tmp_path):
    """The raw numbers step by 0.01 (= --dt), but they are tenths of seconds."""
    cols = _truth(n=101)
    p = _write(tmp_path / "ticks.csv", cols)
    traj = _load(p, "--time-scale", "10")
    assert traj.duration == pytest.approx(10.0)
    assert traj.n == 1001


def test_a_file_on_the_grid_is_kept_exactly(tmp_path):
    truth = Trajectory(np.arange(200) * 0.01, np.column_stack(
        [np.random.default_rng(1).normal(size=(200, 2)), np.full(200, G)]), np.zeros((200, 3)))
    p = truth.to_csv(tmp_path / "exact.csv")
    traj, rep = load_telemetry(p, dt=0.01)
    assert not rep.resampled
    np.testing.assert_array_equal(traj.f, truth.f)
    np.testing.assert_array_equal(traj.t, truth.t)


@pytest.mark.parametrize("flags", [[], ["--force-unit", "g"]])
def test_repeated_timestamps_same_answer_with_or_without_flags(tmp_path, capsys, flags):
    cols = _truth(n=101)
    if flags:
        cols.update({c: cols[c] / G for c in ("f_x", "f_y", "f_z")})
    p = _write(tmp_path / "rep.csv", cols)
    lines = p.read_text().splitlines()
    lines.insert(30, lines[30])  # a logger that wrote one tick twice
    p.write_text("\n".join(lines) + "\n")
    traj = _load(p, *flags)
    err = capsys.readouterr().err
    assert "repeat the previous row's timestamp" in err
    assert traj.n == 101
    np.testing.assert_allclose(traj.f[:, 2], _truth(n=101)["f_z"], atol=1e-9)


def test_bss_tilt_accepts_a_resampled_file_with_its_columns(tmp_path, capsys):
    cols = _truth(n=601, dt=0.005)
    p = _write(tmp_path / "bss.csv", cols)
    rc = main(["simulate", "--input", str(p), "--algorithm", "bss-tilt-003", "--platform",
               "hexapod", "--output", str(tmp_path / "o.csv"), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    rc = main(["simulate", "--input", str(p), "--algorithm", "bss-tilt-003", "--platform",
               "hexapod", "--rate-unit", "rad/s", "--angle-unit", "rad", "--time-scale", "1",
               "--output", str(tmp_path / "o2.csv"), "--quiet"])
    assert rc == 0


# ---------------------------------------------------------------------- implausible data
@pytest.mark.parametrize("fz, fragment, fix", [
    (1.0, "--force-unit g", ["--force-unit", "g"]),
    (0.0, "--force-is-acceleration", ["--force-is-acceleration"]),
    (-G, "points the wrong way", ["--columns", "t=t,f_x=f_x,f_y=f_y,f_z=-f_z,omega_x=omega_x,"
                                              "omega_y=omega_y,omega_z=omega_z"]),
])
def test_gravity_missing_or_in_g_is_refused_with_the_fix(tmp_path, capsys, fz, fragment, fix):
    cols = _truth(n=201)
    cols["f_z"] = fz + 0.02 * np.sin(cols["t"])
    p = _write(tmp_path / "g.csv", cols)
    argv = ["simulate", "--input", str(p), "--algorithm", "neutral", "--platform",
            "ideal-6dof", "--output", str(tmp_path / "o.csv"), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "--allow-implausible" in err and str(p) in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()
    assert main(argv + fix) == 0
    assert main(argv + ["--allow-implausible"]) == 0


def test_time_in_milliseconds_is_refused(tmp_path, capsys):
    cols = _truth(n=251, dt=0.02)  # a 5 s log at 50 Hz ...
    cols["t"] = cols["t"] * 1000  # ... written in ms
    p = _write(tmp_path / "ms.csv", cols)
    with pytest.raises(TrajectoryError, match=r"time in milliseconds\? pass --time-scale 0\.001"):
        load_telemetry(p)
    traj = _load(p, "--time-scale", "0.001")
    assert traj.duration == pytest.approx(5.0)


def test_a_long_gap_is_refused_with_its_line(tmp_path, capsys):
    cols = _truth(n=201, dt=0.02)
    cols["t"] = np.where(np.arange(201) >= 100, cols["t"] + 300.0, cols["t"])
    p = _write(tmp_path / "gap.csv", cols)
    with pytest.raises(TrajectoryError, match=r"line 102: 1 gap\(s\).*longest 300 s after "
                                              r"t = 1\.98 s.*--max-gap"):
        load_telemetry(p)
    traj = _load(p, "--max-gap", "400")
    assert "bridged by linear interpolation" in capsys.readouterr().err
    assert traj.duration == pytest.approx(304.0)


def _phone_log(rng: np.random.Generator, rate: float = 25.0, duration: float = 20.0):
    """A phone IMU log: jittered time in ms, f in g with noise, omega in deg/s, two dropouts."""
    n = int(duration * rate)
    step = 1.0 / rate
    t = np.cumsum(np.full(n, step) + rng.uniform(-0.3, 0.3, n) * step)
    t = t - t[0] + 1234.5  # the app's clock does not start at 0
    keep = ~(((t > 1238.0) & (t < 1238.4)) | ((t > 1245.0) & (t < 1245.6)))
    t = t[keep]
    ax = 2.0 * np.sin(0.5 * (t - t[0]))  # m/s^2
    wz = 0.2 * np.sin(0.3 * (t - t[0]))  # rad/s
    cols = {"time_ms": np.round(t * 1000.0, 0), "ax": (ax + rng.normal(0, 0.05, t.size)) / G,
            "ay": rng.normal(0, 0.05, t.size) / G, "az": (G + rng.normal(0, 0.05, t.size)) / G,
            "gx": np.rad2deg(rng.normal(0, 0.005, t.size)),
            "gy": np.rad2deg(rng.normal(0, 0.005, t.size)),
            "gz": np.rad2deg(wz + rng.normal(0, 0.005, t.size))}
    return cols, t - t[0], ax, wz


@pytest.mark.parametrize("rate, seed", [(10.0, 0), (25.0, 1), (50.0, 2)])
def test_realistic_phone_log(tmp_path, capsys, rate, seed):
    cols, t_true, ax, wz = _phone_log(np.random.default_rng(seed), rate=rate)
    p = _write(tmp_path / "phone.csv", cols, fmt="%.6f")
    mapping = "t=time_ms,f_x=ax,f_y=ay,f_z=az,omega_x=gx,omega_y=gy,omega_z=gz"
    ok = ["--columns", mapping, "--time-scale", "0.001", "--force-unit", "g",
          "--rate-unit", "deg/s"]
    traj = _load(p, *ok)
    err = capsys.readouterr().err
    assert "gap(s)" in err and "time shifted" in err
    assert traj.is_uniform() and traj.dt == pytest.approx(0.01)
    inside = traj.t < t_true[-1] - 0.5
    np.testing.assert_allclose(traj.f[inside, 2], G, atol=0.3)  # 6 sigma of the noise
    np.testing.assert_allclose(traj.f[inside, 0], np.interp(traj.t[inside], t_true, ax),
                               atol=0.25)
    np.testing.assert_allclose(traj.omega[inside, 2], np.interp(traj.t[inside], t_true, wz),
                               atol=0.03)
    # each unit mistake is refused, naming the flag that fixes it
    for missing, fragment in (("--time-scale", "--time-scale 0.001"),
                              ("--force-unit", "--force-unit g")):
        i = ok.index(missing)
        with pytest.raises(TrajectoryError, match=fragment.replace(".", r"\.")):
            _load(p, *(ok[:i] + ok[i + 2:]))
    i = ok.index("--rate-unit")
    with pytest.raises(TrajectoryError, match="omega_z reaches .* deg/s"):
        # a 0.2 rad/s yaw rate in deg/s read as rad/s passes 20 "rad/s" only for fast turns:
        # make it one, as a hostile user would
        fast = dict(cols)
        fast["gz"] = cols["gz"] * 200.0
        _load(_write(tmp_path / "fast.csv", fast, fmt="%.6f"), *(ok[:i] + ok[i + 2:]))


def test_file_errors_give_line_numbers_and_plain_numbers(tmp_path):
    p = tmp_path / "back.csv"
    cols = _truth(n=20)
    cols["t"][10] = cols["t"][8]
    _write(p, cols)
    with pytest.raises(TrajectoryError) as exc:
        Trajectory.from_csv(p)
    assert "line 12" in str(exc.value) and "np.float64" not in str(exc.value)
    with pytest.raises(TrajectoryError) as exc:
        load_telemetry(p)
    assert "line 12" in str(exc.value) and "np.float64" not in str(exc.value)


def test_column_map_errors_name_the_flag(tmp_path, capsys):
    p = _write(tmp_path / "c.csv", _truth(n=20))
    rc = main(["simulate", "--input", str(p), "--columns", "t=t,fx=f_x", "--algorithm",
               "neutral", "--output", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "--columns" in err and "ColumnMap" not in err


def test_bench_and_tune_read_input_through_the_same_checks(tmp_path, capsys):
    cols = _truth(n=201)
    cols.update({c: cols[c] / G for c in ("f_x", "f_y", "f_z")})  # a log in g
    p = _write(tmp_path / "in_g.csv", cols)
    assert main(["bench", "--input", str(p), "--algorithm", "neutral", "--platform",
                 "ideal-6dof", "--quiet", "--output-dir", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "--force-unit g" in err and len(err.strip().splitlines()) == 1
    assert main(["tune", "--scenarios", str(p), "--output", str(tmp_path / "t.json")]) == 2
    assert "--force-unit g" in capsys.readouterr().err
    assert not (tmp_path / "t.json").exists()


@pytest.mark.parametrize("argv", [
    ["simulate", "--scenario", "brake", "--dt", "-1", "--output", "o.csv"],
    ["bench", "--dt", "0", "--output-dir", "b"],
    ["tune", "--start-offsets", "x", "--output", "t.json"],
    ["simulate", "--scenario", "brake", "--config", "nope.toml", "--output", "o.csv"],
])
def test_bad_numbers_and_names_are_one_line(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "nope.toml: nope.toml" not in err


@settings(max_examples=25, deadline=None)
@given(force_g=st.booleans(), rate_deg=st.booleans(), angle_deg=st.booleans(),
       time_ms=st.booleans(), accel=st.booleans(), flip_y=st.booleans(),
       src_dt=st.sampled_from([0.004, 0.01, 0.02]), n=st.integers(40, 200))
def test_any_flags_give_the_si_file_back(force_g, rate_deg, angle_deg, time_ms, accel, flip_y,
                                         src_dt, n):
    """Invariant: a log written in any combination of foreign units and read with the
    matching flags is the same trajectory as the SI file read without flags."""
    import tempfile

    from mpc_cueing.signals import ColumnMap

    truth = _truth(n=n, dt=src_dt)
    cols = dict(truth)
    if force_g:
        cols.update({c: cols[c] / G for c in ("f_x", "f_y", "f_z")})
    if accel:
        cols["f_z"] = cols["f_z"] - (1.0 if force_g else G)
    if rate_deg:
        cols.update({c: np.rad2deg(cols[c]) for c in ("omega_x", "omega_y", "omega_z")})
    if angle_deg:
        cols.update({c: np.rad2deg(cols[c]) for c in ("roll", "pitch", "yaw", "beta", "steer")})
    if time_ms:
        cols["t"] = cols["t"] * 1000.0
    mapping = {c: c for c in ("t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")}
    if flip_y:
        cols["ay_right"] = -cols.pop("f_y")
        mapping["f_y"] = "-ay_right"
    cmap = ColumnMap(mapping, time_scale=1e-3 if time_ms else 1.0,
                     force_unit="g" if force_g else "m/s^2", force_is_acceleration=accel,
                     rate_unit="deg/s" if rate_deg else "rad/s",
                     angle_unit="deg" if angle_deg else "rad")
    with tempfile.TemporaryDirectory() as d:
        ref, _ = load_telemetry(_write(Path(d) / "si.csv", truth), dt=0.01)
        got, _ = load_telemetry(_write(Path(d) / "foreign.csv", cols), cmap, dt=0.01)
    assert got.n == ref.n
    np.testing.assert_allclose(got.t, ref.t, atol=1e-12)
    np.testing.assert_allclose(got.f, ref.f, atol=1e-9)
    np.testing.assert_allclose(got.omega, ref.omega, atol=1e-9)
    for key in OPTIONAL_COLUMNS:
        np.testing.assert_allclose(getattr(got, key), getattr(ref, key), atol=1e-9, err_msg=key)
