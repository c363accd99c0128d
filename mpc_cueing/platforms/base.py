"""The platform interface: DOFs, limits, actuators, the safety projection, actuator dynamics.

A *pose* is always the 6-vector ``(x, y, z, roll, pitch, yaw)`` of the platform frame relative
to neutral (m, rad); a platform with fewer DOFs keeps the others at zero. World position of the
platform origin = ``neutral_position + (x, y, z)``, attitude ``R(roll, pitch, yaw)``
(``CONVENTIONS.md``; the rail-yaw platform, whose rail turns with its turret, is the one
exception and documents it). Pose velocities and accelerations are time derivatives of the pose
coordinates (Euler-angle rates, not body rates).

Besides the abstract :class:`Platform` this module holds the value types the harness and the
algorithms exchange (:class:`PlatformCommand`, :class:`PlatformState`, :class:`Clamp`,
:class:`Violation`), the limits (:class:`DofLimits`, :class:`ActuatorLimits`) and the generic
actuator dynamics (:class:`IdealActuators`, :class:`LagActuators`, :class:`RateLimitedActuators`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..constants import POSE_NAMES
from ..kinematics import head_motion as _head_motion

__all__ = [
    "DofLimits", "ActuatorLimits", "PlatformCommand", "PlatformState", "Clamp", "Violation",
    "Platform", "ActuatorModel", "IdealActuators", "LagActuators", "RateLimitedActuators",
    "PlatformError", "register_kind", "platform_kinds", "command_state",
]

_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}


class PlatformError(ValueError):
    """Invalid platform description; the message names the file (when there is one) and the
    field."""


@dataclass(frozen=True)
class DofLimits:
    """Per-DOF limits over the full 6-vector pose.

    Attributes
    ----------
    position : ndarray, shape (6, 2)
        ``[min, max]`` per pose coordinate (m or rad); ``[0, 0]`` for a DOF the platform lacks.
    velocity : ndarray, shape (6,)
        Symmetric magnitude, m/s or rad/s (``inf``: none; 0 for a DOF the platform lacks).
    acceleration : ndarray, shape (6,)
        Symmetric magnitude, m/s^2 or rad/s^2 (``inf``: none).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        for name, shape in (("position", (6, 2)), ("velocity", (6,)), ("acceleration", (6,))):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise PlatformError(f"limits.{name} must have shape {shape}, got {a.shape}")
            if np.any(np.isnan(a)):
                raise PlatformError(f"limits.{name} contains NaN")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        bad = np.flatnonzero(self.position[:, 0] > self.position[:, 1])
        if bad.size:
            n = POSE_NAMES[bad[0]]
            raise PlatformError(f"limits.{n}: min {self.position[bad[0], 0]} > max "
                                f"{self.position[bad[0], 1]}")
        for name in ("velocity", "acceleration"):
            a = getattr(self, name)
            if np.any(a < 0):
                j = int(np.argmax(a < 0))
                raise PlatformError(f"{name}_limits.{POSE_NAMES[j]} must be >= 0, got {a[j]}")

    @classmethod
    def unlimited(cls, dofs: tuple[str, ...] = POSE_NAMES) -> DofLimits:
        """No limits on ``dofs``; the other coordinates are pinned at zero."""
        pos = np.zeros((6, 2))
        vel = np.zeros(6)
        for j, n in enumerate(POSE_NAMES):
            if n in dofs:
                pos[j] = (-np.inf, np.inf)
                vel[j] = np.inf
        return cls(pos, vel, vel.copy())

    @classmethod
    def from_dofs(cls, position: dict[str, tuple[float, float]], velocity: dict[str, float],
                  acceleration: dict[str, float]) -> DofLimits:
        """Build from per-DOF dicts (keys from :data:`POSE_NAMES`; absent keys pinned at 0)."""
        pos = np.zeros((6, 2))
        vel = np.zeros(6)
        acc = np.zeros(6)
        for j, n in enumerate(POSE_NAMES):
            if n in position:
                pos[j] = position[n]
                vel[j] = velocity[n]
                acc[j] = acceleration[n]
        return cls(pos, vel, acc)


@dataclass(frozen=True)
class ActuatorLimits:
    """Per-actuator limits: lengths (or strokes, or joint coordinates), m (rad for a rotary
    joint); speed, m/s (rad/s); acceleration, m/s^2 (rad/s^2)."""

    min_length: np.ndarray
    max_length: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in ("min_length", "max_length", "max_velocity", "max_acceleration"):
            a = np.atleast_1d(np.array(getattr(self, name), dtype=float))
            if n is None:
                n = a.shape[0]
            if a.shape != (n,):
                raise PlatformError(f"actuators.{name} must have {n} values, got {a.shape}")
            if np.any(np.isnan(a)):
                raise PlatformError(f"actuators.{name} contains NaN")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        bad = np.flatnonzero(self.min_length >= self.max_length)
        if bad.size:
            i = int(bad[0])
            raise PlatformError(f"actuators: min_length {self.min_length[i]} must be below "
                                f"max_length {self.max_length[i]} (actuator {i + 1})")
        for name in ("max_velocity", "max_acceleration"):
            a = getattr(self, name)
            if np.any(a <= 0):
                i = int(np.argmax(a <= 0))
                raise PlatformError(f"actuators.{name} must be positive, got {a[i]} "
                                    f"(actuator {i + 1})")

    @property
    def n(self) -> int:
        """Number of actuators."""
        return int(self.min_length.shape[0])

    @property
    def stroke(self) -> np.ndarray:
        """``max_length - min_length`` per actuator."""
        return self.max_length - self.min_length


