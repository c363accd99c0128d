"""One conformance suite for every installed QP backend (in the manner of CVXPY's
``tests/solver_test_helpers.py``): the same problems, each with an answer known
independently, through each backend, its statuses normalised.

Problems: random strictly convex QPs with a known optimum (built from the optimality
conditions: a chosen ``x*`` and multipliers, ``q`` and the bounds made to fit), a degenerate
one with dependent active rows, an infeasible one, equality rows, and the MPC's own QPs
recorded in closed loop (checked against PIQP at a tight tolerance and between backends).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.mpc.qp import make_solver
from mpc_cueing.qp import BACKENDS, STATUSES, installed_backends, make_backend

#: each backend at settings that make it exact enough to compare with a closed form
EXACT = {"daqp": {}, "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000},
         "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-12,
                  "eps_duality_gap_rel": 1e-12, "max_iter": 400}}
#: how close each must come to the known optimum
ATOL = {"daqp": 1e-8, "osqp": 1e-5, "piqp": 1e-6}
BACKENDS_HERE = installed_backends()


def _known_optimum(seed: int, n: int = 8, m: int = 12, n_eq: int = 0):
    """A QP whose solution is ``x*`` by construction: ``P`` positive definite, rows of ``A``
    at random, a random subset at a bound with a multiplier of the right sign (OSQP's sign),
    the others strictly inside, and ``q = -P x* - A' y``."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    A = rng.standard_normal((m, n))
    x = rng.standard_normal(n)
    z = A @ x
    side = rng.choice([-1, 0, 1], size=m, p=[0.25, 0.5, 0.25])
    side[:n_eq] = 2  # equality rows, any multiplier
    side[np.cumsum(np.abs(side) > 0) > n - 1] = 0  # at most n - 1 rows at a bound
    y = np.where(side == 1, rng.uniform(0.1, 2, m), np.where(side == -1, -rng.uniform(0.1, 2, m),
                                                              0.0))
    y[side == 2] = rng.standard_normal(np.count_nonzero(side == 2))
    l = z - rng.uniform(0.1, 1, m)
    u = z + rng.uniform(0.1, 1, m)
    l[side == -1] = z[side == -1]
    u[side == 1] = z[side == 1]
    l[side == 2] = u[side == 2] = z[side == 2]
    q = -P @ x - A.T @ y
    return P, q, A, l, u, x


def _solve(name: str, P, q, A, l, u):
    s = make_backend(name, EXACT[name])
    s.setup(P, q, A, l, u)
    return s, s.solve()


@pytest.mark.parametrize("name", BACKENDS_HERE)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n_eq=st.integers(0, 3))
def test_a_random_qp_with_a_known_optimum(name, seed, n_eq):
    P, q, A, l, u, x = _known_optimum(seed, n_eq=n_eq)
    _, r = _solve(name, P, q, A, l, u)
    assert r.status == "solved" and r.ok
    np.testing.assert_allclose(r.x, x, atol=ATOL[name] * max(1.0, float(np.abs(x).max())))


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_dependent_active_rows(name):
    """Three rows active at the optimum of a 2-variable problem, one the sum of the others
    (a degenerate vertex): min |x - (2, 2)|^2 / 2 with x1 <= 1, x2 <= 1, x1 + x2 <= 2, and
    the same row twice. Optimum (1, 1)."""
    P = np.eye(2)
    q = -np.array([2.0, 2.0])
    A = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    l = np.full(4, -1e30)
    u = np.array([1.0, 1.0, 2.0, 2.0])
    s, r = _solve(name, P, q, A, l, u)
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=1e-5)
    # warm started from a set that holds every dependent row: the same answer
    s.warm_start(r.x, np.array([1.0, 1.0, 1.0, 1.0]))
    r2 = s.solve()
    assert r2.status == "solved"
    np.testing.assert_allclose(r2.x, [1.0, 1.0], atol=1e-5)


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_an_infeasible_qp_is_reported_as_infeasible(name):
    P, q = np.eye(2), np.zeros(2)
    A = np.array([[1.0, 1.0], [1.0, 1.0]])
    l, u = np.array([1.0, -1e30]), np.array([1e30, -1.0])  # x1 + x2 >= 1 and <= -1
    _, r = _solve(name, P, q, A, l, u)
    assert r.status == "infeasible" and not r.ok


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_equality_rows_hold(name):
    """min |x|^2 / 2 with x1 + x2 + x3 = 3 and x1 - x3 = 0: x = (1, 1, 1)."""
    P, q = np.eye(3), np.zeros(3)
    A = np.array([[1.0, 1.0, 1.0], [1.0, 0.0, -1.0]])
    b = np.array([3.0, 0.0])
    _, r = _solve(name, P, q, A, b, b)
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, [1.0, 1.0, 1.0], atol=1e-6)


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_updates_give_the_answer_of_a_fresh_setup(name):
    P, q, A, l, u, _ = _known_optimum(3)
    P2, q2, A2, l2, u2, x2 = _known_optimum(4)
    s, _ = _solve(name, P, q, A, l, u)
    s.update(q=q2, l=l2, u=u2, A=A2, P=P2)
    r = s.solve()
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, x2, atol=ATOL[name] * max(1.0, float(np.abs(x2).max())))


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_a_reset_solver_solves_from_scratch(name):
    P, q, A, l, u, x = _known_optimum(5)
    s, _ = _solve(name, P, q, A, l, u)
    s.reset()
    r = s.solve()
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, x, atol=ATOL[name] * max(1.0, float(np.abs(x).max())))


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_statuses_are_the_normalised_ones(name):
    P, q, A, l, u, _ = _known_optimum(6)
    s = make_backend(name, {**EXACT[name], **({"iter_limit": 1} if name == "daqp" else
                                               {"max_iter": 1})})
    s.setup(P, q, A, l, u)
    r = s.solve()
    assert r.status in STATUSES
    assert r.status in ("max_iter", "solved")
    assert set(BACKENDS) >= {"daqp", "osqp", "piqp"}


