"""The tuner: differential evolution over a bounded parameter space, scored in the harness.

Objective
---------
For parameters ``p`` and each training scenario ``s``, the algorithm is built and run in closed
loop (:func:`mpc_cueing.harness.simulate`, or an exact faster path, see
:mod:`mpc_cueing.tuning.fast`). Per scenario the *weighted score* is

    J_s = sqrt( sum_c w_c (e_c / thr_c)^2 / sum_c w_c )

with ``e_c`` the perceived RMS error of channel ``c`` and ``thr_c`` its perceived threshold:
with all weights 1 it is exactly the metrics' ``score``. The objective is the mean of ``J_s``
over the scenarios. A run with a limit violation (and, by default, with any clamp by the safety
layer: the command left the platform's limits and the safety layer had to cut it) is
*infeasible*: its objective is ``INFEASIBLE + 100 * (fraction of clamped or violating steps) +
mean J_s``, above every feasible value yet still graded, so the population moves toward the
feasible set.

Search
------
:func:`scipy.optimize.differential_evolution`, seeded (``seed``), with a Latin-hypercube initial
population of exactly ``popsize`` members whose first member is the start ``x0`` (the analytic
design of Capustiac et al., "Motion Cueing: From Design until Implementation", or the algorithm's
defaults), ``updating="deferred"`` so that the result does not depend on the number of worker
processes, and no gradient polish (the objective is not smooth at the feasibility boundary);
optionally (``local_maxfev``) a bounded Powell search refines the best member afterwards. ``workers
> 1`` evaluates the population on the sweep engine (:mod:`mpc_cueing.sweeps`: a local or a remote
Dask cluster; the evaluator sent once per worker). The best member is then
re-run in the full harness (``verify``), and that run's scores are the result.
"""

from __future__ import annotations

import copy
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc
from tqdm import tqdm

from .._threads import single_threaded_blas
from ..cueing.base import ConfigError, merge_parameters
from ..sweeps import Engine
from .evaluation import AlgorithmFactory, Evaluation, Evaluator
from .result import TuneResult
from .scoring import ACTIVE_THRESHOLD, INFEASIBLE, parse_weights, peak_use
from .space import ParameterSpace, parameter_space

# the evaluation, its scoring and the result live in their own modules; their public names
# stay importable from here, where they were first
__all__ = ["INFEASIBLE", "ACTIVE_THRESHOLD", "AlgorithmFactory", "Evaluation", "Evaluator",
           "TuneResult", "tune", "parse_weights", "peak_use"]


class _Objective:
    """``z -> evaluator.objective(space.decode(z))``: what the optimiser (and each worker)
    calls. :attr:`known` holds objectives already computed, with their vectors (the start's,
    scored before the search, is the population's first member again, back from scipy's
    scaling within rounding), and every point scored since: one closed-loop evaluation of the
    MPC is several MPC runs, and a Powell line search returns to points it scored."""

    def __init__(self, evaluator: Evaluator, space: ParameterSpace) -> None:
        self.evaluator = evaluator
        self.space = space
        self.known: list[tuple[np.ndarray, float]] = []
        self.hits = 0
        #: a label: print a line per evaluation (its objective and vector) on stderr
        self.log: str | None = None
        self.t0 = time.perf_counter()

    def lookup(self, z: np.ndarray) -> float | None:
        """The known objective of ``z`` (equal within 1e-12 per coordinate), or None."""
        z = np.asarray(z, dtype=float)
        for zk, v in self.known:
            if np.allclose(z, zk, rtol=1e-12, atol=1e-12):
                self.hits += 1
                return v
        return None

    def __call__(self, z: np.ndarray) -> float:
        v = self.lookup(z)
        if v is None:
            v = self.evaluator.objective(self.space.decode(z))
            # Powell's line searches come back to points already scored
            self.known.append((np.array(z, dtype=float), v))
            if self.log is not None:
                best = min(f for _, f in self.known)
                zs = " ".join(f"{x:.4g}" for x in np.asarray(z, dtype=float))
                print(f"{self.log}: evaluation {len(self.known)}, objective {v:.4f}, best "
                      f"{best:.4f}, {time.perf_counter() - self.t0:.0f} s, z [{zs}]",
                      file=sys.stderr, flush=True)
        return v


