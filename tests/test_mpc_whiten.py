"""The whitened-input solver: the transformation, the solver against the plain problem, and
the controller's first moves against the exact solution of the same QP."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.qp import PIQPSolver, make_solver
from mpc_cueing.cueing.mpc.whiten import WhitenedSolver, _causal_mask, lower_whitening

TIGHT = {"eps_abs": 1e-9, "eps_rel": 1e-10, "max_iter": 400}


def _spd(rng: np.random.Generator, n: int, cond: float) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (Q * np.geomspace(1.0, 1.0 / cond, n)) @ Q.T


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 30), st.floats(1.0, 1e8), st.integers(0, 2 ** 31 - 1))
def test_whitening_is_lower_triangular_and_whitens(n, cond, seed):
    P = _spd(np.random.default_rng(seed), n, cond)
    T = lower_whitening(P)
    assert np.array_equal(T, np.tril(T))
    assert np.allclose(T.T @ P @ T, np.eye(n), atol=1e-6 * max(1.0, np.sqrt(cond)))


def test_whitening_rejects_a_singular_input_block():
    with pytest.raises(ValueError, match="positive definite"):
        lower_whitening(np.diag([1.0, 0.0, 1.0]))
    P = np.eye(4)
    P[0, 3] = P[3, 0] = 0.1
    s = WhitenedSolver(make_solver("osqp"), 2)
    with pytest.raises(ValueError, match="couples"):
        s.setup(P, np.zeros(4), np.eye(4), -np.ones(4), np.ones(4))


def test_causal_mask_covers_the_whitened_rows():
    rng = np.random.default_rng(3)
    n_u, n = 8, 11
    A = np.zeros((6, n))
    for i, last in enumerate([0, 3, 7, 2, -1, 5]):
        if last >= 0:
            A[i, :last + 1] = rng.standard_normal(last + 1) * (rng.random(last + 1) > 0.3)
            A[i, last] = 1.0
    A[:, n_u:] = rng.standard_normal((6, n - n_u))
    T = lower_whitening(_spd(rng, n_u, 1e3))
    AT = A.copy()
    AT[:, :n_u] = A[:, :n_u] @ T
    mask = _causal_mask(A != 0, n_u)
    assert not np.any((AT != 0) & ~mask)
    assert mask[4, :n_u].sum() == 0  # a row without inputs keeps none


def _random_qp(seed: int, n_u: int = 12, n_s: int = 4):
    rng = np.random.default_rng(seed)
    n = n_u + n_s
    P = np.zeros((n, n))
    P[:n_u, :n_u] = _spd(rng, n_u, 1e5)
    P[n_u:, n_u:] = np.diag(rng.uniform(1, 10, n_s))
    A = np.vstack([np.eye(n), np.tril(rng.standard_normal((6, n)))])
    lo = np.concatenate([-np.ones(n), -rng.uniform(0.1, 1, 6)])
    hi = np.concatenate([np.ones(n), rng.uniform(0.1, 1, 6)])
    q = rng.standard_normal(n) * 3
    return P, q, A, lo, hi


@pytest.mark.parametrize("backend", ["daqp", "osqp", "piqp"])
def test_whitened_solver_solves_the_original_problem(backend):
    P, q, A, lo, hi = _random_qp(7)
    ref = PIQPSolver(TIGHT)
    ref.setup(P, q, A, lo, hi)
    x_ref = ref.solve().x
    settings_ = {"osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000},
                 "daqp": {}, "piqp": TIGHT}[backend]
    s = make_solver(backend, settings_, whiten=12)
    assert isinstance(s, WhitenedSolver)
    s.setup(P, q, A, lo, hi)
    r = s.solve()
    assert r.ok
    assert np.allclose(r.x, x_ref, atol=1e-5)
    # new vectors, A values and P: the same as a fresh setup of the changed problem
    P2, q2, A2, lo2, hi2 = _random_qp(8)
    A2[A == 0] = 0.0
    s.update(q=q2, l=lo2, u=hi2, A=A2, P=P2)
    r2 = s.solve()
    ref2 = PIQPSolver(TIGHT)
    ref2.setup(P2, q2, A2, lo2, hi2)
    assert np.allclose(r2.x, ref2.solve().x, atol=1e-5)


def test_warm_start_maps_between_the_coordinates():
    P, q, A, lo, hi = _random_qp(11)
    st_ = {"max_iter": 4000, "finish": "none"}
    s = make_solver("osqp", st_, whiten=12)
    s.setup(P, q, A, lo, hi)
    x = np.random.default_rng(1).standard_normal(16)
    assert np.allclose(s.from_white(s.to_white(x)), x)
    cold = s.solve()
    assert cold.status == "solved"
    s.warm_start(x)  # far away
    far = s.solve().iterations
    s.warm_start(cold.x)  # the solution, in the original coordinates
    assert s.solve().iterations < far / 2


def test_whitening_helps_osqp_on_an_ill_conditioned_qp():
    P, q, A, lo, hi = _random_qp(11)
    its = {}
    for w in (0, 12):
        s = make_solver("osqp", {"max_iter": 4000, "finish": "none"}, whiten=w)
        s.setup(P, q, A, lo, hi)
        r = s.solve()
        its[w] = r.iterations if r.status == "solved" else 4000  # (plain: not in 4000)
    assert its[12] < 500
    assert its[12] < its[0] / 2


def test_the_controller_setting_is_checked():
    from mpc_cueing.platforms import load_platform

    with pytest.raises(ConfigError, match="solver.whiten"):
        MPCCueing(load_platform("rpz-3dof"), 0.01, None, {"solver": {"whiten": 1}})


def _daqp_inside(params) -> Any:
    """The DAQP solver inside the hexapod controller built with ``params``."""
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import load_platform

    alg = MPCCueing(load_platform("hexapod"), 0.01, get_perception("reid-nahon"), params)
    return alg.solver().inner


def _first_move_errors(plat, perc, traj, params) -> tuple[list[float], dict]:
    """Closed loop in ``oracle``: the first-move error (in a_max) of the controller's solver
    against PIQP at 1e-9 on every QP whose move the controller may apply, and the
    controller's diagnostics."""
    from mpc_cueing.bench.first_move import FirstMoveCheck
    from mpc_cueing.harness import simulate

    alg = MPCCueing(plat, 0.01, perc, params)
    check = FirstMoveCheck(alg, 1)
    res = simulate(alg, plat, traj, perc, preview="oracle")
    return check.errors, res.diagnostics