def _recorded_mpc_qps():
    """The MPC's QPs as the controller poses them (hexapod, Reid & Nahon, default problem)
    along a closed-loop run of a lane change: (P, q, A, l, u) every 25th step."""
    from mpc_cueing.bench.runner import load_trajectory
    from mpc_cueing.cueing.mpc import MPCCueing
    from mpc_cueing.harness import simulate
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import load_platform

    plat, perc = load_platform("hexapod"), get_perception("reid-nahon")
    alg = MPCCueing(plat, 0.01, perc, {"hold": {"detect": False}})
    solver = alg.solver()
    recorded = []
    update = solver.update
    state = {"A": alg.constraint_matrix.copy(), "k": 0}

    def recording_update(q=None, l=None, u=None, A=None, P=None):
        if A is not None:
            state["A"] = np.array(A)
        state["k"] += 1
        if state["k"] % 25 == 0:
            recorded.append((alg.qp.P.copy(), np.array(q), state["A"].copy(), np.array(l),
                             np.array(u)))
        update(q=q, l=l, u=u, A=A, P=P)

    solver.update = recording_update
    traj = load_trajectory("lane-change", 0.01).slice(300, 700)
    simulate(alg, plat, traj, perc, preview="oracle")
    return alg, recorded


@pytest.fixture(scope="module")
def mpc_qps():
    return _recorded_mpc_qps()


@pytest.mark.parametrize("name", BACKENDS_HERE)
def test_the_mpcs_own_qps(name, mpc_qps):
    """Each recorded QP, in the whitened inputs the controller solves it in, by each backend
    at its real-time settings: the first move within 1e-5 of a_max of PIQP at a tight
    tolerance (DAQP and OSQP finished by DAQP: exact; OSQP's tolerance allows more)."""
    from mpc_cueing.bench.first_move import REFERENCE_SETTINGS

    alg, qps = mpc_qps
    nd, nu = alg.model.nd, alg.qp.nu
    assert len(qps) >= 15
    worst = 0.0
    for P, q, A, l, u in qps:
        ref = make_backend("piqp", REFERENCE_SETTINGS)
        ref.setup(P, q, A, l, u, A_mask=alg.qp.A_mask, P_mask=alg.qp.P_mask)
        rr = ref.solve()
        assert rr.status == "solved"
        s = make_solver(name, {} if name != "piqp" else EXACT["piqp"], whiten=nu)
        s.setup(P, q, A, l, u, A_mask=alg.qp.A_mask, P_mask=alg.qp.P_mask)
        r = s.solve()
        assert r.status == "solved"
        worst = max(worst, float(np.max(np.abs(r.x[:nd] - rr.x[:nd]))))
    assert worst < 1e-5