def _call_objective(objective: _Objective, z: np.ndarray) -> float:
    """What a worker runs: one evaluation (``objective`` is sent once per worker)."""
    return objective(z)


class _EngineMap:
    """A map-like callable for ``differential_evolution(workers=...)`` that evaluates a
    generation on the sweep engine (:class:`mpc_cueing.sweeps.Engine`), the objective sent once
    to every worker and only the vectors per task. The values come back in the population's
    order whatever the order the workers finish in, so the search is the serial one.

    An evaluation that fails twice (its worker raised or died) scores ``2 * INFEASIBLE`` and is
    recorded in :attr:`failed` with its parameters."""

    def __init__(self, objective: _Objective, engine: Any) -> None:
        self.objective = objective
        self.engine = engine
        self.failed: list[dict[str, Any]] = []
        self.generation = 0

    def __call__(self, func: Callable[[np.ndarray], float], iterable: Iterable[Any]) -> list[float]:
        del func  # the same objective, sent once to the workers
        zs = [np.asarray(z, dtype=float) for z in iterable]
        gen = self.generation
        self.generation += 1

        known = [self.objective.lookup(z) for z in zs]
        todo = [i for i, v in enumerate(known) if v is None]

        def failed(f: Any) -> float:
            self.failed.append({"generation": gen, "member": todo[f.index], "reason": f.reason,
                                "attempts": f.attempts,
                                "parameters": self.objective.space.decode(f.item)})
            return 2 * INFEASIBLE

        values = self.engine.map(
            _call_objective, [zs[i] for i in todo], desc="evaluations", progress=False,
            on_failure=failed, shared=self.objective, use_shared=True)
        out = [math.nan if v is None else float(v) for v in known]
        for i, v in zip(todo, values, strict=True):
            out[i] = float(v)
        return out


def _lhs_population(space: ParameterSpace, n: int, rng: np.random.Generator,
                    x0: np.ndarray | None) -> np.ndarray:
    lo, hi = np.array(space.scipy_bounds()).T
    sample = qmc.LatinHypercube(d=space.dim, seed=rng).random(n)
    pop = lo + sample * (hi - lo)
    if x0 is not None:
        pop[0] = np.clip(x0, lo, hi)
    return pop


def tune(evaluator: Evaluator, space: ParameterSpace | None = None, *, seed: int = 0,
         maxiter: int = 20, popsize: int = 16, workers: int = 1,
         start: Mapping[str, Any] | None = None,
         extra_starts: Sequence[Mapping[str, Any]] = (),
         defaults: Mapping[str, Any] | None = None, mutation: tuple[float, float] = (0.5, 1.0),
         recombination: float = 0.7, tol: float = 0.0, progress: bool | None = None,
         scenario_labels: Sequence[str] | None = None, local_maxfev: int = 0,
         local_xtol: float = 1e-3, engine: Any = None) -> TuneResult:
    """Tune ``evaluator``'s algorithm by differential evolution over ``space``.

    Parameters
    ----------
    evaluator : Evaluator
        Algorithm, platform, scenarios, perception, weights and feasibility rule.
    space : ParameterSpace, optional
        Default: :func:`~mpc_cueing.tuning.space.parameter_space` of the algorithm restricted to
        the platform's DOFs.
    seed : int
        Seeds the initial population and the optimiser: the same seed gives the same result.
    maxiter : int
        Generations after the initial one.
    popsize : int
        Population size (members, not scipy's per-dimension multiplier); at least 5.
    workers : int
        Without ``engine``: 1 evaluates the population in this process, N > 1 (-1: every core)
        on a local Dask cluster of N processes started for this call.
    start : dict, optional
        Parameters of the first member (the analytic design); default the algorithm's
        defaults. Its values of the keys outside the space stay fixed during the search.
    extra_starts : sequence of dict
        More designed members (the next ones of the initial population).
    defaults : dict, optional
        The untuned parameters the result is compared with (default: the algorithm's).
    mutation : tuple of float
        scipy's differential weight range ``(min, max)`` (dithered per generation).
    recombination : float
        scipy's crossover probability, in [0, 1].
    tol : float
        scipy's relative convergence tolerance (0: run every generation).
    progress : bool, optional
        Progress on stderr: True a tqdm bar over the generations, False nothing, None (the
        default) a bar on a terminal and one line per generation otherwise (a log or a pipe).
    scenario_labels : sequence of str, optional
        Names recorded for the scenarios (default their trajectory names).
    local_maxfev : int
        After the global search, a bounded Powell search (derivative-free, serial) from the
        best member with at most this many evaluations (0: none); its result is kept when
        better.
    local_xtol : float
        The Powell line searches' tolerance on the optimiser's axes (a log axis: decades): a
        coarse one (0.05) spends a small budget on more directions instead of digits.
    engine : Engine, optional
        Where the population is evaluated (:class:`mpc_cueing.sweeps.Engine`, started; e.g.
        on a remote cluster); overrides ``workers``.

    Returns
    -------
    TuneResult
        The best parameters, their scores and limit use, and the search's record.

    Raises
    ------
    ConfigError
        If ``popsize`` is below 5.
    """
    with single_threaded_blas():
        return _tune(evaluator, space, seed=seed, maxiter=maxiter, popsize=popsize,
                     workers=workers, start=start, extra_starts=extra_starts,
                     defaults=defaults, mutation=mutation, recombination=recombination,
                     tol=tol, progress=progress, scenario_labels=scenario_labels,
                     local_maxfev=local_maxfev, local_xtol=local_xtol, engine=engine)


