"""The outcome of a tuning (:class:`TuneResult`): the best parameters, their harness-verified
scores and limit use, the search's record, and the tuned-gains export document it becomes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..constants import CHANNELS
from ..cueing.base import platform_fingerprint
from ..platforms.base import Platform
from ..tuned.document import export_document

__all__ = ["TuneResult"]


@dataclass
class TuneResult:
    """The outcome of :func:`tune`.

    Attributes
    ----------
    algorithm : str
        Registry name of the algorithm tuned.
    platform : str
        Name of the platform tuned for.
    perception : str
        Name of the perception model.
    dt : float
        Control step, s.
    scenarios : list of str
        The training set (names, with the duration used when sliced).
    parameters : dict
        The best parameters, complete (the algorithm's full table, SI).
    searched : dict
        The searched keys with their bounds.
    objective : float
        The best objective (mean weighted score, harness-verified).
    score : float
        Mean over the scenarios of the metrics' ``score``.
    scores : dict
        Per-scenario ``score``.
    weighted : dict
        Per-scenario weighted score.
    feasible : bool
        Zero violations (and zero clamps unless allowed) in the verifying harness runs.
    violations, clamps : int
        Limit violations and safety-layer clamps in those runs.
    peak_use : dict
        Peak use of every limit over the scenarios (1 = at the limit).
    active_limits : list of str
        Limits with peak use >= :data:`ACTIVE_THRESHOLD`.
    start : dict
        ``{"parameters", "objective", "score", "feasible"}`` of the start point.
    defaults : dict
        Same for the algorithm's default parameters.
    weights : list of float
        Channel weights of the score (f_x, ..., omega_z).
    nfev, nit : int
        Objective evaluations and generations of the optimiser.
    wall_time_s : float
        Wall time of the whole tuning, s.
    evaluation_time_s : float
        Wall time of one evaluation (all scenarios) measured before the search.
    settings : dict
        seed, popsize, maxiter, workers, fast.
    message : str
        The optimiser's message.
    platform_object : Platform, optional
        The platform itself (``platform`` holds its name), for exports that need its
        geometry; not shown in the repr.
    """

    algorithm: str
    platform: str
    perception: str
    dt: float
    scenarios: list[str]
    parameters: dict[str, Any]
    searched: dict[str, Any]
    objective: float
    score: float
    scores: dict[str, float]
    weighted: dict[str, float]
    feasible: bool
    violations: int
    clamps: int
    peak_use: dict[str, float]
    active_limits: list[str]
    start: dict[str, Any]
    defaults: dict[str, Any]
    weights: list[float]
    nfev: int
    nit: int
    wall_time_s: float
    evaluation_time_s: float
    settings: dict[str, Any]
    message: str = ""
    platform_object: Platform | None = field(default=None, repr=False)

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = [f"{self.algorithm} on {self.platform} ({self.perception}, dt {self.dt} s), "
                 f"{len(self.scenarios)} scenario(s): objective {self.objective:.4f}, "
                 f"score {self.score:.4f} (start {self.start['score']:.4f}, defaults "
                 f"{self.defaults['score']:.4f}), feasible {self.feasible} "
                 f"({self.violations} violations, {self.clamps} clamps)"]
        for n, s in self.scores.items():
            lines.append(f"  {n:24s} score {s:.4f}  weighted {self.weighted[n]:.4f}")
        lines.append("  active limits: " + (", ".join(
            f"{k} {self.peak_use[k]:.3f}" for k in self.active_limits) or "none"))
        lines.append(f"  {self.nfev} evaluations, {self.nit} generations, "
                     f"{self.wall_time_s:.1f} s (one evaluation {self.evaluation_time_s:.3f} s)")
        return "\n".join(lines)

    def to_document(self) -> dict[str, Any]:
        """The tuned-gains export document (``mpc_cueing/CONVENTIONS.md``), see
        :func:`mpc_cueing.tuned.document.export_document`."""
        return export_document(
            self.algorithm, self.parameters, platform=self.platform,
            perception=self.perception, dt=self.dt, scenarios=self.scenarios,
            score=self.score, scores=self.scores,
            tuning={"objective": self.objective, "weighted_scores": self.weighted,
                    "weights": dict(zip(CHANNELS, self.weights, strict=True)),
                    "feasible": self.feasible, "violations": self.violations,
                    "clamps": self.clamps, "peak_use": self.peak_use,
                    "active_limits": self.active_limits,
                    "start_score": self.start["score"], "default_score": self.defaults["score"],
                    "nfev": self.nfev, "generations": self.nit,
                    "wall_time_s": self.wall_time_s,
                    "evaluation_time_s": self.evaluation_time_s,
                    "searched": self.searched, **self.settings},
            extra=({"platform_fingerprint": platform_fingerprint(self.platform_object)}
                   if self.platform_object is not None else None))
