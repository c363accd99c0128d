"""Resampling of a raw log onto the uniform grid the algorithms run on (repeated timestamps,
holds and gaps, anti-alias filter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from .checks import TrajectoryError


# ---------------------------------------------------------------------- real logs
@dataclass(frozen=True)
class ResampleReport:
    """What :func:`resample_log` did to a raw log.

    Attributes
    ----------
    n_in, n_out : int
        Rows read and samples produced.
    duplicate_times : int
        Rows sharing a timestamp with the previous row (averaged into one).
    held_rows : int
        Rows dropped as sample-and-hold repeats of the previous value.
    gaps : list of (float, float)
        Intervals (t_start, t_end), s, longer than ``gap_factor`` times the median step,
        bridged by linear interpolation.
    source_dt : float
        Median source step, s.
    antialiased : bool
        Whether a low-pass filter was applied before decimation.
    resampled : bool
        False when the file was already on the requested grid and its values were kept as read.
    time_shift : float
        Seconds subtracted from the file's time so that the trajectory starts at 0.
    warnings : tuple of str
        What the caller should tell the user: repeated timestamps averaged, gaps bridged.
    """

    n_in: int
    n_out: int
    duplicate_times: int
    held_rows: int
    gaps: list[tuple[float, float]]
    source_dt: float
    antialiased: bool
    resampled: bool = True
    time_shift: float = 0.0
    warnings: tuple[str, ...] = ()


def resample_log(t: np.ndarray, values: np.ndarray, dt: float, *, antialias: bool = True,
                 collapse_holds: int = 4, gap_factor: float = 5.0,
                 max_gap: float | None = None) -> tuple[np.ndarray, np.ndarray, ResampleReport]:
    """Put a raw, possibly messy log onto a uniform grid of step ``dt``.

    Steps, in order:

    1. rows with the same timestamp are averaged (loggers that write twice per tick);
    2. sample-and-hold repeats (a row whose every value equals the previous row's, in runs of
       at most ``collapse_holds`` rows) are dropped: the value belongs to the first row's time,
       so interpolating through the repeats would add a staircase delay. Longer runs are kept:
       they are a genuinely constant signal;
    3. the cleaned samples (irregular, jittered) are linearly interpolated onto the uniform grid;
       gaps longer than ``gap_factor`` median steps are reported (and rejected if longer than
       ``max_gap``);
    4. anti-aliasing, when the target step is coarser than the source step: the signal is first
       interpolated onto a uniform grid at the source's median step, filtered there with a
       4th-order Butterworth low-pass at 80 % of the target Nyquist frequency, applied forward and
       backward (``filtfilt``: zero phase, so no lag is added to the cues), and then sampled at
       ``dt``. Without it, vibration above the target Nyquist frequency folds into the cueing band.

    Parameters
    ----------
    t : array_like, shape (N,)
        Timestamps, s; non-decreasing (sorted), jitter and repeats allowed.
    values : array_like, shape (N, M)
        The channels.
    dt : float
        Target step, s.
    antialias : bool
        Apply step 4; without it, vibration above the target Nyquist frequency folds into the
        cueing band.
    collapse_holds : int
        Longest run of repeated rows dropped in step 2 (0: keep every row).
    gap_factor : float
        A gap longer than this many median steps is reported in ``report``.
    max_gap : float, optional
        Longest gap bridged by interpolation, s; a longer one raises
        :class:`TrajectoryError`. None accepts any gap (still reported).

    Returns
    -------
    t_new : ndarray, shape (K,)
    values_new : ndarray, shape (K, M)
    report : ResampleReport
    """
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if not (dt > 0 and math.isfinite(dt)):
        raise TrajectoryError(f"resample: dt must be a positive number of seconds, got "
                              f"{float(dt)!r}")
    if t.ndim != 1 or values.shape[0] != t.shape[0]:
        raise TrajectoryError(f"resample: t has shape {t.shape} but values {values.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
        raise TrajectoryError("resample: non-finite time or value")
    d = np.diff(t)
    if np.any(d < 0):
        i = int(np.argmax(d < 0))
        raise TrajectoryError(f"resample: time goes backwards at sample {i + 1}, counting "
                              f"from 0 ({float(t[i + 1])!r} s after {float(t[i])!r} s)")
    n_in = t.shape[0]
    # 1. duplicate timestamps -> mean
    uniq, inverse, counts = np.unique(t, return_inverse=True, return_counts=True)
    dup = int(n_in - uniq.shape[0])
    if dup:
        acc = np.zeros((uniq.shape[0], values.shape[1]))
        np.add.at(acc, inverse, values)
        values = acc / counts[:, None]
        t = uniq
    # 2. sample-and-hold repeats
    held = 0
    if collapse_holds > 0 and t.shape[0] > 2:
        same = np.all(values[1:] == values[:-1], axis=1)
        keep = np.ones(t.shape[0], dtype=bool)
        i = 0
        while i < same.shape[0]:
            if same[i]:
                j = i
                while j < same.shape[0] and same[j]:
                    j += 1
                run = j - i
                if run <= collapse_holds:
                    keep[i + 1:j + 1] = False
                    held += run
                i = j
            else:
                i += 1
        keep[-1] = True
        t, values = t[keep], values[keep]
    if t.shape[0] < 2:
        raise TrajectoryError("resample: fewer than 2 distinct samples")
    steps = np.diff(t)
    src_dt = float(np.median(steps))
    gaps = [(float(t[i]), float(t[i + 1])) for i in np.flatnonzero(steps > gap_factor * src_dt)]
    if max_gap is not None:
        for a, b in gaps:
            if b - a > max_gap:
                raise TrajectoryError(f"resample: a gap of {b - a:.3g} s at t = {a:.6g} s exceeds "
                                      f"max_gap = {max_gap:g} s")
    n_out = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    t_new = t[0] + dt * np.arange(n_out)
    do_aa = antialias and dt > 1.25 * src_dt and t.shape[0] > 30
    if do_aa:
        n_fine = int(math.floor((t[-1] - t[0]) / src_dt)) + 1
        t_fine = t[0] + src_dt * np.arange(n_fine)
        fine = np.column_stack([np.interp(t_fine, t, v) for v in values.T])
        wn = min(0.8 * (0.5 / dt) / (0.5 / src_dt), 0.99)
        sos = sps.butter(4, wn, output="sos")
        padlen = min(3 * 2 * sos.shape[0], n_fine - 1)
        fine = sps.sosfiltfilt(sos, fine, axis=0, padlen=padlen)
        out = np.column_stack([np.interp(t_new, t_fine, v) for v in fine.T])
    else:
        out = np.column_stack([np.interp(t_new, t, v) for v in values.T])
    report = ResampleReport(n_in=n_in, n_out=n_out, duplicate_times=dup, held_rows=held,
                            gaps=gaps, source_dt=src_dt, antialiased=do_aa)
    return t_new, out, report
