"""The MPC's quadratic program and the solvers behind one small interface.

Problem form (every backend)::

    minimise    1/2 x' P x + q' x
    subject to  l <= A x <= u

built once (``setup``); per step only ``q``, ``l``, ``u`` and the values of ``A`` (same
sparsity) change (``update``). Backends:

``osqp``
    OSQP 1.x (ADMM, the toolkit's primary solver): vector updates keep the factorisation;
    ``Ax`` updates refactor numerically with the symbolic factorisation kept. Warm started
    from the previous solution. Behind the whitened solver
    (:class:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver`) a solve has two stages: a coarse
    tolerance, then the exact solution on OSQP's active set, certified by the optimality
    conditions, or the tight tolerance where that fails (:class:`OSQPSolver`).
``piqp``
    PIQP (proximal interior point; sparse KKT by default, ``dense = true`` for the dense
    one): the second backend and, at tight tolerances, the exact reference the tests and the
    benchmark compare against.

Both return a :class:`QPResult` with a normalised status string (``solved``,
``solved_inaccurate``, ``max_iter``, ``time_limit``, ``infeasible``, ``failed``).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from .model import at_yaw

__all__ = ["QPResult", "QPSolver", "OSQPSolver", "PIQPSolver", "make_solver", "SparsePattern",
           "OSQP_DEFAULTS", "PIQP_DEFAULTS"]

#: OSQP settings chosen by measurement on the hexapod / Reid & Nahon problem (replayed QP
#: sequences of the lane-change, the slalom and the lap, against a PIQP reference at 1e-9).
#:
#: ``coarse_eps`` (not an OSQP setting; 0 turns it off): the two-stage solve of
#: :class:`OSQPSolver` behind a solver that can certify a solution (the whitened one,
#: :meth:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver.polish`). Each solve first runs to
#: this looser tolerance; the active set OSQP has found, corrected by a few dual active-set
#: steps where it is wrong, then gives the exact solution by small linear solves, checked
#: against every constraint and the signs of the multipliers.
#: Only when that check fails does OSQP go on, warm, to ``eps_abs`` / ``eps_rel``, within
#: the same ``max_iter`` in all. Closed loop on the hexapod (lap ``hold``, slalom
#: ``oracle``, city ``hold``, bumpy road ``oracle``): the check passed on 99.6-100 % of the
#: solves at 3e-3, 5e-3 and 1e-2 alike, with the same scores to four digits; 5e-3 took the
#: median iterations from 60 / 80 (one stage at 1e-4) to 15 / 20 and the first moves to
#: within 0.3 % of a_max of PIQP at 1e-9 (the worst had been 2.0 / 0.7 %). Per-step CPU,
#: minimum of three interleaved runs: slalom ``oracle`` median 1.75 ms (one stage at 1e-4)
#: -> 1.41 (3e-3) -> 1.23 (5e-3) -> 1.09 (1e-2); 1e-2 sent twice as many solves to the
#: second stage and raised the 99th percentile (4.4 -> 5.8 ms). OSQP's own polishing
#: (``polishing``) succeeded on only 3 solves in 4 at 1e-3 (its criterion is smaller
#: residuals, not the optimality conditions), and the ones it failed were up to 5 % of a_max
#: off in a closed-loop lap.
#:
#: eps 1e-4 keeps an unpolished first move within about 1 % of a_max at the median and p99
#: (1e-5 doubled the iterations for little gain; 5e-4 without polishing halved them on the
#: lap, but a closed-loop lap then had first moves 11 % off); adaptive rho re-estimated every
#: 10 iterations (fewer tail iterations than 25 or OSQP's time-based default); OSQP's scaling
#: 10 (4 saved 10-25 % of the iterations but doubled the lap's worst first-move error). The
#: iteration cap bounds the worst step (about 27 us per iteration on the default
#: 270-variable whitened problem): 200, against 300 before, took the worst CPU step over the
#: lap and slalom runs from 12.7 to 10.8 ms for the same scores (one stage). With the two
#: stages the worst step is a solve whose polish fails at ``coarse_eps`` and which goes on
#: to the cap: the slalom ``oracle``'s, per-step minimum of three interleaved runs, was 9.2 /
#: 7.6 / 6.5 ms at a cap of 200 / 180 / 160, with the same scores and every solve still
#: ``solved`` at 160 (lap, slalom, city, step steer). With the dual active-set polish (which
#: certifies from a worse guess) and the 3 s, 16-block horizon: 100, with the same scores,
#: first moves (lap and slalom, both modes) and every solve ``solved``; slalom ``oracle``
#: worst step 9.7 ms at 160, 7.7 at 120 and 7.0 at 90 (per-step minimum of three runs).
#: Since the polish may take 60 steps at the first chance
#: (:attr:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver.POLISH_STEPS_FIRST`), the second
#: stage is rare (none in the fourteen runs of ``benchmarks/results/mpc_speed.md``) and the
#: cap is a backstop. A capped solve reports ``max_iter`` or ``solved_inaccurate``; the
#: controller falls back or applies it (``solver.accept_inaccurate``), or has PIQP solve it
#: (``solver.rescue``).
OSQP_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 100, "polishing": False, "coarse_eps": 5e-3,
    "adaptive_rho": True, "adaptive_rho_interval": 10, "check_termination": 5,
    "scaling": 10, "rho": 0.1, "sigma": 1e-6, "alpha": 1.6, "time_limit": 0.0,
    "warm_starting": True,
}
#: PIQP settings (tight: the reference). The infeasibility tolerances: at PIQP 0.7's default
#: of 1e-4 it declared primal infeasible, after about 9 iterations, 63 of the 400 closed-loop
#: QPs of a lane change (3 s horizon; the soft rows' slack penalty puts 2e6 on the Hessian's
#: diagonal next to 1), every one of them feasible (OSQP at 1e-9; HiGHS); at 1e-10 it solved
#: all 400 (its cost scaling, ``preconditioner_scale_cost``, moved the failures to others).
PIQP_DEFAULTS: dict[str, Any] = {"eps_abs": 1e-8, "eps_rel": 1e-9, "max_iter": 250,
                                 "dense": False, "eps_primal_inf": 1e-10,
                                 "eps_dual_inf": 1e-10}


@dataclass
class QPResult:
    """Outcome of one solve.

    Attributes
    ----------
    x : ndarray or None
        Primal solution (None when the solver returned nothing usable).
    status : str
        ``solved``, ``solved_inaccurate``, ``max_iter``, ``time_limit``, ``infeasible``,
        ``failed``, or ``rescued`` (stopped short and solved again by a second solver,
        :mod:`~mpc_cueing.cueing.mpc.rescue`).
    iterations : int
    solve_time : float
        Solver-reported time, s.
    """

    x: np.ndarray | None
    status: str
    iterations: int
    solve_time: float

    @property
    def ok(self) -> bool:
        """Whether the solution may be applied (solved, or solved to the inaccurate
        tolerance)."""
        return self.x is not None and self.status in ("solved", "solved_inaccurate",
                                                      "rescued")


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
        counts = np.bincount(cols, minlength=mask.shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def values(self, dense: np.ndarray) -> np.ndarray:
        """The CSC data of ``dense`` on the pattern."""
        return np.ascontiguousarray(dense[self.rows, self.cols])

    def matrix(self, dense: np.ndarray) -> sp.csc_matrix:
        """``dense`` as a CSC matrix with exactly this pattern."""
        return sp.csc_matrix((self.values(dense), self.rows.astype(np.int64), self.indptr),
                             shape=self.shape)


class QPSolver(ABC):
    """The small interface the controller talks to.

    Parameters
    ----------
    settings : dict
        Backend settings (merged over the backend's defaults).
    """

    name: str = ""

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        self.settings = dict(settings or {})

    @abstractmethod
    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        """Build the solver for dense ``P`` (symmetric), ``A`` with the structure ``A_mask``
        (default: the nonzeros of ``A``) and ``P`` with the upper-triangular structure
        ``P_mask`` (default: the nonzeros of ``P``'s upper triangle)."""

    @abstractmethod
    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        """Change the vectors, and the values of ``A`` and ``P`` (dense, on the setup's
        structures)."""

    @abstractmethod
    def solve(self) -> QPResult:
        """Solve the current problem (warm started where the backend can)."""

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:  # noqa: B027
        """Start the next solve from ``x`` (and duals ``y``) where supported."""


class OSQPSolver(QPSolver):
    """OSQP 1.x behind :class:`QPSolver` (see the module docstring).

    Two-stage solves: when ``coarse_eps`` (:data:`OSQP_DEFAULTS`) is looser than ``eps_abs``
    / ``eps_rel`` and a ``polisher`` is set (a callable ``(x, y, last) -> x or None`` that
    returns the exact solution of the current problem from an approximate primal-dual pair,
    or None when it cannot certify one; ``last``: OSQP will not go on), OSQP first runs to
    ``coarse_eps`` and the polisher is tried. When it fails, OSQP goes on from where it
    stopped to the tight tolerance, with the iterations left of ``max_iter``, and the
    polisher is tried again. A certified solution is ``solved``, whatever OSQP's
    status; otherwise the status is the tight tolerance's: OSQP's own at the tight
    tolerance, or, when the iterations ran out at a looser one, ``solved_inaccurate`` if that
    was within ten times the tight tolerance (OSQP's own meaning of the word) and
    ``max_iter`` if not. Without a polisher the solve is OSQP's, at the tight tolerance.
    """

    name = "osqp"
    #: fewest iterations worth starting the second stage with
    MIN_SECOND_STAGE = 10

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        #: see the class docstring; set before ``setup``
        self.polisher: Any = None
        #: the stages of the last solve (1 or 2) and whether its answer was certified
        self.stages, self.polished = 0, False

    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        import osqp

        self._osqp = osqp
        st = {**OSQP_DEFAULTS, **self.settings}
        coarse = st.pop("coarse_eps")
        if not isinstance(coarse, (int, float)) or not (math.isfinite(coarse) and coarse >= 0):
            raise ValueError(f"osqp: coarse_eps must be a number >= 0 (0 = one stage), got "
                             f"{coarse!r}")
        self._max_iter = int(st["max_iter"])
        self._tight = {"eps_abs": st["eps_abs"], "eps_rel": st["eps_rel"]}
        self._two_stage = (self.polisher is not None
                           and coarse > max(st["eps_abs"], st["eps_rel"]))
        self._coarse = {"eps_abs": float(coarse), "eps_rel": float(coarse)}
        self._tight_max = max(st["eps_abs"], st["eps_rel"])
        if self._two_stage:
            st.update(self._coarse)
        self._pattern = SparsePattern(A != 0 if A_mask is None else A_mask)
        self._P_pattern = _upper_pattern(P, P_mask)
        self._solver = osqp.OSQP()
        kw = {k: v for k, v in st.items() if not (k == "time_limit" and not v)}
        self._solver.setup(self._P_pattern.matrix(P), np.asarray(q, float),
                           self._pattern.matrix(A),
                           np.asarray(l, float), np.asarray(u, float), verbose=False, **kw)
        S = osqp.SolverStatus
        self._status = {
            S.OSQP_SOLVED: "solved", S.OSQP_SOLVED_INACCURATE: "solved_inaccurate",
            S.OSQP_MAX_ITER_REACHED: "max_iter", S.OSQP_TIME_LIMIT_REACHED: "time_limit",
            S.OSQP_PRIMAL_INFEASIBLE: "infeasible",
            S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: "infeasible",
            S.OSQP_DUAL_INFEASIBLE: "infeasible", S.OSQP_DUAL_INFEASIBLE_INACCURATE: "infeasible",
        }

    @property
    def two_stage(self) -> bool:
        """Whether solves run in two stages (see the class docstring)."""
        return self._two_stage

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        kw: dict[str, Any] = {}
        if q is not None:
            kw["q"] = q
        if l is not None:
            kw["l"] = l
        if u is not None:
            kw["u"] = u
        if A is not None:
            kw["Ax"] = self._pattern.values(A)
        if P is not None:
            kw["Px"] = self._P_pattern.values(P)
        if kw:
            self._solver.update(**kw)

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        if y is None:
            self._solver.warm_start(x=x)
        else:
            self._solver.warm_start(x=x, y=y)

    def tight_settings(self) -> dict[str, Any]:
        """Put the solver at its tight tolerance, one stage (for the C export, which has no
        polisher), and return what :meth:`restore_settings` needs to undo it."""
        if not self._two_stage:
            return {}
        self._solver.update_settings(**self._tight)
        return dict(self._coarse)

    def restore_settings(self, saved: dict[str, Any]) -> None:
        """Undo :meth:`tight_settings`."""
        if saved:
            self._solver.update_settings(**saved)

    def _one(self) -> tuple[Any, str]:
        r = self._solver.solve(raise_error=False)
        return r, self._status.get(r.info.status_val, "failed")

    def _polish(self, r: Any, last: bool) -> np.ndarray | None:
        if r.x is None or r.y is None or not (np.all(np.isfinite(r.x))
                                              and np.all(np.isfinite(r.y))):
            return None
        return self.polisher(np.asarray(r.x), np.asarray(r.y), last)

    def _short(self, status: str) -> str:
        """The status, at the tight tolerance, of an uncertified first stage that has no
        iterations left to go on with."""
        if status == "solved" and self._coarse["eps_abs"] <= 10 * self._tight_max:
            return "solved_inaccurate"  # OSQP's meaning: within ten times the tolerance
        return "max_iter" if status in ("solved", "solved_inaccurate") else status

    def solve(self) -> QPResult:
        r, status = self._one()
        iters, t = int(r.info.iter), float(r.info.solve_time)
        self.stages, self.polished = 1, False
        x_pol = None
        if self._two_stage and status != "infeasible":
            left = self._max_iter - iters
            go_on = left >= self.MIN_SECOND_STAGE
            x_pol = self._polish(r, last=not go_on)
            if x_pol is None and not go_on:
                status = self._short(status)
            elif x_pol is None:
                # a tolerance between the coarse and the tight one changed nothing measurable:
                # the solves whose polish fails at 5e-3 take OSQP 130-190 iterations to 7e-4
                self._solver.update_settings(**self._tight, max_iter=left)
                try:
                    r, status = self._one()
                finally:
                    self._solver.update_settings(**self._coarse, max_iter=self._max_iter)
                iters += int(r.info.iter)
                t += float(r.info.solve_time)
                self.stages = 2
                if status != "infeasible":
                    x_pol = self._polish(r, last=True)
        #: OSQP's info of the last solve (of its last stage: iterations, rho updates, times)
        self.info = r.info
        if x_pol is not None:
            self.polished = True
            return QPResult(np.array(x_pol), "solved", iters, t)
        x = None
        if r.x is not None and np.all(np.isfinite(r.x)):
            x = np.array(r.x)
        return QPResult(x, status, iters, t)


class PIQPSolver(QPSolver):
    """PIQP (proximal interior point; sparse KKT, or dense with ``dense = true``) behind
    :class:`QPSolver`."""

    name = "piqp"

    def setup(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
              A_mask: np.ndarray | None = None, P_mask: np.ndarray | None = None) -> None:
        import piqp

        self._piqp = piqp
        st = {**PIQP_DEFAULTS, **self.settings}
        self._dense = bool(st.pop("dense"))
        self._solver = piqp.DenseSolver() if self._dense else piqp.SparseSolver()
        self._solver.settings.verbose = False
        for k, v in st.items():
            setattr(self._solver.settings, k, v)
        if self._dense:
            self._solver.setup(np.asfortranarray(P), np.asarray(q, float), None, None,
                               np.asfortranarray(A), self._inf(l), self._inf(u))
        else:
            self._pattern = SparsePattern(A != 0 if A_mask is None else A_mask)
            self._P_pattern = _upper_pattern(P, P_mask)
            self._solver.setup(self._P_pattern.matrix(P), np.asarray(q, float), None, None,
                               self._pattern.matrix(A),
                               self._inf(l), self._inf(u))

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
        piqp = self._piqp
        status = {piqp.PIQP_SOLVED: "solved", piqp.PIQP_MAX_ITER_REACHED: "max_iter",
                  piqp.PIQP_PRIMAL_INFEASIBLE: "infeasible",
                  piqp.PIQP_DUAL_INFEASIBLE: "infeasible"}.get(st, "failed")
        res = self._solver.result
        x = np.array(res.x)
        if not np.all(np.isfinite(x)):
            x = None
        # the row duals in OSQP's sign convention (positive on an active upper bound), for
        # warm starting a first-order solver from this solution
        self.y = np.array(res.z_u) - np.array(res.z_l)
        return QPResult(x, status, int(res.info.iter), dt)


def _upper_pattern(P: np.ndarray, P_mask: np.ndarray | None) -> SparsePattern:
    """The upper-triangular structure of ``P``: ``P_mask``'s, else ``P``'s nonzeros (the
    diagonal always: a proximal or ADMM solver may add to it)."""
    mask = (np.asarray(P) != 0) if P_mask is None else np.asarray(P_mask, dtype=bool)
    mask = np.triu(mask) | np.eye(mask.shape[0], dtype=bool)
    return SparsePattern(mask)


_BACKENDS: dict[str, type[QPSolver]] = {"osqp": OSQPSolver, "piqp": PIQPSolver}


def make_solver(backend: str, settings: dict[str, Any] | None = None,
                whiten: int = 0, rescue: dict[str, Any] | None = None) -> QPSolver:
    """A solver by name (``osqp`` or ``piqp``); with ``whiten > 0``, one that solves the
    problem with its first ``whiten`` variables whitened
    (:class:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver`); with ``rescue`` (PIQP settings
    over :data:`~mpc_cueing.cueing.mpc.rescue.RESCUE_DEFAULTS`), one whose solves that stop
    short are solved again by PIQP (:class:`~mpc_cueing.cueing.mpc.rescue.RescuedSolver`)."""
    try:
        solver = _BACKENDS[backend](settings)
    except KeyError:
        raise ValueError(f"unknown QP backend {backend!r}; expected one of "
                         f"{', '.join(_BACKENDS)}") from None
    if whiten:
        from .whiten import WhitenedSolver

        solver = WhitenedSolver(solver, whiten)
    if rescue is not None:
        from .rescue import RESCUE_DEFAULTS, RescuedSolver

        solver = RescuedSolver(solver, PIQPSolver({**RESCUE_DEFAULTS, **rescue}))
    return solver


# ---------------------------------------------------------------------- the condensed QP
@dataclass
class _RowGroup:
    """Rows of one kind: name, row range, whether they carry a slack."""

    name: str
    start: int
    stop: int
    soft: bool


class CondensedQP:
    """The cueing QP, condensed in the move-blocked accelerations, assembled once.

    Decision variables ``x = (U~, delta)``: the block accelerations scaled by each DOF's
    acceleration limit (``U = a_max U~``, so the input box is ``|U~| <= 1``), then one slack per
    soft constraint row (in units of that row's limit).

    Cost (see :class:`~mpc_cueing.cueing.mpc.controller.MPCCueing` for the weights)::

        sum_i dt [ e_i' We e_i + s_i' Ws s_i + a_i' Wa a_i ]       perceived error, washout, effort
        + sum_b  (U_b - U_{b-1})' Wj (U_b - U_{b-1}) / dt_b       jerk (U_{-1}: the achieved acc.)
        + s_{H-1}' Wt s_{H-1}                                     terminal cost
        + rho sum delta^2 (+ rho_terminal on the terminal rows)   soft constraints

    Constraints, at the ``points`` (sample indices of the horizon):
    input box (hard); DOF position with a braking look-ahead (``p + c v`` inside the limits,
    ``c = dt + v_max / (2 a_max)``: a linear inner bound of the safety layer's braking rule, so
    the platform can always stop) and velocity (soft, optional tilt-rate bound on roll and
    pitch velocity); actuator lengths (with the same look-ahead on the legs) and speeds
    through the platform Jacobian linearised about the predicted plan (soft; bounds updated
    every step, slopes every ``relinearise_every`` steps); terminal set: at rest (velocity 0)
    inside the position limits at the last sample (soft, heavier). Soft rows read
    ``l <= a' U~ + delta <= u``.

    Parameters
    ----------
    model : PredictionModel
    lifted : LiftedModel
    platform : Platform
    config : dict
        ``weights``, ``constraints`` tables of the controller's parameters (validated there).
    perceived_thresholds : ndarray, shape (6,)
        Threshold of each perceived channel (SI): the error unit of the cost.
    """

    def __init__(self, model: Any, lifted: Any, platform: Any, config: dict[str, Any],
                 perceived_thresholds: np.ndarray) -> None:
        self.model, self.lifted, self.platform = model, lifted, platform
        w, c = config["weights"], config["constraints"]
        dt = model.dt
        nd, nz = model.nd, model.nz
        ns = 2 * nd
        H, nb = lifted.H, lifted.nb
        nu = nb * nd
        self.nd, self.nz, self.ns, self.H, self.nb, self.nu = nd, nz, ns, H, nb, nu
        dofs = model.dofs
        lim = platform.limits
        pos = lim.position[dofs].astype(float)
        # the model is linearised about level: an unlimited tilt gets the model's domain as
        # its (soft) limit, or the plan tilts to where the linear model mistakes the force
        tilt_domain = float(c.get("model_tilt_limit") or np.inf)
        for j, d in enumerate(dofs):
            if d in (3, 4):
                pos[j] = np.where(np.isfinite(pos[j]), pos[j],
                                  np.array([-tilt_domain, tilt_domain]))
        vmax = lim.velocity[dofs].astype(float)
        amax = lim.acceleration[dofs].astype(float)
        half = 0.5 * (pos[:, 1] - pos[:, 0])
        self.pos_scale = np.where(np.isfinite(half) & (half > 0), half, 1.0)
        self.vel_scale = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0)
        self.acc_scale = np.where(np.isfinite(amax) & (amax > 0), amax, 1.0)
        sa = np.tile(self.acc_scale, nb)  # U = sa * U~
        self.sa = sa
        # ---------------- cost on U~
        thr = np.asarray(perceived_thresholds, float)
        We = np.asarray(w["perceived"], float) / thr ** 2
        self._Wev = (perceived_discount(w.get("perceived_decay_time", 0.0), H, dt)
                     * We[None, :]).ravel() * dt
        # the perceived-error terms depend on the yaw the model is linearised about
        # (PredictionModel.linearisation): P_e, Q_s_e and Q_z, Q_r, kept apart from the rest
        self.yaw = 0.0
        self._Xi, self._Psi = lifted.Xi, lifted.Psi.reshape(H * 6, nz)
        if lifted.yaw_parts is not None:
            parts = lifted.yaw_parts
            self._Q_zr_parts = [self._linear_terms(parts[2 * k + 1]) for k in range(3)]
            # P_e and Q_s_e are bilinear in the lifted outputs, whose yaw dependence is
            # X0 + cos X_c + sin X_s: their nine products, so that a relinearisation costs a
            # few additions (the (nu, 6H) x (6H, nu) product took 3 ms inside a control step)
            Ges = [parts[2 * k + 1].reshape(H * 6, nu) * sa for k in range(3)]
            Phis = [parts[2 * k].reshape(H * 6, ns) for k in range(3)]
            GWs = [(g * self._Wev[:, None]).T for g in Ges]
            self._P_e_parts = [[gw @ g for g in Ges] for gw in GWs]
            self._Qs_e_parts = [[gw @ ph for ph in Phis] for gw in GWs]
        P_e, Qs_e, Q_z, Q_r = self._perception_terms(lifted.Phi_e, lifted.Gam_e)
        P = np.zeros((nu, nu))
        self.Q_s = np.zeros((nu, ns))
        ws = np.concatenate([_per_dof(w["position"], dofs) / self.pos_scale ** 2,
                             _per_dof(w["velocity"], dofs) / self.vel_scale ** 2])
        Gs = lifted.Gam_s.reshape(H * ns, nu) * sa
        Wsv = np.tile(ws, H) * dt
        P += Gs.T @ (Gs * Wsv[:, None])
        self.Q_s += (Gs * Wsv[:, None]).T @ lifted.Phi_s.reshape(H * ns, ns)
        wt = np.concatenate([_per_dof(w["terminal_position"], dofs) / self.pos_scale ** 2,
                             _per_dof(w["terminal_velocity"], dofs) / self.vel_scale ** 2])
        GT = lifted.Gam_s[-1] * sa
        P += GT.T @ (GT * wt[:, None])
        self.Q_s += (GT * wt[:, None]).T @ lifted.Phi_s[-1]
        wa = _per_dof(w["acceleration"], dofs) / self.acc_scale ** 2
        blen = np.asarray(lifted.blocks, float)
        P += np.diag(np.repeat(blen * dt, nd) * np.tile(wa, nb) * sa ** 2)
        # jerk: (U_b - U_{b-1}) / dt_b, weight wj / amax^2 (jerk in a_max per second)
        wj = _per_dof(w["jerk"], dofs) / self.acc_scale ** 2
        Dm = np.zeros((nu, nu))
        dtb = np.empty(nb)
        for b in range(nb):
            Dm[b * nd:(b + 1) * nd, b * nd:(b + 1) * nd] = np.eye(nd)
            if b:
                Dm[b * nd:(b + 1) * nd, (b - 1) * nd:b * nd] = -np.eye(nd)
            dtb[b] = dt if b == 0 else 0.5 * (blen[b] + blen[b - 1]) * dt
        Wj = np.repeat(1.0 / dtb, nd) * np.tile(wj, nb)
        Dm = Dm * sa
        P += Dm.T @ (Dm * Wj[:, None])
        # the first difference is against the achieved acceleration a_prev: q += -Dm0' Wj a_prev
        self.Q_a = -(Dm[:nd].T * Wj[:nd])  # (nu, nd)
        P = 0.5 * (P + P.T)
        self._P_rest, self._Qs_rest = P, self.Q_s
        P = P + 0.5 * (P_e + P_e.T)
        self.Q_s = self.Q_s + Qs_e
        self.Q_z, self.Q_r = Q_z, Q_r
        # braking look-ahead: p + c v stays inside the limits, c = dt + v_max / (2 a_max), a
        # linear inner bound of the safety layer's braking rule v dt + v^2 / (2 a_max) <= d
        self.brake_time = np.where(np.isfinite(amax) & np.isfinite(vmax),
                                   dt + self.vel_scale / (2 * self.acc_scale), 0.0)
        # ---------------- constraint points
        self.points = _constraint_points(lifted, int(c["points"]))
        pts = self.points
        npt = pts.size
        margin = float(c["margin"])
        rows: list[_RowGroup] = []
        A_blocks: list[np.ndarray] = []
        L: list[np.ndarray] = []
        U: list[np.ndarray] = []
        F: list[np.ndarray] = []  # bound offset per s0: l = L - F s0
        Gs3 = lifted.Gam_s * sa  # (H, ns, nu)

        def add(name: str, a: Any, lo: Any, hi: Any, f: Any, soft: bool) -> None:
            """Append one group of rows: A z in [lo - f s0, hi - f s0]."""
            start = sum(len(b) for b in L)
            a, lo = np.asarray(a, dtype=float), np.asarray(lo, dtype=float)
            rows.append(_RowGroup(name, start, start + lo.shape[0], soft))
            A_blocks.append(a)
            L.append(lo)
            U.append(np.asarray(hi, dtype=float))
            F.append(np.asarray(f, dtype=float))

        # input box, hard
        inf_a = ~np.isfinite(np.tile(amax, nb))
        add("input", np.eye(nu), np.where(inf_a, -np.inf, -1.0), np.where(inf_a, np.inf, 1.0),
            np.zeros((nu, ns)), False)
        # DOF positions
        fin_p = np.isfinite(pos).all(axis=1)
        idx_p = np.flatnonzero(fin_p)
        if idx_p.size:
            a_rows, lo, hi, f_rows = [], [], [], []
            for i in pts:
                for j in idx_p:
                    R = self.pos_scale[j]
                    mg = margin * R
                    cb = self.brake_time[j]
                    a_rows.append((Gs3[i, j] + cb * Gs3[i, nd + j]) / R)
                    lo.append((pos[j, 0] + mg) / R)
                    hi.append((pos[j, 1] - mg) / R)
                    f_rows.append((lifted.Phi_s[i, j] + cb * lifted.Phi_s[i, nd + j]) / R)
            add("position", a_rows, lo, hi, f_rows, True)
        # DOF velocities (tilt-rate limit on roll and pitch if given)
        vlim = vmax.copy()
        tilt = c.get("tilt_rate_limit")
        if tilt is not None:
            for j, d in enumerate(dofs):
                if d in (3, 4):
                    vlim[j] = min(vlim[j], float(tilt))
        idx_v = np.flatnonzero(np.isfinite(vlim))
        if idx_v.size:
            a_rows, lo, hi, f_rows = [], [], [], []
            for i in pts:
                for j in idx_v:
                    S = self.vel_scale[j]
                    a_rows.append(Gs3[i, nd + j] / S)
                    lo.append(-vlim[j] * (1 - margin) / S)
                    hi.append(vlim[j] * (1 - margin) / S)
                    f_rows.append(lifted.Phi_s[i, nd + j] / S)
            add("velocity", a_rows, lo, hi, f_rows, True)
        # terminal set: at rest at the last sample (position limits are in the points)
        if c["terminal"] == "rest":
            i = H - 1
            a_rows = [Gs3[i, nd + j] / self.vel_scale[j] for j in range(nd)]
            f_rows = [lifted.Phi_s[i, nd + j] / self.vel_scale[j] for j in range(nd)]
            add("terminal", a_rows, np.zeros(nd), np.zeros(nd), f_rows, True)
        # actuators (values filled every step)
        act = platform.actuator_limits if c["actuators"] else None
        self.act = act
        if act is not None and act.n:
            na = act.n
            self.na = na
            n_len = npt * na
            for name in ("actuator_length", "actuator_speed"):
                add(name, np.zeros((n_len, nu)), np.zeros(n_len), np.zeros(n_len),
                    np.zeros((n_len, ns)), True)
            self.len_half = 0.5 * (act.max_length - act.min_length)
            self.len_lo = act.min_length + margin * self.len_half
            self.len_hi = act.max_length - margin * self.len_half
            self.spd = act.max_velocity * (1 - margin)
        else:
            self.na = 0
        self.groups = {g.name: g for g in rows}
        A_U = np.vstack(A_blocks)
        m = A_U.shape[0]
        soft_rows = np.concatenate([np.arange(g.start, g.stop) for g in rows if g.soft]
                                   ) if any(g.soft for g in rows) else np.zeros(0, int)
        n_soft = soft_rows.size
        self.n_soft = n_soft
        n = nu + n_soft
        self.n, self.m = n, m
        A = np.zeros((m, n))
        A[:, :nu] = A_U
        A[soft_rows, nu + np.arange(n_soft)] = 1.0
        self.A = A
        mask = A != 0
        # structural pattern of the actuator rows: every DOF of the blocks up to the point
        if self.na:
            last_block = lifted.block_of_sample[pts]
            for gname in ("actuator_length", "actuator_speed"):
                g = self.groups[gname]
                for k in range(pts.size):
                    r0 = g.start + k * self.na
                    mask[r0:r0 + self.na, :(last_block[k] + 1) * nd] = True
        self.A_mask = mask
        self.L0 = np.concatenate(L)
        self.U0 = np.concatenate(U)
        self.F = np.vstack(F)
        rho = float(c["soft_penalty"])
        soft_w = np.full(n_soft, rho)
        if "terminal" in self.groups:
            g = self.groups["terminal"]
            k0 = int(np.searchsorted(soft_rows, g.start))
            soft_w[k0:k0 + nd] = float(c["terminal_penalty"])
        self.P = np.zeros((n, n))
        self.P[:nu, :nu] = 2.0 * P
        self.P[nu:, nu:] = np.diag(2.0 * soft_w)
        self.Q_s, self.Q_z, self.Q_r, self.Q_a = (2.0 * self.Q_s, 2.0 * self.Q_z,
                                                  2.0 * self.Q_r, 2.0 * self.Q_a)
        # upper triangle of the input block and the slack diagonal: the structure P keeps when
        # the yaw linearisation moves (OSQP's Px updates need a fixed pattern)
        self.P_mask = np.zeros((n, n), dtype=bool)
        self.P_mask[:nu, :nu] = np.triu(np.ones((nu, nu), dtype=bool))
        self.P_mask[nu:, nu:] = np.eye(n_soft, dtype=bool)
        # actuator helpers
        act_lim = platform.actuator_limits if c["actuators"] else None
        if act_lim is not None and act_lim.n and np.all(np.isfinite(act_lim.max_acceleration)):
            self.act_brake_time = dt + float(np.max(act_lim.max_velocity
                                                    / (2 * act_lim.max_acceleration)))
        else:
            self.act_brake_time = 0.0
        # leg length rows use the braking look-ahead pose p + c v
        self._Gp_pts = Gs3[pts][:, :nd, :] + self.act_brake_time * Gs3[pts][:, nd:, :]
        self._Gv_pts = Gs3[pts][:, nd:, :]
        self._Gx_pts = Gs3[pts][:, :nd, :]
        self._Phi_x_pts = lifted.Phi_s[pts][:, :nd, :]
        self._Phi_p_pts = (lifted.Phi_s[pts][:, :nd, :]
                           + self.act_brake_time * lifted.Phi_s[pts][:, nd:, :])
        self._Phi_v_pts = lifted.Phi_s[pts][:, nd:, :]
        # the three predictions stacked, (3 npt nd, nu) and (3 npt nd, 2 nd): the controller
        # needs all three every step, and one product costs less than six small ones
        self._G_pred = np.concatenate([self._Gp_pts, self._Gx_pts, self._Gv_pts]
                                      ).reshape(-1, nu)
        self._Phi_pred = np.concatenate([self._Phi_p_pts, self._Phi_x_pts, self._Phi_v_pts]
                                        ).reshape(-1, 2 * nd)

    # ------------------------------------------------------------------ yaw linearisation
    def _linear_terms(self, Ge_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q_z``, ``Q_r`` (before the factor 2) of a lifted ``Gam_e``: linear in it."""
        Ge_w = (Ge_raw.reshape(self.H * 6, self.nu) * self.sa * self._Wev[:, None]).T
        return Ge_w @ self._Psi, -(Ge_w @ self._Xi)

    def _perception_terms(self, Phi_e: np.ndarray, Gam_e: np.ndarray
                          ) -> tuple[np.ndarray, ...]:
        """``P_e, Q_s_e, Q_z, Q_r`` (before the factor 2) of the perceived-error cost for the
        lifted outputs ``Phi_e``, ``Gam_e``; ``Q_z``, ``Q_r`` from the precomputed yaw parts
        when there are some (a product with the (6H, 6H) ``Xi`` is too slow for a step)."""
        H, nu = self.H, self.nu
        Ge = Gam_e.reshape(H * 6, nu) * self.sa
        Ge_w = (Ge * self._Wev[:, None]).T  # (nu, 6H)
        P_e = Ge_w @ Ge
        Qs_e = Ge_w @ Phi_e.reshape(H * 6, self.ns)
        if self.lifted.yaw_parts is None:
            Q_z, Q_r = Ge_w @ self._Psi, -(Ge_w @ self._Xi)
        else:
            Q_z, Q_r = at_yaw(tuple(self._Q_zr_parts), self.yaw)
        return P_e, Qs_e, Q_z, Q_r

    @property
    def yaw_dependent(self) -> bool:
        """Whether :meth:`set_yaw` can change the problem."""
        return self.lifted.yaw_parts is not None

    def set_yaw(self, yaw: float) -> None:
        """Relinearise the perceived-error cost about platform yaw ``yaw`` (rad): ``P`` (on
        :attr:`P_mask`), ``Q_s``, ``Q_z`` and ``Q_r`` change, the constraints do not (they are
        on the DOF coordinates). A no-op on a model without yaw dependence."""
        if not self.yaw_dependent:
            return
        self.yaw = float(yaw)
        w = (1.0, math.cos(self.yaw), math.sin(self.yaw))
        P_e = sum(w[i] * w[j] * self._P_e_parts[i][j] for i in range(3) for j in range(3))
        Qs_e = sum(w[i] * w[j] * self._Qs_e_parts[i][j] for i in range(3) for j in range(3))
        Q_z, Q_r = at_yaw(tuple(self._Q_zr_parts), self.yaw)
        nu = self.nu
        P = self._P_rest + 0.5 * (P_e + P_e.T)
        self.P[:nu, :nu] = 2.0 * P
        self.Q_s = 2.0 * (self._Qs_rest + Qs_e)
        self.Q_z, self.Q_r = 2.0 * Q_z, 2.0 * Q_r

    # ------------------------------------------------------------------ per step
    def linear_cost(self, s0: np.ndarray, dz: np.ndarray, r: np.ndarray,
                    a_prev: np.ndarray) -> np.ndarray:
        """``q`` for the initial platform state ``s0`` (2 nd), perception-state difference
        ``dz`` (simulator minus vehicle), reference deviation ``r`` (H * 6) and achieved
        acceleration ``a_prev`` (nd)."""
        q = np.zeros(self.n)
        q[:self.nu] = self.Q_s @ s0 + self.Q_z @ dz + self.Q_r @ r + self.Q_a @ a_prev
        return q

    def bounds(self, s0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``l, u`` of the fixed rows for ``s0`` (actuator rows are set by
        :meth:`actuator_rows`)."""
        off = self.F @ s0
        return self.L0 - off, self.U0 - off

    def actuator_rows(self, s0: np.ndarray, p_bar: np.ndarray, lengths: np.ndarray,
                      jac: np.ndarray | None, A: np.ndarray | None, l: np.ndarray,
                      u: np.ndarray, jac_speed: np.ndarray | None = None,
                      v_bar: np.ndarray | None = None) -> None:
        """Fill the actuator rows of ``l``, ``u`` (and of ``A`` when ``jac`` is given) in place.

        Lengths: the leg lengths at the braking look-ahead poses of the constraint points are
        linearised about the predicted look-ahead poses ``p_bar`` (npt, nd): ``l(p) = lengths
        + J (p - p_bar)`` with the exact ``lengths`` (npt, na) there and the Jacobians ``J``
        (npt, na, nd). A new ``jac`` rewrites the rows of ``A`` (a refactorisation in OSQP);
        with ``jac=None`` the last Jacobians are kept and only the bounds move (the exact
        lengths at the new prediction with the previous slope).

        Speeds: ``J_v v`` at the points, with ``J_v`` the Jacobians at the predicted poses
        themselves (not the look-ahead ones: the safety layer checks the speed where the legs
        are). ``jac_speed`` (npt, na, nd) is given every step, with the predicted DOF
        velocities ``v_bar`` (npt, nd): when ``jac`` is given too it becomes the rows' slope;
        otherwise the kept slope ``J_v`` is corrected to be exact at the prediction, ``J_v v +
        (jac_speed - J_v) v_bar``, so a stale slope errs only by ``(jac_speed - J_v)(v -
        v_bar)``. Without ``jac_speed`` the length Jacobians serve for the speeds too.
        """
        if not self.na:
            return
        gl, gv = self.groups["actuator_length"], self.groups["actuator_speed"]
        if jac is not None:
            self._jac = jac.copy()
            self._jac_v = (jac if jac_speed is None else jac_speed).copy()
            assert A is not None
            Jl = jac / self.len_half[None, :, None]
            A[gl.start:gl.stop, :self.nu] = np.einsum("kad,kdn->kan", Jl,
                                                      self._Gp_pts).reshape(-1, self.nu)
            Jv = self._jac_v / self.spd[None, :, None]
            A[gv.start:gv.stop, :self.nu] = np.einsum("kad,kdn->kan", Jv,
                                                      self._Gv_pts).reshape(-1, self.nu)
        J = self._jac
        pp = self._Phi_p_pts @ s0
        base = lengths + np.einsum("kad,kd->ka", J, pp - p_bar)
        l[gl.start:gl.stop] = ((self.len_lo - base) / self.len_half).ravel()
        u[gl.start:gl.stop] = ((self.len_hi - base) / self.len_half).ravel()
        Jv = self._jac_v
        vv = self._Phi_v_pts @ s0
        speed = np.einsum("kad,kd->ka", Jv, vv)
        if jac_speed is not None and v_bar is not None:  # (a zero correction on a new slope)
            speed = speed + np.einsum("kad,kd->ka", jac_speed - Jv, v_bar)
        sv = (speed / self.spd).ravel()
        l[gv.start:gv.stop] = -1.0 - sv
        u[gv.start:gv.stop] = 1.0 - sv

    def predicted(self, s0: np.ndarray, x: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`predicted_poses`, :meth:`predicted_positions` and
        :meth:`predicted_velocities` (each (npt, nd)) of the solution ``x`` in one
        product."""
        y = self._Phi_pred @ s0 + self._G_pred @ x[:self.nu]
        pd, px, vd = y.reshape(3, self.points.size, self.nd)
        return pd, px, vd

    def predicted_positions(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF poses (npt, nd) at the constraint points for the solution ``x`` (without the
        braking look-ahead of :meth:`predicted_poses`)."""
        return self.predicted(s0, x)[1]

    def predicted_velocities(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF velocities (npt, nd) at the constraint points for the solution ``x``."""
        return self.predicted(s0, x)[2]

    def predicted_poses(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF poses (npt, nd) at the constraint points for the solution ``x``, at the braking
        look-ahead (the leg-length rows' poses)."""
        return self.predicted(s0, x)[0]

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """Block accelerations (nb, nd), SI, of the solution ``x``."""
        return (x[:self.nu] * self.sa).reshape(self.nb, self.nd)


def perceived_discount(decay_time: Any, H: int, dt: float) -> np.ndarray:
    """Horizon-position weights (H, 6) of the perceived error: ``exp(-t_i / T_c)`` per channel
    (``decay_time``: a scalar or six values, s; 0 = no discount on that channel)."""
    tau = np.broadcast_to(np.asarray(decay_time, dtype=float), (6,))
    t = np.arange(H)[:, None] * dt
    with np.errstate(divide="ignore"):
        return np.where(tau > 0, np.exp(-t / np.where(tau > 0, tau, 1.0)), 1.0)


def _per_dof(value: Any, dofs: np.ndarray) -> np.ndarray:
    """A scalar or a 6-vector (x, y, z, roll, pitch, yaw) restricted to ``dofs``."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return np.full(dofs.size, float(v))
    return v[dofs]


def _constraint_points(lifted: Any, n_points: int) -> np.ndarray:
    """Sample indices where the state constraints are imposed: the applied sample (0), the
    ends of the blocks, then the midpoints of the first blocks while fewer than ``n_points``;
    with more block ends than ``n_points``, the ends thinned with a roughly geometric spacing
    (dense at the start, where the plan is applied). The last sample is always included."""
    ends = np.cumsum(lifted.blocks) - 1
    if ends.size > n_points:
        pick = np.unique(np.round(np.geomspace(1, ends.size, n_points)).astype(int) - 1)
        ends = ends[pick]
    pts = set(int(e) for e in ends) | {0, int(lifted.H - 1)}
    starts = np.concatenate([[0], np.cumsum(lifted.blocks)[:-1]])
    for s0, b in zip(starts, lifted.blocks, strict=True):
        if len(pts) >= n_points:
            break
        if b >= 4:
            pts.add(int(s0 + b // 2))
    return np.array(sorted(pts), dtype=int)
