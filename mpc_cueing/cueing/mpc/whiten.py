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
solution on a guessed active set is one small linear solve: :meth:`WhitenedSolver.polish`,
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

    #: active-set corrections :meth:`polish` tries after OSQP's guess: when OSQP could still
    #: go on (the first stage of a two-stage solve), and when it is the last chance. A failed
    #: correction costs about 0.2 ms on the default hexapod problem; closed-loop lap
    #: (oracle): 8 corrections certified a solve whose first move was 12 % of a_max off with 2
    POLISH_CORRECTIONS_FIRST, POLISH_CORRECTIONS = 3, 8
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

        The active set is OSQP's rule (row ``i`` at its lower bound when ``A_i v - l_i <
        -y_i``, at its upper when ``u_i - A_i v < y_i``, equality rows always). With the
        diagonal whitened Hessian ``D`` the optimality conditions on that set are ``D v + A_a'
        y_a = -q`` and ``A_a v = b_a``: ``(A_a D^-1 A_a') y_a = -A_a D^-1 q - b_a``. The
        answer is certified when every row holds within :attr:`POLISH_FEAS_TOL` (the rows of
        the set at their bounds) and every multiplier has its bound's sign
        (:attr:`POLISH_SIGN_TOL`): the KKT conditions of the convex QP, so it is its
        solution. Otherwise rows that break their bound join the set and multipliers of the
        wrong sign leave it, up to :attr:`POLISH_CORRECTIONS` times (``last``) or
        :attr:`POLISH_CORRECTIONS_FIRST` times (when OSQP can still go on), and no further
        once a set comes back.

        Parameters
        ----------
        v, y : ndarray
            Primal point (whitened coordinates) and constraint multipliers (OSQP's sign:
            negative at a lower bound).
        last : bool
            Whether this is the last attempt (more corrections).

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
        low = (z - l < -y) & ~eq
        upp = (u - z < y) & ~eq
        seen: set[bytes] = set()
        for _ in range((self.POLISH_CORRECTIONS if last else self.POLISH_CORRECTIONS_FIRST) + 1):
            key = low.tobytes() + upp.tobytes()
            if key in seen:
                return None  # the corrections cycle: no set they reach is optimal
            seen.add(key)
            act = np.flatnonzero(low | upp | eq)
            Aa = A[act]
            b = np.where(low[act], l[act], u[act])
            AD = Aa / d
            ya = np.zeros(0)
            if act.size:
                S = AD @ Aa.T
                S.flat[::act.size + 1] += 1e-13
                try:
                    ya = np.linalg.solve(S, -(AD @ q) - b)
                except np.linalg.LinAlgError:
                    return None
            vp = -(q + Aa.T @ ya) / d
            zp = A @ vp
            tol = self.POLISH_FEAS_TOL
            if np.any(np.abs(zp[act] - b) > tol):
                return None  # the linear solve is too inexact to certify anything
            below, above = zp < l - tol, zp > u + tol
            wrong = np.zeros(z.size, bool)
            wrong[act] = np.where(low[act], ya > self.POLISH_SIGN_TOL,
                                  ya < -self.POLISH_SIGN_TOL) & ~eq[act]
            if not (below.any() or above.any() or wrong.any()):
                return vp
            low = (low & ~wrong) | below
            upp = (upp & ~wrong) | above
        return None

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
