"""A change of variables that gives the QP's input block an identity Hessian.

The condensed cueing QP is badly conditioned for a first-order solver: a one-block
acceleration hardly moves the (strictly proper) otolith's output, so the cost is nearly flat
along some input directions (a condition number of the order of 1e5 or more) and OSQP, at
its working tolerance, leaves the first move undetermined by a visible fraction of its
limit. Substituting ``x_u = T v`` with a lower-triangular ``T`` such that ``T' P_uu T =
I`` removes that: the solver sees an identity Hessian on ``v`` and the conditioning moves into
``A T``, where OSQP's equilibration copes with it.

``T`` is lower triangular (from the Cholesky factor of ``P_uu`` with its order reversed,
``P_uu = M' M`` with ``M`` lower triangular, ``T = M^-1``), so ``A T`` keeps the causal
structure of the condensed rows: a row that reads the blocks up to ``b`` still reads only
those. The first move depends on the first block of ``v`` only.

A lower-triangular ``T`` keeps ``A T`` as sparse as the causal structure allows (a full
whitening makes ``A T`` dense); the measurements behind this choice are in
``benchmarks/README.md``. The whitened Hessian is diagonal (identity on ``v``, the slacks'
penalties), which makes DAQP's own factorisation of it a division.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ...qp import QPResult, QPSolver

__all__ = ["WhitenedSolver", "lower_whitening"]

_trmm = sla.blas.dtrmm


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
    # LAPACK's triangular inverse (a third less work than solving against the identity, and
    # no identity to form): T = M^-1 is in every relinearisation of the yaw
    T, info = sla.lapack.dtrtri(M, lower=1)
    if info != 0:
        raise ValueError("whitening: the input block of P is singular")
    return T


def _causal_mask(A_mask: np.ndarray, n_u: int) -> np.ndarray:
    """The structure of ``A T`` for a lower-triangular ``T`` on the first ``n_u`` columns: each
    row is full from column 0 to its last structural nonzero among them."""
    mask = np.asarray(A_mask, dtype=bool).copy()
    head = mask[:, :n_u]
    has = head.any(axis=1)
    last = np.where(has, n_u - 1 - np.argmax(head[:, ::-1], axis=1), -1)
    mask[:, :n_u] = np.arange(n_u)[None, :] <= last[:, None]
    return mask


def _times_lower(B: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``B T`` for a lower-triangular ``T``, by BLAS's triangular product (half the work of a
    general one): ``(B T)' = T' B'``, with ``B'`` of a C-ordered copy of ``B`` in Fortran
    order, overwritten in place."""
    out = np.array(B, dtype=float, order="C")
    if out.size:
        _trmm(1.0, T, out.T, side=0, lower=1, trans_a=1, overwrite_b=1)
    return out


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` (ascending) as a slice when it is a contiguous range, else as it is."""
    if idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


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

    def __init__(self, inner: QPSolver, n_u: int) -> None:
        super().__init__(inner.settings)
        self.inner, self.n_u = inner, int(n_u)
        self.name = inner.name

    # -------------------------------------------------------------- transformation
    def _set_P(self, P: np.ndarray) -> None:
        n_u = self.n_u
        P = np.asarray(P, dtype=float)
        if np.any(P[:n_u, n_u:] != 0):
            raise ValueError("whitening: P couples the whitened inputs to the other variables")
        self.T = lower_whitening(P[:n_u, :n_u])
        self._Tt = np.ascontiguousarray(self.T.T)
        old = getattr(self, "_Pw", None)
        if old is not None and np.array_equal(old[n_u:], P[n_u:]):
            return  # (the whitened P is the same: only the input block moved)
        Pw = P.copy()
        Pw[:n_u, :n_u] = np.eye(n_u)
        self._Pw = Pw

    def _A_white(self, A: np.ndarray, rows: np.ndarray | slice | None = None) -> np.ndarray:
        """``A`` with its input columns times ``T`` (all rows, or only ``rows`` refreshed)."""
        n_u = self.n_u
        if rows is None:
            Aw = np.array(A, dtype=float)
            Aw[:, :n_u] = _times_lower(A[:, :n_u], self.T)
        else:
            Aw = self._Aw
            Aw[rows, n_u:] = A[rows, n_u:]
            Aw[rows, :n_u] = _times_lower(A[rows, :n_u], self.T)
        return Aw

    def _q_white(self, q: np.ndarray) -> np.ndarray:
        """``q`` in the whitened inputs, into the solver's own buffer (no allocation)."""
        n_u, qw = self.n_u, self._qw
        np.dot(self._Tt, q[:n_u], out=qw[:n_u])
        qw[n_u:] = q[n_u:]
        return qw

    def to_white(self, x: np.ndarray) -> np.ndarray:
        """The whitened coordinates of a point.

        Parameters
        ----------
        x : ndarray, shape (n,)
            A point of the original problem.

        Returns
        -------
        ndarray, shape (n,)
            ``v``.
        """
        v = np.array(x, dtype=float)
        v[:self.n_u] = sla.solve_triangular(self.T, v[:self.n_u], lower=True)
        return v

    def from_white(self, v: np.ndarray) -> np.ndarray:
        """The original coordinates of a point.

        Parameters
        ----------
        v : ndarray, shape (n,)
            A point of the whitened problem.

        Returns
        -------
        ndarray, shape (n,)
            ``x``.
        """
        v = np.asarray(v, dtype=float)
        x = np.empty_like(v)
        # (np.dot, not @: no floating-point warnings, a non-finite answer stays so)
        np.dot(self.T, v[:self.n_u], out=x[:self.n_u])
        x[self.n_u:] = v[self.n_u:]
        return x

    # -------------------------------------------------------------- QPSolver
    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        n_u = self.n_u
        A = np.asarray(A, dtype=float)
        self._set_P(P)
        self._A = A.copy()
        self._Aw = self._A_white(A)
        self._neq = np.empty(A.shape, dtype=bool)  # (update's comparison of A, in place)
        self._hint: slice | np.ndarray | None = None
        mask = _causal_mask(A != 0 if A_mask is None else A_mask, n_u)
        P_mask_w = (np.asarray(P) != 0) if P_mask is None else np.asarray(P_mask, bool).copy()
        P_mask_w[:n_u, :] = False
        P_mask_w[:, :n_u] = False
        P_mask_w[np.arange(n_u), np.arange(n_u)] = True
        self.A_mask, self.P_mask = mask, P_mask_w
        self._q = np.array(q, dtype=float)
        self._qw = np.empty_like(self._q)
        self._q_white(self._q)
        self._last_v: np.ndarray | None = None
        self._Pw_sent = self._Pw
        self.inner.setup(self._Pw, self._qw.copy(), self._Aw, l, u, A_mask=mask,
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
            rows = self._hint
            if rows is None:
                changed = np.flatnonzero(np.not_equal(A, self._A, out=self._neq).any(axis=1))
                rows = _as_slice(changed) if changed.size else None  # (a range: views)
            if rows is not None:
                self._A[rows] = A[rows]
                Aw = self._Aw = self._A_white(self._A, rows)
                self.inner.rows_changed(rows)
        self._hint = None
        if q is not None:
            if q is not self._q:
                np.copyto(self._q, q)
            self._q_white(self._q)
        P_inner = None
        if P is not None and self._Pw_sent is not self._Pw:
            P_inner = self._Pw_sent = self._Pw  # (the slack block changed)
        self.inner.update(q=None if q is None else self._qw, l=l, u=u, A=Aw, P=P_inner)
        if (P is not None and self._last_v is not None
                and not getattr(self.inner, "keeps_working_set", False)):
            # the inner solver warm starts from its last v, which was in the old coordinates
            x = self._last_v.copy()
            x[:self.n_u] = T_old @ x[:self.n_u]
            self.inner.warm_start(self.to_white(x))

    def rows_changed(self, rows: slice | np.ndarray) -> None:
        """The next update's ``A`` differs from the last one in ``rows`` only: those rows are
        whitened and passed on without comparing the rest
        (:meth:`~mpc_cueing.qp.base.QPSolver.rows_changed`).

        Parameters
        ----------
        rows : slice or ndarray of int
            The rows of ``A`` whose values change.
        """
        self._hint = rows

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        self.inner.warm_start(self.to_white(x), y)

    def reset(self) -> None:
        self._last_v = None
        self.inner.reset()

    def set_time_limit(self, seconds: float) -> None:
        self.inner.set_time_limit(seconds)

    def solve(self) -> QPResult:
        r = self.inner.solve()
        if r.x is None:
            return r
        self._last_v = r.x
        return QPResult(self.from_white(r.x), r.status, r.iterations, r.solve_time, r.y)

    # -------------------------------------------------------------- for the C export
    @property
    def whitened_A(self) -> np.ndarray:
        """The whitened ``A`` the inner solver holds."""
        return self._Aw
