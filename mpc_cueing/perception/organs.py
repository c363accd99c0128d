"""The vestibular organs' channel dynamics, one function per organ and model (the otoliths' and
canals' transfer functions of :mod:`mpc_cueing.perception.vestibular`, with their published
parameters as defaults), and the dead zone that models a perception threshold.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .blocks import ChannelDynamics, check_time_constant, high_pass, lead_lag, low_pass


# ---------------------------------------------------------------------- dead zone
def deadzone(y: np.ndarray, width: np.ndarray | float, mode: str = "shift") -> np.ndarray:
    """Indifference-threshold nonlinearity, for evaluation only (the MPC uses the linear model).

    Parameters
    ----------
    y : ndarray, shape (N, k) or (k,)
        Perceived signals (SI).
    width : float or ndarray, shape (k,)
        Half-width of the dead zone per channel, same units as ``y`` (> 0).
    mode : {"shift", "gate"}
        ``"shift"``: ``sign(y) max(|y| - width, 0)``, continuous (the classic dead zone).
        ``"gate"``: ``y`` where ``|y| > width``, else 0 (suprathreshold signals unchanged).

    Returns
    -------
    ndarray, the shape of ``y``.
    """
    y = np.asarray(y, dtype=float)
    w = np.asarray(width, dtype=float)
    if np.any(~np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"deadzone: width must be non-negative and finite, got {width!r}")
    if mode == "shift":
        return np.sign(y) * np.maximum(np.abs(y) - w, 0.0)
    if mode == "gate":
        return np.where(np.abs(y) > w, y, 0.0)
    raise ValueError(f"deadzone: mode must be 'shift' or 'gate', got {mode!r}")


_deadzone = deadzone  # reachable inside methods whose keyword argument is also "deadzone"


# ---------------------------------------------------------------------- channel models
def otolith_reid_nahon(K: float = 0.4, tau_a: float = 13.2, tau_L: float = 5.33,
                       tau_s: float = 0.66) -> ChannelDynamics:
    """Reid & Nahon (1985) otolith, ``K (tau_a s + 1) / ((tau_L s + 1)(tau_s s + 1))``.

    Parameters
    ----------
    K : float
        Static gain (0.4), dimensionless, > 0.
    tau_a : float
        Lead time constant, s (13.2).
    tau_L : float
        Long lag time constant, s (5.33).
    tau_s : float
        Short lag time constant, s (0.66; Reid & Nahon's value). 0 drops the factor: the
        otolith of Capustiac et al., human-centred simulator, as its Table II lists it (K,
        tau_a, tau_L only; :data:`TABLE_II_000`).

    Blocks (states): ``otolith_lag`` = ``K (tau_a s + 1) / (tau_L s + 1)``, then
    ``otolith_short`` = ``1 / (tau_s s + 1)`` (absent for ``tau_s = 0``).
    """
    where = "reid-nahon otolith"
    K = _check_gain(K, "K", where)
    tau_a = check_time_constant(tau_a, "tau_a", allow_zero=True, where=where)
    tau_L = check_time_constant(tau_L, "tau_L", where=where)
    tau_s = check_time_constant(tau_s, "tau_s", allow_zero=True, where=where)
    if tau_s == 0.0:
        return ChannelDynamics(
            (lead_lag(K, tau_a, tau_L, "otolith_lag"),), "otolith",
            f"Reid & Nahon 1985 otolith without the short lag {K:g} ({tau_a:g} s + 1) / "
            f"({tau_L:g} s + 1)")
    return ChannelDynamics(
        (lead_lag(K, tau_a, tau_L, "otolith_lag"), low_pass(tau_s, "otolith_short")),
        "otolith",
        f"Reid & Nahon 1985 otolith {K:g} ({tau_a:g} s + 1) / (({tau_L:g} s + 1)"
        f"({tau_s:g} s + 1))")


def canal_reid_nahon(T_L: float = 6.1, T_s: float = 0.1, T_a: float = 30.0) -> ChannelDynamics:
    """Reid & Nahon (1985) semicircular canal with adaptation,
    ``T_L T_a s^2 / ((T_L s + 1)(T_s s + 1)(T_a s + 1))`` (angular velocity in and out).

    Parameters
    ----------
    T_L : float
        Long (cupula) time constant, s: 6.1 roll, 5.3 pitch, 10.2 yaw.
    T_s : float
        Short time constant, s (0.1). 0 drops the factor: the canal of Capustiac et al.,
        human-centred simulator, eq. 3-4 and Table II (which lists T_L and T_a only), flat
        up to 20 rad/s as its Fig. 6 shows (:data:`TABLE_II_000`).
    T_a : float
        Adaptation time constant, s (30).

    Blocks (states): ``adaptation`` = ``T_a s / (T_a s + 1)``, ``cupula`` =
    ``T_L s / (T_L s + 1)``, ``cupula_short`` = ``1 / (T_s s + 1)`` (absent for ``T_s = 0``).
    """
    where = "reid-nahon canal"
    T_L = check_time_constant(T_L, "T_L", where=where)
    T_s = check_time_constant(T_s, "T_s", allow_zero=True, where=where)
    T_a = check_time_constant(T_a, "T_a", where=where)
    if T_s == 0.0:
        return ChannelDynamics(
            (high_pass(T_a, "adaptation"), high_pass(T_L, "cupula")), "canal",
            f"Reid & Nahon 1985 canal without the short time constant {T_L:g} * {T_a:g} s^2 / "
            f"(({T_L:g} s + 1)({T_a:g} s + 1))")
    return ChannelDynamics(
        (high_pass(T_a, "adaptation"), high_pass(T_L, "cupula"), low_pass(T_s, "cupula_short")),
        "canal",
        f"Reid & Nahon 1985 canal {T_L:g} * {T_a:g} s^2 / (({T_L:g} s + 1)({T_s:g} s + 1)"
        f"({T_a:g} s + 1))")


def otolith_telban_cardullo(K: float = 0.4, tau_L: float = 10.0, tau_1: float = 5.0,
                            tau_2: float = 0.016) -> ChannelDynamics:
    """Telban & Cardullo (2005) otolith, ``K (tau_L s + 1) / ((tau_1 s + 1)(tau_2 s + 1))``
    (the scale-model hexapod paper's eq. 1-2; the normalising ``G_oto`` is not applied).

    Parameters
    ----------
    K : float
        Static gain (0.4).
    tau_L : float
        Lead time constant, s (10).
    tau_1 : float
        Long lag, s (5).
    tau_2 : float
        Short lag, s (0.016).

    Blocks (states): ``otolith_lag`` = ``K (tau_L s + 1) / (tau_1 s + 1)``, ``otolith_short``
    = ``1 / (tau_2 s + 1)``.
    """
    where = "telban-cardullo otolith"
    K = _check_gain(K, "K", where)
    tau_L = check_time_constant(tau_L, "tau_L", allow_zero=True, where=where)
    tau_1 = check_time_constant(tau_1, "tau_1", where=where)
    tau_2 = check_time_constant(tau_2, "tau_2", where=where)
    return ChannelDynamics(
        (lead_lag(K, tau_L, tau_1, "otolith_lag"), low_pass(tau_2, "otolith_short")),
        "otolith",
        f"Telban & Cardullo 2005 otolith {K:g} ({tau_L:g} s + 1) / (({tau_1:g} s + 1)"
        f"({tau_2:g} s + 1))")


def canal_telban_cardullo(tau_1: float = 5.73, tau_2: float = 0.005, tau_a: float = 80.0,
                          tau_L: float = 0.06) -> ChannelDynamics:
    """Telban & Cardullo (2005) canal,
    ``tau_a tau_1 s^2 (tau_L s + 1) / ((tau_a s + 1)(tau_1 s + 1)(tau_2 s + 1))``.

    Parameters
    ----------
    tau_1 : float
        Long (cupula) time constant, s (5.73).
    tau_2 : float
        Short time constant, s (0.005).
    tau_a : float
        Adaptation time constant, s (80).
    tau_L : float
        Lead time constant, s (0.06); the high-frequency gain is ``tau_L / tau_2``.

    Blocks (states): ``adaptation``, ``cupula`` (high-passes), ``lead`` =
    ``(tau_L s + 1) / (tau_2 s + 1)``.
    """
    where = "telban-cardullo canal"
    tau_1 = check_time_constant(tau_1, "tau_1", where=where)
    tau_2 = check_time_constant(tau_2, "tau_2", where=where)
    tau_a = check_time_constant(tau_a, "tau_a", where=where)
    tau_L = check_time_constant(tau_L, "tau_L", allow_zero=True, where=where)
    return ChannelDynamics(
        (high_pass(tau_a, "adaptation"), high_pass(tau_1, "cupula"),
         lead_lag(1.0, tau_L, tau_2, "lead")),
        "canal",
        f"Telban & Cardullo 2005 canal {tau_a:g} * {tau_1:g} s^2 ({tau_L:g} s + 1) / "
        f"(({tau_a:g} s + 1)({tau_1:g} s + 1)({tau_2:g} s + 1))")


def canal_telban_cardullo_simplified(tau_1: float = 5.73, tau_a: float = 80.0) -> ChannelDynamics:
    """The canal as read in the scale-model hexapod paper, eq. 3,
    ``tau_1 tau_a s^2 / ((tau_a s + 1)(tau_1 s + 1))`` = ``5.73 * 80 s^2 / ((1 + 80 s)(1 + 5.73
    s))``: Telban & Cardullo's canal without the lead and the short time constant. Unit
    high-frequency gain.

    Blocks (states): ``adaptation``, ``cupula``.

    Parameters
    ----------
    tau_1 : float
        Cupula (long) time constant, s.
    tau_a : float
        Adaptation time constant, s.
    """
    where = "telban-cardullo-simplified canal"
    tau_1 = check_time_constant(tau_1, "tau_1", where=where)
    tau_a = check_time_constant(tau_a, "tau_a", where=where)
    return ChannelDynamics(
        (high_pass(tau_a, "adaptation"), high_pass(tau_1, "cupula")), "canal",
        f"simplified canal (scale-model hexapod paper) {tau_1:g} * {tau_a:g} s^2 / "
        f"((1 + {tau_a:g} s)(1 + {tau_1:g} s))")


def _check_gain(value: Any, name: str, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{where}: {name} must be a positive finite gain, got {value!r}")
    return v
