"""The MPC corrects its own moves near the strokes: a first move its checks reject is
replaced by the safety layer's own move (counted), not left to the platform, and its checks
assume the layer's braking."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import PlatformCommand
from mpc_cueing.platforms.safety import braking_limits, braking_samples
from mpc_cueing.vehicle import make_scenario

DT = 0.01


@pytest.fixture(scope="module")
def hexapod():
    return load_platform("hexapod")


def test_lap_start_runs_without_a_clamp(hexapod):
    """The first 3.6 s of the lap drive the hexapod's legs to their strokes at 3.3 s, where
    the QP's linearised strokes ask for a first move the layer must brake. The MPC applies
    the layer's move itself and keeps its plan: the harness sees no clamp, the diagnostics
    count the moves, no washout, and the motion keeps every limit."""
    perception = get_perception("reid-nahon")
    traj = make_scenario("lap", dt=DT).slice(0, 360)
    # the stroke margin of the MPC's defaults (hexapod's shipped table widens it, which
    # keeps this lap's first moves inside the layer's braking on its own)
    alg = MPCCueing(hexapod, DT, perception, {"constraints": {"margin": 0.01}})
    res = simulate(alg, hexapod, traj, perception, preview="hold")
    m = res.metrics()
    d = alg.diagnostics()
    assert m["clamps"] == 0
    assert m["violations"] == 0
    assert d["projected_moves"] >= 1
    assert d["fallback_washout"] == 0


@settings(max_examples=25, deadline=None)
@given(x=st.floats(-0.4, 0.4), v=st.floats(-0.8, 0.8), a=st.floats(-6.0, 6.0),
       pitch=st.floats(-0.3, 0.3))
def test_made_safe_is_the_move_or_the_layers(hexapod, x, v, a, pitch):
    """For any state the layer can still stop and any move, ``made_safe`` returns the move
    itself exactly when it is admissible, else the layer's move, which the layer then passes
    unchanged; an admissible move is one the layer changes by at most the check's
    allowance."""
    alg = _alg(hexapod)
    state = dataclasses.replace(hexapod.neutral_state(),
                                pose=np.array([x, 0, 0, 0, pitch, 0]),
                                velocity=np.array([v, 0, 0, 0, 0, 0]))
    brake = alg._command(state, alg.safety.braking(state.velocity[alg.model.dofs],
                                                   alg.safety.brake_max))
    assume(hexapod.project(brake, state, DT)[1] == [])  # a state the layer can still save
    acc = np.zeros(alg.model.nd)
    acc[list(alg.model.dofs).index(0)] = a
    cmd = alg._command(state, acc)
    layer, clamps = hexapod.project(cmd, state, DT)
    safe = alg.safety.made_safe(cmd, state)
    if alg.safety.admissible(cmd, state):
        assert safe is cmd
        step = np.abs(cmd.pose - state.pose)
        assert np.all(np.abs(layer.pose - cmd.pose) <= 0.02 * step + 1e-6)
    else:
        np.testing.assert_array_equal(safe.acceleration, layer.acceleration)
        assert hexapod.project(safe, state, DT)[1] == []


def test_the_checks_brake_as_the_layer_does(hexapod):
    """The braking poses the checks test are the layer's braking samples, at its braking
    limits (not the DOFs' acceleration limits, which stop sooner)."""
    alg = _alg(hexapod)
    v = np.array([0.5, 0.0, 0.2, 0.0, 0.3, 0.0])
    cmd = PlatformCommand(np.array([0.1, 0, 0.05, 0, 0.05, 0]), v, np.zeros(6))
    poses = alg.safety.braking_poses(cmd)
    ref = braking_samples(cmd.pose[None], v[None], braking_limits(hexapod), DT)[0][0]
    np.testing.assert_array_equal(poses, ref)
    full_stop = cmd.pose + 0.5 * v * np.max(v / hexapod.limits.acceleration)
    assert np.linalg.norm(poses[-1] - cmd.pose) > np.linalg.norm(full_stop - cmd.pose)


_ALG: dict[int, MPCCueing] = {}


def _alg(platform) -> MPCCueing:
    key = id(platform)
    if key not in _ALG:
        _ALG[key] = MPCCueing(platform, DT, get_perception("reid-nahon"),
                              {"horizon": 0.5, "n_blocks": 5})
    return _ALG[key]


def test_a_wrapped_solver_is_the_one_the_step_calls(hexapod):
    """``wrap_solver`` (what the speed suite's recorder uses) puts the wrapper where the step
    calls it: every solve of a held-preview run goes through it, and the commands are the
    unwrapped controller's."""
    perception = get_perception("reid-nahon")
    traj = make_scenario("lane-change", dt=DT).slice(300, 330)
    params = {"horizon": 0.5, "n_blocks": 5}

    class Counting:
        def __init__(self, inner):
            self.inner, self.solves = inner, 0

        def solve(self, *a, **k):
            self.solves += 1
            return self.inner.solve(*a, **k)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    plain = MPCCueing(hexapod, DT, perception, params)
    watched = MPCCueing(hexapod, DT, perception, params)
    w = watched.wrap_solver("hold", Counting)
    assert watched.solver("hold") is w
    a = simulate(plain, hexapod, traj, perception, preview="hold")
    b = simulate(watched, hexapod, traj, perception, preview="hold")
    assert w.solves == watched.diagnostics()["hold_solves"] == traj.n
    np.testing.assert_array_equal(a.pose, b.pose)
