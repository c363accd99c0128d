"""First-order building blocks and the per-channel chains the vestibular models are made of.

Every vestibular transfer function of this package factors into real first-order terms, so a
channel is a *chain* (series connection) of blocks

    H_i(s) = (b1_i s + b0_i) / (tau_i s + 1),       tau_i > 0,

and is never multiplied out into one polynomial (the time constants span 0.005 s to 80 s;
products of such factors lose digits and move the poles). The state realisation is pinned
here, not left to a library's ``tf2ss``:

* each block has one state ``x_i``, the input of the block low-passed by its pole:
  ``x_i' = (v_i - x_i) / tau_i``, where ``v_i`` is the block's input;
* its output is ``(b0_i - b1_i / tau_i) x_i + (b1_i / tau_i) v_i``;
* block 1 is fed the channel input, block ``i + 1`` the output of block ``i``.

So ``A`` is lower triangular with diagonal ``-1 / tau_i``, and in steady state under a
constant input every state equals its block's input (``x_i = v_i``). A high-pass
``T s / (T s + 1)`` (``b1 = T, b0 = 0``) has output ``v - x``: its state is the adapted
(low-passed) input. A low-pass ``1 / (T s + 1)`` has output ``x``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize

__all__ = ["FirstOrderBlock", "ChannelDynamics", "check_time_constant", "lead_lag", "high_pass",
           "low_pass"]


def check_time_constant(value: float, name: str, *, allow_zero: bool = False,
                        where: str = "") -> float:
    """``value`` as a float if it is a finite time constant in s.

    Parameters
    ----------
    value : float
        The time constant to check, s.
    name : str
        Its parameter name, for the error message.
    allow_zero : bool
        Accept 0 as well (a block that is absent); otherwise it must be positive.
    where : str
        Prefix of the error message naming the model or file, or ``""``.

    Raises
    ------
    ValueError
        If ``value`` is not a number, not finite, or not positive (non-negative).
    """
    prefix = f"{where}: " if where else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{prefix}{name} must be a number (a time constant in s), "
                         f"got {value!r}") from None
    ok = math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        need = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{prefix}{name} must be a {need} finite time constant in s, "
                         f"got {value!r}")
    return v


@dataclass(frozen=True)
class FirstOrderBlock:
    """One first-order factor ``(b1 s + b0) / (tau s + 1)``.

    Parameters
    ----------
    tau : float
        Pole time constant, s (> 0).
    b1 : float
        Numerator coefficient of ``s``, s (same unit as the output over the input).
    b0 : float
        Numerator constant: the block's static (DC) gain.
    label : str
        Short name of the block's state (``adaptation``, ``cupula``, ...), used in state names.
    """

    tau: float
    b1: float
    b0: float
    label: str

    def __post_init__(self) -> None:
        check_time_constant(self.tau, "tau", where=f"block {self.label!r}")
        for key in ("b1", "b0"):
            v = getattr(self, key)
            if not math.isfinite(float(v)):
                raise ValueError(f"block {self.label!r}: {key} must be finite, got {v!r}")

    @property
    def c(self) -> float:
        """Output coefficient of the state, ``b0 - b1 / tau``."""
        return self.b0 - self.b1 / self.tau

    @property
    def d(self) -> float:
        """Feed-through, ``b1 / tau`` (the block's high-frequency gain)."""
        return self.b1 / self.tau

    def response(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` at complex ``s`` (any shape).

        Parameters
        ----------
        s : ndarray of complex
            Laplace variable, rad/s (``1j * omega`` for the frequency response).
        """
        return (self.b1 * s + self.b0) / (self.tau * s + 1.0)


def lead_lag(gain: float, lead: float, lag: float, label: str) -> FirstOrderBlock:
    """``gain (lead s + 1) / (lag s + 1)``.

    Parameters
    ----------
    gain : float
        Static gain, dimensionless (output unit per input unit).
    lead, lag : float
        Lead and lag time constants, s.
    label : str
        Name of the block in descriptions and error messages.
    """
    return FirstOrderBlock(tau=lag, b1=gain * lead, b0=gain, label=label)


def high_pass(tau: float, label: str) -> FirstOrderBlock:
    """``tau s / (tau s + 1)`` (unit high-frequency gain).

    Parameters
    ----------
    tau : float
        Time constant, s.
    label : str
        Name of the block in descriptions and error messages.
    """
    return FirstOrderBlock(tau=tau, b1=tau, b0=0.0, label=label)


def low_pass(tau: float, label: str) -> FirstOrderBlock:
    """``1 / (tau s + 1)`` (unit static gain).

    Parameters
    ----------
    tau : float
        Time constant, s.
    label : str
        Name of the block in descriptions and error messages.
    """
    return FirstOrderBlock(tau=tau, b1=0.0, b0=1.0, label=label)


@dataclass(frozen=True)
class ChannelDynamics:
    """A single-input single-output channel: a chain of :class:`FirstOrderBlock`.

    Parameters
    ----------
    blocks : sequence of FirstOrderBlock
        Applied in order: the channel input feeds ``blocks[0]``, the output of the last block
        is the channel output.
    organ : str
        ``"otolith"`` or ``"canal"``.
    description : str
        Citation and transfer function as published, for docs and ``repr``.
    """

    blocks: tuple[FirstOrderBlock, ...]
    organ: str
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "blocks", tuple(self.blocks))
        if not self.blocks:
            raise ValueError("ChannelDynamics: blocks must hold at least one block")
        for b in self.blocks:
            if not isinstance(b, FirstOrderBlock):
                raise ValueError(f"ChannelDynamics: blocks must be FirstOrderBlock, got {b!r}")

    @property
    def order(self) -> int:
        """Number of states."""
        return len(self.blocks)

    # ------------------------------------------------------------------ realisation
    def realisation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The pinned continuous realisation ``(A, B, C, D)``, shapes (n, n), (n, 1), (1, n),
        (1, 1); ``A`` lower triangular (see the module docstring)."""
        n = self.order
        A = np.zeros((n, n))
        B = np.zeros((n, 1))
        cv = np.zeros(n)  # the current signal v = cv @ x + dv * u
        dv = 1.0
        for i, blk in enumerate(self.blocks):
            A[i, :] = cv / blk.tau
            A[i, i] -= 1.0 / blk.tau
            B[i, 0] = dv / blk.tau
            cv = blk.d * cv
            cv[i] += blk.c
            dv = blk.d * dv
        return A, B, cv.reshape(1, n), np.array([[dv]])

    def steady_state(self, u: float) -> np.ndarray:
        """States ``(n,)`` in equilibrium with a constant input (``A x + B u = 0``).

        Parameters
        ----------
        u : float
            The constant channel input, in its unit (m/s^2 for an otolith, rad/s for a canal).
        """
        x = np.empty(self.order)
        v = float(u)
        for i, blk in enumerate(self.blocks):
            x[i] = v
            v = blk.b0 * v
        return x

    # ------------------------------------------------------------------ gains and responses
    def response(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` as the product of the block factors, evaluated at complex ``s``.

        Parameters
        ----------
        s : ndarray of complex
            Laplace variable, rad/s (``1j * omega`` for the frequency response).
        """
        s = np.asarray(s, dtype=complex)
        h = np.ones_like(s)
        for blk in self.blocks:
            h = h * blk.response(s)
        return h

    @property
    def dc_gain(self) -> float:
        """``H(0)``."""
        return float(np.prod([b.b0 for b in self.blocks]))

    @property
    def hf_gain(self) -> float:
        """``lim H(j omega)`` as ``omega -> infinity`` (the feed-through ``D``)."""
        return float(np.prod([b.d for b in self.blocks]))

    def peak_gain(self, omega_min: float | None = None, omega_max: float | None = None) -> float:
        """Peak of ``|H(j omega)|``.

        Without bounds: the supremum over ``omega >= 0``, including the limits at 0 and
        infinity. With ``omega_min, omega_max`` (rad/s): the maximum over that band.
        A log-spaced scan (1e-6 .. 1e6 rad/s by default), refined by a bounded scalar search
        around the best grid point, so the peak is found to rounding error, not to the grid.

        Parameters
        ----------
        omega_min, omega_max : float, optional
            Band of the search, rad/s; None for 1e-6 and 1e6 rad/s and the limits at 0 and
            infinity.
        """
        lo = -6.0 if omega_min is None else math.log10(omega_min)
        hi = 6.0 if omega_max is None else math.log10(omega_max)
        logw = np.linspace(lo, hi, 2401)
        mag = np.abs(self.response(1j * 10.0 ** logw))
        k = int(np.argmax(mag))
        best = float(mag[k])
        if 0 < k < logw.size - 1:
            res = optimize.minimize_scalar(
                lambda lw: -abs(complex(self.response(1j * 10.0 ** lw))),
                bounds=(logw[k - 1], logw[k + 1]), method="bounded",
                options={"xatol": 1e-12})
            best = max(best, float(-res.fun))
        if omega_min is None:
            best = max(best, abs(self.dc_gain))
        if omega_max is None:
            best = max(best, abs(self.hf_gain))
        return best

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator coefficients (highest power first) of the channel's
        transfer function. For presentation and python-control only: every computation of
        this package uses the chained blocks."""
        num = np.array([1.0])
        den = np.array([1.0])
        for blk in self.blocks:
            num = np.polymul(num, [blk.b1, blk.b0])
            den = np.polymul(den, [blk.tau, 1.0])
        nz = np.flatnonzero(num)
        num = num[nz[0]:] if nz.size else np.array([0.0])
        return num, den


def chain(blocks: Sequence[FirstOrderBlock], organ: str, description: str) -> ChannelDynamics:
    """Shorthand for :class:`ChannelDynamics`."""
    return ChannelDynamics(tuple(blocks), organ, description)
