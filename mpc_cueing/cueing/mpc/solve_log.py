"""The MPC controller's counters and per-solve records, what its ``diagnostics()`` reports.

The counters say how often each path of the step was taken (solves, hold solves, fallbacks,
projected moves, rejected answers, ...); the per-solve records (iterations, wall and thread CPU
time of each solve) are kept in typed arrays, so that a long run keeps no Python object per
step.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from ...qp import QPResult

__all__ = ["SolveLog"]

#: The counters, in the order ``diagnostics()`` reports them (``status``: solves per status).
COUNTERS = ("steps", "solves", "hold_solves", "hold_predictions", "status",
            "fallback_shifted_plan", "fallback_washout", "projected_moves",
            "yaw_relinearisations", "certified", "second_stages", "solver_failures",
            "solver_exceptions", "rejected_answers", "time_limit_hits")


class SolveLog:
    """One run's counters and per-solve records.

    Attributes
    ----------
    counts : dict
        Every name of :data:`COUNTERS` -> its count (``status``: a dict status -> solves),
        incremented by the step.
    iterations : array of int
        The iterations of each solve.
    solve_ms, cpu_ms : array of float
        Each solve's wall-clock and thread CPU time, ms (the backend's call, the answer check
        included).
    """

    def __init__(self) -> None:
        self.counts: dict[str, Any] = {k: {} if k == "status" else 0 for k in COUNTERS}
        self.iterations = array("l")
        self.solve_ms = array("d")
        self.cpu_ms = array("d")

    def record(self, res: QPResult, wall_ms: float, cpu_ms: float) -> None:
        """Count a solve and keep its record.

        Parameters
        ----------
        res : QPResult
            Its outcome as the step takes it (a rejected answer as failed).
        wall_ms, cpu_ms : float
            Its wall-clock and thread CPU time, ms.
        """
        c = self.counts
        c["solves"] += 1
        c["time_limit_hits"] += res.status == "time_limit"
        st = c["status"]
        st[res.status] = st.get(res.status, 0) + 1
        self.iterations.append(res.iterations)
        self.solve_ms.append(wall_ms)
        self.cpu_ms.append(cpu_ms)

    def counters(self) -> dict[str, Any]:
        """A copy of the counters.

        Returns
        -------
        dict
            As :attr:`counts` (``status`` copied too).
        """
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.counts.items()}

    def timings(self) -> dict[str, dict[str, float]]:
        """The statistics of the per-solve records (empty before the first solve).

        Returns
        -------
        dict
            ``iterations`` (median, p99, max, mean), ``qp_ms`` and ``qp_cpu_ms`` (median,
            p99, max; ms).
        """
        it = np.asarray(self.iterations, dtype=float)
        if not it.size:
            return {}
        ms = np.asarray(self.solve_ms, dtype=float)
        cpu = np.asarray(self.cpu_ms, dtype=float)
        return {"iterations": {"median": float(np.median(it)),
                               "p99": float(np.percentile(it, 99)),
                               "max": float(it.max()), "mean": float(it.mean())},
                "qp_ms": {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
                          "max": float(ms.max())},
                "qp_cpu_ms": {"median": float(np.median(cpu)),
                              "p99": float(np.percentile(cpu, 99)), "max": float(cpu.max())}}
