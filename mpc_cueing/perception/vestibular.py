"""Six-channel linear vestibular models: otoliths on ``f_x, f_y, f_z``, semicircular canals on
``omega_x, omega_y, omega_z``.

Models (the registry names of :func:`mpc_cueing.perception.get_perception`)
---------------------------------------------------------------------------
``reid-nahon``
    Reid & Nahon (1985), the parameters of Table II of Capustiac et al., *A Human Centered
    Control Strategy for a Driving Simulator*.
    Otolith, every axis: ``K (tau_a s + 1) / ((tau_L s + 1)(tau_s s + 1))`` with K = 0.4,
    tau_a = 13.2 s, tau_L = 5.33 s, tau_s = 0.66 s. This is Young & Meiry's
    ``1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))`` with rounded coefficients (within 0.7 % over
    0.01-100 rad/s). Static gain 0.4, peak 0.891 near 0.5 rad/s.
    Canal: ``T_L T_a s^2 / ((T_L s + 1)(T_s s + 1)(T_a s + 1))``, T_L = 6.1 s (roll), 5.3 s
    (pitch), 10.2 s (yaw), T_s = 0.1 s, T_a = 30 s (adaptation). Within 3 dB of unity over
    0.1-1.5 Hz; -6.6 dB at 3 Hz.
``telban-cardullo``
    Telban & Cardullo (2005), as used in *Evaluating the Fidelity of a Scale Model Hexapod
    Motion Simulator* (below: the scale-model hexapod paper).
    Otolith: ``K (tau_L s + 1) / ((tau_1 s + 1)(tau_2 s + 1))``, K = 0.4, tau_L = 10 s,
    tau_1 = 5 s, tau_2 = 0.016 s (the hexapod paper's eq. 1-2 written in time-constant form, i.e.
    ``0.4 (10 s + 1) / ((5 s + 1)(0.016 s + 1))``). Static gain 0.4, mid-band 0.8. The
    hexapod paper's normalising gain ``G_oto`` (0.0625 / 0.0569 m/s^2) is *not* applied: perceived
    signals are the published model outputs, in m/s^2.
    Canal: ``tau_a tau_1 s^2 (tau_L s + 1) / ((tau_a s + 1)(tau_1 s + 1)(tau_2 s + 1))``,
    tau_1 = 5.73 s, tau_2 = 0.005 s, tau_a = 80 s, tau_L = 0.06 s (the lead of the neural
    processing). Its gain rises to ``tau_L / tau_2 = 12`` at high frequency.
``telban-cardullo-simplified``
    The Telban & Cardullo otolith with the canal read in the hexapod paper's eq. 3,
    ``5.73 * 80 s^2 / ((1 + 80 s)(1 + 5.73 s))`` (no lead, no short time constant: the
    printed form lost a power of s; with angular velocity in and out it is this).

Convention (see :mod:`mpc_cueing.perception.base`): the models are fed the deviation from rest,
``f - (0, 0, g)`` and ``omega``, and output the perceived deviation; a simulation starts in the
steady state of its first sample, so a trajectory that starts moving, tilted or at rest has no
start-up transient. A held tilt by ``theta`` gives the input ``(-g sin theta, 0,
g cos theta - g)`` and settles at the otoliths' static gain (0.4) times that.

Discrete time (``hold``): the harness's signals are samples of continuous motion, so a
discrete model is the continuous model's exact response to the samples *interpolated* by a
polynomial (:func:`~mpc_cueing.perception.statespace.hold_equivalent`). The default,
:data:`DEFAULT_HOLD` = 3, interpolates each step by the cubic through its two end samples and
the two before; ``hold=1`` is the first-order (triangle) hold, linear between the samples;
``hold=0`` the zero-order hold, which lags the continuous response by half a sample. A
sampled sinusoid's perceived response errs by about ``(omega dt)^2 / 12`` with the
first-order hold; the lead of the Telban & Cardullo canal multiplies that by
``|H - H(inf)| / |H|`` (several times over at the top of the OMCT band), and at 50 Hz only
the cubic hold keeps every model close to its transfer function at every OMCT frequency (the
tolerance ``tests/test_perception.py`` checks): hence the default. The cubic hold keeps the
two earlier samples of each channel as states.

Thresholds (``thresholds``, SI): 0.17, 0.17, 0.28 m/s^2 (Reid & Nahon 1985) and 3.0, 3.6,
2.6 deg/s for roll, pitch, yaw (Capustiac et al., *Motion Cueing: From Design until
Implementation*, Table 2; the hexapod paper), held in rad/s.

This module builds the named models; the model class is in
:mod:`~mpc_cueing.perception.vestibular_model`, the organs' transfer functions in
:mod:`~mpc_cueing.perception.organs`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .casadi_view import CasadiModel
from .organs import (
    canal_reid_nahon,
    canal_telban_cardullo,
    canal_telban_cardullo_simplified,
    deadzone,
    otolith_reid_nahon,
    otolith_telban_cardullo,
)
from .vestibular_model import DEFAULT_HOLD, VestibularModel

__all__ = ["VestibularModel", "CasadiModel", "DEFAULT_HOLD", "deadzone", "otolith_reid_nahon",
           "canal_reid_nahon", "TABLE_II_000", "otolith_telban_cardullo", "canal_telban_cardullo",
           "canal_telban_cardullo_simplified", "reid_nahon", "telban_cardullo",
           "telban_cardullo_simplified", "MODEL_BUILDERS"]


# ---------------------------------------------------------------------- named models
def _per_axis(params: Mapping[str, Any] | None, allowed: Sequence[str], where: str,
              defaults: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """Three per-axis keyword dicts: ``defaults`` overridden by ``params`` (scalar for all
    axes, or a 3-sequence for x/roll, y/pitch, z/yaw)."""
    params = dict(params or {})
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {', '.join(unknown)}; expected "
                         f"{', '.join(allowed)}")
    out: list[dict[str, float]] = [{}, {}, {}]
    for key in allowed:
        value = params.get(key, defaults[key])
        arr = np.asarray(value, dtype=object)
        if arr.ndim == 0:
            values = [value] * 3
        elif arr.shape == (3,):
            values = list(value)
        else:
            raise ValueError(f"{where}: {key} must be a number or 3 numbers (one per axis), "
                             f"got {value!r}")
        for i in range(3):
            out[i][key] = values[i]
    return out


#: Overrides of :func:`reid_nahon` that give the model of Capustiac et al., *A Human Centered
#: Control Strategy for a Driving Simulator* (Capustiac et al.) as its Table II lists it: canal
#: ``T_L T_a s^2 / ((T_L s + 1)(T_a s + 1))`` (eq. 3-4: three bracket pairs each, the
#: argument's and the two factors) and otolith ``K (tau_a s + 1) / (tau_L s + 1)``; the
#: table has no ``T_s`` and no ``tau_s``. With ``T_s = 0`` the canal is flat up to 20 rad/s,
#: as the paper's Fig. 6 shows; Reid & Nahon's ``T_s = 0.1`` s is 3 dB down at 10 rad/s.
#: Use as ``reid_nahon(**TABLE_II_000)``.
TABLE_II_000: dict[str, dict[str, float]] = {"canal": {"T_s": 0.0}, "otolith": {"tau_s": 0.0}}


def reid_nahon(otolith: Mapping[str, Any] | None = None, canal: Mapping[str, Any] | None = None,
               thresholds: np.ndarray | Sequence[float] | None = None,
               hold: int = DEFAULT_HOLD) -> VestibularModel:
    """The Reid & Nahon (1985) model (Capustiac et al., human-centred simulator, Table II),
    registered as ``reid-nahon``.

    Parameters
    ----------
    otolith : mapping, optional
        Overrides of ``K, tau_a, tau_L, tau_s`` (see :func:`otolith_reid_nahon`); a value is a
        number for all axes or 3 numbers (x, y, z).
    canal : mapping, optional
        Overrides of ``T_L, T_s, T_a`` (see :func:`canal_reid_nahon`); default
        ``T_L = (6.1, 5.3, 10.2)`` s for roll, pitch, yaw.
    thresholds : array_like, shape (6,), optional
        SI thresholds; default 0.17, 0.17, 0.28 m/s^2, 3.0, 3.6, 2.6 deg/s.
    hold : int, optional
        Hold order of the discrete model (:class:`VestibularModel`).
    """
    oto = _per_axis(otolith, ("K", "tau_a", "tau_L", "tau_s"), "reid-nahon otolith",
                    {"K": 0.4, "tau_a": 13.2, "tau_L": 5.33, "tau_s": 0.66})
    can = _per_axis(canal, ("T_L", "T_s", "T_a"), "reid-nahon canal",
                    {"T_L": (6.1, 5.3, 10.2), "T_s": 0.1, "T_a": 30.0})
    dyn = [otolith_reid_nahon(**p) for p in oto] + [canal_reid_nahon(**p) for p in can]
    return VestibularModel(dyn, name="reid-nahon", thresholds=thresholds, hold=hold)


def telban_cardullo(otolith: Mapping[str, Any] | None = None,
                    canal: Mapping[str, Any] | None = None,
                    thresholds: np.ndarray | Sequence[float] | None = None,
                    hold: int = DEFAULT_HOLD) -> VestibularModel:
    """The Telban & Cardullo (2005) model, registered as ``telban-cardullo``.

    Parameters
    ----------
    otolith : mapping, optional
        Overrides of ``K, tau_L, tau_1, tau_2`` (:func:`otolith_telban_cardullo`).
    canal : mapping, optional
        Overrides of ``tau_1, tau_2, tau_a, tau_L`` (:func:`canal_telban_cardullo`).
    thresholds : array_like, shape (6,), optional
        SI thresholds.
    hold : int, optional
        Hold order of the discrete model (:class:`VestibularModel`).
    """
    oto = _per_axis(otolith, ("K", "tau_L", "tau_1", "tau_2"), "telban-cardullo otolith",
                    {"K": 0.4, "tau_L": 10.0, "tau_1": 5.0, "tau_2": 0.016})
    can = _per_axis(canal, ("tau_1", "tau_2", "tau_a", "tau_L"), "telban-cardullo canal",
                    {"tau_1": 5.73, "tau_2": 0.005, "tau_a": 80.0, "tau_L": 0.06})
    dyn = [otolith_telban_cardullo(**p) for p in oto] + [canal_telban_cardullo(**p)
                                                          for p in can]
    return VestibularModel(dyn, name="telban-cardullo", thresholds=thresholds, hold=hold)


def telban_cardullo_simplified(otolith: Mapping[str, Any] | None = None,
                               canal: Mapping[str, Any] | None = None,
                               thresholds: np.ndarray | Sequence[float] | None = None,
                               hold: int = DEFAULT_HOLD) -> VestibularModel:
    """Telban & Cardullo otolith with the simplified canal of the scale-model hexapod paper
    ``5.73 * 80 s^2 / ((1 + 80 s)(1 + 5.73 s))``, registered as
    ``telban-cardullo-simplified``.

    Parameters
    ----------
    otolith : mapping, optional
        Overrides of ``K, tau_L, tau_1, tau_2`` (:func:`otolith_telban_cardullo`).
    canal : mapping, optional
        Overrides of ``tau_1, tau_a`` (:func:`canal_telban_cardullo_simplified`).
    thresholds : array_like, shape (6,), optional
        SI thresholds.
    hold : int, optional
        Hold order of the discrete model (:class:`VestibularModel`).
    """
    oto = _per_axis(otolith, ("K", "tau_L", "tau_1", "tau_2"), "telban-cardullo otolith",
                    {"K": 0.4, "tau_L": 10.0, "tau_1": 5.0, "tau_2": 0.016})
    can = _per_axis(canal, ("tau_1", "tau_a"), "telban-cardullo-simplified canal",
                    {"tau_1": 5.73, "tau_a": 80.0})
    dyn = [otolith_telban_cardullo(**p) for p in oto] + [
        canal_telban_cardullo_simplified(**p) for p in can]
    return VestibularModel(dyn, name="telban-cardullo-simplified", thresholds=thresholds, hold=hold)


#: Registry name -> builder (keyword arguments ``otolith``, ``canal``, ``thresholds``,
#: ``hold``).
MODEL_BUILDERS = {
    "reid-nahon": reid_nahon,
    "telban-cardullo": telban_cardullo,
    "telban-cardullo-simplified": telban_cardullo_simplified,
}
