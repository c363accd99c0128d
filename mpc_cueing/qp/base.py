"""The interface every QP backend speaks, the result it returns and the helpers they share.

Problem form (every backend)::

    minimise    1/2 x' P x + q' x
    subject to  l <= A x <= u

built once (:meth:`QPSolver.setup`); per step only ``q``, ``l``, ``u`` and the values of ``A``
and ``P`` (on the structures given at setup) change (:meth:`QPSolver.update`). A backend maps
its own exit codes onto the statuses of :data:`STATUSES` in a table of its module (as CVXPY's
``*_qpif.py`` interfaces do), so the caller never sees a backend's codes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np
import scipy.sparse as sp

__all__ = ["QPResult", "QPSolver", "SparsePattern", "upper_pattern", "STATUSES", "OK_STATUSES",
           "BackendSettings"]

#: The normalised statuses: ``solved`` (to the backend's tolerance, or exactly for an
#: active-set method), ``solved_inaccurate`` (stopped at a looser tolerance),
#: ``max_iter``, ``time_limit`` (the backend's own limits), ``infeasible`` (primal or dual),
#: ``failed`` (a numerical failure, a raised exception or an answer that is not finite),
#: ``rescued`` (stopped short and solved again by a second solver).
STATUSES = ("solved", "solved_inaccurate", "max_iter", "time_limit", "infeasible", "failed",
            "rescued")
#: The statuses whose ``x`` may be applied.
OK_STATUSES = ("solved", "solved_inaccurate", "rescued")

S = TypeVar("S", bound="BackendSettings")


@dataclass
class QPResult:
    """Outcome of one solve.

    Attributes
    ----------
    x : ndarray or None
        Primal solution (None when the solver returned nothing usable).
    status : str
        One of :data:`STATUSES`.
    iterations : int
        Iterations the backend took (every stage's, for a staged solve).
    solve_time : float
        Solver-reported time, s.
    y : ndarray or None
        Constraint multipliers, OSQP's sign (positive where the upper bound is active,
        negative at the lower), when the backend gives them.
    """

    x: np.ndarray | None
    status: str
    iterations: int
    solve_time: float
    y: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        """Whether the solution may be applied (solved, solved to the inaccurate tolerance,
        or rescued)."""
        return self.x is not None and self.status in OK_STATUSES


@dataclass
class BackendSettings:
    """Base of the backends' settings: a dataclass whose fields are the settings, with their
    defaults; :meth:`from_mapping` builds one from a (partial) table and rejects unknown
    keys and values of the wrong kind, naming them."""

    #: the backend's name, for messages (a class attribute, not a field)
    backend = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            kind = type(f.default) if not isinstance(f.default, type) else f.default
            if kind is bool:
                if not isinstance(v, bool):
                    raise ValueError(f"{self.backend}: {f.name} must be true or false, got {v!r}")
            elif kind in (int, float):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"{self.backend}: {f.name} must be a finite number, got "
                                     f"{v!r}")
                if kind is int:
                    if float(v) != int(v):
                        raise ValueError(f"{self.backend}: {f.name} must be an integer, got "
                                         f"{v!r}")
                    setattr(self, f.name, int(v))
                else:
                    setattr(self, f.name, float(v))
        self.check()

    def check(self) -> None:
        """Range checks of a backend (raise ``ValueError`` naming the setting)."""

    @classmethod
    def from_mapping(cls: type[S], table: Any = None) -> S:
        """The settings of a (partial) table, over the defaults.

        Parameters
        ----------
        table : mapping, optional
            Some of the fields by name (a TOML table, the controller's ``solver.<backend>``);
            None for the defaults.

        Returns
        -------
        BackendSettings
            The settings, checked.

        Raises
        ------
        ValueError
            If a key is not a setting, or a value is of the wrong kind or out of range
            (naming it).
        """
        table = dict(table or {})
        names = {f.name for f in fields(cls)}
        bad = sorted(set(table) - names)
        if bad:
            raise ValueError(f"{cls.backend}: unknown setting(s) {', '.join(bad)}; expected "
                             f"some of {', '.join(sorted(names))}")
        return cls(**table)

    def as_dict(self) -> dict[str, Any]:
        """The settings as a plain table."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def positive(settings: BackendSettings, *names: str, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` unless each setting in ``names`` is > 0 (or >= 0)."""
    for name in names:
        v = getattr(settings, name)
        if not (v >= 0 if allow_zero else v > 0):
            need = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{settings.backend}: {name} must be {need}, got {v!r}")


class SparsePattern:
    """A fixed CSC sparsity pattern over a dense matrix: ``values(dense)`` gives the CSC data
    vector in the pattern's order, so updated values keep the structure (explicit zeros
    included).

    Parameters
    ----------
    mask : ndarray of bool, shape (m, n)
        Structural nonzeros.
    """

    def __init__(self, mask: np.ndarray) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.shape = mask.shape
        cols, rows = np.nonzero(mask.T)  # column-major order
        self.rows, self.cols = rows, cols
        # flat (row-major) indices: one gather instead of a fancy two-index one
        self._flat = rows * mask.shape[1] + cols
        counts = np.bincount(cols, minlength=mask.shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def values(self, dense: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The CSC data vector of a dense matrix on the pattern, in the pattern's order.

        Parameters
        ----------
        dense : ndarray, shape (m, n)
            The matrix (entries off the pattern are ignored).
        out : ndarray, shape (nnz,), optional
            Where to write the values (no allocation per step).

        Returns
        -------
        ndarray, shape (nnz,)
            The values at the pattern's entries, column by column (``out`` if given).
        """
        d = np.ascontiguousarray(dense).reshape(-1)
        return np.take(d, self._flat, out=out)

    def matrix(self, dense: np.ndarray) -> sp.csc_matrix:
        """A dense matrix as a CSC matrix with exactly this pattern (explicit zeros kept).

        Parameters
        ----------
        dense : ndarray, shape (m, n)
            The matrix (entries off the pattern are dropped).

        Returns
        -------
        scipy.sparse.csc_matrix
            The matrix on the pattern.
        """
        return sp.csc_matrix((self.values(dense), self.rows.astype(np.int64), self.indptr),
                             shape=self.shape)


def upper_pattern(P: np.ndarray, P_mask: np.ndarray | None) -> SparsePattern:
    """The upper-triangular structure of a Hessian, for the sparse solvers.

    The diagonal is always in it: a proximal or ADMM solver may add to it.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The (symmetric) Hessian.
    P_mask : ndarray of bool, shape (n, n), optional
        The structural nonzeros to use (the entries that may ever be nonzero in an update);
        default: the nonzeros of ``P``.

    Returns
    -------
    SparsePattern
        The upper triangle of the structure, diagonal included.
    """
    mask = (np.asarray(P) != 0) if P_mask is None else np.asarray(P_mask, dtype=bool)
    mask = np.triu(mask) | np.eye(mask.shape[0], dtype=bool)
    return SparsePattern(mask)


class QPSolver(ABC):
    """The small interface the controller talks to.

    Parameters
    ----------
    settings : mapping or BackendSettings, optional
        Backend settings (over the backend's defaults).
    """

    name: str = ""

    def __init__(self, settings: Any = None) -> None:
        self.settings = dict(settings.as_dict() if isinstance(settings, BackendSettings)
                             else (settings or {}))

    @abstractmethod
    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        """Build the solver for ``min 1/2 x' P x + q' x`` subject to ``l <= A x <= u``.

        The structures fixed here (``A_mask``, ``P_mask``) are the ones later updates of the
        values of ``A`` and ``P`` must stay on.

        Parameters
        ----------
        P : ndarray, shape (n, n)
            Hessian, dense and symmetric (positive definite for an active-set backend).
        q : ndarray, shape (n,)
            Linear cost.
        A : ndarray, shape (m, n)
            Constraint matrix, dense.
        l, u : ndarray, shape (m,)
            Lower and upper bounds of the rows (``l == u``: an equality row; an infinite or
            very large magnitude: no bound on that side).
        A_mask : ndarray of bool, shape (m, n), optional
            Structural nonzeros of ``A`` (the entries an update may make nonzero); default:
            the nonzeros of ``A``.
        P_mask : ndarray of bool, shape (n, n), optional
            Structural nonzeros of ``P`` (its upper triangle is used); default: the nonzeros
            of ``P``.

        Raises
        ------
        ValueError
            If the backend refuses the problem (DAQP: a Hessian that is not positive
            definite).
        """

    @abstractmethod
    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        """Change the problem's data; what is None stays as it was.

        Parameters
        ----------
        q : ndarray, shape (n,), optional
            New linear cost.
        l, u : ndarray, shape (m,), optional
            New row bounds.
        A : ndarray, shape (m, n), optional
            New constraint values, dense, on the structure given at setup.
        P : ndarray, shape (n, n), optional
            New Hessian values, dense and symmetric, on the structure given at setup.
        """

    @abstractmethod
    def solve(self) -> QPResult:
        """Solve the current problem (warm started where the backend can).

        Returns
        -------
        QPResult
            The solution, its normalised status, iterations and solve time.
        """

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:  # noqa: B027
        """Start the next solve from a primal point and, if given, multipliers.

        A backend that cannot warm start ignores it.

        Parameters
        ----------
        x : ndarray, shape (n,)
            Primal point.
        y : ndarray, shape (m,), optional
            Row multipliers, OSQP's sign (positive at an active upper bound, negative at a
            lower one).
        """

    def rows_changed(self, rows: slice | np.ndarray) -> None:  # noqa: B027
        """Say that the next update's ``A`` differs from the last one in ``rows`` only.

        A hint: a backend that can use it (DAQP, the whitening) refreshes only those rows; the
        others ignore it. It holds for the next update that passes ``A``.

        Parameters
        ----------
        rows : slice or ndarray of int
            The rows whose values change.
        """

    def reset(self) -> None:  # noqa: B027
        """Forget every iterate and working set, so that the next solve starts clean (after
        a failure whose iterate must not seed the next solve)."""

    def set_time_limit(self, seconds: float) -> None:  # noqa: B027
        """Bound each solve's time with the backend's own limit.

        Parameters
        ----------
        seconds : float
            The limit, s; 0 for none. A solve that hits it returns ``time_limit``.
        """