def _with_slacks(seed: int):
    """A random QP with a slack on some rows (``l <= a'x + delta <= u``, cost ``rho
    delta^2``) and rows tight enough that some slacks are in use at the optimum."""
    P, q, A, l, u, _ = _known_optimum(seed)
    rng = np.random.default_rng(seed + 1)
    m, n = A.shape
    soft = np.flatnonzero(rng.random(m) < 0.6)
    k = soft.size
    shift = np.zeros(m)
    shift[soft] = rng.uniform(0.0, 2.0, k)
    l, u = l + shift, u + shift  # the soft rows moved off x*: some slacks in use
    rho = rng.uniform(0.5, 50.0, k)
    Pf = np.zeros((n + k, n + k))
    Pf[:n, :n] = P
    Pf[n + np.arange(k), n + np.arange(k)] = 2 * rho
    Af = np.zeros((m, n + k))
    Af[:, :n] = A
    Af[soft, n + np.arange(k)] = rng.choice([-1.0, 1.0], k)
    return Pf, np.concatenate([q, np.zeros(k)]), Af, l, u


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1))
def test_daqp_soft_slacks_solve_the_same_problem(seed):
    """DAQP with the slacks as its soft rows (``soft_slacks``) against the explicit slacks
    and against PIQP at a tight tolerance, and after an update that gives a slack a linear
    cost (the solver falls back to the full problem)."""
    P, q, A, l, u = _with_slacks(seed)
    soft = make_backend("daqp")  # (the default)
    soft.setup(P, q, A, l, u)
    assert soft.soft
    r = soft.solve()
    _, ref = _solve("piqp", P, q, A, l, u)
    full = make_backend("daqp", {"soft_slacks": False})
    full.setup(P, q, A, l, u)
    rf = full.solve()
    assert not full.soft
    assert r.status == "solved" and rf.status == "solved"
    scale = max(1.0, float(np.abs(ref.x).max()))
    np.testing.assert_allclose(r.x, rf.x, atol=1e-9 * scale)
    np.testing.assert_allclose(r.x, ref.x, atol=1e-5 * scale)
    q2 = q.copy()
    q2[-1] = 0.5
    soft.update(q=q2)
    r2 = soft.solve()
    assert not soft.soft  # a slack with a linear cost: the full problem
    full.update(q=q2)
    np.testing.assert_allclose(r2.x, full.solve().x, atol=1e-9 * scale)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), soft=st.booleans(), contiguous=st.booleans())
def test_daqp_rows_changed_hint_is_the_full_update(seed, soft, contiguous):
    """An update of ``A`` after :meth:`rows_changed` (only those rows copied) leaves DAQP with
    the same matrix and the same solution as an update that passes ``A`` whole, with the
    slacks as variables or as soft rows, for a range of rows and for scattered ones."""
    P, q, A, l, u = _with_slacks(seed)
    rng = np.random.default_rng(seed)
    m, n_x = A.shape[0], 8  # (the first 8 variables are the non-slack ones)
    rows = (slice(m // 3, m) if contiguous
            else np.sort(rng.choice(m, size=max(1, m // 3), replace=False)))
    A2 = A.copy()
    A2[rows, :n_x] += 0.1 * rng.standard_normal(A2[rows, :n_x].shape)
    whole, hinted = (make_backend("daqp", {"soft_slacks": soft}) for _ in range(2))
    for s in (whole, hinted):
        s.setup(P, q, A, l, u)
        s.solve()
    whole.update(A=A2)
    hinted.rows_changed(rows)
    hinted.update(A=A2)
    np.testing.assert_array_equal(hinted.A, whole.A)
    rw, rh = whole.solve(), hinted.solve()
    assert rw.status == rh.status
    if rw.x is not None:
        np.testing.assert_array_equal(rh.x, rw.x)
    # the hint holds for one update only: the next one copies A whole again
    A3 = A.copy()
    hinted.update(A=A3)
    whole.update(A=A3)
    np.testing.assert_array_equal(hinted.A, whole.A)


def test_the_osqp_finish_keeps_the_explicit_slacks():
    """OSQP's DAQP finish is set up with :data:`FINISH_SETTINGS`, not DAQP's defaults (soft
    rows): it reads the rows with the caller's variables, slacks included."""
    from mpc_cueing.qp import OSQPSolver
    from mpc_cueing.qp.daqp_qpif import FINISH_SETTINGS

    assert make_backend("daqp").backend_settings.soft_slacks  # the default
    P, q, A, l, u = _with_slacks(5)
    s = OSQPSolver()
    s.setup(P, q, A, l, u)
    assert not s.finisher.soft and not s.finisher.backend_settings.soft_slacks
    assert s.finisher.backend_settings.primal_tol == FINISH_SETTINGS["primal_tol"]
    assert s.finisher.A.shape == A.shape
    r = s.solve()
    assert r.status == "solved" and s.finished
    full = make_backend("daqp", {"soft_slacks": False})
    full.setup(P, q, A, l, u)
    np.testing.assert_allclose(r.x, full.solve().x, atol=1e-7)


def test_find_slacks_reads_the_structure():
    """Only a variable with a diagonal cost, no linear cost and one +-1 entry, alone in its
    row, is a slack."""
    from mpc_cueing.qp.daqp_qpif import find_slacks

    P = np.diag([1.0, 2.0, 4.0, 8.0, 5.0])
    P[0, 1] = P[1, 0] = 0.1
    A = np.array([[1.0, 0.0, 1.0, 0.0, 0.0],
                  [0.0, 1.0, 0.0, -1.0, 0.0],
                  [1.0, 1.0, 0.0, 0.0, 2.0]])
    cols, rows, signs, rho = find_slacks(P, np.zeros(5), A)
    assert cols.tolist() == [2, 3] and rows.tolist() == [0, 1]
    assert signs.tolist() == [1.0, -1.0]
    np.testing.assert_allclose(rho, [0.25, 0.125])
    q = np.zeros(5)
    q[3] = 1.0
    assert find_slacks(P, q, A)[0].tolist() == [2]
