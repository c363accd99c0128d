"""One benchmark case (algorithm x platform x input) run in the harness, and many of them on
the sweep engine (:mod:`mpc_cueing.sweeps`: serial, a local or a remote Dask cluster).

A :class:`Case` holds only names and numbers, so it can be sent to a worker process; the worker
builds the platform, perception model, algorithm and trajectory itself and hands back plain
data (the metrics and a decimated record of the signals the figures need). An algorithm that
raises :class:`~mpc_cueing.cueing.base.ConfigError` on a platform, or needs a trajectory column
the input lacks, "does not apply there": the case comes back with status ``"n/a"`` and the
reason, and the suite goes on. Any other exception is recorded as status ``"error"`` with its
message, so that one broken algorithm never loses a long run.
"""

from __future__ import annotations

import copy
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..cueing import algorithm_class, algorithm_names, make_algorithm
from ..cueing.base import ConfigError, find_tuned
from ..cueing.mpc import solve_offline
from ..harness import simulate
from ..perception import get_perception
from ..perception.base import REST
from ..platforms import load_platform
from ..platforms.base import PlatformError
from ..signals import Trajectory, TrajectoryError
from ..sweeps import Engine, current_engine, distributed_available
from ..vehicle import SCENARIOS, make_scenario
from .cases import MAX_TRACE_POINTS, OFFLINE, Case, CaseResult, Variant, failed_result, load_results
from .cases import ok_results as ok_results

__all__ = ["Variant", "Case", "CaseResult", "run_case", "run_cases", "load_trajectory",
           "uses_preview", "MAX_TRACE_POINTS", "failed_result", "tuned_overrides",
           "searched_overrides", "load_results"]


# ---------------------------------------------------------------------- building blocks
_TRAJ_CACHE: dict[tuple[Any, ...], Any] = {}


def load_trajectory(scenario: str, dt: float, input_path: str | None = None,
                    max_duration: float | None = None,
                    window: tuple[float, float] | None = None) -> Any:
    """The vehicle trajectory of a case, on the uniform ``dt`` grid (cached per process).

    Parameters
    ----------
    scenario : str
        Scenario name, or the label given to ``input_path``.
    dt : float
        Control step, s.
    input_path : str, optional
        A trajectory CSV (``mpc_cueing/CONVENTIONS.md``); resampled to ``dt`` when its grid differs.
    max_duration : float, optional
        Keep the first ``max_duration`` seconds only (of the window, if any).
    window : (float, float), optional
        Keep ``start <= t <= stop`` only (s); the start moves to the quietest sample of the
        window's first 5 s (least deviation from rest, in thresholds), so that no algorithm
        starts "in trim" on a road bump.

    Returns
    -------
    Trajectory
        The input at the head (specific force, m/s^2, and angular velocity, rad/s, body
        frame), cut as asked; shared with later calls of the same arguments.
    """
    key = (scenario, dt, input_path, max_duration, window)
    if key in _TRAJ_CACHE:
        return _TRAJ_CACHE[key]
    if input_path is not None:
        traj = Trajectory.from_csv(input_path)
        if not traj.is_uniform() or abs(traj.dt - dt) > 1e-9 * dt:
            traj = traj.resample(dt)
        traj = traj.replace(name=scenario)
    else:
        traj = make_scenario(scenario, dt=dt)
    if window is not None:
        lo, hi = np.searchsorted(traj.t, [window[0] - 1e-9, window[1] + 1e-9])
        lo = _quiet_start(traj, int(lo), int(hi))
        if hi - lo >= 2:
            traj = traj.slice(int(lo), int(hi))
    if max_duration is not None and traj.duration > max_duration:
        n = int(round(max_duration / traj.dt)) + 1
        traj = traj.slice(0, n)
    if len(_TRAJ_CACHE) > 16:
        _TRAJ_CACHE.clear()
    _TRAJ_CACHE[key] = traj
    return traj


def _quiet_start(traj: Any, lo: int, hi: int, search: float = 5.0) -> int:
    """The sample in ``[lo, lo + search s)`` (and before ``hi``) closest to rest, measured in
    perception thresholds (0.17 m/s^2, 0.05 rad/s)."""
    n = min(hi, lo + int(round(search / traj.dt)))
    if n - lo < 2:
        return lo
    d = np.abs(traj.reference[lo:n] - REST)
    dev = np.linalg.norm(d[:, :3] / 0.17, axis=1) + np.linalg.norm(d[:, 3:] / 0.05, axis=1)
    return lo + int(np.argmin(dev))