def test_first_moves_match_the_exact_solution_of_the_same_qp():
    """Hexapod, Reid & Nahon, in closed loop on a lane change: the applied first move of the
    default DAQP solve (the slacks as DAQP's soft rows) is within 1e-9 of a_max of the exact
    solution of the slack QP, that of OSQP finished by DAQP on the default QP within 1e-6
    (the exact solution: PIQP's, or the solver's, made exact on its active set where that set
    certifies itself). On the QP of the earlier defaults (2 s of 12 blocks from 0.1
    s), OSQP alone at eps 1e-4 on the whitened inputs is within 1 % of it, and the plain
    formulation several times further off."""
    from mpc_cueing.bench.runner import load_trajectory
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import load_platform

    plat, perc = load_platform("hexapod"), get_perception("reid-nahon")
    traj = load_trajectory("lane-change", 0.01).slice(300, 700)
    worst = {}
    one_stage = {"coarse_eps": 0.0, "max_iter": 200}  # (the defaults before the two stages)
    earlier = {"horizon": 2.0, "n_blocks": 12, "first_block": 0.1,
               "solver": {"backend": "osqp", "max_time_ms": 0.0}}
    for name, params in (("daqp", {}),
                         ("two-stage", {"solver": {"backend": "osqp", "max_time_ms": 0.0}}),
                         ("whitened", {**earlier, "solver": {**earlier["solver"],
                                                             "osqp": one_stage}}),
                         ("plain", {**earlier, "solver": {**earlier["solver"], "whiten": False,
                                                          "osqp": one_stage}})):
        # the constraint margin the tolerances below were set at (hexapod's table widens it)
        errors, d = _first_move_errors(plat, perc, traj,
                                       {"constraints": {"margin": 0.01}, **params})
        assert len(errors) >= 398  # (PIQP, the reference, solves every one of them)
        if name == "daqp":
            assert _daqp_inside(params).soft
        worst[name] = max(errors)
        if name == "two-stage":
            assert d["certified"] >= 0.97 * d["solves"]
        else:
            assert d["certified"] == 0 and d["second_stages"] == 0
    assert worst["daqp"] < 1e-9
    assert worst["two-stage"] < 1e-6
    assert worst["whitened"] < 0.01
    assert worst["plain"] > 2 * worst["whitened"]


