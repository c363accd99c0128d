"""The first-move check of the MPC: its applied accelerations against the exact solution of
the same QP (used by ``benchmarks/mpc_speed.py`` and the tests)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..qp import PIQPSolver

__all__ = ["FirstMoveCheck", "REFERENCE_SETTINGS"]

#: PIQP settings of the reference. PIQP stops on its residuals *and* its duality gap; with the
#: soft rows' large penalties next to the inputs' unit weights, a gap of 1e-12 still left
#: the reference's first move 1e-5 of a_max from the exact active-set solution on a few
#: lane-change QPs, where these settings agree with it to 1e-6 (``benchmarks/README.md``).
REFERENCE_SETTINGS = {"eps_abs": 1e-11, "eps_rel": 1e-12, "eps_duality_gap_abs": 1e-13,
                      "eps_duality_gap_rel": 1e-14, "max_iter": 400}


class FirstMoveCheck:
    """Every ``every`` solves, solve the MPC's current QP with a tight PIQP and record the
    first-move error in units of the acceleration limit. Both of the controller's solvers
    are watched (the base QP and, in ``hold`` mode, the held-preview QP), each against a
    reference of its own that follows the same ``q``, ``l``, ``u``, ``A`` and ``P`` updates.
    The time the references take is kept per solve (``wall_ms``, ``cpu_ms``) so that the step
    times can be reported without it.

    Parameters
    ----------
    alg : MPCCueing
        A freshly built controller (its solvers are wrapped in place).
    every : int
        Check every ``every``-th solve (1: all).
    """

    def __init__(self, alg: Any, every: int) -> None:
        self.alg, self.every = alg, every
        self.errors: list[float] = []
        #: (solve index, status, iterations) of each checked solve, as ``errors``
        self.solves: list[tuple[int, str, int]] = []
        self.ref_fail = 0
        self.wall_ms: list[float] = []
        self.cpu_ms: list[float] = []
        self._k = 0
        l0, u0 = alg.qp.bounds(np.zeros(2 * alg.model.nd))
        for qp, solver in ((alg.qp, alg._solver), (alg.qp_hold, alg._solver_hold)):
            if qp is not None and solver is not None:
                self._wrap(qp, solver, np.clip(l0, -1e30, 1e30), np.clip(u0, -1e30, 1e30))

    def _wrap(self, qp: Any, solver: Any, l0: np.ndarray, u0: np.ndarray) -> None:
        ref = PIQPSolver(REFERENCE_SETTINGS)
        ref.setup(qp.P, np.zeros(qp.n), self.alg._A, l0, u0, A_mask=qp.A_mask,
                  P_mask=qp.P_mask)
        inner_update, inner_solve = solver.update, solver.solve
        last: dict[str, Any] = {}

        def update(q: Any = None, l: Any = None, u: Any = None, A: Any = None,
                   P: Any = None) -> None:
            last.update(q=q, l=l, u=u)
            t0, c0 = time.perf_counter(), time.thread_time()
            # matrices are passed on at once (the reference must not miss a change)
            if A is not None or P is not None:
                ref.update(A=A, P=P)
            self._spent = [(time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3]
            inner_update(q=q, l=l, u=u, A=A, P=P)

        def solve() -> Any:
            res = inner_solve()
            self._k += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            # the moves the controller may apply: a capped or failed solve falls back instead
            usable = res.ok and (res.status in ("solved", "rescued")
                                 or getattr(self.alg, "_accept_inaccurate", True))
            if self._k % self.every == 0 and usable:
                ref.update(**last)
                r = ref.solve()
                if r.status == "solved" and r.x is not None:
                    nd = self.alg.model.nd
                    self.errors.append(float(np.max(np.abs(res.x[:nd] - r.x[:nd]))))
                    self.solves.append((self._k, res.status, res.iterations))
                else:
                    self.ref_fail += 1
            spent = getattr(self, "_spent", [0.0, 0.0])
            self.wall_ms.append(spent[0] + (time.perf_counter() - t0) * 1e3)
            self.cpu_ms.append(spent[1] + (time.thread_time() - c0) * 1e3)
            self._spent = [0.0, 0.0]
            return res

        solver.update = update
        solver.solve = solve