def uses_preview(algorithm: str) -> bool:
    """Whether a registered algorithm reads a preview of the reference.

    Looks for a class attribute ``uses_preview``, then a class-level ``preview_samples > 0``;
    otherwise only the receding-horizon MPC (``mpc``) is taken to use one.

    Parameters
    ----------
    algorithm : str
        Registry name; an unknown name is taken to use none unless it is ``mpc``.

    Returns
    -------
    bool
        True if the benchmark should run it once per preview mode.
    """
    try:
        cls = algorithm_class(algorithm)
    except Exception:  # noqa: BLE001 - an unknown or broken algorithm is reported elsewhere
        return algorithm == "mpc"
    flag = getattr(cls, "uses_preview", None)
    if isinstance(flag, bool):
        return flag
    n = getattr(cls, "preview_samples", 0)
    if isinstance(n, int) and n > 0:
        return True
    return algorithm == "mpc"


#: Algorithms whose shipped tuned table (``mpc_cueing/tuned/<preset>-<algorithm>.json``) the
#: benchmark merges over their defaults; the classical washout looks its table up itself.
TUNED_BY_BENCH: tuple[str, ...] = ("mpc",)


def tuned_overrides(algorithm: str, platform: Any) -> tuple[dict[str, Any] | None, str | None]:
    """The searched parameters of the shipped tuned table of ``algorithm`` for ``platform``
    (found by :func:`mpc_cueing.tuned.find_tuned`: by geometry and limits, not name).

    Only the keys the tuning searched (its ``tuning.searched`` record; a list element such as
    ``weights.perceived[3]`` brings its whole list) are returned, so that the rest of the
    algorithm's defaults (horizon, solver settings) stay the algorithm's own.

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm.
    platform : Platform
        The platform the table must match.

    Returns
    -------
    (dict or None, str or None)
        The nested overrides and the table's file name; (None, None) when no table applies or
        ``algorithm`` is not in :data:`TUNED_BY_BENCH`.
    """
    if algorithm not in TUNED_BY_BENCH:
        return None, None
    found = find_tuned(algorithm, platform)
    if found.document is None:
        return None, None
    return searched_overrides(found.document), getattr(found.path, "name", None)


def searched_overrides(doc: dict[str, Any]) -> dict[str, Any] | None:
    """The parameters of a tuned-gains document that its tuning searched.

    Parameters
    ----------
    doc : dict
        A tuned-gains export document (``mpc-cueing tune``'s output), with ``parameters``
        and the ``tuning.searched`` record.

    Returns
    -------
    dict or None
        The searched keys' values as a nested table (a list element's key brings its whole
        list); None when there are none. A searched key absent from the parameters is
        skipped.
    """
    params = doc.get("parameters")
    if not isinstance(params, dict):
        return None
    searched = (doc.get("tuning") or {}).get("searched") or {}
    out: dict[str, Any] = {}
    for key in searched:
        path = key.split("[", 1)[0].split(".")
        src: Any = params
        dst = out
        try:
            for part in path[:-1]:
                src = src[part]
                dst = dst.setdefault(part, {})
            dst[path[-1]] = copy.deepcopy(src[path[-1]])
        except (KeyError, TypeError):
            continue
    return out or None


def _merged(base: dict[str, Any] | None, over: dict[str, Any] | None) -> dict[str, Any] | None:
    """``base`` updated recursively by ``over`` (either may be None)."""
    if not base:
        return over
    out = dict(base)
    for k, v in (over or {}).items():
        out[k] = (_merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict)
                  else v)
    return out


def _decimate(a: np.ndarray, step: int) -> np.ndarray:
    return np.ascontiguousarray(a[::step]).astype(np.float32)


def simulate_case(case: Case, trajectory: Any = None) -> tuple[Any, float]:
    """Build everything a case names and run it in the harness.

    Raises whatever the building blocks raise (see :func:`run_case` for the classification).

    Parameters
    ----------
    case : Case
        The run.
    trajectory : Trajectory, optional
        The input to use instead of loading the case's (:func:`load_trajectory`).

    Returns
    -------
    result : SimulationResult
        The harness run.
    build_s : float
        Time spent building the algorithm, s.
    """
    traj = trajectory if trajectory is not None else load_trajectory(
        case.scenario, case.dt, case.input_path, case.max_duration, case.window)
    platform = load_platform(case.platform)
    perception = get_perception(case.perception)
    params = case.variant.parameter_dict()
    if case.tuned:
        params = _merged(tuned_overrides(case.variant.algorithm, platform)[0], params)
    t0 = time.perf_counter()
    if case.variant.algorithm == OFFLINE and OFFLINE not in algorithm_names():
        alg = solve_offline(platform, perception, traj, params)
    else:
        alg = make_algorithm(case.variant.algorithm, platform, traj.dt, perception,
                             parameters=params)
    build_s = time.perf_counter() - t0
    preview = case.variant.preview or "hold"
    result = simulate(alg, platform, traj, perception, preview=preview, progress=False)
    return result, build_s