@dataclass(frozen=True)
class PlatformCommand:
    """What a cueing algorithm asks of the platform for one step.

    Attributes
    ----------
    pose : ndarray, shape (6,)
        Target pose relative to neutral, m and rad.
    velocity, acceleration : ndarray, shape (6,), optional
        The pose's time derivatives (Euler-angle rates, not body rates). When omitted the
        safety layer derives them by backward differences.
    """

    pose: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("pose", "velocity", "acceleration"):
            a = getattr(self, name)
            if a is None:
                continue
            a = np.asarray(a, dtype=float).reshape(-1)
            if a.shape != (6,):
                raise ValueError(f"PlatformCommand.{name} must have 6 values "
                                 f"(x, y, z, roll, pitch, yaw), got {a.shape}")
            object.__setattr__(self, name, a)

    @classmethod
    def neutral(cls) -> PlatformCommand:
        """Stay at neutral, at rest."""
        return cls(np.zeros(6), np.zeros(6), np.zeros(6))


@dataclass
class PlatformState:
    """The achieved platform state after a step: pose and its first two derivatives (m, rad,
    and their rates), and the actuator lengths (m; strokes or joint coordinates) they give.

    Attributes
    ----------
    pose, velocity, acceleration : ndarray (6,)
    lengths : ndarray (n,)
    reference : PlatformState, optional
        Set by actuator models whose achieved state lags the command (``lag``, ``rate``,
        ``pid``, ``dynamics``, ``hydraulic``): the last safe command they are tracking.
        :meth:`Platform.project` measures its step from it (the safety layer shapes the
        command stream, which must stay feasible whatever the actuators' lag), so a harness can
        pass the achieved state unchanged. None for ideal tracking.
    """

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lengths: np.ndarray
    reference: PlatformState | None = None

    def copy(self) -> PlatformState:
        return PlatformState(self.pose.copy(), self.velocity.copy(), self.acceleration.copy(),
                             self.lengths.copy(),
                             None if self.reference is None else self.reference.copy())

    @classmethod
    def from_command(cls, command: PlatformCommand, platform: Platform) -> PlatformState:
        """The state of exact tracking of ``command`` (velocity and acceleration required)."""
        assert command.velocity is not None and command.acceleration is not None
        return cls(command.pose.copy(), command.velocity.copy(), command.acceleration.copy(),
                   platform.inverse_kinematics(command.pose))


@dataclass(frozen=True)
class Clamp:
    """One change the safety layer made: ``quantity`` of ``target`` went from ``requested``
    to ``applied`` because of ``limit`` (SI)."""

    target: str
    quantity: str
    requested: float
    applied: float
    limit: float


@dataclass(frozen=True)
class Violation:
    """A limit exceeded in a pose history: at sample ``k``, ``quantity`` of ``target`` had
    ``value`` against ``limit`` (SI)."""

    k: int
    target: str
    quantity: str
    value: float
    limit: float


# ---------------------------------------------------------------------------- actuator dynamics
def command_state(platform: Platform, command: PlatformCommand, previous: PlatformState,
                  dt: float) -> PlatformState:
    """The state of exact tracking of ``command``: missing derivatives by backward differences
    from ``previous``."""
    pose = np.array(command.pose, dtype=float)
    vel = (np.array(command.velocity, dtype=float) if command.velocity is not None
           else (pose - previous.pose) / dt)
    acc = (np.array(command.acceleration, dtype=float) if command.acceleration is not None
           else (vel - previous.velocity) / dt)
    return PlatformState(pose, vel, acc, platform.inverse_kinematics(pose))


class ActuatorModel(ABC):
    """Actuator dynamics between the safe command and the achieved state."""

    @abstractmethod
    def reset(self, state: PlatformState) -> None:
        """Start from ``state``."""

    @abstractmethod
    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        """Advance one step of ``dt`` s toward the (already feasible) command."""


class IdealActuators(ActuatorModel):
    """Exact tracking: the achieved state is the command."""

    def __init__(self, platform: Platform) -> None:
        self.platform = platform
        self._state = platform.neutral_state()

    def reset(self, state: PlatformState) -> None:
        self._state = state.copy()
        self._state.reference = None

    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        self._state = command_state(self.platform, command, self._state, dt)
        return self._state.copy()


