"""The closed loop every algorithm runs in: reference -> algorithm -> safety layer -> actuators
-> motion at the head -> perception -> metrics.

The harness owns the loop, so every comparison is like for like: the same platform object, the
same safety projection, the same recomputation of what the simulator really produced (the exact
nonlinear head motion of ``platform.head_motion`` (:func:`mpc_cueing.kinematics.head_motion`
for a pose that is a world displacement), whatever model the algorithm
assumed) and the same perception model for vehicle and simulator.

The achieved motion is one trajectory by construction, whatever the algorithm declares: the
safety layer (:meth:`Platform.project`) turns each command into one constant acceleration over
the step, integrated exactly, and every actuator model reports its achieved state the same way
(:class:`~mpc_cueing.platforms.base.ActuatorModel`), so the head motion, the perceived
signals and the scores belong to a motion the platform can perform.

The previews the loop hands a previewing algorithm are made in :mod:`mpc_cueing.preview`.
"""

from __future__ import annotations

import gc
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ._threads import single_threaded_blas
from ._version import __version__
from .constants import CHANNELS, POSE_NAMES
from .cueing.base import ConfigError, CueingAlgorithm
from .metrics import compute_metrics
from .perception.base import IdentityPerception, PerceptionModel
from .platforms.base import Clamp, Platform, PlatformState, Violation
from .plotting import plot_result
from .preview import (
    PREVIEW_MODES,
    REALTIME_MODES,
    Previewer,
    auto_preview,
    default_preview,
    make_preview,
)
from .preview import VEHICLE_TRUST_TIME as VEHICLE_TRUST_TIME
from .signals import Trajectory, TrajectoryError, atomic_write

__all__ = ["PREVIEW_MODES", "REALTIME_MODES", "make_preview", "default_preview", "auto_preview",
           "Previewer", "simulate", "SimulationResult"]


