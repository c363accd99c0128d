"""The speed suite: time per MPC step against horizon length and DOF count, the real-time factor
of whole runs, and the very QPs the MPC solved in the run re-solved by other routes as
yardsticks.

Method
------
1. *Sweeps.* The ``mpc`` controller (``hold`` preview: real time) runs in the harness on one
   scenario for a horizon sweep (the number of move blocks grows with the horizon at the
   default density, :func:`horizon_parameters`) on the reference platform, and at the
   default horizon on platforms of different DOF counts. Per run: the step time (the
   harness's wall time of ``step``: update + solve), its median, p99 and max; the QP time
   alone; OSQP iterations; the real-time factor of the whole run (simulated time / wall time,
   perception and metrics included). Every run is a plain single run, exactly as a user's:
   per step the median, p99, p99.9 and max and the counts of steps over 5 ms and 10 ms, wall
   and CPU (no minimum over repeated runs, which would remove what a user sees). At the
   default horizon the other real-time backend and the classical washout (the noise floor
   of the machine's timing) run on the same input in the same process.
2. *Yardsticks.* During the reference run a recorder wrapped around the controller's solver
   keeps a contiguous window of the QPs it solved (``P`` is constant; ``q``, ``l``, ``u`` and
   the actuator rows of ``A`` change per step) with the in-run OSQP time of each. The same QPs
   are then solved, in the same process and in the same order (warm started from the previous
   solution where the route allows), by: OSQP again through the package's wrapper (a check of
   the replay), PIQP (dense interior point), CasADi's conic interface (``casadi.qpsol`` with the
   ``osqp`` and ``qpoases`` plugins), CVXPY with parameters (OSQP and Clarabel underneath) and
   do-mpc with IPOPT (the QP written as a one-stage do-mpc problem: the decision vector is the
   stage input, ``q``, ``l``, ``u`` and ``A`` are time-varying parameters). Each route's time per
   QP is given as a ratio to the in-run OSQP time of the same QP (median and worst over the QPs);
   each route's first move (the first block's accelerations) is compared with a tight PIQP
   solution, as a fraction of the DOF's acceleration limit.

A route whose package is not installed is skipped with the reason (``pip install
'mpc-cueing[bench]'`` installs cvxpy and do-mpc).

The yardsticks are :mod:`~mpc_cueing.bench.speed_yardsticks`, the report
:mod:`~mpc_cueing.bench.speed_report`; their names are re-exported here.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ..cueing import algorithm_names, make_algorithm
from ..cueing.base import ConfigError
from ..harness import simulate
from ..perception import get_perception
from ..perception.base import REST
from ..platforms import load_platform, platform_names
from ..platforms.base import PlatformError
from .report import machine_description
from .runner import load_trajectory
from .speed_report import _mpc_defaults, speed_markdown, speed_targets, write_speed
from .speed_yardsticks import (
    YARDSTICK_PARAMETERS,
    QPRecorder,
    _stats,
    run_yardsticks,
    yardstick_routes,
)

__all__ = ["SpeedConfig", "QPRecorder", "run_yardsticks", "horizon_parameters",
           "yardstick_routes", "run_speed", "write_speed", "speed_targets", "speed_markdown"]


@dataclass
class SpeedConfig:
    """What the speed suite measures.

    Attributes
    ----------
    platform : str
        The reference platform (horizon sweep and yardsticks).
    dof_platforms : list of str
        Platforms for the DOF-count comparison (those not registered are skipped).
    horizons : list of float
        Horizon lengths, s (the move blocks scale with it: :func:`horizon_parameters`).
    scenario : str
        The input of every run.
    max_duration : float
        Cap on the scenario's duration, s.
    n_record : int
        QPs kept for the yardsticks (a contiguous window of steps).
    record_start : float, optional
        Time of the first recorded step, s; default: the window is centred on the largest
        deviation of the reference from rest.
    routes : list of str, optional
        Yardstick routes (default: all of :func:`yardstick_routes`).
    perception : str
        Perception model given to the MPC.
    dt : float
        Control step, s.
    input_path : str, optional
        A trajectory CSV to use instead of ``scenario``.
    """

    platform: str = "hexapod"
    dof_platforms: list[str] = field(default_factory=lambda: [
        "rail-yaw-2dof", "rpz-3dof", "vehicle-4post", "hexapod", "ideal-6dof"])
    horizons: list[float] = field(default_factory=lambda: [1.0, 2.0, 3.0, 4.0])
    scenario: str = "lane-change"
    max_duration: float = 20.0
    n_record: int = 150
    record_start: float | None = None
    perception: str = "reid-nahon"
    dt: float = 0.01
    routes: list[str] | None = None
    input_path: str | None = None

    @classmethod
    def for_suite(cls, suite: Any, full: bool = False) -> SpeedConfig:
        """Speed settings matching a fidelity suite's perception, step, input and platform.

        Parameters
        ----------
        suite : FidelitySuite
            The fidelity suite; its first platform, if it names any, becomes the reference
            platform, and its input file, if any, the input.
        full : bool
            Keep the full sweep; otherwise fewer horizons (1 and 3 s), fewer recorded QPs
            and a shorter input.

        Returns
        -------
        SpeedConfig
            The settings.
        """
        cfg = cls(perception=suite.perception, dt=suite.dt, input_path=suite.input_path)
        if suite.input_path:
            cfg.scenario = Path(suite.input_path).stem
        if suite.platforms:
            cfg.platform = suite.platforms[0]
        if not full:
            cfg.horizons = [1.0, 3.0]  # (3 s: the default, whose run carries the targets)
            cfg.n_record = 80
            cfg.max_duration = 10.0
        return cfg


def _mpc(platform: Any, dt: float, perception: Any, parameters: dict[str, Any] | None) -> Any:
    return make_algorithm("mpc", platform, dt, perception, parameters=parameters)


def horizon_parameters(horizon: float) -> dict[str, Any]:
    """MPC parameter overrides for a horizon length at the default move-block density.

    The default number of blocks is scaled by ``horizon / default horizon`` (at least
    one); the other block settings (e.g. the first block's length) are unchanged.

    Parameters
    ----------
    horizon : float
        Horizon length, s.

    Returns
    -------
    dict
        ``horizon`` and, when the MPC's defaults are known, ``n_blocks``.
    """
    d = _mpc_defaults()
    out: dict[str, Any] = {"horizon": float(horizon)}
    h0, nb0 = d.get("horizon"), d.get("n_blocks")
    if isinstance(h0, (int, float)) and isinstance(nb0, int) and h0 > 0:
        out["n_blocks"] = max(1, int(round(nb0 * horizon / h0)))
    return out



def _record_start(traj: Any, cfg: SpeedConfig) -> int:
    """First recorded step: ``record_start`` if given, else the window is centred on the
    largest deviation of the reference from rest (in thresholds): the QPs where the
    constraints and the solver work hardest."""
    if cfg.record_start is not None:
        return int(round(cfg.record_start / traj.dt))
    d = np.abs(traj.reference - REST)
    dev = np.linalg.norm(d[:, :3] / 0.17, axis=1) + np.linalg.norm(d[:, 3:] / 0.05, axis=1)
    peak = int(np.argmax(dev))
    return int(np.clip(peak - cfg.n_record // 2, 0, max(0, traj.n - cfg.n_record - 1)))


def _run_mpc(cfg: SpeedConfig, platform_name: str, parameters: dict[str, Any] | None,
             record: bool = False) -> dict[str, Any]:
    """One MPC run in the harness; with ``record`` the QP window too."""
    traj = load_trajectory(cfg.scenario, cfg.dt, cfg.input_path, cfg.max_duration)
    try:
        platform = load_platform(platform_name)
        perception = get_perception(cfg.perception)
        t0 = time.perf_counter()
        alg = _mpc(platform, traj.dt, perception, parameters)
        build_s = time.perf_counter() - t0
    except (ConfigError, PlatformError) as exc:
        return {"status": "n/a", "platform": platform_name,
                "reason": f"{type(exc).__name__}: {exc}"}
    except Exception as exc:  # noqa: BLE001 - recorded, the suite goes on
        return {"status": "error", "platform": platform_name,
                "reason": f"{type(exc).__name__}: {exc}"}
    recorders: list[QPRecorder] = []
    if record:
        # the controller's solver(s): the base QP's and, where it has one, a second for a
        # held preview (its own Hessian "qp_hold.P")
        modes = [("preview", alg.qp)] + ([("hold", alg.qp_hold)]
                                         if getattr(alg, "qp_hold", None) is not None else [])
        for mode, qp in modes:
            if qp is None or not hasattr(qp, "P"):
                continue
            start = _record_start(traj, cfg)
            recorders.append(alg.wrap_solver(mode, lambda inner, qp=qp, start=start: QPRecorder(
                inner, qp.P, alg.constraint_matrix, start, cfg.n_record)))
        if not recorders:
            return {"status": "error", "reason": "the MPC exposes no solver/QP to record"}
    cpu_ms = _time_cpu(alg)  # CPU time of each step, next to the harness's wall time
    try:
        res = simulate(alg, platform, traj, perception, preview="hold", progress=False)
    except Exception as exc:  # noqa: BLE001 - recorded, the suite goes on
        return {"status": "error", "platform": platform_name,
                "reason": f"{type(exc).__name__}: {exc}"}
    m = res.metrics()
    d = m.get("diagnostics", {})
    out = {"status": "ok", "platform": platform_name, "dofs": len(platform.dofs),
           "n_variables": d.get("n_variables"), "n_constraints": d.get("n_constraints"),
           "step_ms": _stats(res.solve_ms, steps=True), "step_cpu_ms": _stats(cpu_ms, steps=True),
           "qp_ms": d.get("qp_ms"), "backend": d.get("backend"),
           "iterations": d.get("iterations"),
           "fallbacks": d.get("fallbacks"), "status_counts": d.get("status"),
           "real_time_factor": m["real_time_factor"], "build_s": build_s,
           "score": m["score"], "violations": m["violations"], "steps": int(res.t.shape[0]),
           "parameters": parameters or {}, "_cpu": cpu_ms}
    if recorders:
        # the solver that did the work (the hold solver under a held preview)
        out["_recorder"] = max(recorders, key=lambda r: r.k)
        out["_alg"] = alg
    return out


# ---------------------------------------------------------------------- yardsticks


def run_speed(cfg: SpeedConfig, progress: bool | None = None) -> dict[str, Any]:
    """Run the sweeps and the yardsticks, sequentially in this process.

    Sequential because timings must not share the CPU with other runs.

    Parameters
    ----------
    cfg : SpeedConfig
        What to time.
    progress : bool, optional
        Progress bars on stderr (default: when stderr is a terminal).

    Returns
    -------
    dict
        ``config``, ``machine``, the runs of the ``horizon`` sweep, the ``dofs`` comparison
        and the other ``backends``, ``yardsticks`` (:func:`run_yardsticks`), ``skipped``
        (what could not run, and why), the load averages at start and end and ``wall_s``.
    """
    if progress is None:
        progress = sys.stderr.isatty()
    t0 = time.perf_counter()
    doc: dict[str, Any] = {"config": cfg, "machine": machine_description(), "horizon": [],
                           "dofs": [], "backends": [], "yardsticks": None, "skipped": [],
                           "load_start": _load()}
    if "mpc" not in algorithm_names():
        doc["skipped"].append("the mpc algorithm is not registered: nothing to time")
        doc["wall_s"] = time.perf_counter() - t0
        return doc
    known = set(platform_names())
    h0 = float(_mpc_defaults().get("horizon", 2.0))
    jobs: list[tuple[str, str, dict[str, Any] | None, bool]] = []
    for h in cfg.horizons:
        jobs.append(("horizon", cfg.platform, horizon_parameters(h), False))
    for p in cfg.dof_platforms:
        if p not in known:
            doc["skipped"].append(f"platform {p} not registered")
            continue
        jobs.append(("dofs", p, None, False))
    # the QP window for the other routes comes from a run of its own that keeps the neutral-yaw
    # linearisation: a relinearised P ends the window (every route is given one P), and on
    # the lane change's peak that happens every ten steps
    jobs.append(("yardstick", cfg.platform, dict(YARDSTICK_PARAMETERS), True))
    bar = None
    if progress:
        bar = tqdm(total=len(jobs), desc="speed", unit="run")
    for kind, plat, params, record in jobs:
        if plat not in known and not plat.endswith(".toml"):
            doc["skipped"].append(f"platform {plat} not registered")
            if bar is not None:
                bar.update(1)
            continue
        r = _run_mpc(cfg, plat, params, record=record)
        rec, alg = r.pop("_recorder", None), r.pop("_alg", None)
        r.pop("_cpu", None)
        if (kind == "horizon" and plat == cfg.platform and r.get("status") == "ok"
                and abs((params or {}).get("horizon", -1.0) - h0) < 1e-9):
            # in the same run, one after the other: the other real-time backend on the same
            # problem, and the classical washout, the noise floor of this machine's timing
            r["classical"] = _run_classical(cfg, plat)
            other = _run_mpc(cfg, plat, _other_backend(params))
            other.pop("_cpu", None)
            other["horizon_s"] = h0
            doc["backends"].append(other)
        if kind != "yardstick":
            r["horizon_s"] = (params or {}).get("horizon", 2.0)
            doc[kind].append(r)
        if rec is not None and r.get("status") == "ok":
            doc["yardsticks"] = run_yardsticks(alg, rec, cfg.routes, progress=False)
            doc["yardsticks"]["platform"] = plat
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    doc["wall_s"] = time.perf_counter() - t0
    doc["load_end"] = _load()
    return doc


def _other_backend(params: dict[str, Any] | None) -> dict[str, Any]:
    """``params`` on the real-time backend that is not the default one."""
    default = _mpc_defaults().get("solver", {}).get("backend", "daqp")
    other = "osqp" if default != "osqp" else "daqp"
    p = dict(params or {})
    p["solver"] = {**p.get("solver", {}), "backend": other}
    return p


def _run_classical(cfg: SpeedConfig, platform_name: str) -> dict[str, Any]:
    """The classical washout's per-step wall and CPU times on the same input (the noise
    floor of the MPC's times: it does next to nothing per step)."""
    traj = load_trajectory(cfg.scenario, cfg.dt, cfg.input_path, cfg.max_duration)
    platform, perception = load_platform(platform_name), get_perception(cfg.perception)
    alg = make_algorithm("classical", platform, traj.dt, perception)
    cpu_ms = _time_cpu(alg)
    res = simulate(alg, platform, traj, perception, preview="hold", progress=False)
    return {"step_ms": _stats(res.solve_ms, steps=True), "step_cpu_ms": _stats(cpu_ms,
                                                                               steps=True)}


def _load() -> float | None:
    """The 1-minute load average (None where the OS has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def _time_cpu(alg: Any) -> list[float]:
    """Wrap ``alg.step`` so that each call appends its thread CPU time (ms) to the returned
    list, which fills as the run goes."""
    cpu_ms: list[float] = []
    step = alg.step

    def timed_step(sample: Any, preview: Any, state: Any) -> Any:
        c0 = time.thread_time()
        out = step(sample, preview, state)
        cpu_ms.append((time.thread_time() - c0) * 1e3)
        return out

    alg.step = timed_step
    return cpu_ms
