"""One Objective Motion Cueing Test measurement: a sine of one OMCT frequency on one axis run in
the harness (:class:`OmctCase`, :func:`run_omct_case`), and the gain and phase of each response
fitted to it (:func:`fit_sinusoid`). The test's frequencies and axes are
:data:`OMCT_FREQUENCIES` and :data:`OMCT_AXES`; the suite is :mod:`mpc_cueing.bench.omct`.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..constants import G
from ..cueing import make_algorithm
from ..cueing.base import ConfigError
from ..harness import simulate
from ..perception import get_perception
from ..platforms import load_platform
from ..platforms.base import PlatformError
from ..signals import Trajectory, TrajectoryError
from .runner import Variant

#: The 12 OMCT frequencies, rad/s (0.100 ... 15.85, log-spaced, 5 per decade).
OMCT_FREQUENCIES: np.ndarray = 0.1 * 10.0 ** (np.arange(12) / 5.0)

#: axis -> (input channel, default amplitude SI, [(response name, output channel)]).
OMCT_AXES: dict[str, tuple[int, float, list[tuple[str, int]]]] = {
    "surge": (0, 1.0, [("surge", 0), ("surge->pitch", 4)]),
    "sway": (1, 1.0, [("sway", 1), ("sway->roll", 3)]),
    "heave": (2, 1.0, [("heave", 2)]),
    "roll": (3, 0.1, [("roll", 3)]),
    "pitch": (4, 0.1, [("pitch", 4)]),
    "yaw": (5, 0.1, [("yaw", 5)]),
}
#: Units of each response's gain (output per input).
RESPONSE_UNITS = {"surge": "-", "sway": "-", "heave": "-", "roll": "-", "pitch": "-",
                  "yaw": "-", "surge->pitch": "rad/s per m/s^2", "sway->roll": "rad/s per m/s^2"}


def fit_sinusoid(t: np.ndarray, y: np.ndarray, omega: float) -> tuple[float, float, float, float]:
    """Least-squares fit ``y ~ a sin(omega t) + b cos(omega t) + c``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, s (best over an integer number of periods).
    y : ndarray, shape (N,)
        The signal to fit (any unit; the amplitude and offset come out in it).
    omega : float
        Frequency, rad/s.

    Returns
    -------
    amplitude : float
        ``sqrt(a^2 + b^2)``.
    phase : float
        rad, in (-pi, pi]: ``y ~ amplitude sin(omega t + phase) + c``.
    offset : float
        ``c``.
    residual : float
        RMS of the fit's residual over the amplitude (0 for a pure sinusoid; inf when the
        amplitude is 0).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    a, b, c = coef
    amp = float(math.hypot(a, b))
    res = float(np.sqrt(np.mean((y - basis @ coef) ** 2)))
    return amp, float(math.atan2(b, a)), float(c), (res / amp if amp > 0 else math.inf)


def _timing(omega: float, dt: float, settle_min: float, settle_periods: float,
            fit_min: float) -> tuple[int, int]:
    """(settling samples, fitting samples: an integer number of periods)."""
    period = 2 * math.pi / omega
    settle = max(settle_min, settle_periods * period)
    n_periods = max(1, math.ceil(fit_min / period))
    return int(round(settle / dt)), int(round(n_periods * period / dt))


def sine_input(axis: str, omega: float, amplitude: float, dt: float, n: int) -> Any:
    """The OMCT input trajectory: rest plus ``amplitude sin(omega t)`` on the axis' channel.

    Rest is the vehicle level and still: specific force (0, 0, g), no rotation. The input
    starts at ``t = 0`` with the sine at zero.

    Parameters
    ----------
    axis : str
        One of :data:`OMCT_AXES` (``surge``, ``sway``, ``heave``: specific force;
        ``roll``, ``pitch``, ``yaw``: angular velocity; body frame at the head).
    omega : float
        Frequency, rad/s.
    amplitude : float
        Amplitude, m/s^2 for the force axes, rad/s for the rate axes.
    dt : float
        Sample time, s.
    n : int
        Number of samples.

    Returns
    -------
    Trajectory
        The input, named ``omct-<axis>-<omega>``.
    """
    ch = OMCT_AXES[axis][0]
    t = np.arange(n) * dt
    ref = np.zeros((n, 6))
    ref[:, 2] = G
    ref[:, ch] += amplitude * np.sin(omega * t)
    return Trajectory.from_reference(t, ref, name=f"omct-{axis}-{omega:.3f}")


