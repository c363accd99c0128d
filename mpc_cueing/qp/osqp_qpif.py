"""OSQP 1.x (ADMM) behind :class:`~mpc_cueing.qp.base.QPSolver`, optionally finished exactly
by DAQP from the active set OSQP has found.

OSQP is cheap per iteration and sparse (its factorisation follows the problem's structure:
long horizons, many blocks), but at the tolerances a control step can afford its first move
is a few tenths of a per cent of its limit off the exact one. With ``finish = "daqp"`` a solve
has two stages: OSQP runs to the coarse tolerance ``coarse_eps``, then DAQP
(:mod:`~mpc_cueing.qp.daqp_qpif`) starts from OSQP's active set and ends on the exact
solution, usually in a few active-set steps. Only when DAQP fails does OSQP go on, warm, to
``eps_abs`` / ``eps_rel`` within the same ``max_iter``, and DAQP is tried once more.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp

from .base import BackendSettings, QPResult, QPSolver, SparsePattern, positive, upper_pattern
from .daqp_qpif import FINISH_SETTINGS, DAQPSolver

__all__ = ["OSQPSolver", "OSQPSettings", "OSQP_DEFAULTS", "status_map", "osqp_inside"]

#: the settings that are this interface's, not OSQP's
_OWN = ("coarse_eps", "finish")


@dataclass
class OSQPSettings(BackendSettings):
    """OSQP's settings (its own names) and the two stages'.

    Attributes
    ----------
    eps_abs, eps_rel : float
        The tight tolerance: of a one-stage solve, and of the second stage.
    max_iter : int
        Iterations of both stages together: the bound of the worst solve.
    coarse_eps : float
        The first stage's tolerance (0: one stage). Loose, because DAQP only needs OSQP's
        active set, not its accuracy.
    finish : str
        ``"daqp"``: finish each solve exactly from OSQP's active set (two stages);
        ``"none"``: OSQP's answer as it is.
    time_limit : float
        Wall-clock limit of a solve, s (0: none): OSQP's own, checked every iteration.
    rho, sigma, alpha : float
        OSQP's ADMM penalty parameter, regularisation and relaxation factor.
    scaling, adaptive_rho_interval, check_termination : int
        OSQP's scaling iterations, rho update interval and termination check interval.
        ``adaptive_rho_interval`` 10 re-estimates rho often enough for a solve of tens of
        iterations.
    adaptive_rho, polishing, warm_starting : bool
        OSQP's. ``polishing`` stays off (its criterion is smaller residuals, not the
        optimality conditions; the DAQP finish is exact).
    """

    backend = "osqp"
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 100
    coarse_eps: float = 5e-3
    finish: str = "daqp"
    time_limit: float = 0.0
    rho: float = 0.1
    sigma: float = 1e-6
    alpha: float = 1.6
    scaling: int = 10
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 10
    check_termination: int = 5
    polishing: bool = False
    warm_starting: bool = True

    def check(self) -> None:
        positive(self, "eps_abs", "eps_rel", "max_iter", "rho", "sigma", "alpha")
        positive(self, "coarse_eps", "time_limit", "scaling", "adaptive_rho_interval",
                 "check_termination", allow_zero=True)
        if self.finish not in ("daqp", "none"):
            raise ValueError(f"osqp: finish must be 'daqp' or 'none', got {self.finish!r}")


#: :class:`OSQPSettings`' defaults as a table (the controller's ``solver.osqp``).
OSQP_DEFAULTS: dict[str, Any] = OSQPSettings().as_dict()


def status_map(osqp: Any) -> dict[Any, str]:
    """OSQP's statuses on the normalised ones.

    Parameters
    ----------
    osqp : module
        The imported ``osqp`` package (its ``SolverStatus`` enum).

    Returns
    -------
    dict
        OSQP's status values to names of :data:`~mpc_cueing.qp.base.STATUSES`; a status not
        in it is ``failed``.
    """
    S = osqp.SolverStatus
    return {S.OSQP_SOLVED: "solved", S.OSQP_SOLVED_INACCURATE: "solved_inaccurate",
            S.OSQP_MAX_ITER_REACHED: "max_iter", S.OSQP_TIME_LIMIT_REACHED: "time_limit",
            S.OSQP_PRIMAL_INFEASIBLE: "infeasible",
            S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: "infeasible",
            S.OSQP_DUAL_INFEASIBLE: "infeasible",
            S.OSQP_DUAL_INFEASIBLE_INACCURATE: "infeasible"}


class OSQPSolver(QPSolver):
    """OSQP 1.x behind :class:`~mpc_cueing.qp.base.QPSolver` (see the module docstring).

    A finished answer is ``solved``, whatever OSQP's status; an unfinished one has OSQP's
    status at the tight tolerance, or, when the iterations ran out at the coarse one,
    ``solved_inaccurate`` if that was within ten times the tight tolerance (OSQP's own
    meaning of the word) and ``max_iter`` if not.

    Parameters
    ----------
    settings : mapping or OSQPSettings, optional
        OSQP's and the two stages' settings (some of :class:`OSQPSettings`' fields; the rest
        at their defaults).

    Raises
    ------
    ValueError
        If a setting is unknown or out of range.
    """

    name = "osqp"
    #: fewest iterations worth starting the second stage with
    MIN_SECOND_STAGE = 10

    def __init__(self, settings: Any = None) -> None:
        super().__init__(settings)
        self._st = OSQPSettings.from_mapping(self.settings)
        #: the stages of the last solve (1 or 2) and whether DAQP finished it
        self.stages, self.finished = 0, False

    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        st = self._st
        kw = {k: v for k, v in st.as_dict().items() if k not in _OWN}
        if not kw["time_limit"]:
            del kw["time_limit"]
        self._max_iter = st.max_iter
        self._tight = {"eps_abs": st.eps_abs, "eps_rel": st.eps_rel}
        self._tight_max = max(st.eps_abs, st.eps_rel)
        self._two_stage = st.finish == "daqp" and st.coarse_eps > self._tight_max
        self._coarse = {"eps_abs": st.coarse_eps, "eps_rel": st.coarse_eps}
        if self._two_stage:
            kw.update(self._coarse)
        self._pattern = SparsePattern(A != 0 if A_mask is None else A_mask)
        self._P_pattern = upper_pattern(P, P_mask)
        self._Ax = self._pattern.values(np.asarray(A, float))
        self._Px = self._P_pattern.values(np.asarray(P, float))
        self._solver = osqp.OSQP()
        self._solver.setup(self._P_pattern.matrix(P), np.asarray(q, float),
                           self._pattern.matrix(A), np.asarray(l, float), np.asarray(u, float),
                           verbose=False, **kw)
        self._status = status_map(osqp)
        self._l = np.array(l, dtype=float)
        self._u = np.array(u, dtype=float)
        self.finisher: Any = None
        if st.finish == "daqp":
            self.finisher = DAQPSolver(FINISH_SETTINGS)
            self.finisher.setup(P, q, A, l, u)
        self.info: Any = None

    @property
    def constraint_pattern(self) -> SparsePattern:
        """The sparsity pattern of ``A`` OSQP holds (fixed at :meth:`setup`; the C export
        lays out its matrix updates on it)."""
        return self._pattern

    @property
    def native(self) -> Any:
        """The ``osqp.OSQP`` object behind this solver (for code generation; a change of its
        settings through it is undone by nothing here)."""
        return self._solver

    @property
    def initial_rho(self) -> float:
        """The ADMM step ``rho`` a :meth:`reset` puts back (OSQP adapts it during solves)."""
        return float(self._st.rho)

    @property
    def two_stage(self) -> bool:
        """Whether solves run in two stages (see the module docstring)."""
        return self._two_stage

    def set_time_limit(self, seconds: float) -> None:
        self._st.time_limit = float(seconds)
        self._solver.update_settings(time_limit=float(seconds) if seconds else 1e10)
        if self.finisher is not None:
            self.finisher.set_time_limit(seconds)

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        kw: dict[str, Any] = {}
        if q is not None:
            kw["q"] = q
        if l is not None:
            kw["l"] = l
            np.copyto(self._l, l)
        if u is not None:
            kw["u"] = u
            np.copyto(self._u, u)
        if A is not None:
            kw["Ax"] = self._pattern.values(A, out=self._Ax)
        if P is not None:
            kw["Px"] = self._P_pattern.values(P, out=self._Px)
        if kw:
            self._solver.update(**kw)
        if self.finisher is not None:
            self.finisher.update(q=q, l=l, u=u, A=A, P=P)

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        if y is None:
            self._solver.warm_start(x=x)
        else:
            self._solver.warm_start(x=x, y=y)

    def reset(self) -> None:
        n, m = self._P_pattern.shape[0], self._pattern.shape[0]
        self._solver.warm_start(x=np.zeros(n), y=np.zeros(m))
        self._solver.update_settings(rho=self._st.rho)
        if self.finisher is not None:
            self.finisher.reset()

    def tight_settings(self) -> dict[str, Any]:
        """Put the solver at its tight tolerance, in one stage (for a check or a reference).

        Returns
        -------
        dict
            What :meth:`restore_settings` needs to undo it (empty for a one-stage solver).
        """
        if not self._two_stage:
            return {}
        self._solver.update_settings(**self._tight)
        return dict(self._coarse)

    def restore_settings(self, saved: dict[str, Any]) -> None:
        """Undo :meth:`tight_settings`.

        Parameters
        ----------
        saved : dict
            What :meth:`tight_settings` returned.
        """
        if saved:
            self._solver.update_settings(**saved)

    def _one(self) -> tuple[Any, str]:
        r = self._solver.solve(raise_error=False)
        return r, self._status.get(r.info.status_val, "failed")

    def _finish(self, r: Any) -> QPResult | None:
        """DAQP from OSQP's active set (row ``i`` at its lower bound when ``A_i x - l_i <
        -y_i``, at its upper when ``u_i - A_i x < y_i``), or None when it fails."""
        x, y = r.x, r.y
        if x is None or y is None or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            return None
        x, y = np.asarray(x), np.asarray(y)
        z = self.finisher.A @ x
        guess = np.where(z - self._l < -y, -1.0, np.where(self._u - z < y, 1.0, 0.0))
        self.finisher.warm_start(x, guess)
        fr = self.finisher.solve()
        if fr.status != "solved" or fr.x is None:
            return None
        return fr

    def _short(self, status: str) -> str:
        """The status, at the tight tolerance, of an unfinished first stage that has no
        iterations left to go on with."""
        if status == "solved" and self._coarse["eps_abs"] <= 10 * self._tight_max:
            return "solved_inaccurate"  # OSQP's meaning: within ten times the tolerance
        return "max_iter" if status in ("solved", "solved_inaccurate") else status

    def solve(self) -> QPResult:
        r, status = self._one()
        iters, t = int(r.info.iter), float(r.info.solve_time)
        self.stages, self.finished = 1, False
        done = None
        if self._two_stage and status not in ("infeasible", "time_limit"):
            left = self._max_iter - iters
            go_on = left >= self.MIN_SECOND_STAGE
            done = self._finish(r)
            if done is None and not go_on:
                status = self._short(status)
            elif done is None:
                self._solver.update_settings(**self._tight, max_iter=left)
                try:
                    r, status = self._one()
                finally:
                    self._solver.update_settings(**self._coarse, max_iter=self._max_iter)
                iters += int(r.info.iter)
                t += float(r.info.solve_time)
                self.stages = 2
                if status not in ("infeasible", "time_limit"):
                    done = self._finish(r)
        #: OSQP's info of the last solve (of its last stage: iterations, rho updates, times)
        self.info = r.info
        if done is not None:
            self.finished = True
            assert done.x is not None
            # the next solve starts from the exact pair, not from the coarse iterate
            self._solver.warm_start(x=done.x, y=done.y)
            return QPResult(np.array(done.x), "solved", iters, t + done.solve_time, done.y)
        x = None
        if r.x is not None and np.all(np.isfinite(r.x)):
            x = np.array(r.x)
        y = None if r.y is None else np.array(r.y)
        return QPResult(x, status if x is not None or status != "solved" else "failed",
                        iters, t, y)


def osqp_inside(solver: Any) -> OSQPSolver | None:
    """The OSQP solver inside a chain of wrappers (rescue, whitening), or None.

    Parameters
    ----------
    solver : QPSolver or None
        A solver, or a wrapper holding one as ``first`` or ``inner``.
    """
    while not isinstance(solver, OSQPSolver):
        solver = getattr(solver, "first", None) or getattr(solver, "inner", None)
        if solver is None:
            return None
    return solver
