"""``A x`` in a fixed sparsity pattern of a dense ``A``, into a kept vector.

The MPC checks every solver answer against every constraint row (one product with ``A`` per
step); ``A`` is stored dense, but only about a twentieth of its entries can be nonzero
(:attr:`~mpc_cueing.cueing.mpc.problem.MPCProblem.constraint_mask`). The product in that
pattern, with the values copied from the dense ``A`` only when it changed, is the same sum
over the same terms.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix

try:  # the kernel of scipy's CSR product, which writes into a given vector
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy that moved it: the public product
    _csr_matvec = None

__all__ = ["PatternProduct"]


class PatternProduct:
    """``A x`` over the entries of ``mask`` of the dense matrix ``A`` it was made from.

    Parameters
    ----------
    A : ndarray, shape (m, n)
        The dense matrix (read again by :meth:`refresh`).
    mask : ndarray of bool, shape (m, n)
        Where ``A`` may be nonzero.
    """

    def __init__(self, A: np.ndarray, mask: np.ndarray) -> None:
        rows, cols = np.nonzero(mask)
        indptr = np.zeros(A.shape[0] + 1, dtype=np.int32)
        np.cumsum(np.bincount(rows, minlength=A.shape[0]), out=indptr[1:])
        self._pattern = (rows, cols)
        self._sp = csr_matrix((A[rows, cols], cols.astype(np.int32), indptr), shape=A.shape)
        self._out = np.empty(A.shape[0])

    def refresh(self, A: np.ndarray) -> None:
        """Take the pattern's values from ``A`` again (after it changed).

        Parameters
        ----------
        A : ndarray, shape (m, n)
            The dense matrix, zero outside the pattern.
        """
        self._sp.data[:] = A[self._pattern]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``A x`` (m,), in a vector kept for the next call.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The vector.
        """
        sp, z = self._sp, self._out
        if _csr_matvec is None:
            z[:] = sp @ x
        else:  # (scipy's kernel behind sp @ x: y += A x)
            z.fill(0.0)
            _csr_matvec(sp.shape[0], sp.shape[1], sp.indptr, sp.indices, sp.data, x, z)
        return z
