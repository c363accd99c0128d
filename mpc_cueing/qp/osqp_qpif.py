"""OSQP 1.x (ADMM) behind :class:`~mpc_cueing.qp.base.QPSolver`, optionally finished exactly
by DAQP from the active set OSQP has found.

OSQP is cheap per iteration where its KKT factorisation is sparse (it follows the problem's
structure; the condensed MPC's rows fill their causal triangle, so there it is not), but at
the tolerances a control step can afford its first move is a few tenths of a per cent of its
limit off the exact one. With ``finish = "daqp"`` a solve
has two stages: OSQP runs to the coarse tolerance ``coarse_eps`` (at most
``coarse_max_iter`` iterations), then DAQP (:mod:`~mpc_cueing.qp.daqp_qpif`) starts from
OSQP's active set and ends on the exact solution, usually in a few active-set steps. Only when
DAQP fails does OSQP go on, warm, to ``eps_abs`` / ``eps_rel`` within the same ``max_iter``,
and DAQP is tried once more.

The first stage is there for its active set, not its accuracy, and its cost is what the
settings trim: a tolerance loose enough, checked every iteration, to stop after one or two
iterations of a warm receding-horizon solve; a cap that bounds the worst step (DAQP finishes
from wherever OSQP stopped); and the constraint matrix's changes handed to OSQP only when its
guesses show that its copy has drifted (``A_refresh_iter``), since each one refactors OSQP's
KKT matrix while DAQP takes it for the price of a copy. A refresh that falls due in a solve
whose update brought a new ``A`` or ``P`` waits for the next solve (one at most): the step
that pays for the new rows (their whitening, DAQP's update) does not also pay for the
refactorisation, the sum of the two being what made the worst steps. The per-step calls go
to OSQP's compiled solver directly (the Python wrapper's update and solve copy more than a
step needs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp

from .base import BackendSettings, QPResult, QPSolver, SparsePattern, positive, upper_pattern
from .daqp_qpif import FINISH_SETTINGS, DAQPSolver

#: OSQP's infinity: bounds beyond it are no bounds (the C interface takes them as they are)
OSQP_INFTY = float(osqp.constant("OSQP_INFTY"))
#: multipliers below this fraction of the largest are zeros (of the finish's active set)
Y_ZERO = 1e-9

__all__ = ["OSQPSolver", "OSQPSettings", "OSQP_DEFAULTS", "status_map", "osqp_inside"]

#: the settings that are this interface's, not OSQP's
_OWN = ("coarse_eps", "coarse_max_iter", "coarse_check_termination",
        "coarse_adaptive_rho_interval", "A_refresh_iter", "finish", "finish_soft_slacks")


@dataclass
class OSQPSettings(BackendSettings):
    """OSQP's settings (its own names) and the two stages'.

    Attributes
    ----------
    eps_abs, eps_rel : float
        The tight tolerance: of a one-stage solve, and of the second stage.
    max_iter : int
        Iterations of both stages together: the bound of the worst solve.
    coarse_max_iter : int
        Iterations of the first stage at most (0: ``max_iter``). DAQP finishes from wherever
        the first stage stopped, so a cap bounds the worst step's ADMM work without losing
        exactness; the second stage, if DAQP fails, has the rest of ``max_iter``.
    coarse_check_termination : int
        The first stage's ``check_termination`` (the tight solves keep ``check_termination``):
        a warm first stage often meets ``coarse_eps`` after its first iteration, and a check
        costs less than the iterations it saves.
    coarse_adaptive_rho_interval : int
        ``adaptive_rho_interval`` of a two-stage solver (OSQP fixes it at setup, so it holds
        for a second stage and an export too): a first stage that does not stop at its first
        check gets a rho of its own soon.
    A_refresh_iter : int
        With the finish: a change of ``A`` goes to DAQP at once but to OSQP (a refactorisation
        of its KKT matrix) only when a finish took more than this many DAQP iterations, a sign
        that the first stage's active set has drifted, and before any second stage (0: at
        once). The first stage only guesses the active set, and a guess from the rows of a few
        relinearisations ago is as good; the answer is DAQP's, on the current ``A``.
    coarse_eps : float
        The first stage's tolerance (0: one stage). Loose, because DAQP only needs OSQP's
        active set, not its accuracy.
    finish : str
        ``"daqp"``: finish each solve exactly from OSQP's active set (two stages);
        ``"none"``: OSQP's answer as it is.
    finish_soft_slacks : bool
        The finish's DAQP takes the problem's pure slack variables as its soft rows
        (:class:`~mpc_cueing.qp.daqp_qpif.DAQPSolver`'s ``soft_slacks``): the same optimum
        with fewer variables.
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
    coarse_max_iter: int = 20
    coarse_check_termination: int = 1
    coarse_adaptive_rho_interval: int = 5
    A_refresh_iter: int = 3
    coarse_eps: float = 0.5
    finish: str = "daqp"
    finish_soft_slacks: bool = False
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
        positive(self, "coarse_eps", "coarse_max_iter", "A_refresh_iter", "time_limit",
                 "scaling", "adaptive_rho_interval", "check_termination",
                 "coarse_check_termination", "coarse_adaptive_rho_interval", allow_zero=True)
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


def _check(code: int, what: str) -> None:
    """Raise on an error code of OSQP's C interface."""
    if code:
        raise ValueError(f"osqp: {what} failed (OSQP error {code})")


@dataclass
class _Run:
    """One OSQP run: its iterate and OSQP's info (iterations, rho updates, times)."""

    x: np.ndarray
    y: np.ndarray
    info: Any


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
        self._tight = {"eps_abs": st.eps_abs, "eps_rel": st.eps_rel, "max_iter": st.max_iter,
                       "check_termination": st.check_termination}
        self._tight_max = max(st.eps_abs, st.eps_rel)
        self._two_stage = st.finish == "daqp" and st.coarse_eps > self._tight_max
        cap = min(st.coarse_max_iter or st.max_iter, st.max_iter)
        self._coarse = {"eps_abs": st.coarse_eps, "eps_rel": st.coarse_eps, "max_iter": cap,
                        "check_termination": st.coarse_check_termination}
        if self._two_stage:
            kw.update(self._coarse, adaptive_rho_interval=st.coarse_adaptive_rho_interval)
        self._pattern = SparsePattern(A != 0 if A_mask is None else A_mask)
        self._P_pattern = upper_pattern(P, P_mask)
        self._Ax = self._pattern.values(np.asarray(A, float))
        self._Px = self._P_pattern.values(np.asarray(P, float))
        self._solver = osqp.OSQP()
        self._solver.setup(self._P_pattern.matrix(P), np.asarray(q, float),
                           self._pattern.matrix(A), np.asarray(l, float), np.asarray(u, float),
                           verbose=False, **kw)
        # the compiled solver itself: the per-step calls skip the Python wrapper, whose
        # update clips the bounds into new arrays and whose solve copies every info field
        self._ext = self._solver._solver
        self._status = status_map(osqp)
        self._l = np.clip(np.array(l, dtype=float), -OSQP_INFTY, OSQP_INFTY)
        self._u = np.clip(np.array(u, dtype=float), -OSQP_INFTY, OSQP_INFTY)
        self.finisher: Any = None
        if st.finish == "daqp":
            # the explicit slack problem at DAQP's former tolerance unless asked otherwise
            self.finisher = DAQPSolver({**FINISH_SETTINGS, "soft_slacks": st.finish_soft_slacks})
            self.finisher.setup(P, q, A, l, u)
        self.info: Any = None
        self._A_pending = False
        # whether the update since the last solve brought a matrix (a due refresh then waits)
        self._fresh = self._deferred = False
        #: OSQP refactorisations since :meth:`setup` (each hand-over of ``A`` or ``P``)
        self.refactorisations = 0
        #: DAQP's iterations in the last finish that succeeded
        self.last_finish_iterations = 0
        # (one stage: OSQP's answer is the answer, so its A is always the latest)
        self._lazy = st.A_refresh_iter if self._two_stage else 0

    @property
    def constraint_pattern(self) -> SparsePattern:
        """The sparsity pattern of ``A`` OSQP holds (fixed at :meth:`setup`; the C export
        lays out its matrix updates on it)."""
        return self._pattern

    @property
    def native(self) -> Any:
        """The ``osqp.OSQP`` object behind this solver (for code generation; a change of its
        settings through it is undone by nothing here). With the finish, its ``A`` may lag
        the latest update (``A_refresh_iter``) until :meth:`tight_settings`."""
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
        ext = self._ext
        # (the ufuncs: np.clip's wrapper costs more than the clipping)
        if l is not None:
            np.maximum(l, -OSQP_INFTY, out=self._l)
        if u is not None:
            np.minimum(u, OSQP_INFTY, out=self._u)
        if q is not None or l is not None or u is not None:
            _check(ext.update_data_vec(None if q is None else np.asarray(q, float),
                                       None if l is None else self._l,
                                       None if u is None else self._u), "update_data_vec")
        if A is not None:
            self._pattern.values(A, out=self._Ax)
            self._A_pending = True
        self._fresh = self._fresh or A is not None or P is not None
        if P is not None or (self._A_pending and not self._lazy):
            self._push(P)
        if self.finisher is not None:
            self.finisher.update(q=q, l=l, u=u, A=A, P=P)

    def _push(self, P: np.ndarray | None = None) -> None:
        """Hand OSQP the new ``P`` (if given) and ``A`` (if one is pending): a refactorisation."""
        Ax, self._A_pending = (self._Ax if self._A_pending else None), False
        Px = None if P is None else self._P_pattern.values(P, out=self._Px)
        _check(self._ext.update_data_mat(Px, None, Ax, None), "update_data_mat")
        self.refactorisations += 1

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        self._ext.warm_start(np.asarray(x, float), None if y is None else np.asarray(y, float))

    def reset(self) -> None:
        n, m = self._P_pattern.shape[0], self._pattern.shape[0]
        if self._A_pending:
            self._push()
        self._ext.warm_start(np.zeros(n), np.zeros(m))
        self._ext.update_rho(self._st.rho)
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
        if self._A_pending:
            self._push()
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
        ext = self._ext
        ext.solve()
        info = ext.info
        sol = ext.solution
        r = _Run(sol.x, sol.y, info)
        return r, self._status.get(info.status_val, "failed")

    def _finish(self, r: Any) -> QPResult | None:
        """DAQP from OSQP's active set (row ``i`` at its upper bound when ``y_i > 0``, at its
        lower when ``y_i < 0``), or None when it fails."""
        x, y = r.x, r.y
        if x is None or y is None:
            return None
        ay = np.abs(y)
        top = ay.max()
        if not (top < np.inf and np.isfinite(x).all()):  # (a NaN fails the comparison)
            return None
        # ADMM's multiplier is nonzero exactly on the rows its projection put at a bound: its
        # signs are OSQP's active set (the zeros up to rounding, hence the tolerance)
        self.finisher.warm_start(x, np.where(ay > Y_ZERO * max(1.0, top), y, 0.0))
        fr = self.finisher.solve()
        self.last_finish_iterations = fr.iterations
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
        due = self._A_pending and self.last_finish_iterations > self._lazy
        # (a refresh waits one solve at most: updates with a matrix every step cannot starve it)
        if due and (not self._fresh or self._deferred):
            self._push()
        self._deferred, self._fresh = due and self._A_pending, False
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
                if self._A_pending:
                    self._push()
                self._solver.update_settings(**{**self._tight, "max_iter": left})
                try:
                    r, status = self._one()
                finally:
                    self._solver.update_settings(**self._coarse)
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
            self._ext.warm_start(done.x, done.y)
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
