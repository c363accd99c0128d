"""The check of a QP solver's answer before the MPC keeps anything of it.

Every answer, of whichever backend, passes here before it reaches the move, the warm start or
the linearisations: the right size, finite, and inside every constraint row (the input box
included) to :attr:`AnswerCheck.TOL`. It is one product with ``A``, done in ``A``'s sparsity
pattern (:class:`~.pattern_product.PatternProduct`) when the QP gives one, into kept buffers:
cheap next to a solve.
"""

from __future__ import annotations

import numpy as np

from .pattern_product import PatternProduct

__all__ = ["AnswerCheck"]


class AnswerCheck:
    """Whether an answer ``x`` satisfies ``l <= A x <= u`` to :attr:`TOL`.

    Parameters
    ----------
    A : ndarray, shape (m, n)
        The constraint matrix, rows scaled to their limits. It is read again after
        :meth:`stale` (the controller relinearises the actuator rows in place).
    mask : ndarray of bool, shape (m, n), or None
        Where ``A`` may be nonzero (None: the dense product).
    """

    #: Tolerance in row units (the rows are scaled to their limits): far above any backend's
    #: own (OSQP's inaccurate answers are within 1e-3), far below what a wrong answer does.
    TOL = 1e-2

    def __init__(self, A: np.ndarray, mask: np.ndarray | None) -> None:
        self._A = A
        self._n = A.shape[1]
        self._z = np.empty(A.shape[0])
        self._ex = (np.empty(A.shape[0]), np.empty(A.shape[0]))
        # the product in A's structural pattern (about a twentieth of the dense product's
        # terms); its values follow A's actuator rows when they change
        self._sparse = None if mask is None else PatternProduct(A, mask)
        self._stale = False

    def stale(self) -> None:
        """Note that ``A`` changed: the pattern's values are taken again at the next check."""
        self._stale = True

    def __call__(self, x: np.ndarray | None, l: np.ndarray, u: np.ndarray) -> bool:
        """Whether ``x`` may be kept.

        Parameters
        ----------
        x : ndarray, shape (n,), or None
            The solver's answer (None: it gave none).
        l, u : ndarray, shape (m,)
            The rows' bounds of the solve.

        Returns
        -------
        bool
            True when ``x`` has the QP's size, is finite and no row is more than :attr:`TOL`
            outside its bounds.
        """
        if x is None or x.shape != (self._n,) or not np.isfinite(x).all():
            return False
        sp = self._sparse
        if sp is None:
            z = np.dot(self._A, x, out=self._z)
        else:
            if self._stale:
                sp.refresh(self._A)
                self._stale = False
            z = sp(x)
        lo, hi = self._ex  # the largest excursion below l or above u
        np.subtract(l, z, out=lo)
        np.subtract(z, u, out=hi)
        np.maximum(lo, hi, out=lo)
        return bool(lo.max() <= self.TOL)
