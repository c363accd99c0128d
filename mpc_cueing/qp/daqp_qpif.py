"""DAQP (a dual active-set solver in C, MIT) behind :class:`~mpc_cueing.qp.base.QPSolver`.

DAQP keeps its working set from one solve to the next, so a warm solve of a problem whose
active set hardly changed (a receding horizon's next step) takes a few iterations, each a
rank-one update of an LDL' factorisation; the answer is the exact solution of the set it
ends on (within ``primal_tol`` of every row). With a diagonal Hessian (the whitened MPC) its
own factorisation of ``P`` is a division, and a change of ``A`` costs one scaling of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np

from .base import BackendSettings, QPResult, QPSolver, positive

__all__ = ["DAQPSolver", "DAQPSettings", "DAQP_DEFAULTS", "FINISH_SETTINGS", "STATUS_MAP",
           "sense_from_duals", "find_slacks"]

#: DAQP's exit flags (``include/constants.h``) on the normalised statuses. Soft-optimal (2):
#: optimal with some soft row's slack in use; it is the exact optimum of the softened problem
#: (:meth:`DAQPSolver.solve` reports it as solved when the soft rows are the caller's slacks).
STATUS_MAP = {1: "solved", 2: "solved_inaccurate", -1: "infeasible", -2: "failed",
              -3: "infeasible", -4: "max_iter", -5: "failed", -6: "failed", -7: "time_limit",
              -8: "failed"}
#: DAQP's ``sense`` bits: active, at the lower bound, immutable (an equality row), soft
ACTIVE, LOWER, IMMUTABLE, SOFT = 1, 2, 4, 8
#: the exit flag of an initial working set with dependent rows
OVERDETERMINED_INITIAL = -6


@dataclass
class DAQPSettings(BackendSettings):
    """DAQP's settings (its own names; https://darnstrom.github.io/daqp/parameters).

    Attributes
    ----------
    primal_tol : float
        Feasibility tolerance of every row, in the row's units (the MPC's rows are scaled to
        their limits). DAQP's default is 1e-6. A soft row that is off its bound by less than
        the tolerance stays out of the working set, and its slack's large penalty turns that
        into an error of the first move of about the penalty times the tolerance; 1e-10 makes
        the soft rows' answer the exact solution of the slack QP to rounding, at the same
        cost on the MPC's QPs.
    dual_tol : float
        Tolerance on the multipliers' signs.
    iter_limit : int
        Iteration cap: a warm solve of the MPC takes a handful, a cold one tens to a few
        hundred; the cap bounds a solve whose set has to change entirely.
    time_limit : float
        Wall-clock limit of a solve, s (0: none). DAQP checks it every 32 iterations.
    cycle_tol, pivot_tol, zero_tol, eps_prox : float
        DAQP's own, at its defaults (``eps_prox < 0``: a proximal term only for a singular
        Hessian).
    soft_slacks : bool
        Hand the problem's pure slack variables to DAQP as soft rows (not one of DAQP's
        settings; see :class:`DAQPSolver`): the same optimum with fewer variables, on by
        default (the MPC's 198 slacks leave DAQP a third of the variables, and each update and
        iteration is cheaper by as much).
    """

    backend = "daqp"
    primal_tol: float = 1e-10
    dual_tol: float = 1e-12
    iter_limit: int = 1000
    time_limit: float = 0.0
    cycle_tol: int = 10
    pivot_tol: float = 1e-6
    zero_tol: float = 1e-11
    eps_prox: float = -1e-6
    soft_slacks: bool = True

    def check(self) -> None:
        positive(self, "primal_tol", "dual_tol", "iter_limit", "cycle_tol", "pivot_tol",
                 "zero_tol")
        positive(self, "time_limit", allow_zero=True)


#: :class:`DAQPSettings`' defaults as a table (the controller's ``solver.daqp``).
DAQP_DEFAULTS: dict[str, Any] = DAQPSettings().as_dict()
#: The settings of OSQP's DAQP finish (:mod:`.osqp_qpif`): the explicit problem it is given,
#: slacks included (it reads its rows with the caller's variables), at the tolerance it was
#: validated at.
FINISH_SETTINGS: dict[str, Any] = {"soft_slacks": False, "primal_tol": 1e-8}


def sense_from_duals(y: np.ndarray, eq: np.ndarray) -> np.ndarray:
    """DAQP's ``sense`` of a working set guessed from multipliers (OSQP's sign).

    Rows with a positive multiplier are active at the upper bound, with a negative one at
    the lower bound; equality rows are always active (and immutable).

    Parameters
    ----------
    y : ndarray, shape (m,)
        Row multipliers, OSQP's sign (positive at an active upper bound).
    eq : ndarray of bool, shape (m,)
        The equality rows.

    Returns
    -------
    ndarray of intc, shape (m,)
        DAQP's ``sense`` bits per row (``ACTIVE``, ``LOWER``, ``IMMUTABLE``).
    """
    s = np.where(y > 0, ACTIVE, np.where(y < 0, ACTIVE | LOWER, 0))
    s = np.where(eq, ACTIVE | IMMUTABLE, s)
    return s.astype(np.intc)


def find_slacks(P: np.ndarray, q: np.ndarray, A: np.ndarray) -> tuple[np.ndarray, ...]:
    """The pure slack variables of a QP: a variable ``j`` with only a diagonal entry
    ``P_jj > 0`` in ``P``, no linear cost, and one entry ``+-1`` in ``A``, in a row that has no
    other such variable. Its row ``i`` reads ``l_i <= a_i' x + s delta_j <= u_i`` and its cost
    is ``P_jj delta_j^2 / 2``: a soft row with DAQP's reciprocal weight ``rho = 1 / P_jj``.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The QP's Hessian (``x' P x / 2``).
    q : ndarray, shape (n,)
        Its linear cost.
    A : ndarray, shape (m, n)
        Its constraint matrix (``l <= A x <= u``).

    Returns
    -------
    cols, rows, signs, rho : ndarray
        The slack columns, their rows, the entries ``s`` and the weights ``1 / P_jj``
        (all empty without slacks).
    """
    d = np.diag(P)
    nz_P = np.count_nonzero(P, axis=0)
    nz_A = np.count_nonzero(A, axis=0)
    cand = np.flatnonzero((d > 0) & (nz_P == 1) & (q == 0) & (nz_A == 1))
    if cand.size:
        rows = np.argmax(A[:, cand] != 0, axis=0)
        signs = A[rows, cand]
        ok = np.abs(signs) == 1.0
        # one slack per row
        uniq, counts = np.unique(rows[ok], return_counts=True)
        single = np.isin(rows, uniq[counts == 1]) & ok
        cand, rows, signs = cand[single], rows[single], signs[single]
    else:
        rows = signs = np.zeros(0)
    return (cand.astype(int), np.asarray(rows, int), np.asarray(signs, float),
            1.0 / d[cand])


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice when it is a contiguous ascending range, else as it is."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


class DAQPSolver(QPSolver):
    """DAQP behind :class:`~mpc_cueing.qp.base.QPSolver` (see the module docstring).

    Dense data (DAQP has no sparse interface): ``P`` and ``A`` as given. Each solve starts
    from the working set the last one ended on; :meth:`warm_start` with multipliers replaces
    it by their set, with a primal point only by the rows that point holds at a bound.
    An initial set with dependent rows (DAQP's exit ``-6``) is retried from the equality
    rows alone, within the same solve.

    With the setting ``soft_slacks`` (the default), the problem's pure slack variables
    (:func:`find_slacks`: the MPC's one slack per soft row) are not given to DAQP as
    variables: their rows become DAQP's soft rows, with the reciprocal weight ``1 / P_jj``
    each, which is the same problem with fewer variables (DAQP's work per row scales with
    them). The interface still speaks the caller's variables: ``x`` carries the slacks (each
    row's violation of the softened row, exact at the optimum), ``update`` and ``warm_start``
    take full vectors. An update that gives a slack a linear cost or couples it in ``P`` sets
    the solver up again without the reduction.

    An update copies only what it is given into the buffers DAQP reads (allocated once, at
    setup), and with a :meth:`rows_changed` hint only those rows of ``A``.

    Parameters
    ----------
    settings : mapping or DAQPSettings, optional
        DAQP's settings (some of :class:`DAQPSettings`' fields; the rest at their defaults).

    Raises
    ------
    ValueError
        If a setting is unknown or out of range.
    """

    name = "daqp"
    #: the working set survives updates: a primal warm start after an update of ``P`` (which
    #: :class:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver` sends) would only lose it
    keeps_working_set = True

    def __init__(self, settings: Any = None) -> None:
        super().__init__(settings)
        self._st = DAQPSettings.from_mapping(self.settings)

    def _daqp_settings(self) -> dict[str, Any]:
        st = self._st.as_dict()
        st.pop("soft_slacks")
        return st

    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        P = np.asarray(P, dtype=float)
        q = np.asarray(q, dtype=float)
        A = np.asarray(A, dtype=float)
        self.m, self.n = A.shape
        self._masks = (A_mask, P_mask)
        cols = np.zeros(0, int)
        if self._st.soft_slacks and not getattr(self, "_full_only", False):
            cols, rows, signs, rho = find_slacks(P, q, A)
        self._soft = cols.size > 0
        if self._soft:
            keep = np.setdiff1d(np.arange(self.n), cols)
            self._keep, self._cols, self._rows, self._signs = keep, cols, rows, signs
            # contiguous index sets as slices: views, not copies, in every step's indexing
            self._ik, self._ic, self._ir = _index(keep), _index(cols), _index(rows)
            self._unit = bool(np.all(signs == 1.0))
            self._H = np.array(P[np.ix_(keep, keep)], order="C")
            self._f = np.array(q[keep])
            self._A = np.array(A[:, keep], order="C")
            self._rho = np.full(self.m, 1e-6)
            self._rho[rows] = rho
            # (the soft rows' values and slacks of each solve, and their rows of A as a view
            # when they are a range)
            self._z = np.empty(rows.size)
            self._delta = np.empty(rows.size)
            self._A_soft = self._A[self._ir] if isinstance(self._ir, slice) else None
        else:
            self._H = np.array(P, order="C")
            self._f = np.array(q)
            self._A = np.array(A, order="C")
        self._bl = np.array(l, dtype=float)
        self._bu = np.array(u, dtype=float)
        self._soft_bits = np.zeros(self.m, np.intc)
        if self._soft:
            self._soft_bits[self._rows] = SOFT
        self._hard = self._soft_bits == 0
        self._eq = ((self._bu - self._bl) <= 0.0) & self._hard
        self._gap = np.empty(self.m)  # (buffers of update's check for new equality rows)
        self._eq_buf = np.empty(self.m, dtype=bool)
        self._sense0 = (np.where(self._eq, ACTIVE | IMMUTABLE, 0).astype(np.intc)
                        | self._soft_bits)
        self._model = daqp.Model()
        flag, _ = self._model.setup(self._H, self._f, self._A, self._bu, self._bl,
                                    self._sense0.copy())
        if flag < 0:
            raise ValueError(f"daqp: setup failed (exit {flag}: "
                             f"{STATUS_MAP.get(flag, 'failed')}); the Hessian must be "
                             f"positive definite")
        self._model.settings = self._daqp_settings()
        if self._soft:
            self._model.soft_weights(rho_l=self._rho, rho_u=self._rho)
        self._pending_sense: np.ndarray | None = None
        self._changed_rows: slice | np.ndarray | None = None
        self.y = np.zeros(self.m)

    @property
    def A(self) -> np.ndarray:
        """The constraint matrix DAQP holds (dense; without the slack columns when they are
        soft rows)."""
        return self._A

    @property
    def H(self) -> np.ndarray:
        """The Hessian DAQP holds (dense; the C export writes it)."""
        return self._H

    @property
    def f(self) -> np.ndarray:
        """The linear cost DAQP holds."""
        return self._f

    @property
    def lower(self) -> np.ndarray:
        """The rows' lower bounds DAQP holds."""
        return self._bl

    @property
    def upper(self) -> np.ndarray:
        """The rows' upper bounds DAQP holds."""
        return self._bu

    @property
    def soft(self) -> bool:
        """Whether the problem's slack variables are DAQP's soft rows (``soft_slacks`` and
        a problem that has pure slacks)."""
        return self._soft

    @property
    def backend_settings(self) -> DAQPSettings:
        """The DAQP settings in force (the time limit included)."""
        return self._st

    def set_time_limit(self, seconds: float) -> None:
        self._st.time_limit = float(seconds)
        self._model.settings = {"time_limit": float(seconds)}

    def rows_changed(self, rows: slice | np.ndarray) -> None:
        """The next update's ``A`` differs from the last one in ``rows`` only: only those
        rows are copied into DAQP's matrix (DAQP then forms its own data of the new ``A``).

        Parameters
        ----------
        rows : slice or ndarray of int
            The rows of ``A`` (the caller's numbering) whose values change.
        """
        self._changed_rows = rows

    def _unreduce(self, q: np.ndarray | None, A: np.ndarray | None,
                  P: np.ndarray | None) -> None:
        """Set up again on the full problem (a slack stopped being a pure slack)."""
        Pf = np.zeros((self.n, self.n))
        keep, cols = self._keep, self._cols
        Pf[np.ix_(keep, keep)] = self._H
        Pf[cols, cols] = 1.0 / self._rho[self._rows]
        Af = np.zeros((self.m, self.n))
        Af[:, keep] = self._A
        Af[self._rows, cols] = self._signs
        qf = np.zeros(self.n)
        qf[keep] = self._f
        self._full_only = True  # (for good: the caller's problem has no pure slacks now)
        self.setup(Pf if P is None else P, qf if q is None else q, Af if A is None else A,
                   self._bl, self._bu, *self._masks)

    def _copy_A(self, A: np.ndarray) -> None:
        """``A`` (the caller's columns) into DAQP's matrix: the hinted rows, or all."""
        rows, self._changed_rows = self._changed_rows, None
        if rows is None:
            np.copyto(self._A, A[:, self._ik] if self._soft else A)
        elif not self._soft:
            self._A[rows] = A[rows]
        elif isinstance(self._ik, slice):
            self._A[rows] = A[rows, self._ik]
        else:
            self._A[rows] = A[rows][:, self._ik]

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        kw: dict[str, Any] = {}
        if self._soft and (A is not None or P is not None
                           or (q is not None and q[self._ic].any())):
            cols, rows = self._cols, self._rows
            if ((q is not None and np.any(q[self._ic]))
                    or (A is not None and np.any(A[rows, cols] != self._signs))
                    or (P is not None and np.count_nonzero(np.asarray(P)[:, cols])
                        != cols.size)):
                self._unreduce(q, A, P)
                q = A = P = None
                self._changed_rows = None
            elif P is not None:
                P = np.asarray(P, dtype=float)
                rho = 1.0 / P[cols, cols]
                if np.any(~(rho > 0)):
                    self._unreduce(q, A, P)
                    q = A = P = None
                    self._changed_rows = None
                else:
                    if not np.array_equal(rho, self._rho[rows]):
                        self._rho[rows] = rho
                        self._model.soft_weights(rho_l=self._rho, rho_u=self._rho)
                    P = P[np.ix_(self._keep, self._keep)]
        if P is not None:
            np.copyto(self._H, P)
            kw["H"] = self._H
        if A is not None:
            self._copy_A(A)
            kw["A"] = self._A
        if q is not None:
            np.copyto(self._f, q[self._ik] if self._soft else q)
            kw["f"] = self._f
        if l is not None:
            np.copyto(self._bl, l)
            kw["blower"] = self._bl
        if u is not None:
            np.copyto(self._bu, u)
            kw["bupper"] = self._bu
        if l is not None or u is not None:
            gap = np.subtract(self._bu, self._bl, out=self._gap)
            eq = np.less_equal(gap, 0.0, out=self._eq_buf)
            if self._soft:
                eq &= self._hard
            if (eq != self._eq).any():
                self._eq = eq.copy()
                self._sense0 = (np.where(eq, ACTIVE | IMMUTABLE, 0).astype(np.intc)
                                | self._soft_bits)
                self._pending_sense = self._sense0.copy()
        if self._pending_sense is not None:
            kw["sense"], self._pending_sense = self._pending_sense, None
        if kw:
            self._model.update(**kw)

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        if y is None:
            x = np.asarray(x, float)
            z = self._A @ (x[self._ik] if self._soft else x)
            tol = 10 * self._st.primal_tol
            y = np.where(z >= self._bu - tol, 1.0, np.where(z <= self._bl + tol, -1.0, 0.0))
        self._model.update(sense=sense_from_duals(np.asarray(y, float), self._eq)
                           | self._soft_bits)

    def reset(self) -> None:
        self._model.update(sense=self._sense0.copy())

    def solve(self) -> QPResult:
        x, _, flag, info = self._model.solve()
        t, it = float(info["solve_time"]), int(info["iterations"])
        if flag == OVERDETERMINED_INITIAL:
            self.reset()
            x, _, flag, info = self._model.solve()
            t += float(info["solve_time"])
            it += int(info["iterations"])
        if self._soft and flag == 2:
            flag = 1  # the caller's slacks carry the softened rows' violation: its optimum
        status = STATUS_MAP.get(int(flag), "failed")
        self.y = np.asarray(info["lam"], dtype=float)
        if not np.isfinite(x).all():
            return QPResult(None, "failed", it, t)
        if self._soft:
            xf = np.empty(self.n)
            xf[self._ik] = x
            rows = self._ir
            z = (np.dot(self._A_soft, x, out=self._z) if self._A_soft is not None
                 else np.dot(self._A[rows], x, out=self._z))
            # the least slack that puts each soft row inside its bounds (the ufuncs, not
            # np.clip, whose wrapper costs more than the clipping)
            delta = np.maximum(z, self._bl[rows], out=self._delta)
            np.minimum(delta, self._bu[rows], out=delta)
            delta -= z
            xf[self._ic] = delta if self._unit else self._signs * delta
            x = xf
        return QPResult(x, status, it, t, self.y)
