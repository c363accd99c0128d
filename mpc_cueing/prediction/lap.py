"""Lap memory: on a circuit, the reference recorded on earlier laps previews the current one.

A driver on a circuit repeats the lap: where the car is on the lap says much of what the next
seconds hold (the braking point, the corner after it). :class:`LapMemory` records the
reference of every lap against the distance along it (the trajectory's ``lap_distance``
column, or ``v_x`` integrated from the start line when the lap's length is given), and from
the second lap on predicts the horizon by reading the last complete lap forward from the
current distance, at the lap's own pace scaled by the ratio of the current speed to the
recorded one. The measured sample is the truth now: the prediction starts from it, and its
difference from the recorded lap fades over ``blend_time`` (the lap differs: a later braking
point, another line, more speed), so the near horizon follows the current lap and the far one
the recorded lap.

Before a lap has been completed (and for inputs that are not laps) the predictor asks its
``fallback`` (the vehicle-model predictor, or the current sample held).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..signals import Sample

__all__ = ["LapMemory"]


class LapMemory:
    """The reference of earlier laps, indexed by distance along the lap (module docstring).

    Call :meth:`predict` once per control step, in order, with every sample.

    Parameters
    ----------
    dt : float
        Control step, s.
    n : int
        Rows of a prediction (row 0 is the current sample).
    fallback : callable, optional
        ``fallback(sample) -> (n, 6)`` rows while no lap is recorded; default: the current
        sample held.
    blend_time : float
        s (default 1.0): the current sample's difference from the recorded lap at the same
        distance decays as ``exp(-t / blend_time)`` over the horizon.
    lap_length : float, optional
        m: the lap's length, to count the distance from ``v_x`` when the samples have no
        ``lap_distance`` (the distance then starts at 0 at the first sample).
    """

    def __init__(self, dt: float, n: int,
                 fallback: Callable[[Sample], np.ndarray] | None = None,
                 blend_time: float = 1.0, lap_length: float | None = None) -> None:
        if not (dt > 0 and n >= 1 and blend_time > 0):
            raise ValueError(f"LapMemory: expected dt > 0, n >= 1, blend_time > 0, got dt = "
                             f"{dt!r}, n = {n!r}, blend_time = {blend_time!r}")
        if lap_length is not None and not (math.isfinite(lap_length) and lap_length > 0):
            raise ValueError(f"LapMemory: lap_length must be a positive length in m, got "
                             f"{lap_length!r}")
        self.dt, self.n = float(dt), int(n)
        self.fallback = fallback
        self.blend_time = float(blend_time)
        self.lap_length = lap_length
        self._t = self.dt * np.arange(self.n)
        self._w = np.exp(-self._t / self.blend_time)[:, None]
        self.reset()

    def reset(self) -> None:
        """Forget every lap (a new run)."""
        self._s: list[float] = []
        self._v: list[float] = []
        self._rows: list[np.ndarray] = []
        self._odo = 0.0
        self._last_s: float | None = None
        self._mem: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.laps = 0
        self.memory_steps = 0
        #: whether the last prediction came from a recorded lap (else from the fallback)
        self.from_memory = False

    def _distance(self, sample: Sample) -> float:
        e = sample.extras
        if "lap_distance" in e:
            return float(e["lap_distance"])
        if self.lap_length is None or "v_x" not in e:
            raise KeyError("lap memory: the sample has no lap_distance, and no lap_length was "
                           "given to count one from v_x")
        if self._last_s is not None:
            self._odo += max(float(e["v_x"]), 0.0) * self.dt
        return self._odo % self.lap_length

    def predict(self, sample: Sample) -> np.ndarray:
        """The predicted reference rows ``k .. k + n - 1``, shape (n, 6), row 0 the sample.

        Parameters
        ----------
        sample : Sample
            The current sample, with ``lap_distance`` (or ``v_x``, given ``lap_length``).
        """
        s = self._distance(sample)
        ref = sample.reference
        # a new lap: the distance falls by more than half (not the jitter of a log)
        if self._last_s is not None and s < 0.5 * self._last_s:
            self._close_lap()
        self._last_s = s
        v = float(sample.extras.get("v_x", math.nan))
        self._s.append(s)
        self._v.append(v)
        self._rows.append(ref.copy())
        self.from_memory = self._mem is not None
        if self._mem is None:
            if self.fallback is not None:
                return self.fallback(sample)
            return np.repeat(ref[None, :], self.n, axis=0)
        self.memory_steps += 1
        s_mem, v_mem, rows = self._mem
        lap_n = s_mem.shape[0]
        # where the recorded lap was at this distance (fractional sample index)
        i0 = float(np.interp(s, s_mem, np.arange(lap_n)))
        pace = 1.0
        if math.isfinite(v):
            vm = float(np.interp(s, s_mem, v_mem))
            if math.isfinite(vm) and vm > 1.0:
                pace = min(max(v / vm, 0.5), 2.0)
        idx = i0 + pace * np.arange(self.n)
        # the recorded lap is followed by itself (the memory holds it twice, end to end)
        idx = np.minimum(idx, rows.shape[0] - 1.0)
        lo = np.floor(idx).astype(int)
        hi = np.minimum(lo + 1, rows.shape[0] - 1)
        fr = (idx - lo)[:, None]
        pred = rows[lo] * (1.0 - fr) + rows[hi] * fr
        return pred + self._w * (ref - pred[0])[None, :]

    def _close_lap(self) -> None:
        """The lap just ended: it becomes the memory (if it covers most of a lap)."""
        s = np.asarray(self._s)
        if s.size >= 2 and s[-1] - s[0] > 0.5 * max(s[-1], 1.0):
            s = np.maximum.accumulate(s)
            v = np.asarray(self._v)
            rows = np.asarray(self._rows)
            self._mem = (s, v, np.vstack([rows, rows]))
            self.laps += 1
        self._s, self._v, self._rows = [], [], []
