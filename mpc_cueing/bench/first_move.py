"""The first-move check of the MPC: its applied accelerations against the exact solution of
the same QP (used by ``benchmarks/mpc_speed.py`` and the tests)."""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..qp import PIQPSolver

__all__ = ["FirstMoveCheck", "REFERENCE_SETTINGS", "exact_on_active_set"]

#: PIQP settings of the reference. PIQP stops on its residuals *and* its duality gap; with the
#: soft rows' large penalties next to the inputs' unit weights, a gap of 1e-12 still left
#: the reference's first move 1e-5 of a_max from the exact active-set solution on a few
#: lane-change QPs, where these settings agree with it to 1e-6 (``benchmarks/README.md``).
REFERENCE_SETTINGS = {"eps_abs": 1e-11, "eps_rel": 1e-12, "eps_duality_gap_abs": 1e-13,
                      "eps_duality_gap_rel": 1e-14, "max_iter": 400}


class FirstMoveCheck:
    """Every ``every`` solves, solve the MPC's current QP with a tight PIQP, make its answer
    exact on the active set it names where that set certifies itself
    (:func:`exact_on_active_set`; else on the set of the solver's own answer, where that one
    certifies itself), and record the first-move error in units of the
    acceleration limit. Both of the controller's solvers
    are watched (the base QP and, in ``hold`` mode, the held-preview QP), each against a
    reference of its own that follows the same ``q``, ``l``, ``u``, ``A`` and ``P`` updates.
    The time the references take is kept per solve (``wall_ms``, ``cpu_ms``) so that the step
    times can be reported without it.

    Parameters
    ----------
    alg : MPCCueing
        A freshly built controller (its solvers are wrapped in place).
    every : int
        Check every ``every``-th solve (1: all).
    """

    def __init__(self, alg: Any, every: int) -> None:
        self.alg, self.every = alg, every
        self.errors: list[float] = []
        #: (solve index, status, iterations) of each checked solve, as ``errors``
        self.solves: list[tuple[int, str, int]] = []
        self.ref_fail = 0
        #: checked solves whose reference was made exact on PIQP's active set
        self.refined = 0
        self.wall_ms: list[float] = []
        self.cpu_ms: list[float] = []
        self._k = 0
        pb = alg.problem  # the QPs and their bounds at setup
        for qp, mode in ((pb.qp, "preview"), (pb.qp_hold, "hold")):
            if qp is not None:
                self._wrap(qp, alg.solver(mode), np.array(pb.lower), np.array(pb.upper))

    def _wrap(self, qp: Any, solver: Any, l0: np.ndarray, u0: np.ndarray) -> None:
        ref = PIQPSolver(REFERENCE_SETTINGS)
        ref.setup(qp.P, np.zeros(qp.n), self.alg.constraint_matrix, l0, u0, A_mask=qp.A_mask,
                  P_mask=qp.P_mask)
        inner_update, inner_solve = solver.update, solver.solve
        last: dict[str, Any] = {}
        dense = {"P": np.array(qp.P, float), "A": np.array(self.alg.constraint_matrix, float),
                 "q": np.zeros(qp.n), "l": l0.copy(), "u": u0.copy()}

        def update(q: Any = None, l: Any = None, u: Any = None, A: Any = None,
                   P: Any = None) -> None:
            last.update(q=q, l=l, u=u)
            for key, v in (("q", q), ("l", l), ("u", u), ("A", A), ("P", P)):
                if v is not None:
                    dense[key] = np.array(v, float)
            t0, c0 = time.perf_counter(), time.thread_time()
            # matrices are passed on at once (the reference must not miss a change)
            if A is not None or P is not None:
                ref.update(A=A, P=P)
            self._spent = [(time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3]
            inner_update(q=q, l=l, u=u, A=A, P=P)

        def solve() -> Any:
            res = inner_solve()
            self._k += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            # the moves the controller may apply: a capped or failed solve falls back instead
            usable = res.ok and (res.status in ("solved", "rescued")
                                 or getattr(self.alg, "_accept_inaccurate", True))
            if self._k % self.every == 0 and usable:
                ref.update(**last)
                r = ref.solve()
                if r.status == "solved" and r.x is not None:
                    nd = self.alg.model.nd
                    exact = exact_on_active_set(dense, r.x)
                    if exact is None:
                        # PIQP's set is blurred by its tolerance where a row is weakly
                        # active; the solver's own set, if it certifies itself (every
                        # optimality condition checked), names the same unique optimum
                        exact = exact_on_active_set(dense, np.asarray(res.x, float))
                    x_ref = r.x if exact is None else exact
                    self.refined += exact is not None
                    self.errors.append(float(np.max(np.abs(res.x[:nd] - x_ref[:nd]))))
                    self.solves.append((self._k, res.status, res.iterations))
                else:
                    self.ref_fail += 1
            spent = getattr(self, "_spent", [0.0, 0.0])
            self.wall_ms.append(spent[0] + (time.perf_counter() - t0) * 1e3)
            self.cpu_ms.append(spent[1] + (time.thread_time() - c0) * 1e3)
            self._spent = [0.0, 0.0]
            return res

        solver.update = update
        solver.solve = solve


def _solve_kkt(kkt: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The solution of an active-set KKT system, symmetrically equilibrated first.

    The soft rows' large penalties next to the inputs' unit weights make the raw system's
    condition number large enough that an unscaled solve leaves the first move several 1e-8
    of its limit off; with rows and columns scaled to unit size, an LU solve and one step of
    iterative refinement are exact to rounding. Dependent active rows (a singular system)
    fall back to least squares on the scaled system.
    """
    d = np.ones(kkt.shape[0])
    K = kkt
    for _ in range(10):  # (Ruiz: the scaling converges in a few sweeps)
        r = np.sqrt(np.abs(K).max(axis=1))
        r[r == 0] = 1.0
        d /= r
        K = kkt * d[:, None] * d[None, :]
    b = rhs * d
    with warnings.catch_warnings():
        warnings.simplefilter("error", sla.LinAlgWarning)
        try:
            lu = sla.lu_factor(K, check_finite=False)
            y = sla.lu_solve(lu, b)
            y += sla.lu_solve(lu, b - K @ y)
        except (sla.LinAlgWarning, np.linalg.LinAlgError, ValueError):
            y = np.full_like(b, np.nan)
    if not np.all(np.isfinite(y)):
        y = np.linalg.lstsq(K, b, rcond=None)[0]
    return y * d


def exact_on_active_set(qp: dict[str, np.ndarray], x: np.ndarray,
                        active_tol: float = 1e-7, check_tol: float = 1e-9) -> np.ndarray | None:
    """The exact minimiser of ``0.5 x'Px + q'x`` s.t. ``l <= Ax <= u`` on the active set that a
    near-optimal ``x`` names, or None where that set does not certify itself.

    An interior-point answer (PIQP's) stops at its tolerances, so its first move carries their
    error; solving the optimality conditions with the rows it holds at a bound as equalities
    removes that error. The answer is kept only if it satisfies every condition of optimality
    (primal feasibility to ``check_tol``, multipliers of the right sign), so a wrongly guessed set
    can never pass for the exact solution.

    Parameters
    ----------
    qp : dict
        Dense ``P`` (n, n), ``q`` (n,), ``A`` (m, n), ``l``, ``u`` (m,).
    x : ndarray, shape (n,)
        A near-optimal point.
    active_tol : float
        A row within ``active_tol * (1 + |bound|)`` of a bound is held at it.
    check_tol : float
        Tolerance of the optimality check, in the rows' and the gradient's units.

    Returns
    -------
    ndarray, shape (n,), or None
        The exact minimiser on that active set, or None when the set fails the optimality
        check.
    """
    P, q, A, l, u = qp["P"], qp["q"], qp["A"], qp["l"], qp["u"]
    ax = A @ x
    at_u = np.abs(ax - u) <= active_tol * (1.0 + np.abs(u))
    at_l = (np.abs(ax - l) <= active_tol * (1.0 + np.abs(l))) & ~at_u
    rows = np.flatnonzero(at_u | at_l)
    n, k = P.shape[0], rows.size
    kkt = np.zeros((n + k, n + k))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = P, A[rows].T, A[rows]
    rhs = np.concatenate([-q, np.where(at_u[rows], u[rows], l[rows])])
    sol = _solve_kkt(kkt, rhs)
    xe, lam = sol[:n], sol[n:]
    scale = 1.0 + np.abs(q).max(initial=0.0)
    ax = A @ xe
    feasible = np.all(ax <= u + check_tol * (1.0 + np.abs(u))) and np.all(
        ax >= l - check_tol * (1.0 + np.abs(l)))
    stationary = np.abs(P @ xe + q + A[rows].T @ lam).max(initial=0.0) <= check_tol * scale
    # an equality row's multiplier takes either sign
    free = (u - l)[rows] <= check_tol * (1.0 + np.abs(u[rows]))
    signs = np.all(lam[at_u[rows] & ~free] >= -check_tol * scale) and np.all(
        lam[at_l[rows] & ~free] <= check_tol * scale)
    return xe if feasible and stationary and signs else None
