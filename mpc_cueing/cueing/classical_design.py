"""The design of the classical washout's parameters: the generic table, the design envelope and
the values derived from a platform's limits (corner poses, actuator derating, the translation
and rotation channels' corner frequencies), which
:func:`mpc_cueing.cueing.classical.classical_defaults` assembles; and the number check every
washout's configuration uses (:func:`check_number`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from itertools import combinations, product
from typing import Any

import numpy as np

from ..constants import POSE_NAMES
from ..platforms.base import Platform
from .base import ConfigError
from .filters import (
    overdamped_peak,
)

#: Tilt-rate perception thresholds of Capustiac et al. Table 2 (after Meiry): roll 3.0, pitch 3.6
#: deg/s. The classical default uses the smaller one for both axes.
TILT_RATE_THRESHOLD = math.radians(3.0)

#: Parameters for a platform without finite limits (the ideal 6-DOF): textbook values of
#: Reid & Nahon (1985) for a mid-size hexapod.
GENERIC_PARAMETERS: dict[str, Any] = {
    "x": {"scale": 0.5, "hp_omega": 2.5, "hp_zeta": 1.0, "hp_omega_b": 0.0},
    "y": {"scale": 0.5, "hp_omega": 2.5, "hp_zeta": 1.0, "hp_omega_b": 0.0},
    "z": {"scale": 0.5, "hp_omega": 4.0, "hp_zeta": 1.0, "hp_omega_b": 0.0},
    "tilt": {"scale": 0.6, "lp_omega": 5.0, "lp_zeta": 1.0, "rate_limit": TILT_RATE_THRESHOLD,
             "angle_limit": math.radians(20.0)},
    "roll": {"scale": 0.5, "hp_omega": 0.5},
    "pitch": {"scale": 0.5, "hp_omega": 0.5},
    "yaw": {"scale": 0.5, "hp_omega": 0.5},
}

#: The manoeuvre envelope the per-platform defaults are designed for: peak |f - g e_z| per
#: axis (m/s^2) and peak body rate per axis (rad/s) of passenger-car driving (hard braking
#: about 0.6 g with a short peak, ISO 3888 lane change about 0.5 g, road heave about 0.3 g;
#: body roll and pitch rates about 20 deg/s, yaw rate up to about 45 deg/s in city turns).
DESIGN_ENVELOPE: dict[str, float] = {"x": 6.0, "y": 5.0, "z": 3.0,
                                     "roll": 0.35, "pitch": 0.35, "yaw": 0.8}

#: Shares of each DOF's half-range (and velocity limit) given to each channel by the
#: default design: translation half the range; roll/pitch 60 % tilt plus 25 % rotation; yaw
#: 80 %. The rest is margin.
SHARES = {"translation": 0.5, "tilt": 0.6, "rotation": 0.25, "yaw": 0.8}

#: Limits on the derived washout frequencies, rad/s.
OMEGA_RANGE = (0.5, 6.0)

def check_number(params: Mapping[str, Any], table: str, key: str, *, positive: bool = False,
                 nonnegative: bool = False, where: str = "") -> float:
    """``params[table][key]`` as a float, or a :class:`ConfigError` naming ``table.key``.

    Parameters
    ----------
    params : mapping
        The algorithm's parameter tables (nested, SI).
    table : str
        The table's name (``x``, ``tilt``, ...); empty for a top-level key.
    key : str
        The parameter's name in the table.
    positive, nonnegative : bool
        Require ``> 0`` or ``>= 0``.
    where : str
        Prefix of the error message (the algorithm's name), if any.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ConfigError
        If the value is not a finite number (a bool is not one), or fails ``positive`` or
        ``nonnegative``.
    KeyError
        If the table or key is absent.
    """
    value = params[table][key] if table else params[key]
    dotted = f"{table}.{key}" if table else key
    prefix = f"{where}: " if where else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{prefix}parameter {dotted!r} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{prefix}parameter {dotted!r} must be finite, got {value!r}")
    if positive and not v > 0:
        raise ConfigError(f"{prefix}parameter {dotted!r} must be positive, got {value!r}")
    if nonnegative and v < 0:
        raise ConfigError(f"{prefix}parameter {dotted!r} must be >= 0, got {value!r}")
    return v


# ---------------------------------------------------------------------- default design
#: How many DOFs the default design assumes at their allotted extremes at once.
CORNER_ORDER = 2


def _corner_poses(amplitude: np.ndarray, order: int = CORNER_ORDER) -> np.ndarray:
    """Poses with up to ``order`` of the non-zero entries of ``amplitude`` at +- their value
    (every choice of DOFs and signs), the others at zero; (M, 6), neutral first."""
    idx = [int(i) for i in np.flatnonzero(amplitude > 0)]
    rows = [np.zeros(6)]
    for m in range(1, min(order, len(idx)) + 1):
        for dofs in combinations(idx, m):
            for signs in product((-1.0, 1.0), repeat=m):
                pose = np.zeros(6)
                pose[list(dofs)] = np.array(signs) * amplitude[list(dofs)]
                rows.append(pose)
    return np.array(rows)


def _actuator_derating(platform: Platform, amplitude: np.ndarray,
                       velocity: np.ndarray) -> tuple[float, float]:
    """Largest factors ``(s_p, s_v)`` in (0, 1] such that every corner of ``s_p * amplitude``
    (any :data:`CORNER_ORDER` DOFs at their extremes together) keeps the actuators inside
    their stroke, and the DOF velocities ``s_v * velocity`` (of the same DOFs, worst-case
    signs) keep every leg below its speed limit at those corners."""
    act = platform.actuator_limits
    if act is None:
        return 1.0, 1.0

    def ok(s: float) -> bool:
        lengths = np.atleast_2d(platform.inverse_kinematics(_corner_poses(s * amplitude)))
        return bool(np.all(lengths >= act.min_length + 1e-4)
                    and np.all(lengths <= act.max_length - 1e-4))

    s_p = 1.0
    if not ok(1.0):
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        s_p = lo
    s_v = 1.0
    for pose in _corner_poses(s_p * amplitude):
        contrib = np.abs(np.atleast_2d(platform.jacobian(pose))) * velocity[None, :]
        # any CORNER_ORDER DOFs moving at their budgets together, worst signs
        speed = np.sort(contrib, axis=1)[:, -CORNER_ORDER:].sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(speed > 0, act.max_velocity / speed, np.inf)
        s_v = min(s_v, float(np.min(ratio)))
    return max(s_p, 1e-3), max(min(s_v, 1.0), 1e-3)


def _design_translation(a: float, p: float, v: float, acc: float) -> tuple[float, float]:
    """(scale, hp_omega) of a critically damped 2nd-order washout for the design step ``a``.

    ``x / a = k / (s^2 + 2 w s + w^2)`` (Capustiac et al. eq. 3 with ``zeta = 1``): a sustained
    step ``a`` settles at ``k a / w^2`` (monotonically; the impulse response is non-negative, so
    this is also the bound for any input up to ``a``), its velocity peaks at ``k xi a / w`` with
    ``xi = 1/e`` (Capustiac et al. eq. 5 at ``zeta = 1``) and its acceleration at ``k a``. The
    frequency is Reid & Nahon's 2.5 rad/s (its phase lead stays below 70 deg for cues above 0.6 Hz);
    the scale is the largest up to 0.6 that keeps the step inside the position allotment ``p``, the
    velocity budget ``v`` and half the acceleration limit.
    Below a scale of 0.1 the frequency rises instead (up to ``OMEGA_RANGE[1]``).
    """
    xi = overdamped_peak(1.0)
    k_max, k_min = 0.6, 0.1

    def k_fit(w: float) -> float:
        k = min(k_max, p * w * w / a)
        if math.isfinite(v):
            k = min(k, v * w / (xi * a))
        if math.isfinite(acc):
            k = min(k, 0.5 * acc / a)
        return k

    w = 2.5
    k = k_fit(w)
    if k < k_min:
        w = min(max(w, math.sqrt(k_min * a / p)), OMEGA_RANGE[1])
        k = k_fit(w)
    return float(k), float(w)


def _design_rotation(k: float, r: float, p: float, v: float) -> tuple[float, float]:
    """(scale, hp_omega) of ``angle / rate = k / (s + w)`` for rates up to ``r``: the impulse
    response ``k e^{-w t}`` has L1 norm ``k / w`` (``|angle| <= k r / w <= p``), and the rate
    ``k (u - w angle)`` is bounded by ``2 k r <= v``."""
    if math.isfinite(v):
        k = min(k, v / (2.0 * r))
    w = max(k * r / p, 0.1)
    return k, w


_DERIVED: dict[str, str] = {}


def _derive(platform: Platform) -> dict[str, Any]:
    params = copy.deepcopy(GENERIC_PARAMETERS)
    mask = platform.dof_mask
    lim = platform.limits
    half = np.array([platform.half_range(j) if mask[j] else 0.0 for j in range(6)])
    vel = np.where(mask, lim.velocity, 0.0)
    acc = np.where(mask, lim.acceleration, 0.0)
    # position allotment per DOF, before the actuator check
    share = np.array([SHARES["translation"]] * 3
                     + [SHARES["tilt"] + SHARES["rotation"]] * 2 + [SHARES["yaw"]])
    finite = mask & np.isfinite(half)
    amp = np.where(finite, share * np.where(finite, half, 0.0), 0.0)
    vshare = np.where(mask & np.isfinite(vel), 0.5 * np.where(np.isfinite(vel), vel, 0.0), 0.0)
    s_p, s_v = _actuator_derating(platform, amp, vshare)
    for j, name in enumerate(POSE_NAMES[:3]):
        if not mask[j]:
            params[name]["scale"] = 0.0
            continue
        if not math.isfinite(half[j]):
            continue
        p = SHARES["translation"] * half[j] * s_p
        v = 0.5 * vel[j] * s_v
        k, w = _design_translation(DESIGN_ENVELOPE[name], p, v, float(acc[j]))
        params[name].update(scale=k, hp_omega=w, hp_zeta=1.0, hp_omega_b=0.0)
    for j, name in enumerate(POSE_NAMES[3:], start=3):
        if not mask[j]:
            params[name]["scale"] = 0.0
            continue
        if not math.isfinite(half[j]):
            continue
        frac = SHARES["yaw"] if name == "yaw" else SHARES["rotation"]
        p = frac * half[j] * s_p
        v = 0.5 * vel[j] * s_v
        k, w = _design_rotation(params[name]["scale"], DESIGN_ENVELOPE[name], p, v)
        params[name].update(scale=float(k), hp_omega=float(w))
    tilt_axes = [j for j in (3, 4) if mask[j]]
    if not tilt_axes:
        params["tilt"]["scale"] = 0.0
    else:
        halves = [half[j] for j in tilt_axes if math.isfinite(half[j])]
        if halves:
            params["tilt"]["angle_limit"] = float(SHARES["tilt"] * min(halves) * s_p)
        rates = [0.5 * vel[j] * s_v for j in tilt_axes if math.isfinite(vel[j])]
        params["tilt"]["rate_limit"] = float(min([TILT_RATE_THRESHOLD, *rates]))
    return params