@dataclass(frozen=True)
class OmctCase:
    """One OMCT run: an algorithm on a platform, one axis, one frequency.

    The run lasts a settling time (``max(settle_min, settle_periods`` periods``)``) then a
    whole number of periods covering at least ``fit_min``, over which the response is
    fitted.

    Attributes
    ----------
    platform : str
        Preset name or TOML file.
    variant : Variant
        The algorithm, its preview mode and parameter overrides.
    axis : str
        One of :data:`OMCT_AXES`.
    omega : float
        Input frequency, rad/s.
    amplitude : float
        Input amplitude, m/s^2 (force axes) or rad/s (rate axes).
    perception : str
        Perception model given to the algorithm (the OMCT itself measures the motion).
    dt : float
        Control step, s.
    settle_min : float
        Shortest settling time before the fit, s.
    settle_periods : float
        Settling time in periods of the input, when longer than ``settle_min``.
    fit_min : float
        Shortest fitting window, s (rounded up to whole periods).
    """

    platform: str
    variant: Variant
    axis: str
    omega: float
    amplitude: float
    perception: str = "reid-nahon"
    dt: float = 0.01
    settle_min: float = 8.0
    settle_periods: float = 0.5
    fit_min: float = 3.0

    def failed(self, reason: str) -> dict[str, Any]:
        """The record of a run whose worker died.

        Parameters
        ----------
        reason : str
            What happened, for the report.

        Returns
        -------
        dict
            An ``error`` record of this case (see :meth:`record`).
        """
        return self.record("error", reason)

    def record(self, status: str, reason: str = "", **kw: Any) -> dict[str, Any]:
        """A result record of this case.

        Parameters
        ----------
        status : {"ok", "n/a", "error"}
            The outcome (``n/a``: the algorithm does not apply to the platform or input).
        reason : str
            Why, when not ``ok``.
        **kw
            More fields of the record (``responses``, ``violations``, ...).

        Returns
        -------
        dict
            The case's platform, variant label, axis, frequency (rad/s) and amplitude, the
            status and reason, and ``kw``.
        """
        return {"platform": self.platform, "variant": self.variant.label, "axis": self.axis,
                "omega": self.omega, "amplitude": self.amplitude, "status": status,
                "reason": reason, **kw}


def run_omct_case(case: OmctCase) -> dict[str, Any]:
    """Run one OMCT case in the harness and fit its responses; never raises.

    Parameters
    ----------
    case : OmctCase
        The run.

    Returns
    -------
    dict
        Its record (:meth:`OmctCase.record`): status ``ok``, ``n/a`` (the algorithm does not
        apply) or ``error``; when ``ok``, ``responses`` by name with the gain (output per
        input; see ``RESPONSE_UNITS``), phase (deg), offset, fit residual and whether it is
        flagged nonlinear, and the violation and clamp counts.
    """
    t0 = time.perf_counter()
    n_settle, n_fit = _timing(case.omega, case.dt, case.settle_min, case.settle_periods,
                              case.fit_min)
    traj = sine_input(case.axis, case.omega, case.amplitude, case.dt, n_settle + n_fit)
    try:
        platform = load_platform(case.platform)
        perception = get_perception(case.perception)
        alg = make_algorithm(case.variant.algorithm, platform, case.dt, perception,
                             parameters=case.variant.parameter_dict())
        res = simulate(alg, platform, traj, perception, preview=case.variant.preview or "hold",
                       progress=False)
    except (ConfigError, PlatformError) as exc:
        return case.record("n/a", f"{type(exc).__name__}: {exc}")
    except TrajectoryError as exc:
        reason = re.sub(r"'omct-[^']*'", "the OMCT input (f and omega only)", str(exc))
        status = "n/a" if "needs the trajectory column" in reason else "error"
        return case.record(status, reason)
    except Exception as exc:  # noqa: BLE001 - recorded, the suite goes on
        return case.record("error", f"{type(exc).__name__}: {exc}")
    sl = slice(n_settle, n_settle + n_fit)
    t = traj.t[sl]
    responses = {}
    for name, ch in OMCT_AXES[case.axis][2]:
        y = res.simulated[sl, ch]
        amp, ph, off, resid = fit_sinusoid(t, y, case.omega)
        responses[name] = {"gain": amp / case.amplitude, "phase_deg": math.degrees(ph),
                           "offset": off, "residual": resid if math.isfinite(resid) else None,
                           "nonlinear": bool(resid > 0.1) if math.isfinite(resid) else False}
    return case.record("ok", responses=responses, violations=len(res.violations),
                       clamps=len(res.clamps), wall_s=time.perf_counter() - t0,
                       duration_s=float(traj.duration))
