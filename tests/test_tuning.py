"""The tuner: parameter spaces, the exact batch path against the harness, reproducibility,
feasibility, and the shipped tuned tables."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Trajectory
from mpc_cueing.tuning import (
    INFEASIBLE,
    Bound,
    Evaluator,
    ParameterSpace,
    parameter_space,
    parse_weights,
    start_parameters,
    tune,
    tuned_parameters,
)
from mpc_cueing.tuning.fast import classical_batch

PLATFORMS = ["hexapod", "hexapod-scale", "rpz-3dof", "rail-yaw-2dof", "vehicle-4post",
             "ideal-6dof"]


def drive(n: int = 800, seed: int = 0, amp: float = 1.0, name: str = "drive") -> Trajectory:
    """Smooth random driving-like motion that starts at rest (dt = 0.01 s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    ramp = np.minimum(t / 2.0, 1.0)[:, None] ** 2
    noise = rng.normal(size=(n, 6)) * np.array([3, 3, 2, 0.3, 0.3, 0.3]) * amp
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref += ramp * lfilter([0.02], [1, -0.98], noise, axis=0)
    return Trajectory.from_reference(t, ref, name=name)


@pytest.fixture(scope="module")
def perception():
    return get_perception("reid-nahon")


# ---------------------------------------------------------------------- spaces
def test_bound_axes_and_round_trip():
    b = Bound(0.1, 10.0, "log")
    assert b.z_bounds == pytest.approx((-1.0, 1.0))
    assert b.from_z(b.to_z(2.5)) == pytest.approx(2.5, rel=1e-15)
    assert b.to_z(100.0) == pytest.approx(1.0)  # clipped
    assert Bound(1, 40, "int").from_z(7.4) == 7
    with pytest.raises(ValueError):
        Bound(0.0, 1.0, "log")
    with pytest.raises(ValueError):
        Bound(2.0, 1.0)


def test_space_decode_encode_and_restrict():
    space = ParameterSpace({"x.scale": (0.1, 1.0), "x.hp_omega": (0.3, 8.0, "log", ("x",)),
                            "yaw.scale": (0.0, 1.0, "lin", ("yaw",))}, base={"tilt": {"a": 1}})
    p = space.decode([0.5, math.log10(2.0), 0.25])
    assert p == {"tilt": {"a": 1}, "x": {"scale": 0.5, "hp_omega": pytest.approx(2.0)},
                 "yaw": {"scale": 0.25}}
    assert np.allclose(space.encode(p), [0.5, math.log10(2.0), 0.25])
    assert space.restrict(("x", "z")).keys == ["x.scale", "x.hp_omega"]
    assert space.without(["x."]).keys == ["yaw.scale"]


def test_declared_space_follows_platform_dofs():
    rail = load_platform("rail-yaw-2dof")
    keys = parameter_space("classical", rail.dofs).keys
    assert "x.hp_omega" in keys and "yaw.hp_omega" in keys
    assert not any(k.startswith(("y.", "z.", "tilt.", "roll.", "pitch.")) for k in keys)
    rpz = parameter_space("classical", load_platform("rpz-3dof").dofs).keys
    assert "tilt.lp_omega" in rpz and "z.scale" in rpz and "x.scale" not in rpz
    with pytest.raises(KeyError, match="no parameter space"):
        parameter_space("nonexistent")


def test_parse_weights():
    assert parse_weights(None).tolist() == [1.0] * 6
    w = parse_weights("f_x=2, omega_y=0.5")
    assert w.tolist() == [2.0, 1.0, 1.0, 1.0, 0.5, 1.0]
    with pytest.raises(ConfigError, match="unknown channel"):
        parse_weights("f_q=1")
    with pytest.raises(ConfigError):
        parse_weights([0, 0, 0, 0, 0, 0])


# ---------------------------------------------------------------------- batch == harness
@pytest.mark.parametrize("name", PLATFORMS)
def test_fast_path_equals_harness_without_clamps(name, perception):
    plat = load_platform(name)
    traj = drive(600, seed=3)
    ev = Evaluator("classical", plat, [traj], perception)
    params = start_parameters("classical", plat)[0]
    fast = ev.evaluate(params)
    full = ev.evaluate(params, full=True)
    assert ev.n_fast == 1
    assert full.feasible and full.clamps == 0 and full.violations == 0
    assert fast.feasible
    assert fast.scores["drive"] == pytest.approx(full.scores["drive"], rel=1e-10)
    # the batch command history is the step loop's
    alg = ev.build(params)
    pose, vel, acc = classical_batch(alg, traj.reference)
    res = ev.simulate(params)[0]
    assert np.allclose(pose, res.pose, atol=1e-12, rtol=0)
    assert np.allclose(vel, res.velocity, atol=1e-11, rtol=0)


def test_fast_path_flags_what_the_harness_clamps(perception):
    plat = load_platform("hexapod")
    traj = drive(600, seed=4, amp=4.0)
    ev = Evaluator("classical", plat, [traj], perception)
    params = start_parameters("classical", plat)[0]
    for ax in ("x", "y"):
        params[ax].update(scale=1.0, hp_omega=0.4)  # far too much translation
    fast = ev.evaluate(params)
    full = ev.evaluate(params, full=True)
    assert full.clamps > 0 and not full.feasible
    assert not fast.feasible and fast.objective > INFEASIBLE
    assert full.objective > INFEASIBLE


def test_rejected_parameters_are_infeasible(perception):
    ev = Evaluator("classical", load_platform("ideal-6dof"), [drive(200)], perception)
    assert ev.objective({"x": {"hp_omega": -1.0}}) > INFEASIBLE


def test_channel_weights_change_the_objective_not_the_score(perception):
    plat = load_platform("hexapod")
    traj = drive(400, seed=5)
    params = start_parameters("classical", plat)[0]
    a = Evaluator("classical", plat, [traj], perception).evaluate(params)
    b = Evaluator("classical", plat, [traj], perception,
                  weights="f_x=5,omega_y=0").evaluate(params)
    assert a.scores == b.scores
    assert a.objective == pytest.approx(a.score)
    e = np.array(a.channel_errors["drive"])
    w = np.array([5, 1, 1, 1, 0, 1.0])
    assert b.objective == pytest.approx(math.sqrt(np.sum(w * e ** 2) / w.sum()))


# ---------------------------------------------------------------------- the search
@pytest.fixture(scope="module")
def small_tune(perception):
    plat = load_platform("hexapod")
    ev = Evaluator("classical", plat, [drive(500, seed=1, name="a"), drive(500, seed=2,
                                                                            name="b")],
                   perception)
    space = parameter_space("classical", plat.dofs).without(["y.", "z.", "roll.", "yaw."])
    start = start_parameters("classical", plat)
    res = tune(ev, space, seed=7, maxiter=2, popsize=6, start=start[0],
               extra_starts=start[1:], progress=False)
    return ev, space, start, res


def test_tune_result_is_feasible_and_not_worse_than_start(small_tune):
    ev, space, start, res = small_tune
    assert res.feasible and res.violations == 0 and res.clamps == 0
    assert res.objective <= res.start["objective"] + 1e-12
    assert set(res.scores) == {"a", "b"}
    assert res.score == pytest.approx(np.mean(list(res.scores.values())))
    assert res.nfev >= 6 * 3 and res.nit == 2
    assert "x" in res.peak_use and "actuator.length" in res.peak_use
    assert all(res.peak_use[k] >= 0.95 for k in res.active_limits)
    # only searched keys moved off the start
    s0 = res.start["parameters"]
    assert res.parameters["y"] == s0["y"] and res.parameters["yaw"] == s0["yaw"]
    assert "tilt.lp_omega" in res.searched
    assert "score" in res.summary()


def test_tune_is_reproducible_and_independent_of_workers(small_tune):
    ev, space, start, res = small_tune
    again = tune(ev, space, seed=7, maxiter=2, popsize=6, start=start[0],
                 extra_starts=start[1:], progress=False, workers=2)
    assert again.parameters == res.parameters
    assert again.objective == res.objective


def test_tune_rejects_tiny_population(perception):
    ev = Evaluator("classical", load_platform("ideal-6dof"), [drive(200)], perception)
    with pytest.raises(ConfigError, match="popsize"):
        tune(ev, popsize=3, maxiter=1, progress=False)


# ---------------------------------------------------------------------- shipped tables
def test_tuned_parameters_absent_is_none():
    assert tuned_parameters("classical", "no-such-platform") is None
    assert tuned_parameters("no-such-algorithm", "hexapod") is None


@pytest.mark.parametrize("name", ["hexapod", "hexapod-scale", "rpz-3dof", "rail-yaw-2dof"])
def test_shipped_tables_load_and_build(name):
    params = tuned_parameters("classical", name)
    if params is None:
        pytest.skip(f"no shipped table for {name}")
    from mpc_cueing.cueing import make_algorithm

    alg = make_algorithm("classical", load_platform(name), 0.01, None, params)
    assert alg.parameters == params


def test_list_elements_are_searchable():
    base = {"weights": {"perceived": [1.0] * 6, "position": 0.05}}
    space = parameter_space("mpc", base=base)
    assert "weights.perceived[3]" in space.keys
    p = space.decode(space.encode(base))
    assert p["weights"]["perceived"] == pytest.approx([1.0] * 6)
    assert p["weights"]["position"] == pytest.approx(0.05)


def test_local_refinement_never_worsens(small_tune):
    ev, space, start, res = small_tune
    ref = tune(ev, space, seed=7, maxiter=2, popsize=6, start=start[0], extra_starts=start[1:],
               progress=False, local_maxfev=12)
    assert ref.objective <= res.objective + 1e-12
    assert ref.settings["local_nfev"] > 0 and ref.nfev > res.nfev


def test_constraint_runs_count_for_feasibility_only(perception):
    from mpc_cueing.tuning import offset_slices

    plat = load_platform("hexapod")
    traj = drive(600, seed=3)
    params = start_parameters("classical", plat)[0]
    hard = drive(600, seed=4, amp=4.0, name="hard")
    cons = offset_slices([hard], (0.5,))
    assert [c.name for c in cons] == ["hard@3s"] and cons[0].n == 300
    plain = Evaluator("classical", plat, [traj], perception).evaluate(params)
    params["y"].update(scale=1.0, hp_omega=0.4)
    for full in (False, True):
        a = Evaluator("classical", plat, [traj], perception).evaluate(params, full=full)
        b = Evaluator("classical", plat, [traj], perception,
                      constraints=[hard]).evaluate(params, full=full)
        assert a.scores == b.scores and set(b.scores) == {"drive"}
        assert b.clamps > a.clamps and not b.feasible
    assert plain.feasible


def test_the_start_is_evaluated_once(perception):
    """The start is scored before the search and is the population's first member: with the
    defaults as the start, one population and no generation the evaluations are the start,
    the other members and the verifying run, and nfev counts what was run."""
    plat = load_platform("hexapod")
    ev = Evaluator("classical", plat, [drive(300, seed=3, name="a")], perception)
    space = parameter_space("classical", plat.dofs).without(["y.", "z.", "roll.", "yaw."])
    start = start_parameters("classical", plat)[0]
    res = tune(ev, space, seed=1, maxiter=0, popsize=5, start=start, defaults=start,
               progress=False)
    assert ev.n_evaluations == 1 + 4 + 1
    assert res.nfev == 5 and res.defaults["objective"] == res.start["objective"]


def test_a_bound_with_an_off_value_puts_it_at_the_top_of_its_axis():
    """``off`` (0 = no limit) encodes to the top of the axis and decodes from there, so a
    start with the limit off is searched from exactly itself; inside the axis nothing
    changes."""
    b = Bound(0.02, 1.0, "log", ("roll",), off=0.0)
    assert b.to_z(0.0) == pytest.approx(0.0) and b.from_z(b.to_z(0.0)) == 0.0
    assert b.from_z(5.0) == 0.0  # beyond the top: clipped to it, off
    assert b.from_z(b.to_z(0.05)) == pytest.approx(0.05, rel=1e-14)
    assert b.to_z(1e-6) == pytest.approx(math.log10(0.02))  # a real value is clipped
    assert Bound.parse({"low": 0.02, "high": 1.0, "scale": "log", "off": 0}) == Bound(
        0.02, 1.0, "log", (), 0.0)
    with pytest.raises(ValueError, match="off value"):
        Bound(0.0, 1.0, "lin", off=0.5)
    space = ParameterSpace({"constraints.tilt_rate_limit": b})
    assert space.decode(space.encode({"constraints": {"tilt_rate_limit": 0.0}})) == {
        "constraints": {"tilt_rate_limit": 0.0}}
    assert space.to_dict()["constraints.tilt_rate_limit"]["off"] == 0.0
    # a start table with per-channel values on a one-number axis: refused by its key
    fc = ParameterSpace({"false_cue.weight": (0.0, 40.0)})
    with pytest.raises(ValueError, match=r"false_cue\.weight is \[30"):
        fc.encode({"false_cue": {"weight": [30.0, 30.0, 0.0]}})
    assert fc.decode(fc.encode({"false_cue": {"weight": 30.0}})) == {"false_cue": {"weight": 30.0}}


def test_a_space_reduced_to_some_keys_keeps_their_order():
    space = parameter_space("classical", load_platform("hexapod").dofs)
    small = space.only(["tilt.rate_limit", "x.", "yaw.scale"])
    assert small.keys == ["tilt.rate_limit", "x.scale", "x.hp_omega", "x.hp_zeta",
                          "x.hp_omega_b", "yaw.scale"]
    assert all(small.bounds[k] == space.bounds[k] for k in small.keys)
    with pytest.raises(ValueError, match="'x.nothing' is not in the space"):
        space.only(["x.scale", "x.nothing"])


def test_the_local_refinement_keeps_the_best_point_it_passed(small_tune):
    """A bounded Powell line search may end above a point it scored; the result is never
    worse than any evaluated point (the objective remembers them all)."""
    ev, space, start, res = small_tune
    n0 = ev.n_evaluations
    ref = tune(ev, space, seed=7, maxiter=0, popsize=6, start=start[0],
               extra_starts=start[1:], progress=False, local_maxfev=10, local_xtol=0.1)
    assert ref.settings["local_xtol"] == 0.1
    # every evaluation but the verifying run and the defaults' went through the objective;
    # the result is the best of them, re-run in the harness
    assert ev.n_evaluations - n0 <= 2 + ref.nfev
    assert ref.objective <= ref.start["objective"] + 1e-12


def test_a_reduced_mpc_table_keeps_the_keys_of_the_table_it_replaces():
    """The search started from the shipped table: its keys the search did not move are part
    of what was tuned, so the new table keeps them (with the result's values) besides the
    searched ones; nothing else of the complete parameters."""
    from mpc_cueing.tuning.ship import with_table_keys

    doc = {"parameters": {"horizon": 3.0, "hold": {"band_time": 0.0, "decay_time": [3.0, 0.5]},
                          "constraints": {"margin": 0.05, "tilt_rate_limit": 0.1}},
           "tuning": {"searched": {"constraints.tilt_rate_limit": {}, "hold.decay_time[1]": {}}}}
    out = with_table_keys(doc, {"constraints": {"margin": 0.01}, "hold": {"band_time": 0.3}})
    assert out["parameters"] == {"hold": {"band_time": 0.0, "decay_time": [3.0, 0.5]},
                                 "constraints": {"margin": 0.05, "tilt_rate_limit": 0.1}}
    assert with_table_keys(doc, None)["parameters"] == {
        "hold": {"decay_time": [3.0, 0.5]}, "constraints": {"tilt_rate_limit": 0.1}}


def test_a_narrowed_space_keeps_each_keys_axis():
    space = parameter_space("mpc", load_platform("hexapod").dofs, preview="hold").only(
        ["hold.perceived[4]", "constraints.tilt_rate_limit"])
    narrow = space.narrowed({"hold.perceived[4]": (1.0, 10.0),
                             "constraints.tilt_rate_limit": (0.05, 0.8)})
    b = narrow.bounds["hold.perceived[4]"]
    assert (b.low, b.high, b.scale, b.needs) == (1.0, 10.0, "log", ("pitch",))
    assert narrow.bounds["constraints.tilt_rate_limit"].off == 0.0
    # a start below the narrowed range is searched from its edge
    back = narrow.decode(narrow.encode({"hold": {"perceived": [1.0] * 4 + [0.2]},
                                        "constraints": {"tilt_rate_limit": 0.0}}))
    assert back["hold"]["perceived"][4] == 1.0 and back["constraints"]["tilt_rate_limit"] == 0.0
    with pytest.raises(ValueError, match="not a searched key"):
        space.narrowed({"weights.position": (0.1, 1.0)})
    with pytest.raises(ValueError, match="low > 0"):
        space.narrowed({"hold.perceived[4]": (0.0, 1.0)})
