"""The six-channel linear vestibular model (:class:`VestibularModel`: otoliths on ``f_x, f_y,
f_z``, canals on ``omega_x, omega_y, omega_z``), continuous and discrete, and its CasADi form
(:class:`~mpc_cueing.perception.casadi_view.CasadiModel`). The published models built on it
are in :mod:`mpc_cueing.perception.vestibular`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import control
import numpy as np

from ..constants import CHANNELS
from ..signals import Trajectory
from .base import REST, PerceptionModel, default_thresholds
from .blocks import ChannelDynamics
from .casadi_view import CasadiModel
from .organs import _deadzone
from .statespace import (
    StateSpaceModel,
    _check_dt,
    _hold_gains,
    check_hold,
    hold_equivalent,
    simulate_lower_triangular,
)

#: The hold order of the discrete models unless one is asked for: cubic interpolation of the
#: input, the lowest order that keeps every model close to its transfer function at the OMCT
#: frequencies at 50 Hz as well as at 100 Hz (the tolerance ``tests/test_perception.py`` checks).
DEFAULT_HOLD = 3


# ---------------------------------------------------------------------- the model
class VestibularModel(PerceptionModel):
    """Linear vestibular model of up to six channels (normally all six, ``CHANNELS`` order).

    Parameters
    ----------
    dynamics : sequence of ChannelDynamics
        One per channel, in the order of ``channel_names``.
    name : str
        Registry name (``reid-nahon``, ...).
    thresholds : array_like, shape (k,), optional
        Perception thresholds of the inputs, SI (m/s^2, rad/s); default
        :func:`~mpc_cueing.perception.base.default_thresholds` restricted to the channels.
    channel_names : sequence of str, optional
        Subset of ``CHANNELS`` in package order (default all six). A model of fewer channels
        (see :meth:`channels`) takes and returns only those.
    hold : int, optional
        Order of the input's interpolation between samples in the discrete model (0 zero-order,
        1 first-order, 2 quadratic, 3 cubic hold; default :data:`DEFAULT_HOLD`), see
        :func:`~mpc_cueing.perception.statespace.hold_equivalent`.

    Attributes
    ----------
    hold : int
        The discrete models' hold order.
    thresholds : ndarray, shape (k,)
        SI thresholds.
    peak_gain : ndarray, shape (k,)
        ``sup_omega |H(j omega)|`` per channel, including the limits at 0 and infinity.
        reid-nahon: 0.891 (otolith), 0.984 / 0.981 / 0.990 (canals roll/pitch/yaw);
        telban-cardullo: 0.798 (otolith), 12 (canal: the high-frequency limit
        ``tau_L / tau_2``); telban-cardullo-simplified: 0.798, 1 (limit).
    """

    def __init__(self, dynamics: Sequence[ChannelDynamics], *, name: str,
                 thresholds: np.ndarray | Sequence[float] | None = None,
                 channel_names: Sequence[str] = CHANNELS, hold: int = DEFAULT_HOLD) -> None:
        self.hold = check_hold(hold)
        channel_names = tuple(channel_names)
        unknown = [c for c in channel_names if c not in CHANNELS]
        if unknown or len(set(channel_names)) != len(channel_names) or not channel_names:
            raise ValueError(f"VestibularModel: channel_names must be distinct names from "
                             f"{CHANNELS}, got {channel_names!r}")
        self._index = np.array([CHANNELS.index(c) for c in channel_names])
        if np.any(np.diff(self._index) <= 0):
            raise ValueError(f"VestibularModel: channel_names must follow the package order "
                             f"{CHANNELS}, got {channel_names!r}")
        dynamics = tuple(dynamics)
        if len(dynamics) != len(channel_names) or not all(
                isinstance(d, ChannelDynamics) for d in dynamics):
            raise ValueError(f"VestibularModel: dynamics must hold one ChannelDynamics per "
                             f"channel ({len(channel_names)}), got {len(dynamics)} item(s)")
        for c, d in zip(channel_names, dynamics, strict=True):
            want = "otolith" if c.startswith("f_") else "canal"
            if d.organ != want:
                raise ValueError(f"VestibularModel: channel {c} needs a {want} model, "
                                 f"got {d.organ} ({d.description})")
        self.name = str(name)
        self.dynamics = dynamics
        self.channel_names = channel_names
        if thresholds is None:
            thr = default_thresholds()[self._index]
        else:
            thr = np.array(thresholds, dtype=float)
        if thr.shape != (len(channel_names),) or not np.all(np.isfinite(thr)) or np.any(
                thr <= 0):
            raise ValueError(f"VestibularModel: thresholds must be {len(channel_names)} "
                             f"positive SI values, got {thresholds!r}")
        self.thresholds = thr
        self.thresholds.setflags(write=False)
        self.peak_gain = np.array([d.peak_gain() for d in dynamics])
        self.peak_gain.setflags(write=False)
        self._continuous = self._build_continuous()
        self._discrete: dict[float, tuple[StateSpaceModel, np.ndarray]] = {}

    # ------------------------------------------------------------------ description
    def __repr__(self) -> str:
        return (f"VestibularModel({self.name!r}, channels={list(self.channel_names)}, "
                f"states={self.n_states}, hold={self.hold})")

    def describe(self) -> str:
        """One line per channel: the transfer function and its threshold in SI."""
        lines = [f"{self.name}:"]
        for c, d, t in zip(self.channel_names, self.dynamics, self.thresholds, strict=True):
            unit = "m/s^2" if c.startswith("f_") else "rad/s"
            lines.append(f"  {c}: {d.description}; threshold {t:.4g} {unit}")
        return "\n".join(lines)

    @property
    def n_channels(self) -> int:
        """Number of channels (inputs = outputs)."""
        return len(self.channel_names)

    @property
    def n_states(self) -> int:
        """Total number of states of the continuous model (the discrete one of a hold of order
        ``h >= 2`` has ``h - 1`` more per channel: :meth:`n_discrete_states`)."""
        return int(sum(d.order for d in self.dynamics))

    @property
    def n_discrete_states(self) -> int:
        """Number of states of the discrete model (:meth:`state_space` ``"discrete"``)."""
        return self.n_states + self.n_channels * max(self.hold - 1, 0)

    @property
    def dc_gain(self) -> np.ndarray:
        """Static gain ``H(0)`` per channel, shape (k,) (0.4 otoliths, 0 canals)."""
        return np.array([d.dc_gain for d in self.dynamics])

    @property
    def hf_gain(self) -> np.ndarray:
        """High-frequency limit of ``H(j omega)`` per channel, shape (k,)."""
        return np.array([d.hf_gain for d in self.dynamics])

    def peak_gain_in_band(self, omega_min: float, omega_max: float) -> np.ndarray:
        """Maximum of ``|H(j omega)|`` per channel over ``omega_min <= omega <= omega_max``,
        shape (k,): an alternative to ``peak_gain`` for models whose gain keeps rising beyond
        the band of interest (the Telban & Cardullo canal's lead).

        Parameters
        ----------
        omega_min, omega_max : float
            The band, rad/s (``0 < omega_min < omega_max``).
        """
        lo, hi = float(omega_min), float(omega_max)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"peak_gain_in_band: need 0 < omega_min < omega_max (rad/s), "
                             f"got {omega_min!r}, {omega_max!r}")
        return np.array([d.peak_gain(lo, hi) for d in self.dynamics])

    # ------------------------------------------------------------------ sub-models
    def channels(self, selection: Sequence[int | str]) -> VestibularModel:
        """A model of the selected channels only (for platforms with fewer DOF).

        Parameters
        ----------
        selection : sequence of int or str
            Indices into this model's channels, or channel names (``"f_x"``, ``"omega_y"``).
            They are put in package order.

        Returns
        -------
        VestibularModel
            Same dynamics and thresholds for those channels; its inputs, outputs,
            ``thresholds`` and ``peak_gain`` have one entry per selected channel.
        """
        idx = sorted({self._local_index(s) for s in selection})
        if not idx:
            raise ValueError("channels: select at least one channel")
        return VestibularModel([self.dynamics[i] for i in idx], name=self.name,
                               thresholds=self.thresholds[idx],
                               channel_names=[self.channel_names[i] for i in idx],
                               hold=self.hold)

    def _local_index(self, s: int | str) -> int:
        if isinstance(s, str):
            if s not in self.channel_names:
                raise ValueError(f"channels: unknown channel {s!r}; this model has "
                                 f"{', '.join(self.channel_names)}")
            return self.channel_names.index(s)
        i = int(s)
        if not 0 <= i < self.n_channels:
            raise ValueError(f"channels: index {s!r} out of range 0..{self.n_channels - 1}")
        return i

    # ------------------------------------------------------------------ state space
    def _build_continuous(self) -> StateSpaceModel:
        n, m = self.n_states, self.n_channels
        A, B, C, D = np.zeros((n, n)), np.zeros((n, m)), np.zeros((m, n)), np.zeros((m, m))
        names: list[str] = []
        slices: dict[str, slice] = {}
        k = 0
        for j, (c, d) in enumerate(zip(self.channel_names, self.dynamics, strict=True)):
            a, b, cc, dd = d.realisation()
            sl = slice(k, k + d.order)
            A[sl, sl], B[sl, j], C[j, sl], D[j, j] = a, b[:, 0], cc[0], dd[0, 0]
            names += [f"{c}.{blk.label}" for blk in d.blocks]
            slices[c] = sl
            k += d.order
        return StateSpaceModel(A, B, C, D, None, tuple(names), self.channel_names,
                               tuple(f"perc_{c}" for c in self.channel_names), slices)

    def _discretised(self, dt: float) -> StateSpaceModel:
        return self._discrete_entry(dt)[0]

    def _discrete_entry(self, dt: float) -> tuple[StateSpaceModel, np.ndarray]:
        """The discrete model at ``dt`` and the map (n_discrete_states, k) of a constant input
        to its steady state (cached)."""
        dt = _check_dt(dt)
        entry = self._discrete.get(dt)
        if entry is None:
            c = self._continuous
            nl = max(self.hold - 1, 0)
            blocks, names, slices = [], [], {}
            ss_map = np.zeros((self.n_discrete_states, self.n_channels))
            k = 0
            # per channel: the zeros between channels stay exact, each block lower triangular
            for j, (ch, sl) in enumerate(c.channel_states.items()):
                a, b = c.A[sl, sl], c.B[sl, j:j + 1]
                cc, dd = c.C[j:j + 1, sl], c.D[j:j + 1, j:j + 1]
                blocks.append(hold_equivalent(a, b, cc, dd, dt, self.hold))
                names += [f"{ch}.input_lag{i + 1}" for i in range(nl)] + list(
                    c.state_names[sl])
                size = nl + (sl.stop - sl.start)
                slices[ch] = slice(k, k + size)
                gamma0 = _hold_gains(a, b, dt, self.hold)[1][0][:, 0]
                # steady state: the earlier samples equal u, xi = x_ss - Gamma_0 u
                ss_map[k:k + nl, j] = 1.0
                ss_map[k + nl:k + size, j] = self.dynamics[j].steady_state(1.0) - gamma0
                k += size
            n, m = k, self.n_channels
            Ad, Bd, Cd, Dd = np.zeros((n, n)), np.zeros((n, m)), np.zeros((m, n)), np.zeros((m, m))
            for j, (sl, (a, b, cc, dd)) in enumerate(zip(slices.values(), blocks, strict=True)):
                Ad[sl, sl], Bd[sl, j], Cd[j, sl], Dd[j, j] = a, b[:, 0], cc[0], dd[0, 0]
            ss = StateSpaceModel(Ad, Bd, Cd, Dd, dt, tuple(names), c.input_names,
                                 c.output_names, slices)
            ss_map.setflags(write=False)
            if len(self._discrete) > 16:
                self._discrete.clear()
            entry = self._discrete[dt] = (ss, ss_map)
        return entry

    def state_space(self, kind: str = "continuous", dt: float | None = None,
                    channels: Sequence[int | str] | None = None) -> StateSpaceModel:
        """The model as named numpy matrices.

        Parameters
        ----------
        kind : {"continuous", "discrete"}
            ``x' = A x + B u``, or ``x[k+1] = A x[k] + B u[k]``: the exact response to the
            samples interpolated by the model's hold (:attr:`hold`; see
            :func:`~mpc_cueing.perception.statespace.hold_equivalent`).
        dt : float, optional
            Sample time, s (required for ``"discrete"``).
        channels : sequence of int or str, optional
            Restrict to these channels (as :meth:`channels`).

        Returns
        -------
        StateSpaceModel
            ``A, B, C, D``, ``state_names``, ``input_names`` (channel names),
            ``output_names`` (``perc_<channel>``), ``channel_states`` and ``dt``. Inputs are
            the deviation from rest (``f - (0, 0, g)``, ``omega``), outputs the perceived
            deviation, SI. The discrete state of a block is the continuous one less the hold's
            share of the current input (``xi = x - Gamma_0 u``), and a hold of order
            ``h >= 2`` adds the ``h - 1`` earlier input samples of each channel
            (``<channel>.input_lag<i>``, first in the channel's states); the discrete ``D``
            holds the hold's feed-through.
        """
        if channels is not None:
            return self.channels(channels).state_space(kind, dt)
        if kind == "continuous":
            if dt is not None:
                raise ValueError("state_space: dt is only for kind='discrete'")
            return self._continuous
        if kind == "discrete":
            if dt is None:
                raise ValueError("state_space: kind='discrete' needs dt (s)")
            return self._discretised(dt)
        raise ValueError(f"state_space: kind must be 'continuous' or 'discrete', got {kind!r}")

    def steady_state(self, u: np.ndarray | Sequence[float], dt: float | None = None
                     ) -> np.ndarray:
        """The state in equilibrium with a constant input.

        Parameters
        ----------
        u : array_like, shape (k,)
            Constant input: deviation from rest (``f - (0, 0, g)`` in m/s^2, then rad/s).
        dt : float, optional
            Sample time, s: the state of the discrete model (:meth:`state_space`
            ``"discrete"``); without it, the continuous model's.

        Returns
        -------
        ndarray, shape (n_states,) or (n_discrete_states,)
            ``x`` with ``A x + B u = 0`` (continuous) or ``x = A x + B u`` (discrete); the
            output there is ``dc_gain * u``.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_channels,):
            raise ValueError(f"steady_state: u must have shape ({self.n_channels},), "
                             f"got {u.shape}")
        if dt is not None:
            return self._discrete_entry(dt)[1] @ u
        return np.concatenate([d.steady_state(v) for d, v in zip(self.dynamics, u, strict=True)])

    # ------------------------------------------------------------------ simulation
    def simulate(self, u: np.ndarray, dt: float, x0: np.ndarray | None = None,
                 return_states: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Run the discrete model (:meth:`state_space` ``"discrete"``, the model's hold) on an
        input that is already a deviation from rest.

        Parameters
        ----------
        u : ndarray, shape (N, k)
            Input samples (``f - (0, 0, g)`` m/s^2, ``omega`` rad/s), interpolated between the
            samples by the hold.
        dt : float
            Sample time, s.
        x0 : ndarray, shape (n_discrete_states,), optional
            Initial state of the discrete model; default its steady state for ``u[0]`` (as if
            ``u[0]`` had been applied forever).
        return_states : bool
            Also return the discrete states, shape (N, n_discrete_states).

        Returns
        -------
        y : ndarray, shape (N, k)
            Perceived deviation at the sample instants.
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != self.n_channels or u.shape[0] < 1:
            raise ValueError(f"simulate: u must have shape (N, {self.n_channels}), "
                             f"got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("simulate: u has non-finite values")
        ss = self._discretised(dt)
        if x0 is None:
            x0 = self.steady_state(u[0], dt)
        else:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (ss.n_states,):
                raise ValueError(f"simulate: x0 must have shape ({ss.n_states},) (the discrete "
                                 f"model's states), got {x0.shape}")
        y, x = simulate_lower_triangular(ss.A, ss.B, ss.C, ss.D, u, x0)
        return (y, x) if return_states else y

    def perceive_array(self, reference: np.ndarray, dt: float, *,
                       deadzone: bool | np.ndarray | Sequence[float] = False) -> np.ndarray:
        """Perceived deviation of a uniformly sampled reference.

        Parameters
        ----------
        reference : ndarray, shape (N, 6) or (N, k)
            Full specific force (including gravity, (0, 0, g) at rest) and angular velocity,
            SI, ``CHANNELS`` order; a model of ``k < 6`` channels also accepts only its own
            columns.
        dt : float
            Sample time, s.
        deadzone : bool or array_like, shape (k,)
            Apply the indifference threshold (evaluation only): ``True`` uses the thresholds as
            the model perceives them (``perceived_thresholds``), an array gives the widths in
            output units. The continuous ``"shift"`` dead zone of :func:`deadzone`.

        Returns
        -------
        ndarray, shape (N, k)
            Perceived ``f - (0, 0, g)`` and ``omega``, starting in steady state.
        """
        reference = np.asarray(reference, dtype=float)
        if reference.ndim != 2 or reference.shape[1] not in (6, self.n_channels):
            want = "(N, 6)" if self.n_channels == 6 else f"(N, 6) or (N, {self.n_channels})"
            raise ValueError(f"perceive: reference must have shape {want}, got "
                             f"{reference.shape}")
        if reference.shape[1] == 6:
            reference = reference[:, self._index]
        u = reference - REST[self._index]
        y = self.simulate(u, dt)
        if deadzone is False or deadzone is None:
            return y
        width = self.perceived_thresholds if deadzone is True else np.asarray(deadzone, float)
        if width.shape not in ((), (self.n_channels,)):
            raise ValueError(f"perceive: deadzone widths must have shape ({self.n_channels},), "
                             f"got {width.shape}")
        return _deadzone(y, width)

    def perceive(self, trajectory: Trajectory, *,
                 deadzone: bool | np.ndarray | Sequence[float] = False) -> np.ndarray:
        """Perceived signals of a uniform trajectory, shape (N, k), deviation from rest.

        Parameters
        ----------
        trajectory : Trajectory
            Motion at the driver's head on a uniform time grid.
        deadzone : bool or array_like, shape (k,)
            The indifference threshold, as for :meth:`perceive_array`.
        """
        return self.perceive_array(trajectory.reference, trajectory.dt, deadzone=deadzone)

    # ------------------------------------------------------------------ responses
    def frequency_response(self, omega: np.ndarray | Sequence[float]) -> np.ndarray:
        """``H(j omega)`` of each channel (continuous model), from the chained first-order
        factors.

        Parameters
        ----------
        omega : array_like, shape (M,)
            Angular frequencies, rad/s (>= 0).

        Returns
        -------
        ndarray, complex, shape (M, k)
        """
        omega = np.asarray(omega, dtype=float)
        if omega.ndim != 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
            raise ValueError("frequency_response: omega must be a 1-D array of non-negative "
                             "finite frequencies in rad/s")
        return np.column_stack([d.response(1j * omega) for d in self.dynamics])

    def to_control(self, form: str = "ss", dt: float | None = None) -> Any:
        """The model as python-control objects.

        Parameters
        ----------
        form : {"ss", "tf"}
            ``"ss"``: one MIMO ``control.StateSpace`` with this package's realisation and
            names. ``"tf"``: a diagonal MIMO ``control.TransferFunction`` (per-channel
            polynomials of order <= 3, for display and design; the simulation never uses them).
        dt : float, optional
            Sample time for the discrete version (the model's hold), s.
        """
        if form == "ss":
            kind = "continuous" if dt is None else "discrete"
            return self.state_space(kind, dt).to_control()
        if form != "tf":
            raise ValueError(f"to_control: form must be 'ss' or 'tf', got {form!r}")
        m = self.n_channels
        num: list[list[Any]] = [[[0.0] for _ in range(m)] for _ in range(m)]
        den: list[list[Any]] = [[[1.0] for _ in range(m)] for _ in range(m)]
        for j, d in enumerate(self.dynamics):
            if dt is None:
                nj, dj = d.polynomials()
            else:
                sub = self.state_space("discrete", dt, channels=[j])
                tf = control.ss2tf(control.ss(sub.A, sub.B, sub.C, sub.D, dt))
                nj, dj = tf.num[0][0], tf.den[0][0]
            num[j][j], den[j][j] = list(nj), list(dj)
        kw = {} if dt is None else {"dt": _check_dt(dt)}
        return control.tf(num, den, inputs=list(self.channel_names),
                          outputs=[f"perc_{c}" for c in self.channel_names], **kw)

    def casadi_model(self, kind: str = "continuous", dt: float | None = None) -> CasadiModel:
        """The same linear model as CasADi SX expressions and a ``casadi.Function``.

        Parameters
        ----------
        kind : {"continuous", "discrete"}
            ``(x, u) -> (xdot, y)`` or, with ``dt``, the discrete ``(x, u) -> (x_next, y)`` of
            :meth:`state_space` (the model's hold).
        dt : float, optional
            Sample time, s (``"discrete"`` only).

        Returns
        -------
        CasadiModel
            ``x``, ``u`` symbols, ``rhs`` and ``y`` expressions and ``function``; ``u`` is the
            deviation from rest (SI), ``y`` the perceived deviation.
        """
        ss = self.state_space(kind, dt)
        x = ca.SX.sym("x", ss.n_states)
        u = ca.SX.sym("u", self.n_channels)
        rhs = ca.mtimes(ca.DM(np.array(ss.A)), x) + ca.mtimes(ca.DM(np.array(ss.B)), u)
        y = ca.mtimes(ca.DM(np.array(ss.C)), x) + ca.mtimes(ca.DM(np.array(ss.D)), u)
        out = "xdot" if kind == "continuous" else "x_next"
        fn = ca.Function("vestibular", [x, u], [rhs, y], ["x", "u"], [out, "y"])
        return CasadiModel(x, u, rhs, y, fn, ss)
