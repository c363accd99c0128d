"""PIQP (proximal interior point; sparse KKT, or dense) behind
:class:`~mpc_cueing.qp.base.QPSolver`: the offline designs' solver and, at tight tolerances,
the exact reference that the tests and the first-move check compare against."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import piqp

from .base import BackendSettings, QPResult, QPSolver, SparsePattern, positive, upper_pattern

__all__ = ["PIQPSolver", "PIQPSettings", "PIQP_DEFAULTS", "status_map"]


@dataclass
class PIQPSettings(BackendSettings):
    """PIQP's settings (its own names) and the choice of its KKT solver.

    Attributes
    ----------
    eps_abs, eps_rel : float
        Residual tolerances (tight: the reference).
    max_iter : int
        Iteration cap of a solve.
    dense : bool
        The dense KKT solver instead of the sparse one.
    eps_primal_inf, eps_dual_inf : float
        Infeasibility tolerances: at PIQP's default of 1e-4 it declared feasible MPC QPs
        (the slack penalty puts a large weight on the Hessian's diagonal) primal infeasible.
    eps_duality_gap_abs, eps_duality_gap_rel : float
        Duality-gap tolerances (PIQP stops on the residuals and the gap).
    time_limit : float
        Not a PIQP setting: the interface rejects a solve that took longer, s (0: none).
    """

    backend = "piqp"
    eps_abs: float = 1e-8
    eps_rel: float = 1e-9
    max_iter: int = 250
    dense: bool = False
    eps_primal_inf: float = 1e-10
    eps_dual_inf: float = 1e-10
    eps_duality_gap_abs: float = 1e-8
    eps_duality_gap_rel: float = 1e-9
    time_limit: float = 0.0

    def check(self) -> None:
        positive(self, "eps_abs", "eps_rel", "max_iter", "eps_primal_inf", "eps_dual_inf",
                 "eps_duality_gap_abs", "eps_duality_gap_rel")
        positive(self, "time_limit", allow_zero=True)


#: :class:`PIQPSettings`' defaults as a table (the controller's ``solver.piqp``).
PIQP_DEFAULTS: dict[str, Any] = PIQPSettings().as_dict()


def status_map(piqp: Any) -> dict[Any, str]:
    """PIQP's statuses on the normalised ones.

    Parameters
    ----------
    piqp : module
        The imported ``piqp`` package (its status constants).

    Returns
    -------
    dict
        PIQP's statuses to names of :data:`~mpc_cueing.qp.base.STATUSES`; a status not in
        it is ``failed``.
    """
    return {piqp.PIQP_SOLVED: "solved", piqp.PIQP_MAX_ITER_REACHED: "max_iter",
            piqp.PIQP_PRIMAL_INFEASIBLE: "infeasible", piqp.PIQP_DUAL_INFEASIBLE: "infeasible"}


class PIQPSolver(QPSolver):
    """PIQP behind :class:`~mpc_cueing.qp.base.QPSolver` (see the module docstring).

    PIQP takes no warm start (the interior point starts from its own point).

    Parameters
    ----------
    settings : mapping or PIQPSettings, optional
        PIQP's settings and its KKT solver's choice (some of :class:`PIQPSettings`' fields;
        the rest at their defaults).

    Raises
    ------
    ValueError
        If a setting is unknown or out of range.
    """

    name = "piqp"

    def __init__(self, settings: Any = None) -> None:
        super().__init__(settings)
        self._st = PIQPSettings.from_mapping(self.settings)

    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        self._status = status_map(piqp)
        st = self._st.as_dict()
        self._dense = bool(st.pop("dense"))
        self._time_limit = float(st.pop("time_limit"))
        self._solver = piqp.DenseSolver() if self._dense else piqp.SparseSolver()
        self._solver.settings.verbose = False
        for k, v in st.items():
            setattr(self._solver.settings, k, v)
        self.m, self.n = np.shape(A)
        if self._dense:
            self._solver.setup(np.asfortranarray(P), np.asarray(q, float), None, None,
                               np.asfortranarray(A), self._inf(l), self._inf(u))
        else:
            self._pattern = SparsePattern(A != 0 if A_mask is None else A_mask)
            self._P_pattern = upper_pattern(P, P_mask)
            self._solver.setup(self._P_pattern.matrix(P), np.asarray(q, float), None, None,
                               self._pattern.matrix(A), self._inf(l), self._inf(u))
        self.y = np.zeros(self.m)

    def set_time_limit(self, seconds: float) -> None:
        """Mark a solve that took longer than a limit as ``time_limit``.

        PIQP is not interrupted: the limit is checked on the solve's measured time after it
        returns, so the caller learns that the answer came too late.

        Parameters
        ----------
        seconds : float
            The limit, s; 0 for none.
        """
        self._time_limit = float(seconds)

    @staticmethod
    def _inf(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, float).copy()
        v[v > 1e19] = np.inf
        v[v < -1e19] = -np.inf
        return v

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        kw: dict[str, Any] = {}
        if P is not None:
            kw["P"] = (np.asfortranarray(P) if self._dense else self._P_pattern.matrix(P))
        if q is not None:
            kw["c"] = np.asarray(q, float)
        if l is not None:
            kw["h_l"] = self._inf(l)
        if u is not None:
            kw["h_u"] = self._inf(u)
        if A is not None:
            kw["G"] = (np.asfortranarray(A) if self._dense else self._pattern.matrix(A))
        if kw:
            self._solver.update(**kw)

    def solve(self) -> QPResult:
        t0 = time.perf_counter()
        st = self._solver.solve()
        dt = time.perf_counter() - t0
        status = self._status.get(st, "failed")
        if self._time_limit and dt > self._time_limit and status == "solved":
            status = "time_limit"
        res = self._solver.result
        x: np.ndarray | None = np.array(res.x)
        if not np.all(np.isfinite(x)):
            x, status = None, "failed"
        # the row duals in OSQP's sign convention (positive on an active upper bound), for
        # warm starting another solver from this solution
        self.y = np.array(res.z_u) - np.array(res.z_l)
        return QPResult(x, status, int(res.info.iter), dt, self.y)