class LagActuators(ActuatorModel):
    """First-order lag on every DOF: ``tau dp/dt = p_cmd - p``, the command held over the step.

    The exact zero-order-hold solution ``p+ = p_cmd + (p - p_cmd) exp(-dt / tau)`` is used, so
    the achieved pose lies on the segment from the previous pose to the (feasible) command.
    Velocity and acceleration of the achieved state are backward differences over the step.

    Parameters
    ----------
    platform : Platform
    tau : float or array_like (6,)
        Time constant per pose coordinate, s (default 0.05 s: a 3.2 Hz bandwidth, typical of
        the position loop of an electric motion-platform actuator).
    """

    def __init__(self, platform: Platform, tau: float | np.ndarray = 0.05) -> None:
        self.platform = platform
        self.tau = np.broadcast_to(np.asarray(tau, dtype=float), (6,)).copy()
        if np.any(self.tau < 0):
            raise PlatformError(f"lag actuator model: tau must be >= 0, got {tau}")
        self.reset(platform.neutral_state())

    def reset(self, state: PlatformState) -> None:
        self._state = state.copy()
        self._ref = state.reference.copy() if state.reference is not None else state.copy()
        self._state.reference = None

    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        p0, v0 = self._state.pose, self._state.velocity
        self._ref = command_state(self.platform, command, self._ref, dt)
        with np.errstate(divide="ignore"):
            decay = np.where(self.tau > 0, np.exp(-dt / np.where(self.tau > 0, self.tau, 1.0)),
                             0.0)
        pose = command.pose + (p0 - command.pose) * decay
        vel = (pose - p0) / dt
        acc = (vel - v0) / dt
        self._state = PlatformState(pose, vel, acc, self.platform.inverse_kinematics(pose))
        out = self._state.copy()
        out.reference = self._ref.copy()
        return out


class RateLimitedActuators(ActuatorModel):
    """Rate limit: the achieved pose moves toward the command by at most ``rate * dt`` per DOF,
    and, for a platform with actuators, the step is shortened (along the line to the command)
    until every actuator's change is at most ``actuator_rate * dt``.

    Parameters
    ----------
    platform : Platform
    rate : float or array_like (6,), optional
        Per-DOF rate, m/s or rad/s (default: the platform's velocity limits).
    actuator_rate : float or array_like (n,), optional
        Per-actuator speed, m/s (default: the actuators' ``max_velocity``).
    """

    def __init__(self, platform: Platform, rate: float | np.ndarray | None = None,
                 actuator_rate: float | np.ndarray | None = None) -> None:
        self.platform = platform
        self.rate = (platform.limits.velocity.copy() if rate is None
                     else np.broadcast_to(np.asarray(rate, float), (6,)).copy())
        act = platform.actuator_limits
        if act is None:
            self.actuator_rate = None
        else:
            self.actuator_rate = (act.max_velocity.copy() if actuator_rate is None
                                  else np.broadcast_to(np.asarray(actuator_rate, float),
                                                       (act.n,)).copy())
        if np.any(self.rate < 0) or (self.actuator_rate is not None
                                     and np.any(self.actuator_rate <= 0)):
            raise PlatformError("rate actuator model: rates must be positive")
        self.reset(platform.neutral_state())

    def reset(self, state: PlatformState) -> None:
        self._state = state.copy()
        self._ref = state.reference.copy() if state.reference is not None else state.copy()
        self._state.reference = None

    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        p0, v0 = self._state.pose, self._state.velocity
        self._ref = command_state(self.platform, command, self._ref, dt)
        step = np.clip(command.pose - p0, -self.rate * dt, self.rate * dt)
        step[~np.isfinite(step)] = 0.0
        pose = p0 + step
        lengths = self.platform.inverse_kinematics(pose)
        if self.actuator_rate is not None:
            l0 = self._state.lengths
            lim = self.actuator_rate * dt
            if np.any(np.abs(lengths - l0) > lim):
                lo, hi = 0.0, 1.0
                for _ in range(30):
                    s = 0.5 * (lo + hi)
                    if np.all(np.abs(self.platform.inverse_kinematics(p0 + s * step) - l0)
                              <= lim):
                        lo = s
                    else:
                        hi = s
                pose = p0 + lo * step
                lengths = self.platform.inverse_kinematics(pose)
        vel = (pose - p0) / dt
        acc = (vel - v0) / dt
        self._state = PlatformState(pose, vel, acc, lengths)
        out = self._state.copy()
        out.reference = self._ref.copy()
        return out


# ---------------------------------------------------------------------------- registry
_KINDS: dict[str, type[Platform]] = {}


def register_kind(kind: str) -> Callable[[type[Platform]], type[Platform]]:
    """Class decorator: make ``Platform.from_dict`` build ``kind`` with the decorated class."""
    def deco(cls: type[Platform]) -> type[Platform]:
        _KINDS[kind] = cls
        return cls
    return deco


def platform_kinds() -> list[str]:
    """The platform kinds a file may name."""
    return sorted(_KINDS)


