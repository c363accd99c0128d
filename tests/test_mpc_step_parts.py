"""The MPC step's fast parts against what they replace: the sensed deviation in plain floats
against the model's CasADi expression and the kinematics module's numpy form, and the horizon
sums of ``Q_r`` against the full product with a held, decaying or blended reference."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.constants import G
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.model import sensed_deviation, sensed_motion_expression
from mpc_cueing.kinematics import head_motion
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

G_REST = np.array([0.0, 0.0, G])
#: head positions (m, platform frame): at the origin, the hexapod's, and an odd one
HEADS = (np.zeros(3), np.array([0.0, 0.0, 1.1]), np.array([0.4, -0.3, 0.9]))
_SENSED = {}


def _sensed_function(i: int):
    if i not in _SENSED:
        p, v, a, dev = sensed_motion_expression(HEADS[i])
        _SENSED[i] = ca.Function("sensed", [p, v, a], [dev])
    return _SENSED[i]

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec6 = st.lists(finite, min_size=6, max_size=6).map(np.array)


@settings(max_examples=60, deadline=None)
@given(pose=vec6, vel=vec6, acc=vec6, i=st.integers(0, len(HEADS) - 1))
def test_sensed_deviation_is_the_model_expression(pose, vel, acc, i):
    head = HEADS[i]
    want = np.array(_sensed_function(i)(pose, vel, acc)).ravel()
    got = sensed_deviation(pose, vel, acc, head)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    f, omega = head_motion(pose[:3], vel[:3], acc[:3], pose[3:], vel[3:], acc[3:], head)
    np.testing.assert_allclose(got, np.concatenate([f - G_REST, omega]), rtol=1e-10,
                               atol=1e-10)


@pytest.fixture(scope="module")
def hexapod_qp():
    alg = MPCCueing(load_platform("hexapod"), 0.01, get_perception("reid-nahon"), {})
    return alg, alg.qp_hold


@settings(max_examples=10, deadline=None)
@given(c=vec6, lp=vec6, yaw=st.floats(-3.0, 3.0, allow_nan=False))
def test_reference_sums_are_the_full_product(hexapod_qp, c, lp, yaw):
    alg, qp = hexapod_qp
    qp.set_yaw(yaw)
    decay = alg._reference.decay
    S, D = qp.reference_sums(decay)
    scale = np.abs(qp.Q_r).sum(axis=1) * 3.0 + 1e-300
    held = qp.Q_r @ np.tile(c, qp.H)
    np.testing.assert_allclose(qp.reference_sums()[0] @ c, held, atol=1e-12 * scale.max())
    np.testing.assert_allclose(D @ c, qp.Q_r @ (decay * c).ravel(), atol=1e-12 * scale.max())
    blend = (lp[None, :] + decay * (c - lp)[None, :]).ravel()
    np.testing.assert_allclose(S @ lp + D @ (c - lp), qp.Q_r @ blend,
                               atol=1e-12 * scale.max())


@settings(max_examples=8, deadline=None)
@given(yaw=st.floats(-3.2, 3.2, allow_nan=False))
def test_set_yaw_is_the_cost_of_the_lifted_model_at_that_yaw(hexapod_qp, yaw):
    # the relinearisation combines precomputed parts; the reference is the perceived-error
    # algebra on the lifted outputs at that yaw, formed whole
    _, qp = hexapod_qp
    parts = qp.lifted.yaw_parts
    c, s = np.cos(yaw), np.sin(yaw)
    Phi_e = parts[0] + c * parts[2] + s * parts[4]
    Gam_e = parts[1] + c * parts[3] + s * parts[5]
    H, nu = qp.H, qp.nu
    Ge = Gam_e.reshape(H * 6, nu) * qp.sa
    Ge_w = (Ge * qp._Wev[:, None]).T
    P_e = Ge_w @ Ge
    qp.set_yaw(yaw)
    P_want = 2.0 * (qp._P_rest + 0.5 * (P_e + P_e.T))
    np.testing.assert_allclose(qp.P[:nu, :nu], P_want, rtol=0, atol=1e-12 * np.abs(P_want).max())
    Qs_want = 2.0 * (qp._Qs_rest + Ge_w @ Phi_e.reshape(H * 6, qp.ns))
    np.testing.assert_allclose(qp.Q_s, Qs_want, rtol=0, atol=1e-12 * np.abs(Qs_want).max())
    Qz_want = 2.0 * Ge_w @ qp._Psi
    np.testing.assert_allclose(qp.Q_z, Qz_want, rtol=0, atol=1e-12 * np.abs(Qz_want).max())
    Qr_want = -2.0 * Ge_w @ qp._Xi
    np.testing.assert_allclose(qp.Q_r, Qr_want, rtol=0, atol=1e-12 * np.abs(Qr_want).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), tol=st.sampled_from([0.0, 1e-3, 1e-2, 0.1]))
def test_answer_check_is_the_full_product(hexapod_qp, seed, tol):
    # the check's product on the inputs plus the slack entries against A x whole
    alg, _ = hexapod_qp
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 0.5, alg.qp.n)
    z = alg.constraint_matrix @ x
    l, u = z - rng.uniform(-2 * tol, tol, z.size), z + rng.uniform(-2 * tol, tol, z.size)
    want = bool(max((l - z).max(), (z - u).max()) <= alg.ANSWER_TOL)
    assert alg._answer_check(x, l, u) == want
