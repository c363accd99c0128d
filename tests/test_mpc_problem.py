"""The MPC's problem object: built from platform, perception and settings alone, it is the
controller's problem, read-only, with the dimensions, patterns and predictions it states."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_cueing.constants import CHANNELS
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.problem import MPCProblem, six_thresholds
from mpc_cueing.cueing.mpc.settings import MPCSettings
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

DT = 0.01
SMALL = {"horizon": 0.5, "n_blocks": 5, "first_block": 0.1}


@pytest.fixture(scope="module")
def hexapod():
    return load_platform("hexapod"), get_perception("reid-nahon")


def test_the_problem_is_the_controllers(hexapod):
    plat, perc = hexapod
    settings = MPCSettings.from_dict(SMALL)
    pb = MPCProblem.build(plat, perc, DT, settings)
    alg = MPCCueing(plat, DT, perc, settings=settings)  # (the settings: no shipped table)
    assert alg.problem.settings == pb.settings
    assert pb.horizon_steps == alg.preview_samples == 50
    assert list(pb.blocks) == [10] * 5
    np.testing.assert_array_equal(pb.qp.P, alg.problem.qp.P)
    np.testing.assert_array_equal(pb.constraint_matrix, alg.constraint_matrix)
    # the dimensions: five blocks of six DOF accelerations, then the slacks
    assert pb.n_inputs == 5 * 6 == pb.whiten
    assert pb.n_variables == pb.qp.n > pb.n_inputs
    assert pb.constraint_matrix.shape == (pb.n_constraints, pb.n_variables)
    assert pb.lower.shape == pb.upper.shape == (pb.n_constraints,)
    assert np.all(pb.lower <= pb.upper)
    assert np.all(np.abs(pb.lower) <= 1e30) and np.all(np.abs(pb.upper) <= 1e30)
    # the pattern covers every entry the matrix has
    assert pb.constraint_mask is not None
    assert not np.any((pb.constraint_matrix != 0) & ~pb.constraint_mask)
    # the Hessian is symmetric positive definite (the QP is strictly convex)
    P = pb.qp.P
    np.testing.assert_allclose(P, P.T, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0


def test_the_arrays_are_read_only(hexapod):
    plat, perc = hexapod
    pb = MPCProblem.build(plat, perc, DT, MPCSettings.from_dict(SMALL))
    for a in (pb.constraint_matrix, pb.lower, pb.upper):
        with pytest.raises(ValueError):
            a[0] = 1.0
    with pytest.raises(AttributeError):
        pb.whiten = 0  # type: ignore[misc]


def test_the_hold_prediction_is_its_closed_form(hexapod):
    """The blend of held previews: ``decay = exp(-t_i / T_d)``, the low-pass gain
    ``1 - exp(-dt / T_lp)``, with the hold table's times."""
    plat, perc = hexapod
    settings = MPCSettings.from_dict(SMALL)
    pb = MPCProblem.build(plat, perc, DT, settings)
    assert pb.hold_blend and pb.predictor == "preview" and pb.qp_hold is not None
    t = np.arange(pb.horizon_steps) * DT
    tau = np.asarray(settings.hold.decay_time)
    np.testing.assert_allclose(pb.decay, np.exp(-t[:, None] / tau[None, :]), rtol=1e-14)
    tlp = np.asarray(settings.hold.lowpass_time)
    np.testing.assert_allclose(pb.lp_gain, -np.expm1(-DT / tlp), rtol=1e-12)


def test_no_hold_qp_when_its_weights_are_the_base_ones(hexapod):
    plat, perc = hexapod
    same = {**SMALL, "hold": {"perceived_decay_time": 0.0}}
    pb = MPCProblem.build(plat, perc, DT, MPCSettings.from_dict(same))
    assert pb.qp_hold is None and pb.hold_blend
    off = {**SMALL, "hold": {"detect": False}, "solver": {"whiten": False}}
    pb = MPCProblem.build(plat, perc, DT, MPCSettings.from_dict(off))
    assert pb.qp_hold is None and not pb.hold_blend and pb.decay is None and pb.whiten == 0


def test_six_thresholds_follow_the_models_channels():
    perc = get_perception("reid-nahon")
    thr = six_thresholds(perc)
    assert thr.shape == (6,) and np.all(thr > 0)
    names = list(perc.channel_names)
    for i, c in enumerate(names):
        assert thr[CHANNELS.index(c)] == perc.perceived_thresholds[i]
