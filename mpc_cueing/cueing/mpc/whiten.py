"""A change of variables that gives the QP's input block an identity Hessian.

The condensed cueing QP is badly conditioned for a first-order solver: a one-block
acceleration hardly moves the (strictly proper) otolith's output, so the cost is nearly flat
along some input directions (condition number about 6e5 on the default hexapod problem) and
OSQP, at its working tolerance of 1e-4, leaves the first move undetermined by several per cent
of its limit. Substituting ``x_u = T v`` with a lower-triangular ``T`` such that ``T' P_uu T =
I`` removes that: the solver sees an identity Hessian on ``v`` and the conditioning moves into
``A T``, where OSQP's equilibration copes with it.

``T`` is lower triangular (from the Cholesky factor of ``P_uu`` with its order reversed,
``P_uu = M' M`` with ``M`` lower triangular, ``T = M^-1``), so ``A T`` keeps the causal
structure of the condensed rows: a row that reads the blocks up to ``b`` still reads only
those. The first move depends on the first block of ``v`` only.

Measured on replayed QP sequences of the hexapod / Reid & Nahon problem (OSQP 1.1, eps 1e-4,
against PIQP at 1e-9; first move as a fraction of ``a_max``; see ``benchmarks/mpc_speed.py``
for the closed-loop numbers): lane change, oracle, worst first-move error 5.6 % -> 0.09 %,
iterations median 20 -> 25, worst 300 (cap) -> 185; lap, oracle, 4.9 % -> 0.9 %, median
iterations 50 -> 25; lap, hold, 3.1 % -> 1.6 %, median iterations 95 -> 55. The constraint
matrix has about 2.4 times the nonzeros, so an iteration costs about 1.4 times as much. A
full (upper-triangular ``T``) whitening made ``A T`` dense and an iteration 3 times dearer;
OSQP's scaling must stay on (without it 1/3 of the lap solves hit the iteration cap).

In closed loop (``benchmarks/results/mpc_speed.md``, oracle, against the same controller on
the plain inputs): median iterations lap 60 -> 35, step steer 30 -> 25, slalom 75 -> 75,
brake 15 -> 20; median step lap 1.84 -> 1.71 ms, slalom 1.70 -> 2.56 ms, brake 0.82 -> 1.13
ms; worst first move (the previous version's run) lane change 5.0 -> 0.05 %, slalom 5.5 ->
1.5 %, lap 10.1 -> 10.0 % (a solve at the iteration cap; 0.4 % at the 99th percentile). The
iteration cap now costs more: the slalom's worst step went 6.5 -> 11.1 ms.

The whitened Hessian is diagonal (identity on ``v``, the slacks' penalties), so the exact
solution on a guessed active set is one small linear solve, and a dual active-set step from
one set to the next is another: :meth:`WhitenedSolver.polish`,
the certificate behind OSQP's two-stage solves (``coarse_eps``,
:data:`~mpc_cueing.cueing.mpc.qp.OSQP_DEFAULTS`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .qp import QPResult, QPSolver

__all__ = ["WhitenedSolver", "lower_whitening"]


def lower_whitening(P_uu: np.ndarray) -> np.ndarray:
    """The lower-triangular ``T`` with ``T' P_uu T = I``.

    Parameters
    ----------
    P_uu : ndarray, shape (n, n)
        A symmetric positive definite matrix.

    Returns
    -------
    ndarray, shape (n, n)
        Lower triangular.

    Raises
    ------
    ValueError
        If ``P_uu`` is not positive definite.
    """
    P_uu = np.asarray(P_uu, dtype=float)
    try:
        Lr = np.linalg.cholesky(P_uu[::-1, ::-1])
    except np.linalg.LinAlgError:
        raise ValueError("whitening: the input block of P is not positive definite (the MPC "
                         "needs a positive acceleration or jerk weight)") from None
    M = Lr[::-1, ::-1].T  # lower triangular, P_uu = M' M
    return sla.solve_triangular(M, np.eye(P_uu.shape[0]), lower=True)


def _causal_mask(A_mask: np.ndarray, n_u: int) -> np.ndarray:
    """The structure of ``A T`` for a lower-triangular ``T`` on the first ``n_u`` columns: each
    row is full from column 0 to its last structural nonzero among them."""
    mask = np.asarray(A_mask, dtype=bool).copy()
    head = mask[:, :n_u]
    has = head.any(axis=1)
    last = np.where(has, n_u - 1 - np.argmax(head[:, ::-1], axis=1), -1)
    mask[:, :n_u] = np.arange(n_u)[None, :] <= last[:, None]
    return mask


class WhitenedSolver(QPSolver):
    """A :class:`~mpc_cueing.cueing.mpc.qp.QPSolver` that solves the problem in whitened
    inputs ``v`` (``x[:n_u] = T v``) with another solver, and speaks the original variables
    to its caller: ``update``, ``warm_start`` and the result's ``x`` are all in ``x``.

    Parameters
    ----------
    inner : QPSolver
        The solver of the whitened problem (not yet set up).
    n_u : int
        The number of leading variables to whiten (the condensed inputs); the rest (the
        slacks) keep their coordinates and must not be coupled to them in ``P``.
    """

    #: dual active-set steps :meth:`polish` may take from OSQP's guess (a drop of a row whose
    #: multiplier has the wrong sign, or a step towards a violated row): when OSQP could still
    #: go on (the first stage of a two-stage solve), and when it is the last chance. A step
    #: costs about 35 us on the default hexapod problem, about as much as one OSQP iteration
    #: (3 s horizon, 16 blocks from 0.02 s). Closed loop on the hexapod, with 100 steps at the
    #: first chance: half the polishes took at most 1 step, 99 % at most 23, the most 53. The
    #: earlier corrections (every violated row in, every wrong sign out, at once) left 16 of
    #: the lap's 7401 solves in ``hold`` uncertified, one 8 % of a_max off. At 10 / 30 (when a
    #: step cost 60 us), a failed first polish sent the solve on to OSQP's iteration cap and a
    #: second polish after it: 63 / 99 / 13 second stages on the lap ``oracle`` / lap
    #: ``hold`` / slalom ``oracle``, 3 / 3 / 1 solves uncertified, and those solves set the
    #: worst step (per-step minimum of two runs: lap ``hold`` 11.95 ms in
    #: ``benchmarks/results/mpc_speed.md`` at 5d31cba). At 60 / 30, with the cheaper steps: no
    #: second stage and every solve certified on those three runs and the city ``hold``, worst
    #: step 6.3 / 5.7 / 5.7 ms and median 1.38 / 1.21 / 1.35 ms (same measure, one run each
    #: on two cores), every second first move within 0.01 % of a_max of PIQP; 40 / 30 left 1
    #: / 3 / 2 second stages and worst steps of 5.9 / 7.3 / 7.4 ms
    POLISH_STEPS_FIRST, POLISH_STEPS = 60, 30
    #: feasibility tolerance of a certified solution (row units: the rows are scaled to their
    #: limits) and the multiplier-sign tolerance
    POLISH_FEAS_TOL, POLISH_SIGN_TOL = 1e-7, 1e-9

    def __init__(self, inner: QPSolver, n_u: int) -> None:
        super().__init__(inner.settings)
        self.inner, self.n_u = inner, int(n_u)
        self.name = inner.name
        if hasattr(inner, "polisher"):
            inner.polisher = self.polish

    # -------------------------------------------------------------- transformation
    def _set_P(self, P: np.ndarray) -> None:
        n_u = self.n_u
        P = np.asarray(P, dtype=float)
        if np.any(P[:n_u, n_u:] != 0):
            raise ValueError("whitening: P couples the whitened inputs to the other variables")
        self.T = lower_whitening(P[:n_u, :n_u])
        Pw = P.copy()
        Pw[:n_u, :n_u] = np.eye(n_u)
        self._Pw = Pw
        # the polish needs a diagonal Hessian (the slacks' penalties are)
        dg = np.diag(Pw)
        self._Pw_diag = dg.copy() if (np.count_nonzero(Pw - np.diag(dg)) == 0
                                      and np.all(dg > 0)) else None

    def _A_white(self, A: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """``A`` with its input columns times ``T`` (all rows, or only ``rows`` refreshed)."""
        n_u = self.n_u
        if rows is None:
            Aw = np.array(A, dtype=float)
            Aw[:, :n_u] = A[:, :n_u] @ self.T
        else:
            Aw = self._Aw
            Aw[rows, n_u:] = A[rows, n_u:]
            Aw[rows, :n_u] = A[rows, :n_u] @ self.T
        return Aw

    def _q_white(self, q: np.ndarray) -> np.ndarray:
        qw = np.array(q, dtype=float)
        qw[:self.n_u] = self.T.T @ qw[:self.n_u]
        return qw

    def to_white(self, x: np.ndarray) -> np.ndarray:
        """``v`` of a point ``x`` of the original problem."""
        v = np.array(x, dtype=float)
        v[:self.n_u] = sla.solve_triangular(self.T, v[:self.n_u], lower=True)
        return v

    def from_white(self, v: np.ndarray) -> np.ndarray:
        """``x`` of a point ``v`` of the whitened problem."""
        x = np.array(v, dtype=float)
        x[:self.n_u] = self.T @ x[:self.n_u]
        return x

    # -------------------------------------------------------------- QPSolver
    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        n_u = self.n_u
        A = np.asarray(A, dtype=float)
        self._set_P(P)
        self._A = A.copy()
        self._Aw = self._A_white(A)
        mask = _causal_mask(A != 0 if A_mask is None else A_mask, n_u)
        P_mask_w = (np.asarray(P) != 0) if P_mask is None else np.asarray(P_mask, bool).copy()
        P_mask_w[:n_u, :] = False
        P_mask_w[:, :n_u] = False
        P_mask_w[np.arange(n_u), np.arange(n_u)] = True
        self.A_mask, self.P_mask = mask, P_mask_w
        self._q = np.array(q, dtype=float)
        self._qw = self._q_white(self._q)
        self._l, self._u = np.array(l, dtype=float), np.array(u, dtype=float)
        self._last_v: np.ndarray | None = None
        self._Pw_sent = self._Pw
        self.inner.setup(self._Pw, self._q_white(self._q), self._Aw, l, u, A_mask=mask,
                         P_mask=P_mask_w)

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        Aw = None
        if P is not None:
            T_old = self.T
            self._set_P(P)
            if A is not None:
                self._A = np.array(A, dtype=float)
            Aw = self._Aw = self._A_white(self._A)
            if q is None:
                q = self._q
        elif A is not None:
            A = np.asarray(A, dtype=float)
            changed = np.flatnonzero(np.any(A != self._A, axis=1))
            self._A[changed] = A[changed]
            if changed.size:
                Aw = self._Aw = self._A_white(self._A, changed)
        if q is not None:
            self._q = np.array(q, dtype=float)
            self._qw = self._q_white(self._q)
        if l is not None:
            self._l = np.array(l, dtype=float)
        if u is not None:
            self._u = np.array(u, dtype=float)
        P_inner = None
        if P is not None and not np.array_equal(self._Pw_sent, self._Pw):
            P_inner = self._Pw_sent = self._Pw  # (the slack block changed)
        self.inner.update(q=None if q is None else self._qw, l=l, u=u, A=Aw, P=P_inner)
        if P is not None and self._last_v is not None:
            # the inner solver warm starts from its last v, which was in the old coordinates
            x = self._last_v.copy()
            x[:self.n_u] = T_old @ x[:self.n_u]
            self.inner.warm_start(self.to_white(x))

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        self.inner.warm_start(self.to_white(x), y)

    def polish(self, v: np.ndarray, y: np.ndarray, last: bool = True) -> np.ndarray | None:
        """The exact solution of the current whitened problem from an approximate
        primal-dual pair, or None.

        The active set starts as OSQP's guess (row ``i`` at its lower bound when ``A_i v - l_i
        < -y_i``, at its upper when ``u_i - A_i v < y_i``, equality rows always) and is
        corrected by a dual active-set method (Goldfarb and Idnani, "A numerically stable dual
        method for solving strictly convex quadratic programs", Math. Programming 27, 1983):
        rows whose multiplier has the wrong sign leave it one at a time, then the most violated
        row is taken in, with a step that keeps every multiplier's sign (a row whose multiplier
        reaches zero on the way leaves). With the diagonal whitened Hessian ``D`` every step
        is one small linear solve, the Schur complement ``A_a D^-1 A_a'`` of the set.

        The answer is certified when every row holds within :attr:`POLISH_FEAS_TOL` (the rows
        of the set at their bounds) and every multiplier has its bound's sign
        (:attr:`POLISH_SIGN_TOL`), checked on the final set by a solve of its own: the KKT
        conditions of the convex QP, so it is its solution.

        Parameters
        ----------
        v, y : ndarray
            Primal point (whitened coordinates) and constraint multipliers (OSQP's sign:
            negative at a lower bound).
        last : bool
            Whether this is the last attempt (:attr:`POLISH_STEPS` steps, else
            :attr:`POLISH_STEPS_FIRST`).

        Returns
        -------
        ndarray or None
            The certified solution ``v``.
        """
        d = self._Pw_diag
        if d is None:
            return None
        A, q, l, u = self._Aw, self._qw, self._l, self._u
        z = A @ v
        eq = (u - l) <= 1e-12
        side = np.where((z - l < -y) & ~eq, -1, np.where((u - z < y) & ~eq, 1, 0))
        steps = self.POLISH_STEPS if last else self.POLISH_STEPS_FIRST
        found = _dual_active_set(A, d, q, l, u, eq, side, steps, self.POLISH_FEAS_TOL,
                                 self.POLISH_SIGN_TOL)
        if found is None:
            return None
        side, act, ya, vp, zp = found
        tol = self.POLISH_FEAS_TOL
        b = np.where(side[act] < 0, l[act], u[act])
        if act.size and np.max(np.abs(zp[act] - b)) > tol:
            return None  # the linear solve is too inexact to certify anything
        if np.any(zp < l - tol) or np.any(zp > u + tol):
            return None
        if np.any(side[act] * ya < -self.POLISH_SIGN_TOL):
            return None
        return vp

    def solve(self) -> QPResult:
        r = self.inner.solve()
        if r.x is None:
            return r
        self._last_v = r.x.copy()
        return QPResult(self.from_white(r.x), r.status, r.iterations, r.solve_time)

    # -------------------------------------------------------------- for the C export
    @property
    def whitened_A(self) -> np.ndarray:
        """The whitened ``A`` the inner solver holds."""
        return self._Aw


# ---------------------------------------------------------------------- the active-set steps
_posv = sla.get_lapack_funcs("posv", (np.zeros((1, 1)),))
#: added to the Schur complement's diagonal: a set with a dependent row stays solvable
_SCHUR_REG = 1e-13


def _spd_solve(S: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``S^-1 b`` for a symmetric positive definite ``S`` (LAPACK's Cholesky ``posv``: a few
    microseconds on the polish's 20-80 rows, against 10-60 for ``numpy.linalg.solve``; LU
    when the Cholesky finds ``S`` not numerically definite)."""
    _, x, info = _posv(S, b)
    return x if info == 0 else np.linalg.solve(S, b)