# ---------------------------------------------------------------------------- the platform
@dataclass
class Platform(ABC):
    """A motion platform: its DOFs, limits, actuators and geometry.

    Subclasses implement :meth:`inverse_kinematics` and an analytic :meth:`jacobian`, and may
    add actuator models (:meth:`actuator_model`).

    Attributes
    ----------
    name : str
    kind : str
        ``hexapod``, ``rpz-3dof``, ``rail-yaw-2dof``, ``vehicle-4post`` or ``ideal-6dof``.
    dofs : tuple of str
        The pose coordinates the platform can move, in :data:`POSE_NAMES` order.
    limits : DofLimits
    head_position : ndarray, shape (3,)
        Driver's head in the platform frame, m.
    neutral_position : ndarray, shape (3,)
        World position of the platform origin at neutral, m.
    """

    name: str
    kind: str
    dofs: tuple[str, ...]
    limits: DofLimits
    head_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    neutral_position: np.ndarray = field(default_factory=lambda: np.zeros(3))

    #: The DOFs every platform of this kind has (files cannot change them).
    KIND_DOFS: ClassVar[tuple[str, ...]] = POSE_NAMES
    #: Whether the pose's translations are measured in the yawing frame (they turn with the
    #: yaw, as a rail on a turret does) instead of the world frame; models linearised about
    #: the current yaw (the MPC) rotate world-frame translations only.
    translations_follow_yaw: ClassVar[bool] = False

    def __post_init__(self) -> None:
        unknown = [d for d in self.dofs if d not in POSE_NAMES]
        if unknown:
            raise PlatformError(f"platform {self.name!r}: unknown DOF(s) {unknown}; expected "
                                f"some of {POSE_NAMES}")
        self.dofs = tuple(d for d in POSE_NAMES if d in self.dofs)
        self.head_position = np.asarray(self.head_position, dtype=float).reshape(3)
        self.neutral_position = np.asarray(self.neutral_position, dtype=float).reshape(3)
        self._mask = np.array([n in self.dofs for n in POSE_NAMES])
        self._index = np.flatnonzero(self._mask)

    # ------------------------------------------------------------------ geometry
    @property
    def dof_mask(self) -> np.ndarray:
        """Boolean (6,): which pose coordinates the platform has."""
        return self._mask.copy()

    @property
    def dof_index(self) -> np.ndarray:
        """Indices into the 6-vector pose of the platform's DOFs."""
        return self._index.copy()

    def half_range(self, j: int) -> float:
        """The symmetric excursion ``min(-min, max)`` of pose coordinate ``j`` (m or rad):
        ``inf`` for an unlimited DOF, 0 for one the platform lacks."""
        lo, hi = self.limits.position[j]
        return float(min(-lo, hi))

    @property
    def actuator_limits(self) -> ActuatorLimits | None:
        """Actuator limits, or None for a platform without actuators (ideal)."""
        return None

    @property
    def n_actuators(self) -> int:
        """Number of actuator coordinates :meth:`inverse_kinematics` returns."""
        lim = self.actuator_limits
        return 0 if lim is None else lim.n

    @abstractmethod
    def inverse_kinematics(self, pose: np.ndarray) -> np.ndarray:
        """Actuator lengths (m) for a pose (6,) -> (n,), or a history (N, 6) -> (N, n)."""

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """d(lengths)/d(pose): (6,) -> (n, 6), or (N, 6) -> (N, n, 6); by central differences
        here (every shipped platform overrides it with the analytic form)."""
        pose = np.asarray(pose, dtype=float)
        h = 1e-7
        cols = []
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            cols.append((self.inverse_kinematics(pose + e) - self.inverse_kinematics(pose - e))
                        / (2 * h))
        return np.stack(cols, axis=-1)

    def lengths_and_jacobian(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(inverse_kinematics(pose), jacobian(pose))`` for one pose (6,), sharing work where
        the platform can."""
        return self.inverse_kinematics(pose), self.jacobian(pose)

    def forward_kinematics(self, lengths: np.ndarray, guess: np.ndarray | None = None,
                           tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
        """The pose (6,) whose actuator lengths are ``lengths`` (n,), by damped Gauss-Newton on
        the platform's DOFs with the analytic Jacobian (least squares when n > n_dofs).

        Parameters
        ----------
        lengths : array_like, shape (n,)
            Measured actuator lengths, m.
        guess : array_like, shape (6,), optional
            Start (default neutral; pass the previous pose when tracking).
        tol : float
            Stop when the Newton step is below this (m, rad).

        Raises
        ------
        PlatformError
            If the iteration does not converge (lengths outside the reachable set).
        """
        target = np.asarray(lengths, dtype=float).reshape(-1)
        pose = np.zeros(6) if guess is None else np.array(guess, dtype=float).reshape(6)
        pose[~self._mask] = 0.0
        idx = self._index
        r = self.inverse_kinematics(pose) - target
        cost = float(r @ r)
        for _ in range(max_iter):
            jac = self.jacobian(pose)[:, idx]
            step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            lam = 1.0
            while True:
                trial = pose.copy()
                trial[idx] += lam * step
                rt = self.inverse_kinematics(trial) - target
                ct = float(rt @ rt)
                if ct <= cost or lam < 1e-4:
                    break
                lam *= 0.5
            pose, r, cost = trial, rt, ct
            if float(np.max(np.abs(lam * step))) < tol:
                return pose
        if math.sqrt(cost) < 1e-9:
            return pose
        raise PlatformError(f"platform {self.name!r}: forward kinematics did not converge "
                            f"(residual {math.sqrt(cost):.3g} m)")

    def origin_position(self, poses: np.ndarray) -> np.ndarray:
        """World displacement of the platform origin from neutral (m): (6,) -> (3,) or
        (N, 6) -> (N, 3). Here ``(x, y, z)`` of the pose."""
        return np.asarray(poses, dtype=float)[..., :3].copy()

    def head_motion(self, poses: np.ndarray, velocities: np.ndarray,
                    accelerations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact specific force (m/s^2) and angular velocity (rad/s) at the head, body frame,
        for a pose history and its derivatives (each (N, 6) or (6,)).

        The generic form is :func:`mpc_cueing.kinematics.head_motion` with the pose's
        translation; a platform whose pose coordinates are not the world displacement (the
        rail-yaw platform) overrides it.
        """
        p = np.asarray(poses, dtype=float)
        v = np.asarray(velocities, dtype=float)
        a = np.asarray(accelerations, dtype=float)
        return _head_motion(p[..., :3], v[..., :3], a[..., :3], p[..., 3:], v[..., 3:],
                            a[..., 3:], self.head_position)

    def neutral_state(self) -> PlatformState:
        """At neutral and at rest."""
        z = np.zeros(6)
        return PlatformState(z.copy(), z.copy(), z.copy(), self.inverse_kinematics(z))

    # ------------------------------------------------------------------ actuator dynamics
    def actuator_models(self) -> dict[str, str]:
        """Actuator model kinds :meth:`actuator_model` accepts, with a one-line description."""
        return {"ideal": "exact tracking of the safe command",
                "lag": "first-order lag per DOF (tau, s)",
                "rate": "rate limit per DOF and per actuator (rate, actuator_rate)"}

    def actuator_model(self, kind: str = "ideal", **params: Any) -> ActuatorModel:
        """The actuator dynamics the harness applies between the safe command and the achieved
        state: ``ideal``, ``lag`` (``tau``) or ``rate`` (``rate``, ``actuator_rate``); some
        platforms add their own (see :meth:`actuator_models`)."""
        if kind == "ideal":
            if params:
                raise PlatformError(f"ideal actuator model takes no parameters, got {params}")
            return IdealActuators(self)
        if kind == "lag":
            return LagActuators(self, **params)
        if kind == "rate":
            return RateLimitedActuators(self, **params)
        raise PlatformError(f"platform {self.name!r}: unknown actuator model {kind!r}; "
                            f"expected one of {', '.join(self.actuator_models())}")

    # ------------------------------------------------------------------ limits
    def in_workspace(self, poses: np.ndarray, tol: float = 1e-9,
                     dof_limits: bool = True) -> np.ndarray:
        """Whether each pose (6,) or (N, 6) is inside the actuator strokes (the workspace in
        actuator space) and, with ``dof_limits``, the DOF position limits: a bool or a bool
        array (N,)."""
        p = np.asarray(poses, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        lim = self.limits.position
        if dof_limits:
            ok = np.all((p >= lim[:, 0] - tol) & (p <= lim[:, 1] + tol), axis=1)
        else:
            ok = np.all((p == 0) | self._mask, axis=1)
        act = self.actuator_limits
        if act is not None:
            ln = self.inverse_kinematics(p)
            ok &= np.all((ln >= act.min_length - tol) & (ln <= act.max_length + tol), axis=1)
        return bool(ok[0]) if single else ok

    def check(self, poses: np.ndarray, velocities: np.ndarray | None = None,
              accelerations: np.ndarray | None = None, tol: float = 1e-9) -> list[Violation]:
        """Every limit a pose history exceeds.

        Checks DOF position, velocity and acceleration limits; actuator lengths; and actuator
        speeds ``jacobian(pose) @ velocity``. A value passes within ``tol`` (absolute) and a
        relative ``1e-9`` of a speed limit.

        Parameters
        ----------
        poses : array_like, shape (N, 6) or (6,)
        velocities, accelerations : array_like, shape (N, 6), optional

        Returns
        -------
        list of Violation
            Ordered by quantity, then sample.
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        vel = None if velocities is None else np.atleast_2d(np.asarray(velocities, float))
        acc = None if accelerations is None else np.atleast_2d(np.asarray(accelerations, float))
        out: list[Violation] = []
        lim = self.limits
        for j, n in enumerate(POSE_NAMES):
            lo, hi = lim.position[j]
            for k in np.flatnonzero((poses[:, j] < lo - tol) | (poses[:, j] > hi + tol)):
                v = poses[k, j]
                out.append(Violation(int(k), n, "position", float(v), float(lo if v < lo else hi)))
            for arr, q, bound in ((vel, "velocity", lim.velocity[j]),
                                  (acc, "acceleration", lim.acceleration[j])):
                if arr is None:
                    continue
                a = arr[:, j]
                for k in np.flatnonzero(np.abs(a) > bound * (1 + 1e-9) + tol):
                    out.append(Violation(int(k), n, q, float(a[k]), float(bound)))
        act = self.actuator_limits
        if act is not None:
            lengths = self.inverse_kinematics(poses)
            for i in range(act.n):
                li = lengths[:, i]
                for k in np.flatnonzero((li < act.min_length[i] - tol)
                                        | (li > act.max_length[i] + tol)):
                    bound = act.min_length[i] if li[k] < act.min_length[i] else act.max_length[i]
                    out.append(Violation(int(k), f"actuator {i + 1}", "length", float(li[k]),
                                         float(bound)))
            if vel is not None:
                ldot = np.einsum("kij,kj->ki", self.jacobian(poses), vel)
                bad = np.abs(ldot) > act.max_velocity * (1 + 1e-9) + tol
                for k, i in zip(*np.nonzero(bad), strict=True):
                    out.append(Violation(int(k), f"actuator {i + 1}", "velocity",
                                         float(ldot[k, i]), float(act.max_velocity[i])))
        return out

    def actuators_ok(self, lengths: np.ndarray, previous: np.ndarray, dt: float,
                     tol: float = 1e-12, braking: bool = False) -> bool:
        """Whether lengths are within stroke and reached from ``previous`` within speed; with
        ``braking``, also whether each actuator can still stop before its stroke end at its
        acceleration limit (the chord speed within the braking bound :meth:`project` uses)."""
        act = self.actuator_limits
        if act is None:
            return True
        chord = np.abs(lengths - previous)
        ok = bool(np.all(lengths >= act.min_length - tol)
                  and np.all(lengths <= act.max_length + tol)
                  and np.all(chord <= act.max_velocity * dt + tol))
        if ok and braking and np.any(np.isfinite(act.max_acceleration)):
            speed = (lengths - previous) / dt
            up = _braking_speeds(act.max_length - previous, act.max_acceleration, dt)
            down = _braking_speeds(previous - act.min_length, act.max_acceleration, dt)
            ok = bool(np.all(speed <= up + tol / dt) and np.all(-speed <= down + tol / dt))
        return ok

    def _margins(self, pose: np.ndarray, p0: np.ndarray, l0: np.ndarray, dt: float,
                 bounds: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actuator constraint values of the step ``p0 -> pose`` (lengths ``l0`` at ``p0``),
        feasible where all are <= 0: stroke ends, the chord speed ``(l - l0)/dt`` against the
        speed limit and the braking bounds toward either stroke end, and the instantaneous
        speed ``J(pose) (pose - p0)/dt``. Returns (margins (6n,), lengths, jacobian)."""
        lmin, lmax, c_up, c_down, vmax = bounds
        lengths, jac = self.lengths_and_jacobian(pose)
        chord = (lengths - l0) / dt
        inst = jac @ ((pose - p0) / dt)
        g = np.concatenate([lengths - lmax, lmin - lengths, chord - c_up, -chord - c_down,
                            inst - vmax, -inst - vmax])
        return g, lengths, jac

    def project(self, command: PlatformCommand, state: PlatformState,
                dt: float) -> tuple[PlatformCommand, list[Clamp]]:
        """Map any command to a feasible one and report every change.

        Per DOF, in order of priority (position and velocity first: the platform must never be
        driven where it cannot stop):

        1. coordinates the platform lacks (and non-finite values) are set to zero;
        2. the step's velocity ``(pose - state.pose) / dt`` is bounded by the velocity limit and
           by the braking bound ``v dt + v^2 / (2 a_max) <= distance to the position limit``;
        3. the change of velocity is bounded by the acceleration limit where that does not
           conflict with 2;
        4. the pose is clipped to the position limits;
        5. actuators: the step from the start pose must keep every actuator within its stroke,
           its chord speed ``(l - l0)/dt`` and its instantaneous speed ``J(pose) v`` within the
           speed limit, and its chord speed within the braking bound toward either stroke end;
           otherwise the step is shortened (a secant estimate, then bisection) along the line
           from a feasible base point: the one nearest to coasting at the current velocity
           within the DOF bounds of 2-4 if the actuators allow it, else the previous pose.

        When nothing is clamped the command's own velocity and acceleration are kept (they are
        exact for the algorithm's model) provided they respect the velocity, actuator-speed and
        acceleration limits; otherwise both are replaced by backward differences of the
        applied pose, so the achieved motion stays consistent.

        From a feasible state (every actuator inside its stroke) the result is always feasible
        for positions, velocities, actuator lengths and speeds. Accelerations hold except where
        stopping at a position or actuator limit needs more.

        Parameters
        ----------
        command : PlatformCommand
        state : PlatformState
            The state the step starts from: the achieved state, or, when it carries one, its
            ``reference`` (the last safe command a lagging actuator model is tracking). Its
            pose and velocity are used; actuator lengths are recomputed from the pose.
        dt : float
            Step, s.

        Returns
        -------
        PlatformCommand
            The safe command, with velocity and acceleration filled in.
        list of Clamp
            Every change made.
        """
        lim = self.limits
        clamps: list[Clamp] = []
        ref = state.reference if state.reference is not None else state
        p0 = np.asarray(ref.pose, dtype=float)
        v0 = np.asarray(ref.velocity, dtype=float)
        pose = np.array(command.pose, dtype=float)
        bad = ~np.isfinite(pose)
        if bad.any():
            for j in np.flatnonzero(bad):
                clamps.append(Clamp(POSE_NAMES[j], "position", float(pose[j]), float(p0[j]),
                                    math.nan))
            pose[bad] = p0[bad]
        lacks = ~self._mask
        for j in np.flatnonzero(lacks & (pose != 0.0)):
            clamps.append(Clamp(POSE_NAMES[j], "position", float(pose[j]), 0.0, 0.0))
        pose[lacks] = 0.0
        pos_lim = lim.position.tolist()
        vel_lim = lim.velocity.tolist()
        acc_lim_l = lim.acceleration.tolist()
        p0l, v0l, req = p0.tolist(), v0.tolist(), pose.tolist()
        box = np.zeros((6, 2))
        for j in self._index.tolist():
            lo, hi = pos_lim[j]
            vmax, amax = vel_lim[j], acc_lim_l[j]
            pj0 = p0l[j]
            vj_req = (req[j] - pj0) / dt
            v_hi, v_lo = vmax, -vmax
            if amax < math.inf:
                v_hi = min(v_hi, _braking_speed(hi - pj0, amax, dt))
                v_lo = max(v_lo, -_braking_speed(pj0 - lo, amax, dt))
                a_lo, a_hi = v0l[j] - amax * dt, v0l[j] + amax * dt
                # the acceleration bound yields to the position/velocity bounds when they conflict
                v_hi2, v_lo2 = min(v_hi, a_hi), max(v_lo, a_lo)
                if v_lo2 <= v_hi2:
                    v_hi, v_lo = v_hi2, v_lo2
                elif a_lo > v_hi:
                    v_lo = v_hi
                else:
                    v_hi = v_lo
            else:
                if hi < math.inf:
                    v_hi = min(v_hi, (hi - pj0) / dt)
                if lo > -math.inf:
                    v_lo = max(v_lo, (lo - pj0) / dt)
            box[j] = v_lo, v_hi
            if v_lo <= vj_req <= v_hi:
                target = req[j]
            else:
                vj = v_lo if vj_req < v_lo else v_hi
                what = "velocity" if abs(vj) >= vmax * (1 - 1e-12) else "acceleration/braking"
                clamps.append(Clamp(POSE_NAMES[j], what, vj_req, vj,
                                    vmax if what == "velocity" else amax))
                target = pj0 + vj * dt
            pj = min(max(target, lo), hi)
            if pj != target:
                clamps.append(Clamp(POSE_NAMES[j], "position", target, pj,
                                    hi if pj >= hi else lo))
            pose[j] = pj
        acc_lim = lim.acceleration
        act = self.actuator_limits
        jac = None
        if act is not None:
            pose, jac = self._actuator_stage(pose, p0, v0, box, dt, act, clamps)
            pose[lacks] = 0.0
        vel = acc = None
        if not clamps:
            vel, acc = command.velocity, command.acceleration
            if vel is not None and not self._velocity_ok(vel, jac, act):
                clamps.append(Clamp("command", "velocity", float(np.max(np.abs(vel))), math.nan,
                                    math.nan))
                vel = acc = None
            if acc is not None and not (np.all(np.isfinite(acc))
                                        and np.all(np.abs(acc) <= acc_lim)):
                clamps.append(Clamp("command", "acceleration", float(np.max(np.abs(acc))),
                                    math.nan, math.nan))
                acc = None
        if vel is None:
            vel = (pose - p0) / dt
        if acc is None:
            acc = (vel - v0) / dt
        return (PlatformCommand(pose, np.array(vel, dtype=float), np.array(acc, dtype=float)),
                clamps)

    def _velocity_ok(self, vel: np.ndarray, jac: np.ndarray | None,
                     act: ActuatorLimits | None) -> bool:
        """Whether a commanded velocity respects the DOF and actuator speed limits."""
        if not np.all(np.isfinite(vel)) or np.any(np.abs(vel) > self.limits.velocity):
            return False
        if act is not None and jac is not None:
            return bool(np.all(np.abs(jac @ vel) <= act.max_velocity))
        return True

    def _actuator_stage(self, pose: np.ndarray, p0: np.ndarray, v0: np.ndarray,
                        box: np.ndarray, dt: float, act: ActuatorLimits,
                        clamps: list[Clamp]) -> tuple[np.ndarray, np.ndarray]:
        """Step 5 of :meth:`project`: shorten a DOF-feasible step until the actuators hold.

        The step is shortened along the segment to ``pose`` from a *base* point that is
        feasible: preferably the point nearest to coasting (``p0 + v0 dt`` clipped into the
        per-DOF velocity box of steps 2-3, so that the acceleration stays small), else the
        previous pose (zero velocity). Both ends lie in the convex DOF box, so the whole
        segment does. Returns the pose and the Jacobian there.
        """
        l0 = self.inverse_kinematics(p0)
        tiny = 1e-12
        # the braking bound is soft (it protects the acceleration limit, which yields anyway):
        # a relative 1e-9 of slack keeps rounding from shortening steps the DOF stage allowed
        up = _braking_speeds(act.max_length - l0, act.max_acceleration, dt) * (1 + 1e-9)
        down = _braking_speeds(l0 - act.min_length, act.max_acceleration, dt) * (1 + 1e-9)
        vtop = act.max_velocity * (1 + tiny)
        bounds = (act.min_length - tiny, act.max_length + tiny, np.minimum(vtop, up + tiny),
                  np.minimum(vtop, down + tiny), vtop)
        g1, l1, j1 = self._margins(pose, p0, l0, dt, bounds)
        if not (g1 > 0).any():
            return pose, j1
        i, what, req, bound = self._worst_actuator(l1, l0, dt, act)
        base = p0 + np.clip(v0, box[:, 0], box[:, 1]) * dt
        base[~self._mask] = 0.0
        gb, lb, jb = self._margins(base, p0, l0, dt, bounds)
        if (gb > 0).any():
            base = p0.copy()
            gb, lb, jb = self._margins(base, p0, l0, dt, bounds)
        if (gb > 0).any():
            # the state itself is outside the actuator limits: stay
            clamps.append(Clamp(f"actuator {i + 1}", what, req, float(req), bound))
            return p0.copy(), jb
        s, (lengths, jac) = self._shorten(base, gb, (lb, jb), pose, g1, p0, l0, dt, bounds)
        out = base + s * (pose - base)
        applied = lengths[i] if what == "length" else abs(lengths[i] - l0[i]) / dt
        clamps.append(Clamp(f"actuator {i + 1}", what, req, float(applied), bound))
        return out, jac

    def _shorten(self, base: np.ndarray, gb: np.ndarray, at_base: tuple[np.ndarray, np.ndarray],
                 pose: np.ndarray, g1: np.ndarray, p0: np.ndarray, l0: np.ndarray, dt: float,
                 bounds: tuple[np.ndarray, ...]
                 ) -> tuple[float, tuple[np.ndarray, np.ndarray]]:
        """Largest fraction ``s`` (to a relative 1e-3) of the segment ``base -> pose`` that is
        actuator-feasible (``base`` is): the secant estimate from the margins at both ends
        (nearly exact for a short step), verified and shrunk a little if needed, then
        bisection."""
        delta = pose - base
        over = g1 > 0
        s_est = float(min(1.0, np.min(-gb[over] / (g1[over] - gb[over]))))
        s_ok, s_bad = 0.0, 1.0
        best = at_base
        found = False
        for shrink in (1.0 - 1e-9, 0.999, 0.99, 0.9):
            s = s_est * shrink
            if s <= 0:
                break
            g, ln, jc = self._margins(base + s * delta, p0, l0, dt, bounds)
            if not (g > 0).any():
                s_ok, best, found = s, (ln, jc), True
                break
            s_bad = s
        if not found:
            while s_bad - s_ok > 1e-3 * s_bad and s_bad > 1e-9:
                s = 0.5 * (s_ok + s_bad)
                g, ln, jc = self._margins(base + s * delta, p0, l0, dt, bounds)
                if not (g > 0).any():
                    s_ok, best = s, (ln, jc)
                else:
                    s_bad = s
        return s_ok, best

    def _worst_actuator(self, full: np.ndarray, l0: np.ndarray, dt: float,
                        act: ActuatorLimits) -> tuple[int, str, float, float]:
        """The actuator the full step (lengths ``full``) violated most, for the Clamp report:
        index, quantity, requested value and the limit."""
        over = np.maximum(full - act.max_length, act.min_length - full)
        speed = np.abs(full - l0) / dt - act.max_velocity
        i, j = int(np.argmax(over)), int(np.argmax(speed))
        if over[i] > 0 and over[i] >= speed[j] * dt:
            bound = act.max_length[i] if full[i] > act.max_length[i] else act.min_length[i]
            return i, "length", float(full[i]), float(bound)
        if speed[j] > 0:
            return j, "velocity", float(abs(full[j] - l0[j]) / dt), float(act.max_velocity[j])
        return j, "braking", float(abs(full[j] - l0[j]) / dt), float(act.max_acceleration[j])

    # ------------------------------------------------------------------ files
    def _common_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "kind": self.kind,
                             "head_position": [float(v) for v in self.head_position],
                             "neutral_position": [float(v) for v in self.neutral_position]}
        d["limits"] = {n: [float(v) for v in self.limits.position[j]]
                       for j, n in enumerate(POSE_NAMES) if n in self.dofs}
        d["velocity_limits"] = {n: float(self.limits.velocity[j])
                                for j, n in enumerate(POSE_NAMES) if n in self.dofs}
        d["acceleration_limits"] = {n: float(self.limits.acceleration[j])
                                    for j, n in enumerate(POSE_NAMES) if n in self.dofs}
        return d

    def to_dict(self) -> dict[str, Any]:
        """The platform file content of ``CONVENTIONS.md`` as a plain dict (TOML-ready)."""
        return self._common_dict()

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>") -> Platform:
        """Build a platform from a platform-file dict; ``Platform.from_dict`` dispatches on
        ``kind``. Errors name ``source`` and the field."""
        from ._schema import parse_kind

        if cls is Platform:
            kind = parse_kind(d, source, _KINDS)
            return _KINDS[kind]._from_dict(d, source)
        return cls._from_dict(d, source)

    @classmethod
    @abstractmethod
    def _from_dict(cls, d: dict[str, Any], source: str) -> Platform:
        """Build this kind from a validated platform-file dict (each kind parses its own
        ``[actuators]`` table)."""

    def describe(self) -> str:
        """A one-line summary: DOFs with their position limits."""
        parts = []
        for j, n in enumerate(POSE_NAMES):
            if n in self.dofs:
                lo, hi = self.limits.position[j]
                parts.append(f"{n} [{lo:.3g}, {hi:.3g}] {_UNITS[n]}")
        act = self.actuator_limits
        extra = "" if act is None else f"; {act.n} actuators"
        return f"{self.name} ({self.kind}): " + ", ".join(parts) + extra


def _braking_speed(distance: float, amax: float, dt: float) -> float:
    """Largest speed v (toward a limit ``distance`` away) with ``v dt + v^2/(2 amax) <= d``.

    Written as ``2 d / (dt + sqrt(dt^2 + 2 d / amax))`` (the rationalised root, exact to
    rounding for any ratio of d to ``amax dt^2``), shrunk by a relative 1e-12 so that rounding
    never lands the step beyond the limit.
    """
    if distance <= 0:
        return 0.0
    if not math.isfinite(distance):
        return math.inf
    root = math.sqrt(dt * dt + 2.0 * distance / amax) if math.isfinite(amax) else dt
    return 2.0 * distance / (dt + root) * (1.0 - 1e-12)


def _braking_speeds(distance: np.ndarray, amax: np.ndarray, dt: float) -> np.ndarray:
    """Vectorised :func:`_braking_speed` (``inf`` acceleration: ``distance / dt``)."""
    d = np.maximum(distance, 0.0)
    v = 2.0 * d / (dt + np.sqrt(dt * dt + 2.0 * d / amax))
    if not np.isfinite(v).all():
        v = np.where(np.isinf(d), np.inf, v)
    return v * (1.0 - 1e-12)
