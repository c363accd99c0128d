"""The MPC's weights are tuned by the same engine (a tiny budget, a short input)."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import controller as mpc_controller
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Trajectory
from mpc_cueing.tuning import Evaluator, load_scenarios, parameter_space, tune

BASE = {"horizon": 0.5, "n_blocks": 5, "first_block": 0.05}


def _factory(platform, dt, perception, parameters):
    return mpc_controller.MPCCueing(platform, dt, perception, {**parameters, **BASE})


def test_mpc_weights_tune_with_the_same_engine():
    plat = load_platform("rpz-3dof")
    per = get_perception("reid-nahon")
    n = 80
    t = np.arange(n) * 0.01
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref[20:, 0] = 1.5
    traj = Trajectory.from_reference(t, ref, name="step")
    ev = Evaluator("mpc", plat, [traj], per, preview="oracle", factory=_factory,
                   allow_clamps=True)
    defaults = _factory(plat, 0.01, per, {}).parameters
    space = parameter_space("mpc", plat.dofs, base=defaults).without(
        ["weights.perceived[1]", "weights.perceived[2]", "weights.perceived[4]",
         "weights.perceived[5]", "weights.acceleration"])
    res = tune(ev, space, seed=0, maxiter=1, popsize=5, start=defaults, progress=False)
    assert res.algorithm == "mpc" and res.nfev >= 10
    assert res.objective <= res.start["objective"] + 1e-12
    assert set(res.searched) == {"weights.perceived[3]", "weights.position",
                                 "weights.velocity"}
    assert res.parameters["horizon"] == 0.5


def _step(n: int = 60, channel: int = 1, amplitude: float = 1.5) -> Trajectory:
    t = np.arange(n) * 0.01
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref[15:, channel] = amplitude
    return Trajectory.from_reference(t, ref, name="step")


def test_the_hold_space_searches_what_a_held_preview_uses():
    """In ``hold`` mode the MPC solves its held-preview QP: the space is its weights, decay
    times and the false-cue hinge, not the base perceived weights, restricted to the DOFs that
    can cue each channel."""
    six = parameter_space("mpc", load_platform("hexapod").dofs, preview="hold")
    assert "hold.perceived[3]" in six.keys and "false_cue.weight" in six.keys
    assert "hold.decay_time[0]" in six.keys and "hold.lowpass_time[0]" in six.keys
    # the tilt-rate rows (what the C export carries, unlike the hinge), off at the top
    tilt = six.bounds["constraints.tilt_rate_limit"]
    assert tilt.off == 0.0 and tilt.from_z(tilt.z_bounds[1]) == 0.0
    for name in ("hexapod", "hexapod-scale", "rpz-3dof", "vehicle-4post"):
        lim = load_platform(name).limits.velocity[3:5]
        assert tilt.high >= lim.max(), name  # the top binds nothing on any preset
    assert not any(k.startswith("weights.perceived") for k in six.keys)
    # the oracle (and any preview that is a true future) keeps the base weights
    assert "weights.perceived[3]" in parameter_space("mpc", preview="oracle").keys
    rail = parameter_space("mpc", load_platform("rail-yaw-2dof").dofs, preview="hold")
    # x cues f_x, yaw cues omega_z: nothing for f_y, f_z, roll or pitch rate
    assert {k for k in rail.keys if "[" in k} == {
        "hold.perceived[5]", "hold.perceived_decay_time[0]", "hold.perceived_decay_time[5]",
        "hold.decay_time[0]", "hold.decay_time[5]", "hold.lowpass_time[0]"}


def test_in_hold_mode_the_base_perceived_weights_do_not_act_and_the_hold_ones_do():
    """Why the hold space exists: two MPCs that differ only in ``weights.perceived`` give the
    same closed loop on a held preview; a change of ``hold.perceived`` changes it."""
    plat = load_platform("rpz-3dof")
    per = get_perception("reid-nahon")
    traj = _step()

    def run(extra):
        ev = Evaluator("mpc", plat, [traj], per, preview="hold", factory=_factory,
                       allow_clamps=True)
        return ev.simulate(extra)[0].pose

    base = run({})
    other = run({"weights": {"perceived": [1.0, 5.0, 1.0, 0.2, 1.0, 1.0]}})
    np.testing.assert_allclose(other, base, rtol=0, atol=1e-12)
    held = run({"hold": {"perceived": [1.0, 5.0, 1.0, 0.2, 1.0, 1.0]}})
    assert np.max(np.abs(held - base)) > 1e-6


def test_a_decoded_hold_space_point_is_a_valid_mpc_configuration():
    plat = load_platform("hexapod")
    per = get_perception("reid-nahon")
    defaults = _factory(plat, 0.01, per, {}).parameters
    space = parameter_space("mpc", plat.dofs, base=defaults, preview="hold")
    for corner in (0.0, 1.0):
        lo, hi = np.array(space.scipy_bounds()).T
        params = space.decode(lo + corner * (hi - lo))
        alg = _factory(plat, 0.01, per, params)
        assert alg.parameters["false_cue"]["weight"] == params["false_cue"]["weight"]
        assert alg.parameters["hold"]["decay_time"] == params["hold"]["decay_time"]


def test_scenario_windows_load_the_same_samples_as_the_full_scenario():
    full, _ = load_scenarios(["lane-change"], 0.01)
    win, labels = load_scenarios(["lane-change[2:5s]"], 0.01)
    assert labels == ["lane-change[2:5s]"] and win[0].name == "lane-change[2:5s]"
    assert win[0].t[0] == pytest.approx(2.0) and win[0].t[-1] == pytest.approx(5.0)
    np.testing.assert_array_equal(win[0].f, full[0].f[200:501])
    # the label a document records loads the same window again
    again, _ = load_scenarios(labels, 0.01)
    np.testing.assert_array_equal(again[0].omega, win[0].omega)
    for bad in ("lane-change[5:2s]", "lane-change[30:40s]"):
        with pytest.raises(ValueError, match="lane-change"):
            load_scenarios([bad], 0.01)


def test_every_shipped_mpc_table_is_exportable_and_tuned_without_clamps(tmp_path):
    """A shipped table exports to C (the default DAQP export, written, not compiled: the
    export tests compile and replay it), its false-cue hinge included; and a tuned table
    records zero violations and zero clamps on its training set."""
    import json
    import warnings
    from pathlib import Path

    from mpc_cueing.cueing.mpc import MPCCueing
    from mpc_cueing.export.mpc_daqp_c import export_mpc_daqp_c

    tables = sorted((Path(__file__).resolve().parents[1] / "mpc_cueing" / "tuned")
                    .glob("*-mpc.json"))
    assert tables
    for path in tables:
        doc = json.loads(path.read_text())
        params = doc["parameters"]
        alg = MPCCueing(load_platform(doc["platform"]), 0.01, get_perception("reid-nahon"))
        weight = params.get("false_cue", {}).get("weight", 0.0)
        assert alg.parameters["false_cue"]["weight"] == weight, path.name
        assert alg.parameters["constraints"]["tilt_rate_limit"] >= 0.0
        with warnings.catch_warnings():  # (the neutral-yaw linearisation's warning)
            warnings.simplefilter("ignore", UserWarning)
            out = export_mpc_daqp_c(alg, tmp_path / path.stem)
        header = (out / "mc_mpc.h").read_text()
        assert f"#define MC_MPC_FALSE_CUE {int(alg.qp.fc is not None)}" in header, path.name
        tuning = doc.get("tuning") or {}
        if "nfev" in tuning:  # a table the tuner wrote (not one chosen by hand)
            assert tuning["violations"] == 0 and tuning["clamps"] == 0, path.name
