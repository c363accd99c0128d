"""The MPC's prediction of the perceived simulator motion against what the harness perceives:
the same discrete perception model (the same hold) on the same samples."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_cueing.cueing import make_algorithm
from mpc_cueing.cueing.mpc.model import PredictionModel
from mpc_cueing.harness import simulate
from mpc_cueing.perception import REST, get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Trajectory

DT = 0.01


def _rollout(m: PredictionModel, u: np.ndarray) -> np.ndarray:
    """The prediction model's perception part, ``y = Cz z + Dz u``, ``z+ = Az z + Bz u``,
    from the steady state of ``u[0]`` (the harness's start), shape (N, 6)."""
    z = m.steady_state(u[0])
    y = np.empty_like(u)
    for k in range(u.shape[0]):
        y[k] = m.Cz @ z + m.Dz @ u[k]
        z = m.Az @ z + m.Bz @ u[k]
    return y


@pytest.mark.parametrize("name", ["reid-nahon", "telban-cardullo"])
@pytest.mark.parametrize("hold", [1, 3])
def test_prediction_model_steps_as_the_harness_perceives(name: str, hold: int) -> None:
    # the model's own step function on a platform-acceleration sequence; the sensed motion it
    # predicts, perceived by the harness's model, is what the step function predicts
    plat = load_platform("hexapod")
    per = get_perception(name, hold=hold)
    m = PredictionModel.build(plat, per, DT)
    assert m.nz == per.n_discrete_states
    n = 400
    rng = np.random.default_rng(4)
    acc = np.cumsum(rng.standard_normal((n, m.nd)), axis=0) * 0.02
    s = np.zeros(2 * m.nd)
    u = np.empty((n, 6))
    for k in range(n):  # the platform step and the sensed deviation (model.py's timing)
        s = m.As @ s + m.Bs @ acc[k]
        u[k] = m.Cs @ s + m.Ds @ acc[k]
    y_harness = per.perceive_array(REST + u, DT)
    s, z = np.zeros(2 * m.nd), m.steady_state(u[0])
    y_model = np.empty((n, 6))
    for k in range(n):
        s_new, z, y = (np.array(v).ravel() for v in m.step(s, z, acc[k]))
        np.testing.assert_allclose(s_new, m.As @ s + m.Bs @ acc[k], atol=1e-12)
        y_model[k], s = y, s_new
    scale = np.abs(y_harness).max(axis=0) + 1e-12
    assert np.max(np.abs(y_model - y_harness) / scale) < 1e-9


def test_a_short_mpc_run_predicts_what_the_harness_perceives() -> None:
    # closed loop through the harness: the achieved motion's sensed deviation, rolled through
    # the MPC's perception matrices, is the harness's perceived simulator motion; with the
    # MPC's linearised kinematics it agrees to the small-angle error of a gentle manoeuvre
    plat = load_platform("hexapod")
    per = get_perception("reid-nahon")
    n = 300
    t = np.arange(n) * DT
    ref = np.tile(REST, (n, 1))
    ref[:, 0] += 0.6 * np.clip((t - 0.5) / 0.5, 0.0, 1.0)
    ref[:, 1] += 0.3 * np.sin(2.0 * t)
    ref[:, 5] += 0.05 * np.sin(1.5 * t)
    traj = Trajectory.from_reference(t, ref, name="gentle")
    alg = make_algorithm("mpc", plat, DT, per, parameters={"horizon": 0.5, "n_blocks": 5})
    res = simulate(alg, plat, traj, per, preview="hold", progress=False)
    m = alg.model
    assert m.nz == per.n_discrete_states
    sensed = np.array([m.sensed_exact(res.pose[k], res.velocity[k], res.acceleration[k])
                       for k in range(n)])
    np.testing.assert_allclose(sensed, res.simulated - REST, atol=1e-9)
    peak = np.abs(res.perceived_simulated).max(axis=0) + 1e-9
    exact = _rollout(m, sensed)
    assert np.max(np.abs(exact - res.perceived_simulated) / peak) < 1e-9
    # the MPC's linear prediction (relinearised at the achieved yaw, as the controller does):
    # within a tenth of a perceived threshold, the kinematics' second-order terms
    d = m.dofs
    lin = np.empty((n, 6))
    for k in range(n):
        cs, ds = m.linearisation(res.pose[k, 5])
        lin[k] = cs @ np.r_[res.pose[k, d], res.velocity[k, d]] + ds @ res.acceleration[k, d]
    err = np.abs(_rollout(m, lin) - res.perceived_simulated).max(axis=0)
    thr = per.perceived_thresholds
    assert np.max(peak / thr) > 1.0  # the manoeuvre is felt
    assert np.all(err / thr < 0.1), err / thr