@dataclass
class SimulationResult:
    """Everything one closed-loop run recorded, one row per control step.

    Attributes
    ----------
    t : ndarray, shape (N,)
    reference : ndarray, shape (N, 6)
        Vehicle motion at the head (f with gravity, omega).
    simulated : ndarray, shape (N, 6)
        What the simulator produced at the head, from the achieved pose.
    perceived_reference, perceived_simulated : ndarray, shape (N, 6)
        Both through the same perception model (deviation from rest).
    command : ndarray, shape (N, 6)
        The algorithm's raw pose command.
    pose, velocity, acceleration : ndarray, shape (N, 6)
        The achieved pose relative to neutral and its time derivatives: one constant
        acceleration per step, integrated exactly (``acceleration[k]`` is that of the step
        ending at sample ``k``).
    lengths : ndarray, shape (N, n_actuators)
    solve_ms : ndarray, shape (N,)
        Wall time of the algorithm's step, ms.
    clamps : list of (int, Clamp)
        Every change the safety layer made, with its step.
    violations : list of Violation
        Limits the achieved motion exceeded (should be empty).
    algorithm : str
        The algorithm's registry name.
    parameters : dict
        Its complete parameter table (SI).
    platform : Platform
        The platform it ran on.
    perception : PerceptionModel
        The perception model of the perceived signals.
    scenario : str
        The input's name.
    preview : str
        The preview mode the run used (:data:`PREVIEW_MODES`).
    diagnostics : dict
        What the algorithm reports about its run (solver statistics, ...).
    wall_time_s : float
        Wall time of the whole run, s.
    """

    t: np.ndarray
    reference: np.ndarray
    simulated: np.ndarray
    perceived_reference: np.ndarray
    perceived_simulated: np.ndarray
    command: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lengths: np.ndarray
    solve_ms: np.ndarray
    clamps: list[tuple[int, Clamp]]
    violations: list[Violation]
    algorithm: str
    parameters: dict[str, Any]
    platform: Platform
    perception: PerceptionModel
    scenario: str
    preview: str
    diagnostics: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    _metrics: dict[str, Any] | None = field(default=None, repr=False)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def metrics(self) -> dict[str, Any]:
        """The metrics object of ``mpc_cueing/CONVENTIONS.md`` (see :mod:`mpc_cueing.metrics`)."""
        if self._metrics is None:
            self._metrics = compute_metrics(self)
        return self._metrics

    @property
    def score(self) -> float:
        """The metrics' scalar score (RMS perceived error in perceived thresholds)."""
        return float(self.metrics()["score"])

    def columns(self) -> dict[str, np.ndarray]:
        """The output CSV's columns, by header name."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for j, c in enumerate(CHANNELS):
            cols[f"ref_{c}"] = self.reference[:, j]
        for j, n in enumerate(POSE_NAMES):
            cols[n] = self.pose[:, j]
        for j, n in enumerate(POSE_NAMES):
            cols[f"d{n}"] = self.velocity[:, j]
        for i in range(self.lengths.shape[1]):
            cols[f"act_{i + 1}"] = self.lengths[:, i]
        for j, c in enumerate(CHANNELS):
            cols[f"sim_{c}"] = self.simulated[:, j]
        for j, c in enumerate(CHANNELS):
            cols[f"perc_ref_{c}"] = self.perceived_reference[:, j]
        for j, c in enumerate(CHANNELS):
            cols[f"perc_sim_{c}"] = self.perceived_simulated[:, j]
        cols["solve_ms"] = self.solve_ms
        return cols

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the simulation output CSV (atomically).

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file.

        Returns
        -------
        Path
            ``path``.
        """
        cols = self.columns()
        data = np.column_stack(list(cols.values()))

        def write(fh: Any) -> None:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.10g")

        return atomic_write(path, write)

    def write_metrics(self, path: str | os.PathLike[str]) -> Path:
        """Write the metrics JSON (atomically).

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file.

        Returns
        -------
        Path
            ``path``.
        """
        text = json.dumps(self.metrics(), indent=2, allow_nan=False)
        return atomic_write(path, lambda fh: fh.write(text + "\n"))

    def plot(self, path: str | os.PathLike[str] | None = None) -> Any:
        """The run's figure (see :func:`mpc_cueing.plotting.plot_result`).

        Parameters
        ----------
        path : str or os.PathLike, optional
            The PNG file; None: only return the figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        return plot_result(self, path)


def simulate(algorithm: CueingAlgorithm, platform: Platform, trajectory: Trajectory,
             perception: PerceptionModel | None = None, *, preview: str = "oracle",
             actuator: str = "ideal", decay_time: float = 1.0,
             progress: bool | None = None, hold_gc: bool = True) -> SimulationResult:
    """Run ``algorithm`` on ``platform`` against ``trajectory`` in closed loop.

    Parameters
    ----------
    algorithm : CueingAlgorithm
        Built for this platform at the trajectory's sample time.
    platform : Platform
        Its safety projection is applied to every command, its actuator model to every step.
    trajectory : Trajectory
        Uniformly sampled vehicle motion at the head (resample it first if needed).
    perception : PerceptionModel, optional
        Applied to vehicle and simulator alike; default: the algorithm's model, else identity.
    preview : str
        How the algorithm's preview window is filled: one of :data:`PREVIEW_MODES` (see
        :func:`make_preview` and :class:`Previewer`), or ``"auto"``: the best real-time mode
        the trajectory allows (:func:`default_preview`).
    actuator : str
        The platform's actuator model (``ideal``, or one the platform offers).
    decay_time : float
        Time constant of the ``decay`` preview, s.
    progress : bool, optional
        Show a progress bar; default: when the run is longer than 1000 steps and stderr is a
        terminal.
    hold_gc : bool
        Hold Python's cyclic garbage collector off during the loop, as a real-time loop
        would (default true; restored afterwards). Reference counting still frees every
        array a step makes; what the collector adds is a pause of several control steps (one
        full collection of the objects NumPy, SciPy and CasADi leave behind), landing on
        whichever step crosses the allocation threshold.

    Returns
    -------
    SimulationResult
    """
    if preview == "auto":
        preview = default_preview(trajectory)
    if preview not in PREVIEW_MODES:
        raise ConfigError(f"unknown preview mode {preview!r}; expected one of "
                          f"{', '.join(PREVIEW_MODES)} or auto")
    dt = trajectory.dt
    if abs(dt - algorithm.dt) > 1e-9 * dt:
        raise ConfigError(f"algorithm {algorithm.name!r} was built for dt = {algorithm.dt} s but "
                          f"the trajectory has dt = {dt} s")
    if algorithm.platform is not platform:
        raise ConfigError(f"algorithm {algorithm.name!r} was built for platform "
                          f"{algorithm.platform.name!r}, not for {platform.name!r}")
    missing = [c for c in algorithm.requires if getattr(trajectory, c, None) is None]
    if missing:
        raise TrajectoryError(f"algorithm {algorithm.name!r} needs the trajectory column(s) "
                              f"{', '.join(missing)}, which {trajectory.name or 'the input'!r} "
                              "does not have")
    perception = perception or algorithm.perception or IdentityPerception()
    n = trajectory.n
    ref = trajectory.reference
    n_prev = int(algorithm.preview_samples)
    state: PlatformState = platform.neutral_state()
    model = platform.actuator_model(actuator)
    model.reset(state)
    command = np.zeros((n, 6))
    pose = np.zeros((n, 6))
    vel = np.zeros((n, 6))
    acc = np.zeros((n, 6))
    lengths = np.zeros((n, state.lengths.shape[0]))
    solve_ms = np.zeros(n)
    clamps: list[tuple[int, Clamp]] = []
    previewer = Previewer(preview, trajectory, n_prev, decay_time) if n_prev else None
    if previewer is not None:
        algorithm.set_preview_guessed(previewer.effective != "oracle", previewer.effective)
    wall0 = time.perf_counter()
    algorithm.reset(trajectory.sample(0), state)
    bar = _progress(n, f"{algorithm.name} on {trajectory.name or 'input'}", progress)
    gc_was_on = gc.isenabled()
    if hold_gc:
        gc.disable()
    # one BLAS thread in the loop, as on a real-time rig (a woken BLAS thread that is not
    # scheduled stalls the step); the previous counts come back after
    blas = single_threaded_blas()
    blas.__enter__()
    try:
        for k in range(n):
            sample = trajectory.sample(k)
            window = previewer.window(k, sample) if previewer is not None else None
            t0 = time.perf_counter()
            cmd = algorithm.step(sample, window, state)
            solve_ms[k] = (time.perf_counter() - t0) * 1e3
            safe, changed = platform.project(cmd, state, dt)
            clamps.extend((k, c) for c in changed)
            state = model.step(safe, dt)
            command[k] = cmd.pose
            pose[k], vel[k], acc[k], lengths[k] = (state.pose, state.velocity,
                                                    state.acceleration, state.lengths)
            if bar is not None and k % 100 == 0:
                bar.update(min(100, n - k))
    finally:
        blas.__exit__(None, None, None)
        if gc_was_on:
            gc.enable()
    if bar is not None:
        bar.close()
    # the platform knows what its pose coordinates mean (the rail of rail-yaw turns with yaw)
    f, omega = platform.head_motion(pose, vel, acc)
    simulated = np.hstack([f, omega])
    sim_traj = Trajectory(trajectory.t, f, omega, name="simulator", allow_large=True)
    result = SimulationResult(
        t=trajectory.t.copy(), reference=ref, simulated=simulated,
        perceived_reference=perception.perceive(trajectory),
        perceived_simulated=perception.perceive(sim_traj),
        command=command, pose=pose, velocity=vel, acceleration=acc, lengths=lengths,
        solve_ms=solve_ms, clamps=clamps,
        violations=platform.check(pose, vel, acc),
        algorithm=algorithm.name, parameters=algorithm.parameters, platform=platform,
        perception=perception, scenario=trajectory.name, preview=preview,
        diagnostics=algorithm.diagnostics(), wall_time_s=time.perf_counter() - wall0)
    return result


def _progress(total: int, desc: str, enabled: bool | None) -> Any:
    if enabled is None:
        enabled = total > 1000 and sys.stderr.isatty()
    if not enabled:
        return None
    return tqdm(total=total, desc=desc, unit="step", leave=False, mininterval=0.5)


def result_summary(result: SimulationResult) -> str:
    """One line: algorithm, platform, scenario, score, violations, median solve time."""
    m = result.metrics()
    return (f"{result.algorithm} on {result.platform.name} / {result.scenario}: "
            f"score {m['score']:.3f}, violations {m['violations']}, clamps {m['clamps']}, "
            f"solve median {m['solve_ms']['median']:.3f} ms "
            f"(mpc_cueing {__version__})")
