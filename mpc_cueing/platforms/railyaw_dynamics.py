"""The rail-and-yaw platform's rigid-body dynamics (seeds/002 eq. 9-15, Lagrange):
``M(q) q'' + C(q, q') = Q`` with

* ``m11 = m1 (x_G1^2 + y_G1^2) + I1zz + m2 y_G2^2 + m2 (x_G2 + q2)^2 + I2zz``,
  ``m12 = m21 = -m2 y_G2``, ``m22 = m2``;
* ``C = (2 m2 (x_G2 + q2) q1' q2', -m2 (x_G2 + q2) q1'^2)``;
* ``Q = (tau1 - tau_f1, tau2 - tau_f2)``, ``tau_i = K_i tau_mi`` (motor torque times the
  reduction ratio), ``tau_f = K_d sign(q') + K_v q'``.

Its parameters (:class:`RailYawParameters`), the model (:class:`RailYawDynamics`) and the
actuator model that drives it with motor torques (:class:`TorqueActuators`); the platform
itself is :class:`~mpc_cueing.platforms.railyaw.RailYawPlatform`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from .base import (
    ActuatorModel,
    PlatformCommand,
    PlatformError,
    PlatformState,
    command_state,
)

if TYPE_CHECKING:  # annotations only: the platform module imports this one
    from .railyaw import RailYawPlatform


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap an angle (rad) to [-pi, pi).

    Parameters
    ----------
    a : float or array_like
        Angle or angles, rad.

    Returns
    -------
    float or ndarray
        ``a`` shifted by a multiple of 2 pi into [-pi, pi), same shape as ``a``, rad.
    """
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class RailYawParameters:
    """Inertial and friction parameters of the rail-yaw platform (seeds/002, identified).

    Joint order is the paper's: 1 = yaw turret (rad, N m), 2 = rail (m, N).

    Attributes
    ----------
    m1 : float
        Mass of the turret body B1, kg (415.98, identified).
    m2 : float
        Mass of the cabin body B2 on the rail, kg (359.32, identified).
    inertia_zz : float
        ``I1zz + I2zz``, kg m^2 (4.69, identified).
    r_g1_sq : float
        ``x_G1^2 + y_G1^2``, m^2 (0.162, identified).
    x_g2, y_g2 : float
        Cabin centre of mass in the rail frame at q2 = 0, m. Not printed (only combinations
        were identified, with the cabin "at a known distance"): 0, the cabin's centre of mass
        over the yaw axis at mid-rail.
    yaw_dry_friction, rail_dry_friction : float
        Coulomb friction at the joints, N m and N. The printed table is garbled ("0.236 N",
        "0.698 N"); read as motor-side values times the reduction ratios: 0.236 * 139.2 = 32.9
        N m and 0.698 * 45 = 31.4 N (a 0.9 % friction coefficient for a 359 kg carriage on
        linear guides, plausible).
    yaw_viscous_friction, rail_viscous_friction : float
        Viscous friction, N m s/rad and N s/m; printed "5478" and "5175" with lost decimal
        points, read as 54.78 and 51.75.
    yaw_reduction, rail_reduction : float
        Gear ratios K_i (joint effort = K_i motor torque): 139.2 and 45.
    friction_velocity : float
        The sign function of the dry friction is smoothed as ``tanh(q' / friction_velocity)``
        (rad/s or m/s; 1e-3) so that the dynamics are integrable by an explicit method.
    """

    m1: float = 415.98
    m2: float = 359.32
    inertia_zz: float = 4.69
    r_g1_sq: float = 0.162
    x_g2: float = 0.0
    y_g2: float = 0.0
    yaw_dry_friction: float = 32.85
    rail_dry_friction: float = 31.41
    yaw_viscous_friction: float = 54.78
    rail_viscous_friction: float = 51.75
    yaw_reduction: float = 139.2
    rail_reduction: float = 45.0
    friction_velocity: float = 1e-3

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise PlatformError(f"dynamics.{f.name} must be finite, got {v}")
            if v < 0 and f.name not in ("x_g2", "y_g2"):
                raise PlatformError(f"dynamics.{f.name} must be >= 0, got {v}")
            if f.name in ("m1", "m2", "yaw_reduction", "rail_reduction", "friction_velocity") \
                    and v <= 0:
                raise PlatformError(f"dynamics.{f.name} must be positive, got {v}")

    def without_friction(self) -> RailYawParameters:
        """The same platform with both friction laws off."""
        d = asdict(self)
        d.update(yaw_dry_friction=0.0, rail_dry_friction=0.0, yaw_viscous_friction=0.0,
                 rail_viscous_friction=0.0)
        return RailYawParameters(**d)


