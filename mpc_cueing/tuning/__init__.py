"""Tuning: the best parameters of a cueing algorithm for a platform, over a set of scenarios.

Public API
----------
:func:`tune_algorithm`
    By names: algorithm, platform, scenarios, perception -> :class:`TuneResult` (differential
    evolution, seeded, parallel, with zero limit violations and zero clamps).
:class:`Evaluator`, :func:`tune`
    The engine over any algorithm factory and :class:`ParameterSpace`.
:func:`tuned_parameters`
    The shipped tuned parameters of ``mpc_cueing/tuned/<platform>-<algorithm>.json`` (or None;
    the lookup is :mod:`mpc_cueing.tuned`).
:func:`start_parameters`
    The analytic start of the search (the platform-derived defaults, and the filter design
    of Capustiac et al., "Motion Cueing: From Design until Implementation").
:data:`TRAINING_SCENARIOS`
    The default training set.

The ``mpc-cueing tune`` command (:mod:`mpc_cueing.cli.tune`) wraps :func:`tune_algorithm` and
writes the result in the export format (:mod:`mpc_cueing.export`).
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from typing import Any

from ..cueing import make_algorithm
from ..cueing.classical import classical_defaults
from ..cueing.papers.rpz_washout import (
    HEAVE_THRESHOLD,
    HEAVE_VELOCITY_THRESHOLD,
    design_washout_filter,
)
from ..perception import get_perception
from ..platforms import load_platform
from ..signals import load_telemetry
from ..tuned import tuned_document, tuned_parameters, tuned_path
from ..vehicle import make_scenario
from .engine import (
    ACTIVE_THRESHOLD,
    INFEASIBLE,
    Evaluation,
    Evaluator,
    TuneResult,
    parse_weights,
    peak_use,
    tune,
)
from .space import PARAMETER_SPACES, Bound, NoParameterSpace, ParameterSpace, parameter_space

__all__ = ["tune_algorithm", "tune", "Evaluator", "Evaluation", "TuneResult", "ParameterSpace",
           "Bound", "NoParameterSpace", "PARAMETER_SPACES", "parameter_space",
           "tuned_parameters", "tuned_document",
           "tuned_path", "start_parameters", "load_scenarios", "TRAINING_SCENARIOS",
           "START_OFFSETS", "offset_slices",
           "INFEASIBLE", "ACTIVE_THRESHOLD", "parse_weights", "peak_use"]

#: Default training set: a braking stop, the ISO 3888 double lane change, a city drive and a
#: slalom (transients in x, in y, mixed, and periodic).
TRAINING_SCENARIOS: tuple[str, ...] = ("brake", "lane-change", "city", "slalom")


# ---------------------------------------------------------------------- starts
def start_parameters(algorithm: str, platform: Any) -> list[dict[str, Any]]:
    """Analytic starting points of the search, best guess first (may be empty).

    ``classical``: (1) :func:`~mpc_cueing.cueing.classical.classical_defaults` without the shipped
    tuned table (the workspace design of Capustiac et al. eq. 3-5 at ``zeta = 1`` from the
    platform's limits); (2) the same with each translational channel replaced by the Capustiac et
    al. design :func:`~mpc_cueing.cueing.papers.rpz_washout.design_washout_filter` (``zeta = 2``,
    half the axis's half-range, the Table 2 thresholds: 0.01 g and 0.1 m/s) for the axes the
    platform has.

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm; only ``classical`` has analytic starts.
    platform : Platform
        The platform the search tunes for (its limits set the designs).

    Returns
    -------
    list of dict
        Parameter tables (nested, SI), best guess first; empty for other algorithms.
    """
    if algorithm != "classical":
        return []
    first = classical_defaults(platform, tuned=False)
    out = [first]
    second = copy.deepcopy(first)
    changed = False
    for j, ax in enumerate(("x", "y", "z")):
        if ax not in platform.dofs:
            continue
        half = platform.half_range(j)
        if not (math.isfinite(half) and half > 0):
            continue
        try:
            d = design_washout_filter(0.5 * half, HEAVE_VELOCITY_THRESHOLD, HEAVE_THRESHOLD,
                                      zeta=2.0, step=1.0)
        except ValueError:
            continue
        second[ax].update(scale=d.scale, hp_omega=d.omega_n, hp_zeta=d.zeta, hp_omega_b=0.0)
        changed = True
    if changed:
        out.append(second)
    return out


def default_parameters(algorithm: str, platform: Any, dt: float, perception: Any) -> dict:
    """The algorithm's untuned defaults on a platform (classical: without the shipped table).

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm.
    platform : Platform
        The platform.
    dt : float
        Control step, s.
    perception : PerceptionModel
        The perception model the algorithm is built with.

    Returns
    -------
    dict
        The parameter table (nested, SI).
    """
    if algorithm == "classical":
        return classical_defaults(platform, tuned=False)
    return make_algorithm(algorithm, platform, dt, perception).parameters


# ---------------------------------------------------------------------- by names
def load_scenarios(names: Sequence[str], dt: float = 0.01,
                   duration: float | None = None) -> tuple[list[Any], list[str]]:
    """Trajectories of built-in scenarios or CSV files, on a uniform grid, optionally cut.

    A label ``name[0:30s]``, as this function writes it, cuts that scenario to 30 s, so that
    the labels of a tuned document load the same trajectories again; ``name[60:95s]`` keeps
    the window from 60 s to 95 s (a shortened training window: the braking of ``brake``
    without its run-up).

    Parameters
    ----------
    names : sequence of str
        Scenario names, trajectory CSV files (``*.csv``) or labels ``name[A:Bs]`` (a window,
        s).
    dt : float
        Sample time, s.
    duration : float, optional
        Keep only the first ``duration`` s of each (a label's own cut wins).

    Returns
    -------
    trajectories : list of Trajectory
        The trajectories, named by their labels.
    labels : list of str
        Their labels (``name`` or ``name[0:Ts]`` when cut).

    Raises
    ------
    ValueError
        If a name is not a scenario, or a CSV file does not read as a trajectory.
    """
    trajs, labels = [], []
    for name in names:
        m = re.fullmatch(r"(.+)\[([0-9.eE+-]+):([0-9.eE+-]+)s\]", name)
        cut, begin = duration, 0.0
        if m:
            name, begin, cut = m.group(1), float(m.group(2)), float(m.group(3))
            if not 0.0 <= begin < cut:
                raise ValueError(f"scenario window {m.group(0)!r}: expected 0 <= start < "
                                 "stop, s")
        if name.endswith(".csv"):
            traj, _ = load_telemetry(name, dt=dt)  # the one reader: its checks and grid
        else:
            traj = make_scenario(name, dt=dt)
        label = traj.name or name
        if begin > 0.0:
            k0 = int(round(begin / dt))
            if k0 >= traj.n - 1:
                raise ValueError(f"scenario window {name}[{begin:g}:{cut:g}s]: starts after "
                                 f"the scenario's end ({traj.duration:g} s)")
            stop = min(int(round(cut / dt)) + 1, traj.n)
            traj = traj.slice(k0, stop)
            label = f"{label}[{begin:g}:{cut:g}s]"
        elif cut is not None and cut < traj.duration:
            n = int(round(cut / dt)) + 1
            traj = traj.slice(0, n)
            label = f"{label}[0:{cut:g}s]"
        trajs.append(traj.replace(name=label) if traj.name != label else traj)
        labels.append(label)
    return trajs, labels


#: Where the feasibility-only constraint runs start, as fractions of each training scenario:
#: the tuned parameters must stay inside every limit also for a drive joined mid-way (the
#: algorithm starts in trim on whatever the first sample is).
START_OFFSETS: tuple[float, ...] = (0.25, 0.5, 0.75)


def offset_slices(trajectories: Sequence[Any], fractions: Sequence[float] = START_OFFSETS
                  ) -> list[Any]:
    """Each trajectory started at each fraction of its length, to its end.

    The runs the tuned parameters must keep feasible (not scored): a drive may be joined
    mid-way. A slice of fewer than 10 samples is left out.

    Parameters
    ----------
    trajectories : sequence of Trajectory
        The training trajectories.
    fractions : sequence of float
        Where the slices start, as fractions of each trajectory in (0, 1).

    Returns
    -------
    list of Trajectory
        The slices, named ``name@<start>s`` (start time in s).

    Raises
    ------
    ValueError
        If a fraction is not in (0, 1).
    """
    out = []
    for traj in trajectories:
        for f in fractions:
            if not 0.0 < f < 1.0:
                raise ValueError(f"start offsets must be fractions in (0, 1), got {f!r}")
            k = int(round(f * (traj.n - 1)))
            if traj.n - k < 10:
                continue
            sl = traj.slice(k)
            out.append(sl.replace(name=f"{traj.name}@{k * traj.dt:g}s"))
    return out


def tune_algorithm(algorithm: str, platform: Any, scenarios: Sequence[str] | None = None, *,
                   perception: str | Any = "reid-nahon", dt: float = 0.01,
                   duration: float | None = None, weights: Any = None, seed: int = 0,
                   maxiter: int = 20, popsize: int = 16, workers: int = 1,
                   preview: str = "hold", allow_clamps: bool = False,
                   space: ParameterSpace | None = None, fast: bool | None = None,
                   progress: bool | None = None,
                   extra_starts: Sequence[dict[str, Any]] = (),
                   local_maxfev: int = 0, local_xtol: float = 1e-3,
                   start_offsets: Sequence[float] = START_OFFSETS,
                   engine: Any = None) -> TuneResult:
    """Tune a registered algorithm on a platform over built-in scenarios.

    Parameters
    ----------
    algorithm : str
        ``classical``, ``mpc``, or any registered algorithm with a declared
        :data:`PARAMETER_SPACES` entry (or pass ``space``).
    platform : str or Platform
        Preset name, TOML file, or a platform object.
    scenarios : sequence of str, optional
        Scenario names or CSV files (default :data:`TRAINING_SCENARIOS`).
    perception : str or PerceptionModel
        Perception model (name or instance) applied to vehicle and simulator alike.
    dt : float
        Control step, s.
    duration : float, optional
        Use only the first ``duration`` s of each scenario.
    weights : optional
        Channel weights (:func:`parse_weights`).
    seed, maxiter, popsize, workers, progress
        See :func:`tune`.
    preview : str
        Harness preview mode (for the MPC).
    allow_clamps : bool
        Accept clamped (but violation-free) runs as feasible.
    space : ParameterSpace, optional
        Default: the algorithm's declared space restricted to the platform's DOFs (for
        ``preview="hold"`` its held-preview space where it has one,
        :data:`~mpc_cueing.tuning.space.HOLD_SPACES`).
    fast : bool, optional
        Use the batch evaluation path when the algorithm has one (default yes).
    extra_starts : sequence of dict
        More parameter sets for the initial population (e.g. a previous tuning's result),
        after the analytic starts.
    local_maxfev : int
        Evaluations of the local (Powell) refinement after the global search (0: none).
    local_xtol : float
        Its line searches' tolerance on the search axes (:func:`tune`).
    start_offsets : sequence of float
        Fractions of each scenario where feasibility-only runs start (:func:`offset_slices`;
        empty: none).
    engine : Engine, optional
        Where the population is evaluated (:class:`mpc_cueing.sweeps.Engine`); overrides
        ``workers``.

    Returns
    -------
    TuneResult
        The best parameters, their scores and limit use, and the search's record.
    """
    plat = load_platform(platform) if isinstance(platform, str) else platform
    model = get_perception(perception) if isinstance(perception, str) else perception
    names = list(scenarios) if scenarios else list(TRAINING_SCENARIOS)
    trajs, labels = load_scenarios(names, dt, duration)
    ev = Evaluator(algorithm, plat, trajs, model, weights=weights, preview=preview,
                   allow_clamps=allow_clamps, fast=fast,
                   constraints=offset_slices(trajs, start_offsets) if start_offsets else ())
    starts = start_parameters(algorithm, plat)
    defaults = default_parameters(algorithm, plat, dt, model)
    if space is None:
        space = parameter_space(algorithm, plat.dofs, preview=preview)
    return tune(ev, space, seed=seed, maxiter=maxiter, popsize=popsize, workers=workers,
                start=starts[0] if starts else defaults,
                extra_starts=[*starts[1:], *extra_starts],
                defaults=defaults, progress=progress, scenario_labels=labels,
                local_maxfev=local_maxfev, local_xtol=local_xtol, engine=engine)
