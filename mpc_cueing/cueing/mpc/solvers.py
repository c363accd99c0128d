"""The QP solvers the MPC step calls: the base QP's and, when there is one, the hold QP's.

Both are made from ``solver`` (:class:`~mpc_cueing.cueing.mpc.settings.SolverSettings`):
the backend, whitened and with the PIQP rescue when those are on
(:func:`~.qp.make_solver`), set up on the problem's QP with the constraint matrix the
controller relinearises, and given the solve's time budget (PIQP takes none). The two share
the constraint rows; they differ in the cost's weights.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ...qp import QPSolver, osqp_inside
from .problem import MPCProblem
from .qp import make_solver

__all__ = ["SolverPair"]


class SolverPair:
    """The base QP's solver and the hold QP's (None without a hold QP).

    Parameters
    ----------
    problem : MPCProblem
        The problem (its QPs, bounds at rest and whitening; its settings' ``solver`` table).
    A : ndarray, shape (m, n)
        The constraint matrix both are set up with (the controller's copy, rows scaled to
        their limits).

    Attributes
    ----------
    backend : str
        ``solver.backend``.
    max_time : float
        The time budget of a solve, s (0: none).
    preview : QPSolver
        The base QP's solver.
    hold : QPSolver or None
        The hold QP's solver.
    cores : dict
        ``"preview"`` / ``"hold"`` -> the two-stage OSQP inside that solver's wrappers, for
        the diagnostics' counts (only the solvers that solve in two stages).
    """

    def __init__(self, problem: MPCProblem, A: np.ndarray) -> None:
        pb = problem
        s = pb.settings.solver
        self.backend = s.backend
        self.max_time = float(s.max_time_ms) * 1e-3
        # the rescue re-solves OSQP's capped solves with PIQP (no use behind PIQP itself)
        rescue = (dict(s.rescue_settings)
                  if s.rescue == "piqp" and self.backend == "osqp" else None)
        backend_settings = getattr(s, self.backend)
        qp = pb.qp
        self.preview: QPSolver = make_solver(self.backend, backend_settings, pb.whiten, rescue)
        self.preview.setup(qp.P, np.zeros(qp.n), A, pb.lower, pb.upper,
                           A_mask=qp.A_mask, P_mask=qp.P_mask)
        self.hold: QPSolver | None = None
        if pb.qp_hold is not None:
            self.hold = make_solver(self.backend, backend_settings, pb.whiten, rescue)
            self.hold.setup(pb.qp_hold.P, np.zeros(qp.n), A, pb.lower, pb.upper,
                            A_mask=qp.A_mask, P_mask=pb.qp_hold.P_mask)
        for solver in (self.preview, self.hold):
            if solver is not None and self.backend != "piqp":
                solver.set_time_limit(self.max_time)
        cores = {"preview": osqp_inside(self.preview), "hold": osqp_inside(self.hold)}
        self.cores: dict[str, Any] = {k: c for k, c in cores.items()
                                      if c is not None and c.two_stage}

    def _mode(self, mode: str) -> str:
        if mode not in ("preview", "hold"):
            raise ValueError(f"mode must be 'preview' or 'hold', got {mode!r}")
        return "hold" if mode == "hold" and self.hold is not None else "preview"

    def get(self, mode: str) -> QPSolver:
        """The solver of ``mode``.

        Parameters
        ----------
        mode : {"preview", "hold"}
            ``hold`` without a hold QP: the base QP's solver.

        Returns
        -------
        QPSolver
        """
        solver = self.hold if self._mode(mode) == "hold" else self.preview
        assert solver is not None
        return solver

    def wrap(self, mode: str, wrap: Callable[[QPSolver], QPSolver]) -> QPSolver:
        """Put ``wrap(solver)`` in the place of the solver of ``mode``.

        Parameters
        ----------
        mode : {"preview", "hold"}
            As for :meth:`get`.
        wrap : callable
            ``wrap(solver) -> QPSolver``.

        Returns
        -------
        QPSolver
            The wrapper, now the one :meth:`get` gives.
        """
        new = wrap(self.get(mode))
        if self._mode(mode) == "hold":
            self.hold = new
        else:
            self.preview = new
        return new

    def core(self, mode: str) -> Any:
        """The two-stage OSQP solver of ``mode``, or None when that QP is not solved in two
        stages.

        Parameters
        ----------
        mode : {"preview", "hold"}
            As for :meth:`get` (anything but ``hold``: the base QP's).

        Returns
        -------
        OSQPSolver or None
        """
        return self.cores.get("hold" if mode == "hold" and self.hold is not None
                              else "preview")

    def rescue_counts(self) -> tuple[int, int]:
        """The PIQP rescues of both solvers: (attempted, failed)."""
        solvers = [x for x in (self.preview, self.hold) if x is not None]
        return (sum(getattr(x, "rescues", 0) for x in solvers),
                sum(getattr(x, "rescue_failures", 0) for x in solvers))
