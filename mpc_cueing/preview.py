"""The preview an algorithm is given each step: the reference rows ahead, from the true future
(``oracle``) or predicted from the samples so far (``hold``, ``decay``, ``vehicle``, ``lap``).
:func:`make_preview` builds the offline modes' previews of a whole trajectory, :class:`Previewer`
predicts live, one step at a time, as :func:`mpc_cueing.harness.simulate` and the runtime loop
call it.
"""

from __future__ import annotations

import warnings
from collections.abc import Collection
from typing import Any

import numpy as np

from .cueing.base import ConfigError
from .cueing.mpc import MPCCueing
from .perception.base import REST
from .prediction.lap import LapMemory
from .prediction.vehicle import DRIVER_COLUMNS, VehiclePredictor
from .signals import Trajectory

#: How the future reference is predicted for algorithms that use a preview.
#: ``oracle``: the true future (offline design; an upper bound for real-time modes), and the
#: vehicle at rest past the trajectory's end;
#: ``hold``: the current sample held (a simulator without prediction);
#: ``decay``: the current deviation from rest decaying exponentially to rest;
#: ``vehicle``: the vehicle model run forward from the car's state with the driver's inputs
#: held (:class:`~mpc_cueing.prediction.vehicle.VehiclePredictor`; needs the driver-input
#: columns, else ``hold`` with a warning);
#: ``lap``: the laps driven before, by distance along the lap
#: (:class:`~mpc_cueing.prediction.lap.LapMemory`; needs ``lap_distance``, else as
#: ``vehicle``), the vehicle model (or ``hold``) until a lap has been driven.
PREVIEW_MODES = ("oracle", "hold", "decay", "vehicle", "lap")
#: The modes that use only what a simulator knows at run time.
REALTIME_MODES = ("hold", "decay", "vehicle", "lap")


def make_preview(reference: np.ndarray, k: int, n: int, mode: str, dt: float,
                 decay_time: float = 1.0) -> np.ndarray:
    """Preview rows ``k .. k+n-1`` of a (N, 6) reference under a preview ``mode``.

    Parameters
    ----------
    reference : ndarray, shape (N, 6)
        Full reference (specific force with gravity, angular velocity).
    k : int
        Current sample.
    n : int
        Rows wanted (row 0 is sample ``k``).
    mode : {"oracle", "hold", "decay"}
    dt : float
        Sample time, s.
    decay_time : float
        Time constant of ``decay``, s.

    Returns
    -------
    ndarray, shape (n, 6)
        Past the end of the reference, ``oracle`` is the vehicle at rest (:data:`REST`). The
        trajectory says nothing of what comes after it, as the offline design, which ends at
        rest and has no cost past the end, does not ask; holding the last sample instead
        invents a sustained motion. Measured with the MPC on the hexapod (Reid & Nahon; a 3 s
        horizon of 16 blocks from 0.02 s): the bumpy road, which ends in the middle of a
        bump, scored 0.0600 with the last sample held and 0.0287 at rest (the offline
        design 0.0364); the other six scenarios changed by at most 0.6 %.
    """
    if mode == "oracle":
        rows = reference[k:k + n]
        if rows.shape[0] < n:
            rows = np.vstack([rows, np.repeat(REST[None, :], n - rows.shape[0], axis=0)])
        return rows
    cur = reference[k]
    if mode == "hold":
        return np.repeat(cur[None, :], n, axis=0)
    if mode == "decay":
        w = np.exp(-np.arange(n) * dt / decay_time)[:, None]
        return REST + w * (cur - REST)
    if mode in ("vehicle", "lap"):
        raise ConfigError(f"preview mode {mode!r} predicts from the samples so far: use a "
                          "Previewer, not make_preview")
    raise ConfigError(f"unknown preview mode {mode!r}; expected one of {', '.join(PREVIEW_MODES)}")


