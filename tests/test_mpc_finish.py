"""OSQP finished exactly by DAQP from OSQP's active set, and DAQP's warm starts from any
working set: a finished answer is the exact solution, a wrong working set is corrected, and
an unfinished answer says how far it got."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.qp import OSQPSolver, PIQPSolver, make_solver
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.qp import DAQPSolver

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-13,
         "eps_duality_gap_rel": 1e-13, "max_iter": 400}


def _random_qp(seed: int, n_u: int = 12, n_s: int = 4, m: int = 10):
    rng = np.random.default_rng(seed)
    n = n_u + n_s
    Q, _ = np.linalg.qr(rng.standard_normal((n_u, n_u)))
    P = np.zeros((n, n))
    P[:n_u, :n_u] = (Q * np.geomspace(1.0, 1e-4, n_u)) @ Q.T
    P[n_u:, n_u:] = np.diag(rng.uniform(1, 10, n_s))
    # hard input boxes, rows that read the inputs causally, soft rows with a slack each
    rows = np.tril(rng.standard_normal((m, n_u)), k=rng.integers(0, n_u))
    soft = np.zeros((m, n_s))
    soft[np.arange(n_s), np.arange(n_s)] = 1.0
    A = np.vstack([np.hstack([np.eye(n_u), np.zeros((n_u, n_s))]), np.hstack([rows, soft])])
    lo = np.concatenate([-np.ones(n_u), -rng.uniform(0.05, 0.5, m)])
    hi = np.concatenate([np.ones(n_u), rng.uniform(0.05, 0.5, m)])
    lo[-1] = hi[-1] = 0.1  # an equality row
    q = rng.standard_normal(n) * 3
    return P, q, A, lo, hi


def _exact(P, q, A, lo, hi):
    ref = PIQPSolver(TIGHT)
    ref.setup(P, q, A, lo, hi)
    r = ref.solve()
    assert r.status == "solved"
    return r.x, ref.y


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.sampled_from([10, 30, 200]))
def test_a_finished_solve_is_the_exact_solution(seed, max_iter):
    P, q, A, lo, hi = _random_qp(seed)
    s = make_solver("osqp", {"max_iter": max_iter}, whiten=12)
    s.setup(P, q, A, lo, hi)
    r = s.solve()
    inner = s.inner
    assert isinstance(inner, OSQPSolver) and inner.two_stage
    if inner.finished:
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, _exact(P, q, A, lo, hi)[0], atol=1e-6)
    else:
        # not finished: OSQP's own answer, labelled by the tight tolerance
        assert r.status in ("solved", "solved_inaccurate", "max_iter")
        assert inner.stages >= 2 or r.status != "solved"


def test_daqp_finishes_every_solve_of_a_sequence():
    P, q, A, lo, hi = _random_qp(11)
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    rng = np.random.default_rng(5)
    finished, worst = 0, 0.0
    for _ in range(40):
        q2 = q + rng.standard_normal(q.size)
        s.update(q=q2)
        r = s.solve()
        finished += s.inner.finished
        worst = max(worst, float(np.max(np.abs(r.x - _exact(P, q2, A, lo, hi)[0]))))
    assert finished == 40
    assert worst < 1e-6


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 40), st.integers(0, 2 ** 31 - 1), st.floats(0.0, 3.0))
def test_daqp_from_any_guessed_working_set_ends_on_the_solution(seed, noise_seed, noise):
    """A spurious row in the guessed set (a multiplier of the wrong sign), a missing one, or
    both: DAQP corrects the set and returns the exact solution."""
    P, q, A, lo, hi = _random_qp(seed)
    x, y = _exact(P, q, A, lo, hi)
    rng = np.random.default_rng(noise_seed)
    s = DAQPSolver()
    s.setup(P, q, A, lo, hi)
    s.warm_start(x, y + noise * rng.standard_normal(y.size))
    r = s.solve()
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, x, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.booleans())
def test_the_dual_active_set_steps_find_the_solution_from_no_guess(seed, all_active):
    """From no row in the set, or from every row in it at its upper bound (dependent rows:
    DAQP refuses the set, and the solve starts again from the equality rows): the exact
    solution, on the whitened problem as on the plain one."""
    P, q, A, lo, hi = _random_qp(seed)
    x = _exact(P, q, A, lo, hi)[0]
    for whiten in (0, 12):
        s = make_solver("daqp", {}, whiten=whiten)
        s.setup(P, q, A, lo, hi)
        if all_active:
            s.warm_start(np.zeros(P.shape[0]), np.full(A.shape[0], 1e3))
        r = s.solve()
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, x, atol=1e-6)


def test_one_stage_without_the_finish():
    P, q, A, lo, hi = _random_qp(2)
    off = make_solver("osqp", {"finish": "none", "max_iter": 400}, whiten=12)
    off.setup(P, q, A, lo, hi)
    assert not off.inner.two_stage
    r = off.solve()
    assert r.status == "solved" and not off.inner.finished
    one = make_solver("osqp", {"coarse_eps": 0.0, "max_iter": 400}, whiten=12)
    one.setup(P, q, A, lo, hi)
    assert not one.inner.two_stage


def test_export_settings_are_the_tight_ones_and_come_back():
    P, q, A, lo, hi = _random_qp(4)
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    inner = s.inner
    saved = inner.tight_settings()
    assert inner.native.settings.eps_abs == pytest.approx(1e-4)
    inner.restore_settings(saved)
    assert inner.native.settings.eps_abs == pytest.approx(0.5)


@pytest.mark.parametrize(("table", "name"), [({"osqp": {"coarse_eps": -1e-3}}, "coarse_eps"),
                                             ({"osqp": {"coarse_eps": float("nan")}}, "coarse_eps"),
                                             ({"osqp": {"coarse_eps": "loose"}}, "coarse_eps"),
                                             ({"osqp": {"finish": "polish"}}, "finish"),
                                             ({"daqp": {"primal_tol": 0}}, "primal_tol"),
                                             ({"daqp": {"iter_limit": 1.5}}, "iter_limit"),
                                             ({"daqp": {"tol": 1e-6}}, "tol"),
                                             ({"backend": "cvxpy"}, "solver.backend")])
def test_bad_solver_settings_are_named(table, name):
    plat = load_platform("hexapod")
    with pytest.raises(ConfigError, match=name):
        MPCCueing(plat, 0.01, get_perception("reid-nahon"), {"solver": table})
