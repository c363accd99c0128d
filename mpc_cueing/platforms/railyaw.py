"""The 2-DOF rail-and-yaw platform of seeds/002: a cabin on a 1.2 m longitudinal rail, on top
of a yaw turret (an RP manipulator: revolute yaw joint ``q1``, prismatic rail joint ``q2``).

Pose coordinates (``CONVENTIONS.md`` 6-vector): ``x`` = rail travel ``q2`` (m) and ``yaw`` =
turret angle ``q1`` (rad); the others stay 0. Because the rail turns with the turret, ``x`` is
the travel *along the rail* (the cabin's own x axis), not a world displacement: the world
position of the cabin origin is ``(q2 cos q1, q2 sin q1, 0)`` relative to neutral (the origin at
neutral is on the yaw axis). :meth:`RailYawPlatform.origin_position` and
:meth:`RailYawPlatform.head_motion` account for this exactly (Coriolis and centripetal terms
included); use them rather than the generic pose-as-world-displacement formula.

Actuators: the two joint coordinates, ``(rail travel m, turret angle rad)``, with the limits of
the DOFs.

Dynamics (seeds/002 eq. 9-15, Lagrange): ``M(q) q'' + C(q, q') = Q`` with

* ``m11 = m1 (x_G1^2 + y_G1^2) + I1zz + m2 y_G2^2 + m2 (x_G2 + q2)^2 + I2zz``,
  ``m12 = m21 = -m2 y_G2``, ``m22 = m2``;
* ``C = (2 m2 (x_G2 + q2) q1' q2', -m2 (x_G2 + q2) q1'^2)``;
* ``Q = (tau1 - tau_f1, tau2 - tau_f2)``, ``tau_i = K_i tau_mi`` (motor torque times the
  reduction ratio), ``tau_f = K_d sign(q') + K_v q'``.

The mode-2 visual rule of seeds/002: the visual heading shown on the screens is the vehicle
heading minus the platform yaw (:func:`visual_heading`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from ..constants import G
from ..kinematics import head_motion as _head_motion
from ..kinematics import rot_z
from ._schema import check_keys, fail, number, parse_common, table
from .base import (
    ActuatorLimits,
    ActuatorModel,
    DofLimits,
    Platform,
    PlatformError,
    register_kind,
)
from .railyaw_dynamics import RailYawDynamics, RailYawParameters, TorqueActuators, wrap_angle

__all__ = ["RailYawParameters", "RailYawDynamics", "RailYawPlatform", "TorqueActuators",
           "visual_heading", "wrap_angle"]


_DOFS = ("x", "yaw")


def visual_heading(vehicle_heading: np.ndarray | float, platform_yaw: np.ndarray | float,
                   wrap: bool = True) -> np.ndarray | float:
    """Heading of the virtual camera on a yawing platform (seeds/002, mode 2), rad.

    The screens are fixed in the room; the platform turns by ``platform_yaw``, so the image
    must turn by the rest: ``visual = vehicle_heading - platform_yaw``. With 1:1 yaw rendering
    (mode 2) a pure rotation in place leaves the image still.

    Parameters
    ----------
    vehicle_heading : float or array_like
        Heading (yaw) of the simulated vehicle in the virtual world, rad (ISO 8855: about z
        up, positive turns left).
    platform_yaw : float or array_like
        Yaw of the platform turret relative to neutral (pose ``yaw``, turret angle ``q1``),
        rad, same sign convention; broadcast against ``vehicle_heading``.
    wrap : bool
        Wrap the result to [-pi, pi) (default True).

    Returns
    -------
    float or ndarray
        Heading of the virtual camera relative to the fixed screens, rad (a float for scalar
        inputs).
    """
    v = np.asarray(vehicle_heading, dtype=float) - np.asarray(platform_yaw, dtype=float)
    out = wrap_angle(v) if wrap else v
    return float(out) if np.ndim(out) == 0 else out


@register_kind("rail-yaw-2dof")
@dataclass
class RailYawPlatform(Platform):
    """Longitudinal rail on a yaw turret (seeds/002).

    The dataclass fields are the constructor's keyword arguments.

    Attributes
    ----------
    name : str
        Platform name (default ``"rail-yaw-2dof"``).
    kind : str
        Platform kind, ``"rail-yaw-2dof"``.
    dofs : tuple of str
        The pose coordinates the platform moves: must be ``("x", "yaw")``.
    limits : DofLimits
        Per-DOF pose limits relative to neutral: rail travel ``x`` (m, m/s, m/s^2) and turret
        ``yaw`` (rad, rad/s, rad/s^2); the position and velocity limits of both must be
        finite. They are also the actuator (joint) limits.
    head_position : ndarray, shape (3,)
        Driver's head in the cabin (platform body) frame, ISO 8855 (x forward, y left, z up),
        m.
    neutral_position : ndarray, shape (3,)
        World position of the cabin origin at neutral, m (world frame, z up; the origin at
        neutral is on the yaw axis).
    dynamics_params : RailYawParameters
        Inertial and friction parameters of the Lagrange model (default: the identified
        values of seeds/002); the model is :attr:`dynamics` (a :class:`RailYawDynamics`).
    steady_acceleration : ndarray, shape (2,)
        Continuous (steady-mode) acceleration of the rail (m/s^2) and the turret (rad/s^2);
        the DOF acceleration limits are the peak-current values. Informational (the MPC may
        prefer them for long manoeuvres).
    max_effort : ndarray, shape (2,), optional
        Peak joint efforts (yaw N m, rail N) of the ``dynamics`` actuator model; default
        (None): what the peak accelerations need at the worst rail position, plus friction at
        top speed.
    """

    name: str = "rail-yaw-2dof"
    kind: str = "rail-yaw-2dof"
    dofs: tuple[str, ...] = _DOFS
    limits: DofLimits = field(default_factory=lambda: DofLimits.unlimited(_DOFS))
    dynamics_params: RailYawParameters = field(default_factory=RailYawParameters)
    steady_acceleration: np.ndarray = field(default_factory=lambda: np.array([0.408 * G,
                                                                               1.695]))
    max_effort: np.ndarray | None = None

    KIND_DOFS: ClassVar[tuple[str, ...]] = _DOFS
    translations_follow_yaw: ClassVar[bool] = True  # the rail turns with the turret

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dofs != _DOFS:
            raise PlatformError(f"rail-yaw-2dof {self.name!r}: the DOFs are x (rail) and yaw")
        lim = self.limits
        jx, jy = 0, 5
        for j in (jx, jy):
            if not (np.all(np.isfinite(lim.position[j])) and math.isfinite(lim.velocity[j])):
                raise PlatformError(f"rail-yaw-2dof {self.name!r}: the rail and yaw need finite "
                                    "position and velocity limits")
        self._act = ActuatorLimits(lim.position[[jx, jy], 0], lim.position[[jx, jy], 1],
                                   lim.velocity[[jx, jy]], lim.acceleration[[jx, jy]])
        self.steady_acceleration = np.asarray(self.steady_acceleration, float).reshape(2)
        self._jac = np.zeros((2, 6))
        self._jac[0, 0] = self._jac[1, 5] = 1.0
        self.dynamics = RailYawDynamics(self.dynamics_params)
        if self.max_effort is None:
            p = self.dynamics_params
            r = max(abs(p.x_g2 + lim.position[jx, 0]), abs(p.x_g2 + lim.position[jx, 1]))
            m11 = self.dynamics._m11_const + p.m2 * r * r
            yaw = (m11 * lim.acceleration[jy] + p.yaw_dry_friction
                   + p.yaw_viscous_friction * lim.velocity[jy])
            rail = (p.m2 * lim.acceleration[jx] + p.rail_dry_friction
                    + p.rail_viscous_friction * lim.velocity[jx])
            self.max_effort = np.array([yaw, rail])
        self.max_effort = np.asarray(self.max_effort, dtype=float).reshape(2)
        if np.any(~(self.max_effort > 0)):
            raise PlatformError(f"rail-yaw-2dof {self.name!r}: actuators.max_effort must be "
                                "positive")

    @property
    def actuator_limits(self) -> ActuatorLimits:
        return self._act

    def inverse_kinematics(self, pose: np.ndarray) -> np.ndarray:
        """Joint coordinates (rail m, yaw rad): (6,) -> (2,), (N, 6) -> (N, 2).

        Parameters
        ----------
        pose : ndarray, shape (6,) or (N, 6)
            Pose relative to neutral, ``(x, y, z, roll, pitch, yaw)`` (``CONVENTIONS.md``):
            ``x`` is the rail travel along the cabin x axis (m, positive forward), ``yaw`` the
            turret angle about z up (rad, positive left); the other entries are ignored.

        Returns
        -------
        ndarray, shape (2,) or (N, 2)
            Actuator coordinates in actuator order: rail travel (m) and turret angle (rad).
        """
        p = np.asarray(pose, dtype=float)
        return p[..., [0, 5]].copy()

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """Constant selection matrix: (6,) -> (2, 6), (N, 6) -> (N, 2, 6).

        Parameters
        ----------
        pose : ndarray, shape (6,) or (N, 6)
            Pose relative to neutral, m and rad; only its shape matters.

        Returns
        -------
        ndarray, shape (2, 6) or (N, 2, 6)
            d(rail, yaw)/d(pose): 1 at (0, x) and (1, yaw), 0 elsewhere.
        """
        p = np.asarray(pose, dtype=float)
        jac = np.zeros(p.shape[:-1] + (2, 6))
        jac[..., 0, 0] = 1.0
        jac[..., 1, 5] = 1.0
        return jac

    def lengths_and_jacobian(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(inverse_kinematics(pose), jacobian(pose))`` for one pose.

        Parameters
        ----------
        pose : ndarray, shape (6,)
            Pose relative to neutral, ``(x, y, z, roll, pitch, yaw)``: rail travel ``x`` (m)
            and turret angle ``yaw`` (rad) are used.

        Returns
        -------
        lengths : ndarray, shape (2,)
            Rail travel (m) and turret angle (rad).
        jac : ndarray, shape (2, 6)
            The constant selection matrix of :meth:`jacobian`.
        """
        p = np.asarray(pose, dtype=float)
        return np.array([p[0], p[5]]), self._jac.copy()

    def forward_kinematics(self, lengths: np.ndarray, guess: np.ndarray | None = None,
                           tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
        """The pose for joint coordinates (rail m, yaw rad): exact.

        Parameters
        ----------
        lengths : array_like, shape (2,)
            Actuator coordinates in actuator order: rail travel (m) and turret angle (rad).
        guess : array_like, shape (6,), optional
            Ignored (the inverse is exact); accepted for the :class:`Platform` interface.
        tol : float
            Ignored (m, rad).
        max_iter : int
            Ignored.

        Returns
        -------
        ndarray, shape (6,)
            Pose relative to neutral: ``x`` = rail travel, ``yaw`` = turret angle, others 0.
        """
        pose = np.zeros(6)
        pose[0], pose[5] = np.asarray(lengths, dtype=float).reshape(2)
        return pose

    @staticmethod
    def joints_from_pose(poses: np.ndarray) -> np.ndarray:
        """Paper-order joint coordinates ``(q1 yaw, q2 rail)`` from poses (..., 6).

        Parameters
        ----------
        poses : array_like, shape (..., 6)
            Poses relative to neutral (or their time derivatives), ``(x, y, z, roll, pitch,
            yaw)``: ``x`` rail travel (m), ``yaw`` turret angle (rad); the others ignored.

        Returns
        -------
        ndarray, shape (..., 2)
            ``(q1, q2)``: turret angle (rad) and rail travel (m), or their derivatives.
        """
        p = np.asarray(poses, dtype=float)
        return p[..., [5, 0]].copy()

    @staticmethod
    def pose_from_joints(q: np.ndarray) -> np.ndarray:
        """Poses (..., 6) from paper-order joint coordinates ``(q1 yaw, q2 rail)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Joint coordinates ``(q1, q2)`` (or their time derivatives): turret yaw angle (rad)
            and rail travel along the cabin x axis (m).

        Returns
        -------
        ndarray, shape (..., 6)
            Poses ``(x, y, z, roll, pitch, yaw)`` with ``x = q2``, ``yaw = q1``, others 0.
        """
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (6,))
        out[..., 0] = q[..., 1]
        out[..., 5] = q[..., 0]
        return out

    def origin_position(self, poses: np.ndarray) -> np.ndarray:
        """World displacement of the cabin origin: ``(q2 cos q1, q2 sin q1, 0)``, m.

        Parameters
        ----------
        poses : ndarray, shape (6,) or (N, 6)
            Poses relative to neutral, ``(x, y, z, roll, pitch, yaw)``: ``x`` the rail travel
            along the cabin x axis (m), ``yaw`` the turret angle (rad); the others ignored.

        Returns
        -------
        ndarray, shape (3,) or (N, 3)
            Displacement of the cabin origin from neutral in the world frame (z up), m.
        """
        p = np.asarray(poses, dtype=float)
        x, psi = p[..., 0], p[..., 5]
        return np.stack([x * np.cos(psi), x * np.sin(psi), np.zeros_like(x)], axis=-1)

    def head_motion(self, poses: np.ndarray, velocities: np.ndarray,
                    accelerations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact specific force and angular velocity at the head (body = cabin frame).

        The cabin origin accelerates, in the cabin frame, by
        ``(q2'' - q2 q1'^2, 2 q2' q1' + q2 q1'', 0)`` (rail travel plus the turret's
        centripetal, Coriolis and tangential terms); rotated to the world frame and passed to
        :func:`mpc_cueing.kinematics.head_motion` with the yaw attitude.

        Parameters
        ----------
        poses, velocities, accelerations : ndarray, shape (N, 6) or (6,)
            Pose history relative to neutral and its first two time derivatives: ``x`` rail
            travel along the cabin x axis (m, m/s, m/s^2) and ``yaw`` turret angle (rad,
            rad/s, rad/s^2); the other entries are ignored.

        Returns
        -------
        f, omega : ndarray, shape (N, 3) or (3,)
            Specific force (m/s^2) and angular velocity (rad/s) at the head, in the cabin body
            frame (ISO 8855: x forward, y left, z up).
        """
        p = np.asarray(poses, dtype=float)
        v = np.asarray(velocities, dtype=float)
        a = np.asarray(accelerations, dtype=float)
        x, xd, xdd = p[..., 0], v[..., 0], a[..., 0]
        psi, r, rd = p[..., 5], v[..., 5], a[..., 5]
        a_cab = np.stack([xdd - x * r * r, 2 * xd * r + x * rd, np.zeros_like(x)], axis=-1)
        a_world = np.einsum("...ij,...j->...i", rot_z(psi), a_cab)
        zeros = np.zeros_like(p[..., 3:])
        euler = zeros.copy()
        euler[..., 2] = psi
        rate = zeros.copy()
        rate[..., 2] = r
        acc = zeros.copy()
        acc[..., 2] = rd
        pos = self.origin_position(p)
        return _head_motion(pos, np.zeros_like(pos), a_world, euler, rate, acc,
                            self.head_position)

    def visual_heading(self, vehicle_heading: np.ndarray | float,
                       platform_yaw: np.ndarray | float) -> np.ndarray | float:
        """See :func:`visual_heading` (always wrapped to [-pi, pi)).

        Parameters
        ----------
        vehicle_heading : float or array_like
            Heading of the simulated vehicle, rad (ISO 8855: positive turns left).
        platform_yaw : float or array_like
            Turret yaw relative to neutral (pose ``yaw``), rad.

        Returns
        -------
        float or ndarray
            Heading of the virtual camera, ``vehicle_heading - platform_yaw`` wrapped, rad.
        """
        return visual_heading(vehicle_heading, platform_yaw)

    # ------------------------------------------------------------------ actuator models
    def actuator_models(self) -> dict[str, str]:
        """Actuator model kinds :meth:`actuator_model` accepts, with a one-line description:
        the generic ones and ``dynamics`` (:class:`TorqueActuators`).

        Returns
        -------
        dict of str to str
            Kind name to description.
        """
        d = super().actuator_models()
        d["dynamics"] = ("computed-torque tracking on the Lagrange model with effort limits "
                         "(bandwidth_hz, damping, max_effort, substeps, friction_compensation)")
        return d

    def actuator_model(self, kind: str = "ideal", **params: Any) -> ActuatorModel:
        """The actuator dynamics the harness applies between the safe command and the achieved
        state.

        Parameters
        ----------
        kind : str
            One of :meth:`actuator_models`: ``ideal``, ``lag``, ``rate`` or ``dynamics``
            (:class:`TorqueActuators`).
        **params
            The model's parameters (SI units). For ``dynamics``: ``bandwidth_hz`` (Hz),
            ``damping``, ``max_effort`` (yaw N m, rail N; default :attr:`max_effort`),
            ``substeps`` and ``friction_compensation``.

        Returns
        -------
        ActuatorModel
        """
        if kind == "dynamics":
            params.setdefault("max_effort", self.max_effort)
            return TorqueActuators(self, **params)
        return super().actuator_model(kind, **params)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The platform file content (``CONVENTIONS.md``) as a plain dict (TOML-ready).

        Returns
        -------
        dict
            The common keys (name, kind, head and neutral positions, limits), an ``actuators``
            table (steady accelerations m/s^2 and rad/s^2, ``max_yaw_torque`` N m,
            ``max_rail_force`` N) and a ``dynamics`` table (the :class:`RailYawParameters`).
        """
        d = self._common_dict()
        d["actuators"] = {"rail_steady_acceleration": float(self.steady_acceleration[0]),
                          "yaw_steady_acceleration": float(self.steady_acceleration[1]),
                          "max_yaw_torque": float(self.max_effort[0]),
                          "max_rail_force": float(self.max_effort[1])}
        d["dynamics"] = {k: float(v) for k, v in asdict(self.dynamics_params).items()}
        return d

    @classmethod
    def _from_dict(cls, d: dict[str, Any], source: str) -> RailYawPlatform:
        common = parse_common(d, source, "rail-yaw-2dof", _DOFS, ("actuators", "dynamics"))
        lim = common["limits"]
        for j, n in ((0, "x"), (5, "yaw")):
            if not np.all(np.isfinite(lim.position[j])):
                raise fail(source, f"limits.{n}", "must be finite for the rail-yaw platform")
            if not math.isfinite(lim.velocity[j]):
                raise fail(source, f"velocity_limits.{n}", "must be finite")
        act = table(d, "actuators", source, required=False)
        check_keys(act, ("rail_steady_acceleration", "yaw_steady_acceleration",
                         "yaw_steady_acceleration_deg_s2", "max_yaw_torque", "max_rail_force"),
                   source, "actuators")
        steady = np.array([
            number(act, "rail_steady_acceleration", source, "actuators", required=False,
                   default=float(lim.acceleration[0]), positive=True, unit="m/s^2"),
            _angle(act, "yaw_steady_acceleration", source, float(lim.acceleration[5]))])
        effort = None
        if "max_yaw_torque" in act or "max_rail_force" in act:
            effort = np.array([number(act, "max_yaw_torque", source, "actuators",
                                      positive=True, unit="N m"),
                               number(act, "max_rail_force", source, "actuators",
                                      positive=True, unit="N")])
        dyn = table(d, "dynamics", source, required=False)
        names = [f.name for f in fields(RailYawParameters)]
        check_keys(dyn, names, source, "dynamics")
        kw = {}
        for k in dyn:
            kw[k] = number(dyn, k, source, "dynamics", nonnegative=k not in ("x_g2", "y_g2"))
        try:
            params = RailYawParameters(**kw)
            return cls(name=common["name"], head_position=common["head_position"],
                       neutral_position=common["neutral_position"], limits=lim,
                       dynamics_params=params, steady_acceleration=steady, max_effort=effort)
        except PlatformError as exc:
            raise PlatformError(f"{source}: {exc}") from None


def _angle(t: dict[str, Any], key: str, source: str, default: float) -> float:
    """An angular acceleration given in rad/s^2 or as ``key_deg_s2``."""
    if key + "_deg_s2" in t:
        if key in t:
            raise fail(source, f"actuators.{key}", f"given both as {key} and {key}_deg_s2")
        return number(t, key + "_deg_s2", source, "actuators", positive=True) * math.pi / 180
    return number(t, key, source, "actuators", required=False, default=default, positive=True,
                  unit="rad/s^2")
