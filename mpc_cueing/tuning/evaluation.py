"""One parameter set scored over the training scenarios: :class:`Evaluator` runs the algorithm
in closed loop on each scenario (the harness, or the exact batch path of
:mod:`mpc_cueing.tuning.fast`) and returns an :class:`Evaluation`: the objective the tuner
minimises (:mod:`mpc_cueing.tuning.engine` states it), feasibility, scores and limit use.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cueing import make_algorithm
from ..cueing.base import ConfigError, CueingAlgorithm
from ..harness import simulate
from ..metrics import score as metric_score
from ..perception.base import PerceptionModel
from ..platforms.base import Platform
from ..signals import Trajectory
from .fast import fast_path
from .scoring import INFEASIBLE, parse_weights, peak_use

__all__ = ["AlgorithmFactory", "Evaluation", "Evaluator"]

AlgorithmFactory = Callable[[Platform, float, PerceptionModel, dict[str, Any]], CueingAlgorithm]


@dataclass
class Evaluation:
    """One parameter set scored over the training scenarios.

    Attributes
    ----------
    objective : float
        What the optimiser minimises (see the module docstring).
    feasible : bool
        No violation (and no clamp, unless clamps are allowed) in any scenario.
    scores : dict
        Per scenario, the metrics' ``score`` (unweighted).
    weighted : dict
        Per scenario, the weighted score ``J_s``.
    violations, clamps : int
        Totals over the scenarios.
    channel_errors : dict
        Per scenario, the six channels' RMS perceived error in perceived thresholds.
    peak_use : dict
        Per limit, the peak use over the scenarios (filled by full evaluations).
    """

    objective: float
    feasible: bool
    scores: dict[str, float]
    weighted: dict[str, float]
    violations: int
    clamps: int
    channel_errors: dict[str, list[float]] = field(default_factory=dict)
    peak_use: dict[str, float] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """Mean of the per-scenario scores."""
        return float(np.mean(list(self.scores.values())))


class Evaluator:
    """Scores parameter sets of one algorithm on one platform over training scenarios.

    Parameters
    ----------
    algorithm : str
        Registered algorithm name (or any label when ``factory`` is given).
    platform : Platform
        The platform tuned for (its limits define feasibility).
    scenarios : sequence of Trajectory
        Uniformly sampled at the control step; their ``name`` labels the scores.
    perception : PerceptionModel
        Applied to vehicle and simulator alike (and given to the algorithm).
    weights : str, mapping or sequence, optional
        Channel weights (see :func:`parse_weights`).
    preview : {"oracle", "hold", "decay"}
        Preview mode of the harness (matters for the MPC only).
    actuator : str
        Actuator model of the harness.
    allow_clamps : bool
        Count a run with clamps (but no violation) as feasible.
    factory : callable, optional
        ``factory(platform, dt, perception, parameters) -> CueingAlgorithm``; default
        :func:`mpc_cueing.cueing.make_algorithm` by name.
    fast : bool, optional
        Use the exact batch path of :mod:`mpc_cueing.tuning.fast` when the algorithm has one
        (default: when available).
    constraints : sequence of Trajectory, optional
        More runs that must be feasible too but do not enter the score (e.g. the scenarios
        started mid-drive: :func:`mpc_cueing.tuning.offset_slices`), so that the tuned
        parameters are not feasible only for the exact training inputs.

    Raises
    ------
    ConfigError
        If there is no scenario, the scenarios or constraint runs have different sample
        times, the weights are bad, or ``fast`` is asked for where there is no fast path.
    """

    def __init__(self, algorithm: str, platform: Platform, scenarios: Sequence[Trajectory],
                 perception: PerceptionModel, *, weights: Any = None, preview: str = "hold",
                 actuator: str = "ideal", allow_clamps: bool = False,
                 factory: AlgorithmFactory | None = None, fast: bool | None = None,
                 constraints: Sequence[Trajectory] = ()) -> None:
        if not scenarios:
            raise ConfigError("tuning needs at least one scenario")
        self.algorithm = algorithm
        self.platform = platform
        self.scenarios = list(scenarios)
        dts = {round(s.dt, 12) for s in self.scenarios}
        if len(dts) != 1:
            raise ConfigError(f"training scenarios at different sample times {sorted(dts)}")
        self.dt = float(self.scenarios[0].dt)
        names = [s.name or f"scenario{i}" for i, s in enumerate(self.scenarios)]
        if len(set(names)) != len(names):
            names = [f"{n}#{i}" for i, n in enumerate(names)]
        self.names = names
        self.constraints = list(constraints)
        for c in self.constraints:
            if abs(c.dt - self.dt) > 1e-12:
                raise ConfigError(f"constraint run {c.name!r} at dt {c.dt}, not {self.dt}")
        self.perception = perception
        self.weights = parse_weights(weights)
        self.preview = preview
        self.actuator = actuator
        self.allow_clamps = bool(allow_clamps)
        self.factory = factory
        self._thr = np.asarray(perception.perceived_thresholds, dtype=float)
        self._perceived_ref = [perception.perceive(s) for s in self.scenarios]
        self._fast = None
        if fast is not False and factory is None and actuator == "ideal" and not allow_clamps:
            self._fast = fast_path(algorithm, platform)
        if fast and self._fast is None:
            raise ConfigError(f"no fast evaluation path for {algorithm!r} with the "
                              f"{actuator!r} actuator model")
        self.n_evaluations = 0
        self.n_fast = 0

    # ------------------------------------------------------------------ building
    def build(self, parameters: Mapping[str, Any] | None) -> CueingAlgorithm:
        """The algorithm with some parameters, for this platform, step and perception.

        Parameters
        ----------
        parameters : mapping, optional
            Overrides of the algorithm's defaults (nested, SI); copied.

        Returns
        -------
        CueingAlgorithm
            A fresh instance.

        Raises
        ------
        ConfigError
            If the algorithm rejects the parameters.
        """
        params = copy.deepcopy(dict(parameters or {}))
        if self.factory is not None:
            return self.factory(self.platform, self.dt, self.perception, params)
        return make_algorithm(self.algorithm, self.platform, self.dt, self.perception, params)

    @property
    def all_runs(self) -> list[Trajectory]:
        """The scenarios, then the constraint runs."""
        return self.scenarios + self.constraints

    def simulate(self, parameters: Mapping[str, Any] | None,
                 constraints: bool = False) -> list[Any]:
        """Full harness runs of a parameter set, a fresh algorithm for each run.

        Parameters
        ----------
        parameters : mapping, optional
            Overrides of the algorithm's defaults (nested, SI).
        constraints : bool
            Run the constraint runs too, after the scenarios.

        Returns
        -------
        list of SimulationResult
            One :class:`~mpc_cueing.harness.SimulationResult` per scenario (then per
            constraint run).
        """
        out = []
        for traj in (self.all_runs if constraints else self.scenarios):
            alg = self.build(parameters)
            out.append(simulate(alg, self.platform, traj, self.perception,
                                preview=self.preview, actuator=self.actuator, progress=False))
        return out

    # ------------------------------------------------------------------ scoring
    def _weighted(self, errors: np.ndarray) -> float:
        w = self.weights
        return float(math.sqrt(np.sum(w * errors ** 2) / np.sum(w)))

    def _channel_errors(self, perceived_sim: np.ndarray, i: int) -> np.ndarray:
        err = perceived_sim - self._perceived_ref[i]
        return np.sqrt(np.mean(err ** 2, axis=0)) / self._thr

    def evaluate(self, parameters: Mapping[str, Any] | None, full: bool = False) -> Evaluation:
        """Score ``parameters`` over every scenario.

        Parameters
        ----------
        parameters : dict
            Overrides of the algorithm's defaults.
        full : bool
            Always use the harness and fill :attr:`Evaluation.peak_use` (slower).

        Returns
        -------
        Evaluation
            The objective, feasibility, per-scenario scores, violation and clamp counts and
            (with the harness) the peak use of every limit.

        Raises
        ------
        ConfigError
            If the algorithm rejects the parameters.
        """
        self.n_evaluations += 1
        scores, weighted, chans = {}, {}, {}
        n_viol = n_clamp = bad_steps = total = 0
        use: dict[str, float] = {}
        runs = None if full or self._fast is None else self._fast(self, parameters)
        ns = len(self.scenarios)
        if runs is not None:
            self.n_fast += 1
            for run in runs[ns:]:
                n_clamp += run.bad_steps
                bad_steps += run.bad_steps
                total += run.perceived.shape[0]
            for i, (name, run) in enumerate(zip(self.names, runs[:ns], strict=True)):
                e = self._channel_errors(run.perceived, i)
                chans[name] = e.tolist()
                scores[name] = metric_score(self._perceived_ref[i], run.perceived, self._thr)
                weighted[name] = self._weighted(e)
                n_clamp += run.bad_steps
                bad_steps += run.bad_steps
                total += run.perceived.shape[0]
        else:
            results = self.simulate(parameters, constraints=True)
            for res in results[ns:]:
                n_viol += len(res.violations)
                n_clamp += len(res.clamps)
                steps = {k for k, _ in res.clamps} if not self.allow_clamps else set()
                bad_steps += len(steps | {v.k for v in res.violations})
                total += res.t.shape[0]
                if full:
                    for k, v in peak_use(res).items():
                        use[k] = max(use.get(k, 0.0), v)
            for i, (name, res) in enumerate(zip(self.names, results[:ns], strict=True)):
                e = self._channel_errors(res.perceived_simulated, i)
                chans[name] = e.tolist()
                # the metrics' own function: the score a --config run reports, bit for bit
                scores[name] = metric_score(res.perceived_reference, res.perceived_simulated,
                                            np.asarray(res.perception.perceived_thresholds))
                weighted[name] = self._weighted(e)
                n_viol += len(res.violations)
                n_clamp += len(res.clamps)
                steps = {k for k, _ in res.clamps} if not self.allow_clamps else set()
                steps |= {v.k for v in res.violations}
                bad_steps += len(steps)
                total += res.t.shape[0]
                if full:
                    for k, v in peak_use(res).items():
                        use[k] = max(use.get(k, 0.0), v)
        mean_w = float(np.mean(list(weighted.values())))
        feasible = n_viol == 0 and (self.allow_clamps or n_clamp == 0)
        if not np.isfinite(mean_w):
            feasible = False
            mean_w = INFEASIBLE
        objective = mean_w if feasible else (INFEASIBLE + 100.0 * bad_steps / max(total, 1)
                                             + min(mean_w, INFEASIBLE))
        return Evaluation(objective, feasible, scores, weighted, n_viol, n_clamp, chans, use)

    def objective(self, parameters: Mapping[str, Any] | None) -> float:
        """The value the optimiser minimises: :attr:`Evaluation.objective` of a parameter set.

        A parameter set the algorithm rejects (:class:`ConfigError`, or a numerical failure
        while building or running it) gets twice the infeasible penalty instead of raising,
        so the search goes on.

        Parameters
        ----------
        parameters : mapping, optional
            Overrides of the algorithm's defaults (nested, SI).

        Returns
        -------
        float
            The objective (lower is better).
        """
        try:
            return self.evaluate(parameters).objective
        except (ConfigError, ValueError, np.linalg.LinAlgError, FloatingPointError):
            return 2 * INFEASIBLE