def _schur(A: np.ndarray, d: np.ndarray,
           act: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The set's rows on the columns they touch, those columns, their ``d`` and the Schur
    complement ``A_a diag(d)^-1 A_a'`` (the columns no row of the set touches add nothing:
    on the cueing QP the set's rows read the inputs and their own slacks, a third of the
    columns)."""
    Aa = A[act]
    cols = np.flatnonzero(np.any(Aa != 0.0, axis=0))
    Ac = Aa[:, cols]
    dc = d[cols]
    S = (Ac / dc) @ Ac.T
    S.flat[::act.size + 1] += _SCHUR_REG
    return Ac, cols, dc, S


def _on_set(A: np.ndarray, d: np.ndarray, q: np.ndarray, l: np.ndarray, u: np.ndarray,
            side: np.ndarray, eq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The minimiser of ``v' diag(d) v / 2 + q' v`` with the rows of the set at their bounds
    (``side`` -1: lower, +1: upper; ``eq`` rows always): the set's rows, their multipliers
    (OSQP's sign) and ``v``."""
    act = np.flatnonzero((side != 0) | eq)
    v = -q / d
    ya = np.zeros(0)
    if act.size:
        Ac, cols, dc, S = _schur(A, d, act)
        b = np.where(side[act] < 0, l[act], u[act])
        ya = _spd_solve(S, -(Ac @ (q[cols] / dc)) - b)
        v[cols] -= (Ac.T @ ya) / dc
    return act, ya, v


