"""One discrete-time linear filter block (:class:`StateSpaceFilter`), a continuous single-input
state-space system discretised by the exact zero-order hold (:func:`zoh`), with its discrete
transfer function for the C-header exporter. The discretisation, the timing of the outputs and
the trim are described in :mod:`mpc_cueing.cueing.filters`, which builds the washouts' blocks.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy import linalg, signal


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``x' = A x + B u`` at ``dt``.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        Continuous state matrix.
    b : ndarray, shape (n,) or (n, m)
        Continuous input matrix.
    dt : float
        Sample time, s.

    Returns
    -------
    Ad : ndarray, shape (n, n)
        ``expm(A dt)``.
    Bd : ndarray, shape of ``b``
        ``int_0^dt expm(A s) ds B``.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float)
    b2 = b.reshape(a.shape[0], -1)
    n, m = b2.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a * dt
    big[:n, n:] = b2 * dt
    e = linalg.expm(big)
    ad, bd = e[:n, :n], e[:n, n:]
    return ad, (bd.reshape(b.shape) if b.ndim == 1 else bd)


def _ss2tf(a: np.ndarray, b: np.ndarray, c: np.ndarray,
           d: float) -> tuple[np.ndarray, np.ndarray]:
    """scipy's ss2tf for one output, without its warnings about round-off coefficients."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", signal.BadCoefficients)
        num, den = signal.ss2tf(a, b.reshape(-1, 1), c.reshape(1, -1), np.array([[d]]))
    return num, den


def _clean(c: np.ndarray) -> np.ndarray:
    """Polynomial coefficients with round-off (below 1e-13 of the largest) set to zero."""
    c = np.array(c, dtype=float)
    big = np.abs(c).max() if c.size else 0.0
    c[np.abs(c) < 1e-13 * big] = 0.0
    return c


