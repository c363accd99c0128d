"""The MPC's weights are tuned by the same engine (a tiny budget, a short input)."""

from __future__ import annotations

import numpy as np

from mpc_cueing.cueing.mpc import controller as mpc_controller
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Trajectory
from mpc_cueing.tuning import Evaluator, parameter_space, tune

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
