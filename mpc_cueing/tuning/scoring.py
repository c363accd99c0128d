"""What makes a tuning run feasible and how its score is weighted: the infeasible floor of the
objective, the channel weights of the score (:func:`parse_weights`) and the peak use of every
limit in a run (:func:`peak_use`), which the tuning record reports as its active limits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..constants import CHANNELS, POSE_NAMES
from ..cueing.base import ConfigError

__all__ = ["INFEASIBLE", "ACTIVE_THRESHOLD", "parse_weights", "peak_use"]

#: Objective floor of an infeasible run.
INFEASIBLE = 1.0e3
#: A limit whose peak use is at least this fraction counts as active.
ACTIVE_THRESHOLD = 0.95


def parse_weights(spec: str | Mapping[str, float] | Sequence[float] | None) -> np.ndarray:
    """Channel weights of the tuning score, from text, a table by channel or six numbers.

    Parameters
    ----------
    spec : str, mapping, sequence of float or None
        ``"f_x=2,omega_y=0.5"`` (the ``--weights`` flag), a dict by channel name, or six
        numbers in the channel order (f_x, f_y, f_z, omega_x, omega_y, omega_z); None or an
        empty string for all 1. Channels not named weigh 1.

    Returns
    -------
    ndarray, shape (6,)
        The weights, in the channel order.

    Raises
    ------
    ConfigError
        For an unknown channel or a negative weight (or all zero).
    """
    w = np.ones(6)
    if spec is None or (isinstance(spec, str) and not spec.strip()):
        return w
    if isinstance(spec, str):
        items = {}
        for part in spec.split(","):
            if "=" not in part:
                raise ConfigError(f"--weights: expected channel=value pairs, got {part!r}")
            k, v = (s.strip() for s in part.split("=", 1))
            try:
                items[k] = float(v)
            except ValueError:
                raise ConfigError(f"--weights: {k}: not a number: {v!r}") from None
        spec = items
    if isinstance(spec, Mapping):
        for k, v in spec.items():
            if k not in CHANNELS:
                raise ConfigError(f"weights: unknown channel {k!r}; expected one of "
                                  f"{', '.join(CHANNELS)}")
            w[CHANNELS.index(k)] = float(v)
    else:
        w = np.asarray(spec, dtype=float).reshape(-1)
        if w.shape != (6,):
            raise ConfigError(f"weights: expected 6 values, got {w.shape[0]}")
    if np.any(~np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ConfigError(f"weights must be finite, >= 0 and not all zero, got {w.tolist()}")
    return w


def peak_use(result: Any) -> dict[str, float]:
    """Peak use of every limit in a run, as a fraction of the limit (1 = at the limit).

    Per DOF the platform has: position (``x``, ``roll``...; against the bound on the side
    the pose went to), velocity (``x.velocity``...) and acceleration; over the actuators,
    their length from mid-stroke against the half-stroke (``actuator.length``) and speed
    (``actuator.speed``). Infinite limits are left out.

    Parameters
    ----------
    result : SimulationResult
        A harness run (:func:`mpc_cueing.harness.simulate`): its platform, poses, velocities,
        accelerations and actuator lengths.

    Returns
    -------
    dict of str to float
        Peak use by limit name.
    """
    plat = result.platform
    lim = plat.limits
    out: dict[str, float] = {}
    for j, n in enumerate(POSE_NAMES):
        if n not in plat.dofs:
            continue
        lo, hi = lim.position[j]
        p = result.pose[:, j]
        use = 0.0
        if np.isfinite(hi) and hi > 0:
            use = max(use, float(p.max() / hi))
        if np.isfinite(lo) and lo < 0:
            use = max(use, float(p.min() / lo))
        out[n] = use
        for arr, q, bound in ((result.velocity, "velocity", lim.velocity[j]),
                              (result.acceleration, "acceleration", lim.acceleration[j])):
            if np.isfinite(bound) and bound > 0:
                out[f"{n}.{q}"] = float(np.max(np.abs(arr[:, j])) / bound)
    act = plat.actuator_limits
    if act is not None and result.lengths.shape[1]:
        mid = 0.5 * (act.min_length + act.max_length)
        half = 0.5 * (act.max_length - act.min_length)
        out["actuator.length"] = float(np.max(np.abs(result.lengths - mid) / half))
        if result.lengths.shape[0] > 1:
            jac = plat.jacobian(result.pose)
            speed = np.abs(np.einsum("kij,kj->ki", jac, result.velocity))
            out["actuator.speed"] = float(np.max(speed / act.max_velocity))
    return out