class StateSpaceFilter:
    """A continuous SISO block with named outputs, discretised by exact ZOH at ``dt``.

    Parameters
    ----------
    a : array_like, shape (n, n)
        Continuous state matrix.
    b : array_like, shape (n,)
        Continuous input vector.
    c : array_like, shape (m, n)
        One row per output.
    d : array_like, shape (m,)
        Feed-through of the input to each output.
    dt : float
        Control step, s.
    outputs : sequence of str
        Output names (``position``, ``velocity``, ...), ``m`` of them.
    label : str
        What the block is, for messages and the exporter.

    Attributes
    ----------
    ad, bd : ndarray
        The discrete state matrices.
    x : ndarray, shape (n,)
        Current state (continuous states at the last sample instant).

    Raises
    ------
    ValueError
        If the output names do not match the rows of ``c`` and ``d``, or ``dt`` is not
        positive.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, dt: float,
                 outputs: Sequence[str], label: str = "") -> None:
        self.a = np.atleast_2d(np.asarray(a, dtype=float))
        n = self.a.shape[0]
        self.b = np.asarray(b, dtype=float).reshape(n)
        self.c = np.asarray(c, dtype=float).reshape(-1, n)
        self.d = np.asarray(d, dtype=float).reshape(-1)
        self.outputs = tuple(outputs)
        if len(self.outputs) != self.c.shape[0] or self.d.shape[0] != self.c.shape[0]:
            raise ValueError(f"{label}: {len(self.outputs)} output names for "
                             f"{self.c.shape[0]} output rows")
        if not dt > 0:
            raise ValueError(f"{label}: dt must be positive, got {dt!r}")
        self.dt = float(dt)
        self.label = label
        self.ad, self.bd = zoh(self.a, self.b, self.dt)
        # output at the end of the interval: y = C (Ad x + Bd u) + D u
        self.cad = self.c @ self.ad
        self.dd = self.c @ self.bd + self.d
        self.x = np.zeros(n)

    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.a.shape[0])

    def output_index(self, name: str) -> int:
        """The row of a named output.

        Parameters
        ----------
        name : str
            One of :attr:`outputs`.

        Returns
        -------
        int
            Its index.

        Raises
        ------
        ValueError
            If the block has no such output.
        """
        try:
            return self.outputs.index(name)
        except ValueError:
            raise ValueError(f"{self.label}: no output {name!r}; expected one of "
                             f"{', '.join(self.outputs)}") from None

    def steady_state(self, u0: float) -> np.ndarray:
        """Continuous steady state under a constant input: ``A x = -B u0``.

        Parameters
        ----------
        u0 : float
            The constant input, in the block's input unit.

        Returns
        -------
        ndarray, shape (n,)
            The state; zeros if ``A`` is singular (a block with an integrator has none).
        """
        if u0 == 0.0:
            return np.zeros(self.n_states)
        if abs(np.linalg.det(self.a)) < 1e-300 or np.linalg.cond(self.a) > 1e14:
            return np.zeros(self.n_states)
        return np.linalg.solve(self.a, -self.b * float(u0))

    def reset(self, u0: float = 0.0) -> None:
        """Start in trim for a constant input (see :meth:`steady_state`).

        Parameters
        ----------
        u0 : float
            The input the run starts with.
        """
        self.x = self.steady_state(u0)

    def step(self, u: float) -> np.ndarray:
        """Advance one step with the input held over it.

        Parameters
        ----------
        u : float
            The input of this step.

        Returns
        -------
        ndarray, shape (m,)
            The outputs at the end of the step, in :attr:`outputs` order.
        """
        y = self.cad @ self.x + self.dd * u
        self.x = self.ad @ self.x + self.bd * u
        return y

    def simulate(self, u: np.ndarray, u0: float | None = None) -> np.ndarray:
        """The outputs for a whole input sequence, from trim; the filter's state is kept.

        Parameters
        ----------
        u : array_like, shape (N,)
            The inputs, one per step.
        u0 : float, optional
            The trim input (default ``u[0]``).

        Returns
        -------
        ndarray, shape (N, m)
            The outputs of every step.
        """
        saved = self.x.copy()
        u = np.asarray(u, dtype=float)
        self.reset(float(u[0]) if u0 is None else u0)
        out = np.empty((u.shape[0], len(self.outputs)))
        for k in range(u.shape[0]):
            out[k] = self.step(u[k])
        self.x = saved
        return out

    # ------------------------------------------------------------------ coefficients
    def tf(self, output: str | int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Discrete transfer function of one output: ``H(z) = z C (zI - Ad)^-1 Bd + D``.

        See the module docstring for the timing.

        Parameters
        ----------
        output : str or int
            The output, by name or index.

        Returns
        -------
        b, a : ndarray
            Numerator and denominator in powers of ``z^-1``, ``a[0] = 1`` (the
            :mod:`scipy.signal` layout); round-off coefficients set to zero.
        """
        j = output if isinstance(output, int) else self.output_index(output)
        num, den = _ss2tf(self.ad, self.bd, self.cad[j], self.dd[j])
        num = _clean(np.atleast_1d(np.squeeze(num)))
        den = _clean(np.atleast_1d(np.squeeze(den)))
        return num / den[0], den / den[0]

    def sos(self, output: str | int = 0) -> np.ndarray:
        """Second-order sections of one output's discrete transfer function (C exporter).

        Parameters
        ----------
        output : str or int
            The output, by name or index.

        Returns
        -------
        ndarray, shape (n_sections, 6)
            scipy's ``sos`` layout, rows ``[b0, b1, b2, 1, a1, a2]``; one zero section for
            an output that is identically zero.
        """
        b, a = self.tf(output)
        if not np.any(b):
            return np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
        return signal.tf2sos(b, a)

    def continuous_tf(self, output: str | int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The continuous transfer function of one output.

        Parameters
        ----------
        output : str or int
            The output, by name or index.

        Returns
        -------
        num, den : ndarray
            Numerator and denominator in powers of ``s``, highest first.
        """
        j = output if isinstance(output, int) else self.output_index(output)
        num, den = _ss2tf(self.a, self.b, self.c[j], self.d[j])
        return _clean(np.atleast_1d(np.squeeze(num))), _clean(np.atleast_1d(np.squeeze(den)))

    def __repr__(self) -> str:
        return (f"StateSpaceFilter({self.label!r}, states={self.n_states}, "
                f"outputs={self.outputs}, dt={self.dt})")