def auto_preview(columns: Collection[str]) -> tuple[str, str]:
    """The best real-time preview mode for inputs carrying ``columns``, and why.

    ``lap`` with a ``lap_distance`` column, ``vehicle`` with every driver-input column
    (:data:`~mpc_cueing.prediction.vehicle.DRIVER_COLUMNS`), else ``hold``.

    Parameters
    ----------
    columns : collection of str
        The optional columns present, by their key in
        :data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`.

    Returns
    -------
    mode : str
        ``lap``, ``vehicle`` or ``hold``.
    why : str
        A phrase saying which columns decided it.
    """
    if "lap_distance" in columns:
        return "lap", "the input carries lap_distance"
    if all(c in columns for c in DRIVER_COLUMNS):
        return "vehicle", f"the input carries the driver inputs {','.join(DRIVER_COLUMNS)}"
    lacking = [c for c in DRIVER_COLUMNS if c not in columns]
    return "hold", (f"the input carries no lap_distance and lacks the driver input(s) "
                    f"{','.join(lacking)}")


def default_preview(trajectory: Trajectory) -> str:
    """The best real-time preview mode ``trajectory`` allows: ``lap`` on a circuit (a
    ``lap_distance`` column), ``vehicle`` with the driver-input columns, else ``hold``
    (:func:`auto_preview` of its columns).

    Parameters
    ----------
    trajectory : Trajectory
        The input.
    """
    return auto_preview(trajectory.optional())[0]