def _tune(evaluator: Evaluator, space: ParameterSpace | None, *, seed: int, maxiter: int,
          popsize: int, workers: int, start: Mapping[str, Any] | None,
          extra_starts: Sequence[Mapping[str, Any]], defaults: Mapping[str, Any] | None,
          mutation: tuple[float, float], recombination: float, tol: float,
          progress: bool | None, scenario_labels: Sequence[str] | None,
          local_maxfev: int = 0, local_xtol: float = 1e-3,
          engine: Any = None) -> TuneResult:
    wall0 = time.perf_counter()
    if space is None:
        space = parameter_space(evaluator.algorithm, evaluator.platform.dofs)
    if popsize < 5:
        raise ConfigError(f"popsize must be at least 5, got {popsize}")
    if workers == -1:
        workers = os.cpu_count() or 1
    workers = max(1, int(workers))
    defaults = (evaluator.build(space.base).parameters if defaults is None
                else evaluator.build(defaults).parameters)
    start_params = merge_parameters(defaults, start) if start else copy.deepcopy(defaults)
    start_params = evaluator.build(start_params).parameters
    x0 = space.encode(start_params)
    # the unsearched values of the start stay fixed during the search
    space = ParameterSpace(space.bounds, merge_parameters(start_params, space.base))
    extra = [space.encode(merge_parameters(start_params, e)) for e in extra_starts]

    t0 = time.perf_counter()
    ev_start = evaluator.evaluate(space.decode(x0))
    eval_time = time.perf_counter() - t0
    # the MPC starts from its defaults: one evaluation of the same parameters is enough
    ev_default = (ev_start if start_params == defaults
                  else evaluator.evaluate(defaults, full=False))
    n_start = 1 if ev_default is ev_start else 2

    rng = np.random.default_rng(seed)
    init = _lhs_population(space, popsize, rng, x0)
    for i, z in enumerate(extra[:popsize - 1], start=1):
        init[i] = z
    objective = _Objective(evaluator, space)
    objective.known.append((np.asarray(x0, dtype=float), ev_start.objective))
    if progress is not False and not sys.stderr.isatty() and engine is None and workers == 1:
        # serial: the evaluations run here (a worker's stderr is not the log)
        objective.log = f"tune {evaluator.algorithm} on {evaluator.platform.name}"
    own = None
    if engine is None and workers > 1:
        own = engine = Engine(workers=workers, announce=progress is not False)
        own.start()
    pool = _EngineMap(objective, engine) if engine is not None else None
    # a terminal gets a bar; a log file or pipe a line per generation (a run lasts minutes)
    tty = sys.stderr.isatty()
    show = progress is not False
    bar = None
    label = f"tune {evaluator.algorithm} on {evaluator.platform.name}"
    if show and (tty or progress):
        bar = tqdm(total=maxiter, desc=label, unit="gen", leave=True)
    elif show:
        print(f"{label}: {maxiter} generations of {popsize} evaluations (one took "
              f"{eval_time:.2f} s), start objective {ev_start.objective:.4f}",
              file=sys.stderr, flush=True)
    nit = [0]

    def callback(intermediate_result: Any) -> None:
        nit[0] += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{float(intermediate_result.fun):.4f}")
        elif show:
            print(f"{label}: generation {nit[0]}/{maxiter}, best objective "
                  f"{float(intermediate_result.fun):.4f}, {time.perf_counter() - wall0:.0f} s",
                  file=sys.stderr, flush=True)

    integrality = space.integrality()
    try:
        res = differential_evolution(
            objective, space.scipy_bounds(), seed=np.random.default_rng(seed + 1),
            maxiter=maxiter, init=init, mutation=mutation, recombination=recombination,
            tol=tol, atol=0.0, polish=False, updating="deferred",
            workers=pool if pool is not None else 1, callback=callback,
            integrality=integrality if integrality.any() else None)
    finally:
        if own is not None:
            own.close()
        if bar is not None:
            bar.close()
    best_z, best_f = np.asarray(res.x, dtype=float), float(res.fun)
    # the start may beat the search on a tiny budget: never return worse than the start
    if ev_start.objective < best_f:
        best_z, best_f = x0, ev_start.objective
    n_local = 0
    if local_maxfev > 0:
        loc = minimize(objective, best_z, method="Powell", bounds=space.scipy_bounds(),
                       options={"maxfev": int(local_maxfev), "xtol": float(local_xtol),
                                "ftol": 1e-5})
        n_local = int(loc.nfev)
        if float(loc.fun) < best_f:
            best_z, best_f = np.asarray(loc.x, dtype=float), float(loc.fun)
        # a bounded line search ends where it ends, not at the best point it passed
        zk, fk = min(objective.known, key=lambda kv: kv[1])
        if fk < best_f:
            best_z, best_f = np.asarray(zk, dtype=float), float(fk)
    best_params = evaluator.build(space.decode(best_z)).parameters
    final = evaluator.evaluate(best_params, full=True)
    if not final.feasible and ev_start.feasible and evaluator._fast is not None:
        # the batch path accepted a point the harness clamps: fall back to the start
        best_params = evaluator.build(space.decode(x0)).parameters
        final = evaluator.evaluate(best_params, full=True)
    active = sorted(k for k, v in final.peak_use.items() if v >= ACTIVE_THRESHOLD)
    labels = list(scenario_labels) if scenario_labels is not None else list(evaluator.names)
    return TuneResult(
        algorithm=evaluator.algorithm, platform=evaluator.platform.name,
        perception=evaluator.perception.name, dt=evaluator.dt, scenarios=labels,
        parameters=best_params, searched=space.to_dict(), objective=final.objective,
        score=final.score, scores=final.scores, weighted=final.weighted,
        feasible=final.feasible, violations=final.violations, clamps=final.clamps,
        peak_use=final.peak_use, active_limits=active,
        start={"parameters": evaluator.build(space.decode(x0)).parameters,
               "objective": ev_start.objective, "score": ev_start.score,
               "feasible": ev_start.feasible},
        defaults={"parameters": defaults, "objective": ev_default.objective,
                  "score": ev_default.score, "feasible": ev_default.feasible},
        weights=evaluator.weights.tolist(), nfev=int(res.nfev) - objective.hits + n_start + n_local,
        nit=int(res.nit),
        wall_time_s=time.perf_counter() - wall0, evaluation_time_s=eval_time,
        settings={"seed": int(seed), "popsize": int(popsize), "maxiter": int(maxiter),
                  "workers": engine.n_workers if engine is not None else workers,
                  "failed_evaluations": pool.failed if pool is not None else [],
                  "fast": evaluator._fast is not None,
                  "local_nfev": n_local, "local_xtol": float(local_xtol),
                  "preview": evaluator.preview,
                  "constraint_runs": [c.name for c in evaluator.constraints]},
        message=str(res.message), platform_object=evaluator.platform)
