"""The OSQP backend's two stages as the real-time step runs them: a capped first stage, the
constraint matrix's changes handed to OSQP late, the compiled solver called directly; every
finished answer still the exact solution of the current problem."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.qp import DAQPSolver, OSQPSolver, PIQPSolver

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-13,
         "eps_duality_gap_rel": 1e-13, "max_iter": 400}


def _qp(seed: int, n_u: int = 10, n_s: int = 4, m: int = 8):
    """Input boxes, rows that read the inputs causally, soft rows with a slack each (the
    MPC's form), identity Hessian on the inputs (as whitened)."""
    rng = np.random.default_rng(seed)
    n = n_u + n_s
    P = np.diag(np.concatenate([np.ones(n_u), rng.uniform(10, 100, n_s)]))
    rows = np.tril(rng.standard_normal((m, n_u)), k=int(rng.integers(0, n_u)))
    soft = np.zeros((m, n_s))
    soft[np.arange(n_s), np.arange(n_s)] = 1.0
    A = np.vstack([np.hstack([np.eye(n_u), np.zeros((n_u, n_s))]), np.hstack([rows, soft])])
    lo = np.concatenate([-np.ones(n_u), -rng.uniform(0.05, 0.5, m)])
    hi = np.concatenate([np.ones(n_u), rng.uniform(0.05, 0.5, m)])
    q = rng.standard_normal(n) * 3
    return P, q, A, lo, hi


def _exact(P, q, A, lo, hi) -> np.ndarray:
    ref = DAQPSolver()
    ref.setup(P, q, A, lo, hi)
    r = ref.solve()
    assert r.status == "solved"
    check = PIQPSolver(TIGHT)  # (an interior point, independent of the active-set finish)
    check.setup(P, q, A, lo, hi)
    np.testing.assert_allclose(check.solve().x, r.x, atol=1e-6)
    return r.x


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.sampled_from([0, 1, 1000]), st.sampled_from([1, 3, 20]))
def test_late_matrix_changes_leave_every_answer_exact(seed, refresh, cap):
    """A sequence of steps whose constraint rows change: whether OSQP gets each change at
    once (0), after any finish of more than one DAQP iteration, or practically never, every
    answer is the exact solution of the current problem, and OSQP's first stage never runs
    past its cap."""
    P, q, A, lo, hi = _qp(seed)
    s = OSQPSolver({"A_refresh_iter": refresh, "coarse_max_iter": cap})
    s.setup(P, q, A, lo, hi, A_mask=A != 0)
    rng = np.random.default_rng(seed ^ 0x5A5A)
    mask = A != 0
    mask[:10] = False  # (the input boxes stay)
    mask[:, 10:] = False  # (and the slacks' entries)
    for k in range(8):
        q = q + rng.standard_normal(q.size)
        if k % 2:
            A = A.copy()
            A[mask] *= 1.0 + 0.2 * rng.standard_normal(int(mask.sum()))
            s.update(q=q, A=A)
        else:
            s.update(q=q)
        r = s.solve()
        assert s.info.iter <= cap or s.stages == 2
        assert r.status == "solved" and s.finished
        np.testing.assert_allclose(r.x, _exact(P, q, A, lo, hi), atol=1e-6)


def test_a_tight_solve_sees_the_latest_matrix():
    """The matrix OSQP lags with is brought up to date before a tight (one-stage) solve: the
    export's and the checks' solves are of the current problem."""
    P, q, A, lo, hi = _qp(3)
    s = OSQPSolver({"A_refresh_iter": 1000, "eps_abs": 1e-9, "eps_rel": 1e-9,
                    "max_iter": 20000})
    s.setup(P, q, A, lo, hi)
    A2 = A.copy()
    A2[10:, :3] += 0.5
    s.update(A=A2)
    s.solve()
    saved = s.tight_settings()
    r = s._one()[0]  # noqa: SLF001 - OSQP alone, as the export solves
    s.restore_settings(saved)
    np.testing.assert_allclose(r.x, _exact(P, q, A2, lo, hi), atol=1e-5)


def test_stage_settings_reach_osqp():
    """The first stage's settings in the two-stage solver, OSQP's own in one stage and in
    the tight settings."""
    P, q, A, lo, hi = _qp(1)
    two = OSQPSolver()
    two.setup(P, q, A, lo, hi)
    st2 = two.native._solver.get_settings()
    assert (st2.eps_abs, st2.check_termination, st2.adaptive_rho_interval, st2.max_iter) == (
        0.5, 1, 5, 20)
    saved = two.tight_settings()
    st2 = two.native._solver.get_settings()
    assert (st2.eps_abs, st2.check_termination, st2.max_iter) == (1e-4, 5, 100)
    two.restore_settings(saved)
    assert two.native._solver.get_settings().max_iter == 20
    one = OSQPSolver({"finish": "none"})
    one.setup(P, q, A, lo, hi)
    st1 = one.native._solver.get_settings()
    assert (st1.eps_abs, st1.check_termination, st1.adaptive_rho_interval, st1.max_iter) == (
        1e-4, 5, 10, 100)


def test_infinite_bounds_are_no_bounds():
    """Bounds given as infinities (the C interface's infinity is finite) leave the rows
    free, in both stages."""
    P, q, A, lo, hi = _qp(7)
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[12:], hi2[12:] = -np.inf, np.inf
    for st_ in ({}, {"finish": "none", "eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000}):
        s = OSQPSolver(st_)
        s.setup(P, q, A, lo, hi)
        s.update(l=lo2, u=hi2)
        r = s.solve()
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, _exact(P, q, A, np.maximum(lo2, -1e30),
                                               np.minimum(hi2, 1e30)), atol=1e-5)


@pytest.mark.parametrize("bad", [{"coarse_max_iter": -1}, {"A_refresh_iter": 1.5},
                                 {"coarse_check_termination": -2}])
def test_bad_stage_settings_are_named(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        OSQPSolver(bad)


def test_a_due_refresh_waits_one_solve_after_a_new_matrix():
    """A refresh of OSQP's ``A`` that falls due in a solve whose update brought new rows is
    done in the next solve instead (one solve at most, even when every update brings rows),
    and the answers stay exact."""
    P, q, A, lo, hi = _qp(11)
    s = OSQPSolver({"A_refresh_iter": 0})  # (0: at once, in the update: the reference count)
    lazy = OSQPSolver({"A_refresh_iter": 1})
    s.setup(P, q, A, lo, hi)
    lazy.setup(P, q, A, lo, hi)
    rng = np.random.default_rng(5)
    mask = A != 0
    mask[:10], mask[:, 10:] = False, False
    waited = waits = 0
    for _ in range(12):
        q = q + rng.standard_normal(q.size)
        A = A.copy()
        A[mask] *= 1.0 + 0.3 * rng.standard_normal(int(mask.sum()))
        before = lazy.refactorisations
        due = lazy.last_finish_iterations > 1
        lazy.update(q=q, A=A)  # (rows every step: the worst case for the waiting)
        r = lazy.solve()
        pushed = lazy.refactorisations - before
        if lazy.stages == 1:
            # never in the solve of the update that brought rows, unless it waited already
            assert pushed == 0 or waited
        waited = int(due and pushed == 0)
        waits += waited
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, _exact(P, q, A, lo, hi), atol=1e-6)
    s.update(A=A)
    assert s.refactorisations == 1  # (at once: one per update)
    assert waits > 0 and lazy.refactorisations > 0  # (both branches ran)