class Previewer:
    """Fills the preview window of every step of one run, causally for the real-time modes.

    The same object serves ``simulate`` (built from the trajectory) and the live loop of
    ``mpc-cueing run`` (:meth:`live`, from the columns the telemetry carries): both call
    :meth:`window` once per step with the step's sample.

    Parameters
    ----------
    mode : str
        One of :data:`PREVIEW_MODES`.
    trajectory : Trajectory
        The run's input (``oracle`` reads its future; the others only the current sample).
    n : int
        Rows of a window.
    decay_time : float
        Time constant of ``decay``, s.
    trust_time : float, optional
        s: a model's prediction (``vehicle``) is trusted near and fades into the blend guess
        of the MPC's held previews (the low-passed reference held, the band-limited rest
        decaying, with the MPC's default ``hold`` times) as ``exp(-t / trust_time)`` over the
        horizon: the model knows the car's response to what the driver does now, not what
        the driver does next. Default :data:`VEHICLE_TRUST_TIME`; 0 or None: the model alone.

    Attributes
    ----------
    effective : str
        The mode the windows come from: ``mode``, or ``hold`` when the trajectory lacks the
        columns ``vehicle`` needs (a ``UserWarning`` says so, once).
    needs : tuple of str
        The optional columns every sample must carry for :attr:`effective`.
    """

    def __init__(self, mode: str, trajectory: Trajectory, n: int,
                 decay_time: float = 1.0, trust_time: float | None = None) -> None:
        self.ref: np.ndarray | None = trajectory.reference
        self._setup(mode, trajectory.dt, n, trajectory.optional(), trajectory.name,
                    decay_time, trust_time)

    @classmethod
    def live(cls, mode: str, dt: float, n: int, columns: Collection[str],
             decay_time: float = 1.0, trust_time: float | None = None,
             name: str = "the telemetry") -> Previewer:
        """A previewer for samples that arrive one at a time (no future is known).

        Parameters
        ----------
        mode : str
            One of :data:`REALTIME_MODES`.
        dt : float
            Control step, s.
        n : int
            Rows of a window.
        columns : collection of str
            The optional columns the samples carry (keys of
            :data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`).
        decay_time, trust_time : float
            As for the constructor.
        name : str
            What the samples are, for the warning when a mode falls back to ``hold``.

        Raises
        ------
        ConfigError
            If ``mode`` is not a real-time mode.
        """
        if mode not in REALTIME_MODES:
            raise ConfigError(f"preview mode {mode!r} needs the future; live, expected one of "
                              f"{', '.join(REALTIME_MODES)}")
        self = cls.__new__(cls)
        self.ref = None
        self._setup(mode, dt, n, columns, name, decay_time, trust_time)
        return self

    def _setup(self, mode: str, dt: float, n: int, columns: Collection[str], name: str,
               decay_time: float, trust_time: float | None) -> None:
        if mode not in PREVIEW_MODES:
            raise ConfigError(f"unknown preview mode {mode!r}; expected one of "
                              f"{', '.join(PREVIEW_MODES)}")
        self.mode, self.n, self.decay_time = mode, int(n), float(decay_time)
        self.dt = float(dt)
        self.effective = mode
        self.needs: tuple[str, ...] = ()
        self._predict = None
        self.predictor: Any = None
        self._vehicle: Any = None
        has_driver = all(c in columns for c in DRIVER_COLUMNS)
        has_lap = "lap_distance" in columns
        if mode in ("vehicle", "lap") and n:
            vehicle = None
            if has_driver:
                vehicle = VehiclePredictor(self.dt, self.n)
            elif mode == "vehicle" or not has_lap:
                lacking = [c for c in DRIVER_COLUMNS if c not in columns]
                warnings.warn(f"preview {mode!r}: {name or 'the input'!r} has no "
                              f"{', '.join(lacking)} column(s): the current sample is held "
                              "(preview 'hold') instead", UserWarning, stacklevel=4)
            if mode == "lap" and has_lap:
                self.predictor = LapMemory(self.dt, self.n, fallback=(
                    vehicle.predict if vehicle is not None else None))
                self.effective = "lap"
                self.needs = ("lap_distance",) + (DRIVER_COLUMNS if vehicle is not None else ())
            elif vehicle is not None:
                self.predictor = vehicle
                self.effective = "vehicle"
                self.needs = DRIVER_COLUMNS
            else:
                self.effective = "hold"
            if self.predictor is not None:
                self._vehicle = vehicle
                self._predict = self.predictor.predict
        tt = VEHICLE_TRUST_TIME if trust_time is None else float(trust_time)
        self._trust = None
        if self.effective in ("vehicle", "lap") and tt > 0 and self.n:
            hd = MPCCueing.default_parameters()["hold"]
            t = self.dt * np.arange(self.n)[:, None]
            self._trust = np.exp(-t / tt)
            self._lp_gain = 1.0 - np.exp(-self.dt / np.asarray(hd["lowpass_time"], float))
            self._decay = np.exp(-t / np.asarray(hd["decay_time"], float)[None, :])
            tb = np.broadcast_to(np.asarray(hd["band_time"], float), (6,))
            self._band_gain = np.where(tb > 0, 1.0 - np.exp(-self.dt / np.where(tb > 0, tb, 1.0)),
                                       1.0)
        self._lp: np.ndarray | None = None
        self._band: np.ndarray | None = None

    def reset(self) -> None:
        """Start a new run: the predictors forget the samples so far (a fresh
        :class:`Previewer` of the same mode and columns, without rebuilding the model)."""
        if self.predictor is not None:
            self.predictor.reset()
            if self._vehicle is not None and self._vehicle is not self.predictor:
                self._vehicle.reset()
        self._lp = self._band = None

    def window(self, k: int, sample: Any) -> np.ndarray:
        """Preview rows ``k .. k + n - 1`` at step ``k``, shape (n, 6).

        Parameters
        ----------
        k : int
            The step (calls come in order, one per step: the real-time modes keep state).
        sample : Sample
            The step's sample (what the real-time modes predict from).
        """
        if self._predict is not None:
            rows = self._predict(sample)
            if self._trust is None:
                return rows
            dev = sample.reference - REST
            self._lp = dev.copy() if self._lp is None else self._lp + self._lp_gain * (
                dev - self._lp)
            # (as MPCCueing's blend: the band-limited rest decays, what it removes is in row
            # 0 only)
            rest = dev - self._lp
            self._band = np.zeros(6) if self._band is None else np.where(
                self._band_gain == 1.0, rest, self._band + self._band_gain * (rest - self._band))
            guess = REST + self._lp[None, :] + self._decay * self._band[None, :]
            guess[0] += rest - self._band
            if getattr(self.predictor, "from_memory", False):
                return rows
            return guess + self._trust * (rows - guess)
        if self.ref is None:  # live: hold and decay read the present sample only
            return make_preview(sample.reference[None, :], 0, self.n, self.effective, self.dt,
                                self.decay_time)
        return make_preview(self.ref, k, self.n, self.effective, self.dt, self.decay_time)


#: Default ``trust_time`` of :class:`Previewer`, s (chosen on the hexapod's lane change,
#: slalom and step steer with the driver model's default, against 0.5 s, 1.5 s, 2 s and
#: none; ``benchmarks/predictors.py``).
VEHICLE_TRUST_TIME = 1.0
