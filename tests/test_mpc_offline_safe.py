"""The offline design's replay applies the safety layer's own move where the layer would change
a step (counted as ``projected_moves``), as the real-time MPC does: the achieved motion is the
one the layer's clamps made of the plain replay, to the bit, without a clamp."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import solve_offline
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario


@pytest.fixture(scope="module")
def runs():
    """vehicle-4post on 4 s of the slalom with its tuned MPC table, the rotation weights at 1
    (the table's heavier ones tilt less, and their plan stays clear of the legs' limits; this
    one's plain replay the layer clamps): the replay as it is, and with the step check
    bypassed."""
    platform = load_platform("vehicle-4post")
    perception = get_perception("reid-nahon")
    traj = make_scenario("slalom", 0.01).slice(300, 700)
    params = {"weights": {"perceived": [1.0] * 6}}  # over the table solve_offline applies
    plan = solve_offline(platform, perception, traj, params)
    safe = simulate(plan, platform, traj, perception, progress=False)
    projected = plan.diagnostics()["projected_moves"]
    plan._made_safe = lambda cmd, state: cmd  # the plain replay: the layer corrects it
    plain = simulate(plan, platform, traj, perception, progress=False)
    return safe, plain, projected


def test_the_replay_applies_the_layers_moves_itself(runs):
    safe, plain, projected = runs
    assert plain.clamps, "the plain replay should need the layer here"
    assert safe.clamps == []
    assert safe.violations == [] and plain.violations == []
    # one projected move per step the layer clamped
    assert projected == len({k for k, _ in plain.clamps})


def test_the_motion_is_the_layers_correction_of_the_plain_replay(runs):
    safe, plain, _ = runs
    np.testing.assert_array_equal(safe.pose, plain.pose)
    np.testing.assert_array_equal(safe.acceleration, plain.acceleration)
    assert safe.metrics()["score"] == plain.metrics()["score"]