def run_case(case: Case) -> CaseResult:
    """Run one benchmark case in the harness and compute its metrics; never raises.

    Parameters
    ----------
    case : Case
        The run.

    Returns
    -------
    CaseResult
        Status ``ok`` (with the metrics and, if asked, the trace), ``n/a`` (the algorithm
        does not apply to the platform or the input: the reason says why) or ``error``.
    """
    t0 = time.perf_counter()
    try:
        result, build_s = simulate_case(case)
    except (ConfigError, PlatformError) as exc:
        return CaseResult(case, "n/a", f"{type(exc).__name__}: {exc}",
                          wall_s=time.perf_counter() - t0)
    except TrajectoryError as exc:
        if "needs the trajectory column" in str(exc):
            return CaseResult(case, "n/a", str(exc), wall_s=time.perf_counter() - t0)
        return CaseResult(case, "error", f"TrajectoryError: {exc}",
                          wall_s=time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - recorded, the suite goes on
        tb = traceback.format_exc(limit=4).strip().splitlines()
        where = tb[-3].strip() if len(tb) >= 3 else ""
        return CaseResult(case, "error", f"{type(exc).__name__}: {exc} ({where})",
                          wall_s=time.perf_counter() - t0)
    metrics = result.metrics()
    trace = None
    if case.keep_trace:
        step = max(1, int(np.ceil(result.t.shape[0] / MAX_TRACE_POINTS)))
        trace = {"t": _decimate(result.t, step),
                 "perceived_reference": _decimate(result.perceived_reference, step),
                 "perceived_simulated": _decimate(result.perceived_simulated, step),
                 "pose": _decimate(result.pose, step)}
    extra: dict[str, Any] = {}
    if case.tuned and case.variant.algorithm in TUNED_BY_BENCH:
        table = tuned_overrides(case.variant.algorithm, load_platform(case.platform))[1]
        if table:
            extra["tuned"] = table
    return CaseResult(case, "ok", metrics=metrics, trace=trace,
                      wall_s=time.perf_counter() - t0, build_s=build_s, extra=extra)


# ---------------------------------------------------------------------- parallel
def _cost(case: Case) -> float:
    """A rough relative cost, to start the longest cases first."""
    try:
        duration = float(SCENARIOS[case.scenario].duration)
    except Exception:  # noqa: BLE001 - unknown scenario or user input: guess
        duration = 60.0
    if case.window is not None:
        duration = min(duration, case.window[1] - case.window[0])
    if case.max_duration is not None:
        duration = min(duration, case.max_duration)
    heavy = 40.0 if case.variant.algorithm.startswith("mpc") else 1.0
    return duration * heavy


def run_cases(cases: Sequence[Any], jobs: int = 1, progress: bool | None = None,
              desc: str = "bench", worker: Callable[[Any], Any] = run_case,
              cost: Callable[[Any], float] | None = None, engine: Any = None) -> list[Any]:
    """Run ``cases`` on the sweep engine (:mod:`mpc_cueing.sweeps`).

    Parameters
    ----------
    cases : sequence
        Picklable job descriptions (e.g. :class:`Case`).
    jobs : int
        Used only without ``engine`` and outside a ``with Engine(...)`` block: 1 runs in this
        process, N > 1 on a local Dask cluster of N processes for this call (serially when Dask's
        ``distributed`` is not installed).
    progress : bool, optional
        True a tqdm bar, False nothing, None a bar on a terminal and lines otherwise.
    desc : str
        Label of the progress.
    worker : callable
        Module-level function mapping a case to its result (default :func:`run_case`).
    cost : callable, optional
        Relative cost of a case; the most expensive are submitted first.
    engine : Engine, optional
        Where to run (default: the engine of the enclosing ``with Engine(...)``).

    Returns
    -------
    list
        The results in the order of ``cases``; a case that failed twice on the engine (its
        worker raised or died) is an ``error`` result saying so (:func:`failed_result`).
    """
    cost = cost or (_cost if all(isinstance(c, Case) for c in cases) else (lambda c: 0.0))
    order = sorted(range(len(cases)), key=lambda i: -cost(cases[i]))
    eng = engine or current_engine()
    if eng is not None:
        return eng.map(worker, cases, desc=desc, progress=progress, order=order,
                       on_failure=failed_result)
    local = jobs > 1 and len(cases) > 1 and distributed_available()
    with Engine(workers=jobs if local else 1, announce=False) as eng:
        return eng.map(worker, cases, desc=desc, progress=progress, order=order,
                       on_failure=failed_result)