class RailYawDynamics:
    """Lagrange dynamics of the RP manipulator of seeds/002: ``M(q) q'' + C(q, q') = Q``.

    ``q = (q1, q2)`` = (yaw rad, rail m) in the paper's order; efforts ``tau = (N m, N)`` at the
    joints (``tau = K tau_motor``). The motion is in the horizontal plane: no potential energy.

    Parameters
    ----------
    params : RailYawParameters, optional
        Inertial and friction parameters (default: the identified values of seeds/002).
    friction : bool
        Include dry and viscous friction (default True; ``False``: the conservative system).
    """

    def __init__(self, params: RailYawParameters | None = None, friction: bool = True) -> None:
        self.params = params if params is not None else RailYawParameters()
        self.friction_on = bool(friction)
        p = self.params
        self._m11_const = p.m1 * p.r_g1_sq + p.inertia_zz + p.m2 * p.y_g2 ** 2
        self._reduction = np.array([p.yaw_reduction, p.rail_reduction])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), (2, 2): kg m^2, kg m, kg.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).

        Returns
        -------
        ndarray, shape (2, 2)
            Mass matrix: ``m11`` (kg m^2), ``m12 = m21`` (kg m), ``m22`` (kg).
        """
        p = self.params
        r = p.x_g2 + float(q[1])
        m12 = -p.m2 * p.y_g2
        return np.array([[self._m11_const + p.m2 * r * r, m12], [m12, p.m2]])

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Centrifugal and Coriolis efforts C(q, q'), (2,): N m, N.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).

        Returns
        -------
        ndarray, shape (2,)
            ``C(q, q')`` (yaw torque N m, rail force N).
        """
        p = self.params
        r = p.x_g2 + float(q[1])
        return np.array([2.0 * p.m2 * r * qd[0] * qd[1], -p.m2 * r * qd[0] ** 2])

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction efforts ``K_d sign(q') + K_v q'`` (sign smoothed by tanh), (2,).

        Parameters
        ----------
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).

        Returns
        -------
        ndarray, shape (2,)
            Friction efforts (yaw torque N m, rail force N) opposing the motion; zeros when the
            model was built with ``friction=False``.
        """
        if not self.friction_on:
            return np.zeros(2)
        p = self.params
        qd = np.asarray(qd, dtype=float)
        dry = np.array([p.yaw_dry_friction, p.rail_dry_friction])
        visc = np.array([p.yaw_viscous_friction, p.rail_viscous_friction])
        return dry * np.tanh(qd / p.friction_velocity) + visc * qd

    def joint_efforts(self, motor_torques: np.ndarray) -> np.ndarray:
        """``tau_i = K_i tau_mi``: motor torques (N m) to joint efforts (N m, N).

        Parameters
        ----------
        motor_torques : array_like, shape (2,) or (..., 2)
            Motor shaft torques ``(tau_m1, tau_m2)`` of the yaw and rail drives, N m, in the
            paper's joint order.

        Returns
        -------
        ndarray, same shape
            Joint efforts (yaw torque N m, rail force N).
        """
        return self._reduction * np.asarray(motor_torques, dtype=float)

    def motor_torques(self, joint_efforts: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`joint_efforts`: ``tau_mi = tau_i / K_i``.

        Parameters
        ----------
        joint_efforts : array_like, shape (2,) or (..., 2)
            Joint efforts (yaw torque N m, rail force N), paper's joint order.

        Returns
        -------
        ndarray, same shape
            Motor shaft torques of the yaw and rail drives, N m.
        """
        return np.asarray(joint_efforts, dtype=float) / self._reduction

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic energy ``0.5 q'^T M(q) q'``, J (the only energy: the motion is horizontal).

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).

        Returns
        -------
        float
            Kinetic energy, J.
        """
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def forward(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations ``M^-1 (tau - tau_f - C)`` for joint efforts ``tau``.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).
        tau : ndarray, shape (2,)
            Joint efforts applied by the drives (yaw torque N m, rail force N).

        Returns
        -------
        ndarray, shape (2,)
            Joint accelerations ``(q1'', q2'')``: rad/s^2 and m/s^2.
        """
        p = self.params
        q2 = float(q[1])
        v1, v2 = float(qd[0]), float(qd[1])
        t1, t2 = float(tau[0]), float(tau[1])
        r = p.x_g2 + q2
        if self.friction_on:
            fv = p.friction_velocity
            t1 -= p.yaw_dry_friction * math.tanh(v1 / fv) + p.yaw_viscous_friction * v1
            t2 -= p.rail_dry_friction * math.tanh(v2 / fv) + p.rail_viscous_friction * v2
        t1 -= 2.0 * p.m2 * r * v1 * v2
        t2 += p.m2 * r * v1 * v1
        m11 = self._m11_const + p.m2 * r * r
        m12 = -p.m2 * p.y_g2
        m22 = p.m2
        det = m11 * m22 - m12 * m12
        return np.array([(m22 * t1 - m12 * t2) / det, (-m12 * t1 + m11 * t2) / det])

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint efforts that produce ``qdd`` at ``(q, qd)``: ``M qdd + C + tau_f``.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).
        qdd : array_like, shape (2,)
            Wanted joint accelerations ``(q1'', q2'')``: rad/s^2 and m/s^2.

        Returns
        -------
        ndarray, shape (2,)
            Joint efforts (yaw torque N m, rail force N).
        """
        return (self.mass_matrix(q) @ np.asarray(qdd, float) + self.coriolis(q, qd)
                + self.friction(qd))

    def step(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray | Callable[..., np.ndarray],
             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One classical Runge-Kutta step of ``dt`` s; ``tau`` held over the step or a function
        ``tau(t_offset, q, qd)``.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint positions in the paper's order ``(q1, q2)``: yaw turret angle (rad, positive
            turns left about z up) and rail travel along the cabin x axis (m, positive forward).
        qd : ndarray, shape (2,)
            Joint velocities ``(q1', q2')``: yaw rate (rad/s) and rail speed (m/s).
        tau : ndarray, shape (2,), or callable
            Joint efforts (yaw torque N m, rail force N), held over the step; or a function
            ``tau(t_offset, q, qd) -> (2,)`` of the time since the start of the step (s) and
            the joint state, evaluated at each Runge-Kutta stage.
        dt : float
            Step, s.

        Returns
        -------
        q, qd : ndarray, shape (2,)
            Joint positions (rad, m) and velocities (rad/s, m/s) at the end of the step.
        """
        f = tau if callable(tau) else (lambda _t, _q, _qd: tau)
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)

        def acc(t: float, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
            return self.forward(qq, vv, f(t, qq, vv))

        k1q, k1v = qd, acc(0.0, q, qd)
        k2q, k2v = qd + 0.5 * dt * k1v, acc(0.5 * dt, q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v)
        k3q, k3v = qd + 0.5 * dt * k2v, acc(0.5 * dt, q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v)
        k4q, k4v = qd + dt * k3v, acc(dt, q + dt * k3q, qd + dt * k3v)
        return (q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
                qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))

    def simulate(self, q0: np.ndarray, qd0: np.ndarray, tau: np.ndarray, dt: float,
                 substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Integrate under a sampled joint-effort history ``tau`` (N, 2), held over each ``dt``
        (``substeps`` RK4 steps each). Returns q and q' histories, (N + 1, 2) each.

        Parameters
        ----------
        q0 : array_like, shape (2,)
            Initial joint positions ``(q1, q2)``: yaw turret angle (rad) and rail travel (m).
        qd0 : array_like, shape (2,)
            Initial joint velocities: yaw rate (rad/s) and rail speed (m/s).
        tau : array_like, shape (N, 2) or (2,)
            Joint efforts (yaw torque N m, rail force N) per sample, each held over ``dt``; a
            single (2,) row is one sample.
        dt : float
            Sample interval, s.
        substeps : int
            Runge-Kutta steps per sample (default 1).

        Returns
        -------
        q, qd : ndarray, shape (N + 1, 2)
            Joint positions (rad, m) and velocities (rad/s, m/s); row 0 is the initial state,
            row k + 1 the state after sample k.
        """
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        q = np.empty((tau.shape[0] + 1, 2))
        qd = np.empty_like(q)
        q[0], qd[0] = q0, qd0
        h = dt / substeps
        for k in range(tau.shape[0]):
            qq, vv = q[k], qd[k]
            for _ in range(substeps):
                qq, vv = self.step(qq, vv, tau[k], h)
            q[k + 1], qd[k + 1] = qq, vv
        return q, qd


class TorqueActuators(ActuatorModel):
    """The rail-yaw platform driven through its Lagrange dynamics by a computed-torque
    controller with effort limits: what a torque-controlled drive achieves.

    At each of ``substeps`` control updates per harness step the joint efforts are

        tau = M(q) (q_d'' + K_d (q_d' - q') + K_p (q_d - q)) + C(q, q') + c tau_f(q'),

    clipped to ``+-max_effort``, with ``K_p = omega^2``, ``K_d = 2 zeta omega``,
    ``omega = 2 pi bandwidth_hz``; the plant (with its true friction) is integrated by RK4.
    The reference is the safe command linearly interpolated over the step. The plant's
    motion is the target the achieved state tracks through the safety layer
    (:class:`~mpc_cueing.platforms.base.ActuatorModel`): one consistent, feasible trajectory
    that follows the plant to within the tracking's small lag.

    Parameters
    ----------
    platform : RailYawPlatform
        The platform driven: its :attr:`~RailYawPlatform.dynamics` model is the plant, its
        safety layer shapes the achieved state.
    bandwidth_hz : float
        Closed-loop natural frequency, Hz (default 8).
    damping : float
        Closed-loop damping ratio (default 1).
    max_effort : array_like, shape (2,), optional
        Yaw torque (N m) and rail force (N) limits, paper's joint order (default: the
        platform's ``max_effort``).
    substeps : int
        Control and integration steps per harness step (default 10: 1 kHz at 100 Hz).
    friction_compensation : float
        Fraction ``c`` of the modelled friction fed forward (default 1).
    """

    def __init__(self, platform: RailYawPlatform, bandwidth_hz: float = 8.0,
                 damping: float = 1.0, max_effort: np.ndarray | None = None,
                 substeps: int = 10, friction_compensation: float = 1.0) -> None:
        if bandwidth_hz <= 0 or damping <= 0 or int(substeps) < 1:
            raise PlatformError("dynamics actuator model: bandwidth_hz, damping and substeps "
                                "must be positive")
        self.platform = platform
        self.model = platform.dynamics
        w = 2 * math.pi * bandwidth_hz
        self.kp, self.kd = w * w, 2 * damping * w
        self.max_effort = np.asarray(platform.max_effort if max_effort is None else max_effort,
                                     dtype=float).reshape(2)
        self.substeps = int(substeps)
        self.c = float(friction_compensation)
        self.reset(platform.neutral_state())

    def reset(self, state: PlatformState) -> None:
        """Start from ``state``: the plant's joints at its pose and velocity.

        Parameters
        ----------
        state : PlatformState
            The achieved state to start from (pose relative to neutral and its derivatives,
            m and rad); its ``reference``, when set, is the command being tracked.
        """
        self._state = state.copy()
        self._ref_state = (state.reference.copy() if state.reference is not None
                           else state.copy())
        self._state.reference = None
        self._q = self.platform.joints_from_pose(state.pose)
        self._qd = self.platform.joints_from_pose(state.velocity)
        self._ref = (self._q.copy(), self._qd.copy(), np.zeros(2))
        self.last_effort = np.zeros(2)

    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        """Advance one step of ``dt`` s: ``substeps`` computed-torque updates toward the
        command, the plant integrated by RK4.

        Parameters
        ----------
        command : PlatformCommand
            The safe command of this step (pose relative to neutral: rail ``x`` m, turret
            ``yaw`` rad; missing derivatives by backward differences).
        dt : float
            Step, s.

        Returns
        -------
        PlatformState
            The achieved state at the end of the step (the last joint efforts are in
            ``last_effort``, yaw N m and rail N).
        """
        self._ref_state = command_state(self.platform, command, self._ref_state, dt)
        q1 = self.platform.joints_from_pose(command.pose)
        v1 = (self.platform.joints_from_pose(command.velocity) if command.velocity is not None
              else (q1 - self._ref[0]) / dt)
        a1 = (self.platform.joints_from_pose(command.acceleration)
              if command.acceleration is not None else (v1 - self._ref[1]) / dt)
        q0, v0, a0 = self._ref
        h = dt / self.substeps
        m = self.model
        q, qd = self._q, self._qd
        for k in range(self.substeps):
            s = (k + 1) / self.substeps
            qr = q0 + s * (q1 - q0)
            vr = v0 + s * (v1 - v0)
            ar = a0 + s * (a1 - a0)
            tau = (m.mass_matrix(q) @ (ar + self.kd * (vr - qd) + self.kp * (qr - q))
                   + m.coriolis(q, qd) + self.c * m.friction(qd))
            tau = np.clip(tau, -self.max_effort, self.max_effort)
            q, qd = m.step(q, qd, tau, h)
        self.last_effort = tau
        qdd = m.forward(q, qd, tau)
        self._q, self._qd = q, qd
        self._ref = (q1, v1, a1)
        pose = self.platform.pose_from_joints(q)
        vel = self.platform.pose_from_joints(qd)
        acc = self.platform.pose_from_joints(qdd)
        # the plant's motion is smooth; the achieved state tracks it through the safety layer
        return self._achieve(PlatformCommand(pose, vel, acc), dt, self._ref_state)