def test_the_exact_reference_is_the_closed_form_solution():
    """``exact_on_active_set`` on a box-constrained QP whose minimiser is known in closed form
    (a diagonal P: each coordinate clipped to its box), from a point 1e-8 off; and a wrongly
    guessed set (a point far from the optimum) is refused."""
    from mpc_cueing.bench.first_move import exact_on_active_set

    rng = np.random.default_rng(3)
    d = rng.uniform(1.0, 3.0, 8)
    q = rng.normal(0.0, 2.0, 8)
    lo, hi = -np.ones(8), np.ones(8)
    exact = np.clip(-q / d, lo, hi)
    qp = {"P": np.diag(d), "q": q, "A": np.eye(8), "l": lo, "u": hi}
    got = exact_on_active_set(qp, exact + 1e-8 * rng.normal(size=8))
    assert got is not None
    np.testing.assert_allclose(got, exact, atol=1e-12)
    wrong = exact.copy()
    free = np.flatnonzero(np.abs(exact) < 1)
    wrong[free[0]] = 1.0  # a free coordinate pushed onto its bound: a multiplier of wrong sign
    assert exact_on_active_set(qp, wrong) is None


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(0, 40), st.integers(0, 2 ** 31 - 1))
def test_the_triangular_product_is_the_product(n_u, k, seed):
    """``_times_lower`` (BLAS's triangular product) against numpy's general one."""
    from mpc_cueing.cueing.mpc.whiten import _times_lower

    rng = np.random.default_rng(seed)
    T = lower_whitening(_spd(rng, n_u, 1e3))
    B = rng.standard_normal((k, n_u))
    np.testing.assert_allclose(_times_lower(B, T), B @ T, rtol=1e-12,
                               atol=1e-12 * max(1.0, float(np.abs(B @ T).max(initial=0.0))))


@pytest.mark.parametrize("hint", [None, "range", "scattered"])
def test_a_row_update_is_the_same_as_a_fresh_setup(hint):
    """An update of some rows of ``A`` (found by comparison, or named by a
    :meth:`rows_changed` hint, a range or scattered rows): the whitened ``A`` and the solution
    are those of a fresh setup of the changed problem, on DAQP with soft rows."""
    P, q, A, lo, hi = _random_qp(5)
    n_u, n_s = 12, 4
    # slack columns of the last rows: soft rows for DAQP
    P[n_u:, n_u:] = np.diag(np.full(n_s, 1e3))
    q[n_u:] = 0.0
    A = np.hstack([A[:, :n_u], np.zeros((A.shape[0], n_s))])[n_s:]
    lo, hi = lo[n_s:], hi[n_s:]
    m = A.shape[0]
    A[m - n_s + np.arange(n_s), n_u + np.arange(n_s)] = 1.0
    rows = {"range": slice(m - 5, m), "scattered": np.array([1, 4, m - 2])}.get(hint)
    changed = np.arange(m)[slice(m - 5, m) if rows is None else rows]
    A2 = A.copy()
    A2[changed, :n_u] *= 1.3
    s = make_solver("daqp", {}, whiten=n_u)
    s.setup(P, q, A, lo, hi)
    assert s.inner.soft
    s.solve()
    if rows is not None:
        s.rows_changed(rows)
    s.update(A=A2)
    r = s.solve()
    fresh = make_solver("daqp", {}, whiten=n_u)
    fresh.setup(P, q, A2, lo, hi)
    np.testing.assert_allclose(s.whitened_A, fresh.whitened_A, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r.x, fresh.solve().x, atol=1e-9)
