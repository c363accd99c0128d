"""The MPC's settings dataclasses: the same table as the parameter dict, self-validating, and a
controller built from settings is the one built from the equivalent dict."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.settings import (
    ConstraintSettings,
    HoldSettings,
    HorizonSettings,
    MPCSettings,
    WeightSettings,
)
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

DT = 0.01
SMALL = {"horizon": 0.5, "n_blocks": 5, "first_block": 0.1}


def test_the_defaults_are_the_parameter_table():
    d = MPCSettings().to_dict()
    assert d == MPCCueing.default_parameters()
    assert MPCSettings.from_dict(d) == MPCSettings()
    assert MPCSettings.from_dict(None) == MPCSettings()
    # every table of the dict is one group, every key one field
    s = MPCSettings()
    for key in ("weights", "constraints", "solver", "false_cue", "fallback", "linearisation",
                "predictor", "hold"):
        assert set(d[key]) == {f.name for f in dataclasses.fields(getattr(s, key))}


def test_settings_are_frozen():
    s = MPCSettings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.weights.jerk = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.horizon = HorizonSettings()  # type: ignore[misc]


@pytest.mark.parametrize("make, key", [
    (lambda: WeightSettings(perceived=(1.0, 1.0)), "weights.perceived"),
    (lambda: WeightSettings(acceleration=0.0, jerk=0.0), "weights.acceleration"),
    (lambda: ConstraintSettings(terminal="box"), "constraints.terminal"),
    (lambda: ConstraintSettings(margin=0.5), "constraints.margin"),
    (lambda: HoldSettings(decay_time=0.0), "hold.decay_time"),
    (lambda: HorizonSettings(n_blocks=0), "n_blocks"),
    (lambda: MPCSettings.from_dict({"solver": {"backend": "cvx"}}), "solver.backend"),
    (lambda: MPCSettings.from_dict({"solver": {"daqp": {"bogus": 1}}}), "solver.daqp"),
    (lambda: MPCSettings.from_dict({"nonsense": 1}), "nonsense"),
    (lambda: MPCSettings(weights={"jerk": 1.0}), "settings.weights"),  # type: ignore[arg-type]
])
def test_a_bad_value_is_refused_by_name(make, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as info:
        make()
    assert "\n" not in str(info.value)


def _dotted(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict) and k != "solver":
            yield from _dotted(v, f"{prefix}{k}.")
        elif not isinstance(v, dict):
            yield f"{prefix}{k}"


#: every dotted parameter of the table (the solver's backend tables have their own checks)
DOTTED = sorted(_dotted(MPCCueing.default_parameters()))


@pytest.mark.parametrize("key", DOTTED)
@pytest.mark.parametrize("bad", [None, "x", [[1.0, 2.0]], {"a": 1}])
def test_a_value_of_the_wrong_type_is_refused_by_name(key, bad):
    """None, a word, nested lists or a table where a setting's value goes: a one-line
    ConfigError naming the setting (not a bare TypeError from inside a conversion), unless
    the setting takes that value."""
    head, _, tail = key.rpartition(".")
    table = {tail: bad}
    for part in reversed(head.split(".") if head else []):
        table = {part: table}
    try:
        MPCSettings.from_dict(table)
    except ConfigError as exc:
        assert tail in str(exc) and "\n" not in str(exc)


def test_horizon_steps_need_the_control_step():
    assert HorizonSettings().steps(DT) == (300, 1)
    with pytest.raises(ConfigError, match="horizon must be a multiple of dt"):
        HorizonSettings(horizon=0.015).steps(DT)
    with pytest.raises(ConfigError, match=r"n_blocks must be an integer in 1\.\.50"):
        HorizonSettings(horizon=0.5, n_blocks=51).steps(DT)
    with pytest.raises(ConfigError, match="first_block must be a multiple of dt"):
        HorizonSettings(horizon=0.5, n_blocks=5, first_block=0.2).steps(DT)


_weight = st.floats(0.0, 10.0, allow_nan=False)


@settings(max_examples=30, deadline=None)
@given(perceived=st.lists(_weight, min_size=6, max_size=6), jerk=st.floats(1e-6, 1.0),
       points=st.integers(1, 40), margin=st.floats(0.0, 0.49),
       decay=st.one_of(st.floats(1e-3, 20.0), st.lists(st.floats(1e-3, 20.0), min_size=6,
                                                        max_size=6)))
def test_the_table_round_trips(perceived, jerk, points, margin, decay):
    """A valid table comes back from its settings unchanged (lists for sequences)."""
    d = {"weights": {"perceived": perceived, "jerk": jerk},
         "constraints": {"points": points, "margin": margin},
         "hold": {"decay_time": decay}}
    s = MPCSettings.from_dict(d)
    out = s.to_dict()
    assert out["weights"]["perceived"] == perceived
    assert out["weights"]["jerk"] == jerk
    assert out["constraints"]["points"] == points and out["constraints"]["margin"] == margin
    assert out["hold"]["decay_time"] == decay
    assert MPCSettings.from_dict(out) == s


def test_a_controller_from_settings_is_the_one_from_the_dict():
    """``settings=`` builds the same QPs and moves as the equivalent ``parameters`` table (on a
    platform without a shipped MPC table, which ``parameters`` would go over)."""
    plat = load_platform("ideal-6dof")
    perc = get_perception("reid-nahon")
    params = {**SMALL, "weights": {"jerk": 1e-3}, "solver": {"max_time_ms": 0.0}}
    by_dict = MPCCueing(plat, DT, perc, params)
    by_settings = MPCCueing(plat, DT, perc, settings=MPCSettings.from_dict(params))
    assert by_settings.settings == by_dict.settings
    assert by_settings.parameters == by_dict.parameters
    np.testing.assert_array_equal(by_settings.qp.P, by_dict.qp.P)
    traj = make_scenario("brake", DT).slice(100, 150)
    runs = [simulate(alg, plat, traj, perc, preview="oracle", progress=False)
            for alg in (by_dict, by_settings)]
    np.testing.assert_array_equal(runs[0].acceleration, runs[1].acceleration)
    assert np.any(runs[0].acceleration != 0)
    with pytest.raises(ConfigError, match="parameters or settings"):
        MPCCueing(plat, DT, perc, params, settings=MPCSettings())
