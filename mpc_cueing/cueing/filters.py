"""Discrete-time linear filter blocks of the washout algorithms, with their coefficients.

Discretisation
--------------
Every block is a continuous single-input state-space system ``x' = A x + B u`` with one or
more outputs ``y_i = C_i x + D_i u``, discretised by the **exact zero-order hold** (ZOH) at the
control step ``dt``: ``Ad = expm(A dt)``, ``Bd = int_0^dt expm(A s) ds B`` (one matrix
exponential of the augmented matrix ``[[A, B], [0, 0]]``). The input is the reference sample,
held over the step, exactly as the harness samples it; the filter states are then the exact
continuous states at the sample instants, for any ``dt``.

Timing: :meth:`StateSpaceFilter.step` takes the input ``u_k`` of step ``k`` and returns the
outputs at the *end* of that hold interval,

    x_{k+1} = Ad x_k + Bd u_k,        y_k = C x_{k+1} + D u_k,

so a position output already contains the effect of ``u_k`` (no extra sample of delay) and a
velocity or acceleration output is the exact continuous derivative at the end of the interval
(the input still ``u_k``). As a discrete transfer function this is

    H(z) = z C (z I - Ad)^-1 Bd + D,

which :meth:`StateSpaceFilter.tf` and :meth:`StateSpaceFilter.sos` return (``z^-1`` powers,
the :mod:`scipy.signal` ``(b, a)`` / ``sos`` layout) for the C-header exporter.

Trim
----
:meth:`StateSpaceFilter.reset` puts the filter in the continuous steady state of a constant
input (``A x = -B u0``), so a run that starts with a sustained input has no start-up
transient. A block with a pure integrator (no steady state) starts from zero state.

The blocks of the classical washout (Reid & Nahon 1985; Conrad & Schmidt 1971):

* :func:`translational_washout`: specific force -> displacement, the double-integrated scaled
  high-pass ``x / a = k s / ((s^2 + 2 zeta w s + w^2)(s + w_b))`` (3rd order) or
  ``k / (s^2 + 2 zeta w s + w^2)`` (2nd order, ``w_b = 0``); outputs position, velocity,
  acceleration;
* :func:`tilt_low_pass`: ``w^2 / (s^2 + 2 zeta w s + w^2)``; outputs value and its rate;
* :func:`rotational_washout`: angular rate -> angle, ``theta / omega = k / (s + w)`` (a
  first-order high-pass of the rate, integrated; ``w = 0`` is a plain integrator), the
  sampled rate reconstructed by a two-sample lag so that the angle's rate is continuous;
  outputs angle, rate, acceleration;
* :func:`from_transfer_function`: any proper rational ``num / den`` (outputs ``y`` and its
  derivative when strictly proper).

:class:`FilterBank` steps many blocks at once (one block-diagonal update), which keeps a
washout step to a few microseconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

from .filter_bank import FilterBank, PathFollower
from .statespace_filter import StateSpaceFilter, zoh

__all__ = [
    "StateSpaceFilter", "FilterBank", "translational_washout", "tilt_low_pass",
    "rotational_washout", "from_transfer_function", "zoh", "overdamped_peak", "PathFollower",
]


def overdamped_peak(zeta: float) -> float:
    """Peak of the impulse response of ``1 / (s^2 + 2 zeta s + 1)`` (Capustiac et al. eq. 5).

    ``xi = exp[zeta / sqrt(zeta^2 - 1) * ln(zeta - sqrt(zeta^2 - 1))]`` for ``zeta > 1``, and
    its limit ``1 / e`` at ``zeta = 1`` (critical damping). 0.2186 at ``zeta = 2``.

    Parameters
    ----------
    zeta : float
        Damping ratio, >= 1.

    Returns
    -------
    float
        The peak ``xi``, in units of the natural frequency (the peak of ``w^2 / (s^2 + 2
        zeta w s + w^2)``'s impulse response is ``xi w``).

    Raises
    ------
    ValueError
        For ``zeta < 1`` (eq. 5 holds for a non-oscillating filter only).
    """
    zeta = float(zeta)
    if not zeta >= 1.0:
        raise ValueError(f"overdamped_peak: zeta must be >= 1, got {zeta!r}")
    if zeta - 1.0 < 1e-9:
        return math.exp(-1.0)
    r = math.sqrt(zeta * zeta - 1.0)
    return math.exp(zeta / r * math.log(zeta - r))


def translational_washout(scale: float, omega: float, zeta: float, omega_b: float,
                          dt: float, label: str = "translation") -> StateSpaceFilter:
    """Scaled high-pass of a specific-force channel, integrated twice to a displacement.

    ``x / a = k s / ((s^2 + 2 zeta w s + w^2)(s + w_b))`` (third order: a 2nd-order high-pass
    times ``s / (s + w_b)``, over ``s^2``), or ``k / (s^2 + 2 zeta w s + w^2)`` for
    ``w_b = 0`` (second order). A sustained input ``a`` then settles at ``k a / w^2``
    (2nd order) or returns to zero (3rd order).

    States ``(x, v[, l])``: displacement (m), velocity (m/s), and the first-order low-pass
    ``l`` of the input that the ``s / (s + w_b)`` factor removes. Outputs ``position`` (m),
    ``velocity`` (m/s), ``acceleration`` (m/s^2), exact from the states.

    Parameters
    ----------
    scale : float
        ``k``, dimensionless.
    omega, zeta : float
        Natural frequency (rad/s, > 0) and damping (> 0) of the 2nd-order high-pass.
    omega_b : float
        Break frequency of the extra first-order high-pass, rad/s (0: none).
    dt : float
        Control step, s.
    label : str
        What the block is, for messages and the exporter.

    Returns
    -------
    StateSpaceFilter
        The block, input in m/s^2.
    """
    k, w, z, wb = float(scale), float(omega), float(zeta), float(omega_b)
    if wb > 0:
        a = [[0.0, 1.0, 0.0], [-w * w, -2 * z * w, -k], [0.0, 0.0, -wb]]
        b = [0.0, k, wb]
        c = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-w * w, -2 * z * w, -k]]
    else:
        a = [[0.0, 1.0], [-w * w, -2 * z * w]]
        b = [0.0, k]
        c = [[1.0, 0.0], [0.0, 1.0], [-w * w, -2 * z * w]]
    d = [0.0, 0.0, k]
    return StateSpaceFilter(np.array(a), np.array(b), np.array(c), np.array(d), dt,
                            ("position", "velocity", "acceleration"), label)


def tilt_low_pass(omega: float, zeta: float, dt: float,
                  label: str = "tilt low-pass") -> StateSpaceFilter:
    """Unit-gain 2nd-order low-pass ``w^2 / (s^2 + 2 zeta w s + w^2)``.

    States ``(y, y')``; outputs ``value`` (the input's unit) and ``rate`` (per s).

    Parameters
    ----------
    omega : float
        Natural frequency, rad/s.
    zeta : float
        Damping ratio.
    dt : float
        Control step, s.
    label : str
        What the block is, for messages and the exporter.

    Returns
    -------
    StateSpaceFilter
        The block.
    """
    w, z = float(omega), float(zeta)
    a = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    b = np.array([0.0, w * w])
    c = np.array([[1.0, 0.0], [0.0, 1.0]])
    return StateSpaceFilter(a, b, c, np.zeros(2), dt, ("value", "rate"), label)


def rotational_washout(scale: float, omega: float, dt: float,
                       label: str = "rotation") -> StateSpaceFilter:
    """Scaled first-order high-pass of an angular rate, integrated to an angle, with the
    sampled rate reconstructed through a first-order lag of two samples.

    ``angle / rate = k / ((s + w) (tau s + 1))`` with ``tau = 2 dt`` (``w = 0``: the scaled
    rate integrated, no washout). The lag makes the commanded rate a state, so it is
    continuous: the rate of a held input sample jumps at every sample instant, and an angle
    whose rate jumps has no finite acceleration (the platform would have to realise an
    impulse, and the acceleration the block declared would not be the derivative of its
    rate). With ``tau = 2 dt`` the acceleration at the end of a step differs from its mean
    over the step by about ``(dt / tau)^2 / 2`` of a jump of the input; it costs ``tau`` of
    delay.

    States: the angle (rad) and the lagged rate input (rad/s). Outputs ``angle`` (rad),
    ``rate`` (rad/s) and ``acceleration`` (rad/s^2), the exact derivatives at the end of the
    hold interval.

    Parameters
    ----------
    scale : float
        ``k``, dimensionless.
    omega : float
        Break frequency of the high-pass ``w``, rad/s (0: none, a plain integrator).
    dt : float
        Control step, s (the lag is ``2 dt``).
    label : str
        What the block is, for messages and the exporter.

    Returns
    -------
    StateSpaceFilter
        The block, input in rad/s.
    """
    k, w = float(scale), float(omega)
    tau = 2.0 * float(dt)
    a = np.array([[-w, k], [0.0, -1.0 / tau]])
    b = np.array([0.0, 1.0 / tau])
    c = np.array([[1.0, 0.0], [-w, k], [w * w, -k * w - k / tau]])
    d = np.array([0.0, 0.0, k / tau])
    return StateSpaceFilter(a, b, c, d, dt, ("angle", "rate", "acceleration"), label)


def from_transfer_function(num: Sequence[float], den: Sequence[float], dt: float,
                           label: str = "filter") -> StateSpaceFilter:
    """A block from a proper continuous transfer function ``num(s) / den(s)``.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator coefficients in powers of ``s``, highest first.
    dt : float
        Control step, s.
    label : str
        What the block is, for messages and the exporter.

    Returns
    -------
    StateSpaceFilter
        The block: output ``y``, and ``dy`` (its derivative) when the function is strictly
        proper.

    Raises
    ------
    ValueError
        If the function is improper (numerator degree above the denominator's).
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    if num.size > den.size:
        raise ValueError(f"{label}: improper transfer function (numerator degree above the "
                         "denominator's)")
    a, b, c, d = signal.tf2ss(num, den)
    b = b.reshape(-1)
    rows = [c.reshape(-1)]
    ds = [float(np.squeeze(d))]
    names = ["y"]
    if abs(ds[0]) < 1e-300 and a.shape[0] > 0:
        rows.append((c @ a).reshape(-1))
        ds.append(float((c @ b.reshape(-1, 1)).squeeze()))
        names.append("dy")
    return StateSpaceFilter(a, b, np.array(rows), np.array(ds), dt, names, label)