def _dual_active_set(A: np.ndarray, d: np.ndarray, q: np.ndarray, l: np.ndarray,
                     u: np.ndarray, eq: np.ndarray, side: np.ndarray, steps: int,
                     feas_tol: float, sign_tol: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                np.ndarray] | None:
    """Goldfarb and Idnani's dual active-set method for ``min v' diag(d) v / 2 + q' v`` with
    ``l <= A v <= u``, from the set ``side`` (-1: at the lower bound, +1: at the upper, 0:
    free; ``eq`` rows are always in). Returns the optimal set with its rows, multipliers,
    minimiser and ``A v`` (from a solve on that set), or None after ``steps`` steps (or on a
    singular set, or when no step can remove a violation: an infeasible problem).

    First the rows whose multiplier has the wrong sign leave, the worst first, until the set's
    minimiser is dual feasible; then, while a row is violated by more than ``feas_tol``, the
    most violated one is pushed towards its bound along the direction that keeps the set's
    rows at theirs, the multipliers moving linearly; a multiplier that reaches zero first takes
    its row out of the set, and the push goes on.

    The set's Schur complement ``S`` is built once and then kept up to date, a row and a
    column at a time: a row pushed to its bound brings its row of ``S``, which is the
    right-hand side of the step's own solve (``A_a D^-1 a_p``), and a row that leaves takes
    its row and column with it. That cut the cost of a step by 40 % (about 60 -> 35 us on the
    default hexapod problem, replayed polishes of the lap in ``hold``); the final set's solve
    builds its own ``S``, so the certificate does not rest on the updates."""
    side = np.where(eq, 0, side)
    k = 0
    qd = q / d
    try:
        act = np.flatnonzero((side != 0) | eq)
        S = _schur(A, d, act)[3] if act.size else np.zeros((0, 0))
        if act.size:
            rhs = -(A[act] @ qd) - np.where(side[act] < 0, l[act], u[act])
            while True:
                ya = _spd_solve(S, rhs)
                sy = side[act] * ya  # equality rows: 0, never wrong
                i = int(np.argmin(sy))
                if sy[i] >= -sign_tol:
                    break
                k += 1
                if k > steps:
                    return None
                side[act[i]] = 0
                keep = np.arange(act.size) != i
                act, S, rhs = act[keep], S[keep][:, keep], rhs[keep]
            v = -qd - (A[act].T @ ya) / d
        else:
            ya, v = np.zeros(0), -qd
        y = np.zeros(A.shape[0])
        y[act] = ya
        exact = True  # v and y are the solve's, not the steps' running updates
        while True:
            z = A @ v
            viol = np.maximum(l - z, z - u)
            viol[act] = 0.0
            p = int(np.argmax(viol))
            if viol[p] <= feas_tol:
                if not exact:
                    act, ya, v = _on_set(A, d, q, l, u, side, eq)
                    z = A @ v
                return side, act, ya, v, z
            exact = False
            sig = -1.0 if l[p] - z[p] > 0 else 1.0
            bp = l[p] if sig < 0 else u[p]
            ap = A[p]
            apd = ap / d
            yp = 0.0
            while True:
                k += 1
                if k > steps:
                    return None
                # the primal direction keeps the set's rows at their bounds
                Aa = A[act]
                sp = Aa @ apd
                r = _spd_solve(S, sp) if act.size else sp
                dz = apd - (Aa.T @ r) / d
                curv = float(ap @ dz)
                t_full = sig * (ap @ v - bp) / curv if curv > 1e-14 else np.inf
                # the multipliers moving towards zero (equality rows have side 0: never)
                rate = (sig * side[act]) * r
                ratios = np.full(act.size, np.inf)
                mv = rate > 1e-14
                ratios[mv] = side[act[mv]] * y[act[mv]] / rate[mv]
                t_drop, i = np.inf, -1
                if act.size:
                    i = int(np.argmin(ratios))
                    t_drop = max(float(ratios[i]), 0.0)
                t = min(t_full, t_drop)
                if not np.isfinite(t):
                    return None  # nothing can remove the violation: infeasible
                v = v - t * sig * dz
                y[act] -= t * sig * r
                yp += t
                if t_full <= t_drop:
                    side[p] = int(sig)
                    y[p] = sig * yp
                    m = act.size
                    S_new = np.empty((m + 1, m + 1))
                    S_new[:m, :m] = S
                    S_new[m, :m] = S_new[:m, m] = sp
                    S_new[m, m] = ap @ apd + _SCHUR_REG
                    act, S = np.append(act, p), S_new
                    break
                side[act[i]] = 0
                y[act[i]] = 0.0
                keep = np.arange(act.size) != i
                act, S = act[keep], S[keep][:, keep]
    except np.linalg.LinAlgError:
        return None
