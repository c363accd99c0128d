"""Per-platform MPC tables (``mpc_cueing/tuned/<preset>-mpc.json``): found by the platform's
fingerprint, applied under the caller's parameters, and what the rail-yaw rig's table is for."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from mpc_cueing.bench.runner import load_trajectory
from mpc_cueing.cueing import make_algorithm
from mpc_cueing.cueing.base import find_tuned, platform_fingerprint
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.metrics import compute_metrics
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

TUNED = Path(__file__).resolve().parents[1] / "mpc_cueing" / "tuned"
DT = 0.01
SMALL = {"horizon": 1.0, "n_blocks": 8, "first_block": 0.02}


def _mpc_tables() -> list[Path]:
    return sorted(TUNED.glob("*-mpc.json"))


def _shipped_rigs() -> list[str]:
    return [json.loads(p.read_text())["platform"] for p in _mpc_tables()]


def test_a_small_rig_has_an_mpc_table_for_its_preset():
    assert set(_shipped_rigs()) & {"rail-yaw-2dof", "rpz-3dof", "vehicle-4post"}
    for p in _mpc_tables():
        doc = json.loads(p.read_text())
        assert doc["algorithm"] == "mpc"
        assert doc["platform_fingerprint"] == platform_fingerprint(load_platform(doc["platform"]))


def test_the_table_is_found_by_fingerprint_and_applied_under_the_callers_parameters(tmp_path):
    rig = _shipped_rigs()[0]
    plat = load_platform(rig)
    found = find_tuned("mpc", plat)
    assert found.path is not None and found.path.name == f"{rig}-mpc.json"
    tuned = found.parameters
    alg = MPCCueing(plat, DT, get_perception("reid-nahon"), SMALL)
    assert alg.tuned_table is not None
    p = alg.parameters
    for table, values in tuned.items():
        for key, v in values.items():
            assert p[table][key] == v, f"{table}.{key}"
    assert p["horizon"] == SMALL["horizon"]
    # the caller's value wins over the table's
    mine = [0.0, 0.0, 0.15, 1.0, 0.7, 0.0]
    alg2 = MPCCueing(plat, DT, get_perception("reid-nahon"),
                     {**SMALL, "hold": {"perceived_decay_time": mine}})
    assert alg2.parameters["hold"]["perceived_decay_time"] == mine
    # a platform without a table keeps the defaults
    hexa = MPCCueing(load_platform("ideal-6dof"), DT, get_perception("reid-nahon"), SMALL)
    assert hexa.tuned_table is None
    assert (hexa.parameters["hold"]["perceived_decay_time"]
            == MPCCueing.default_parameters()["hold"]["perceived_decay_time"])
    # an edited copy named like the preset: another platform, no table, and a warning
    text = (Path(__file__).resolve().parents[1] / "mpc_cueing" / "platforms" / "presets"
            / f"{rig}.toml").read_text()
    i = text.index("[velocity_limits]")
    key_line = text[i:].splitlines()[1]
    key, value = key_line.split("#")[0].split("=")
    edited_line = f"{key}= {0.9 * float(value):.6g}"
    path = tmp_path / "rig.toml"
    path.write_text(text.replace(key_line, edited_line, 1))
    edited = load_platform(str(path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        alg3 = MPCCueing(edited, DT, get_perception("reid-nahon"), SMALL)
    assert alg3.tuned_table is None
    assert any(f"{rig}-mpc.json" in str(w.message) for w in caught)


def test_the_table_keeps_the_platform_off_the_roads_noise():
    """On the bumpy road the vehicle's motion is road noise: the held preview's guess of it
    is wrong a moment later, and chasing it gives perceived error the filter does not; the
    table's discount of the held error prevents it."""
    rig = "vehicle-4post"
    plat = load_platform(rig)
    perc = get_perception("reid-nahon")
    traj = load_trajectory("bumpy-road", DT, max_duration=5.0)
    defaults = MPCCueing.default_parameters()["hold"]
    tuned = find_tuned("mpc", plat).parameters["hold"]
    out = {}
    for label, extra in (("default", {"hold": {k: defaults[k] for k in tuned}}),
                         ("table", {})):
        alg = MPCCueing(plat, DT, perc, {**SMALL, **extra})
        m = compute_metrics(simulate(alg, plat, traj, perc, preview="hold"))
        assert m["violations"] == 0
        out[label] = (m["score"], m["false_cues_total"])
    assert out["table"][0] < 0.9 * out["default"][0]
    assert out["table"][1] <= out["default"][1]
    assert np.isfinite(out["table"][0])


def test_the_rigs_rotation_weights_keep_the_roll_rate_error_below_the_classicals():
    """vehicle-4post's table weighs the roll- and pitch-rate errors five times the forces' and
    turns on the false-cue hinge (issue 22's rotation targets): on the lane change, in the
    real-time default preview, the perceived roll-rate RMS error is below the classical's,
    where the same table with those weights at 1 and no hinge tilts for the lateral force and
    is well above it; the score stays better than the classical's, without a violation."""
    rig = "vehicle-4post"
    plat = load_platform(rig)
    perc = get_perception("reid-nahon")
    traj = load_trajectory("lane-change", DT)
    tuned = find_tuned("mpc", plat).parameters
    assert tuned["weights"]["perceived"][3] > 1.0 and tuned["hold"]["perceived"][4] > 1.0
    assert tuned["false_cue"]["weight"] > 0
    unit = {**{g: {"perceived": [1.0] * 6} for g in ("weights", "hold")},
            "false_cue": {"weight": 0.0}}
    roll, scores = {}, {}
    for label, alg in (("classical", make_algorithm("classical", plat, DT, perc)),
                       ("table", MPCCueing(plat, DT, perc)),
                       ("unit", MPCCueing(plat, DT, perc, unit))):
        m = compute_metrics(simulate(alg, plat, traj, perc, preview="auto"))
        assert m["violations"] == 0, label
        roll[label] = m["channels"]["omega_x"]["rms_error"]
        scores[label] = m["score"]
    assert roll["table"] < 0.9 * roll["classical"] < 0.9 * roll["unit"]
    assert scores["table"] < scores["classical"]
