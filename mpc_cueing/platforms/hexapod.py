"""The 6-DOF Stewart platform (hexapod) of any geometry.

Geometry (``mpc_cueing/CONVENTIONS.md``, "Platform files"): six base joints ``b_i`` in the
world frame and six platform joints ``p_i`` in the platform frame (m); the platform origin sits
at the world position ``neutral_position`` in the neutral pose. For a pose ``(x, y, z, roll,
pitch, yaw)`` leg ``i`` is the vector

    d_i = neutral_position + (x, y, z) + R(roll, pitch, yaw) p_i - b_i,     l_i = |d_i|,

with ``R = Rz(yaw) Ry(pitch) Rx(roll)``. The Jacobian with respect to the pose coordinates is
analytic: ``dl_i/d(x, y, z) = u_i`` and ``dl_i/d(angle_k) = u_i . (dR/d angle_k) p_i`` with
``u_i = d_i / l_i`` (so ``J @ pose_rate`` is the leg speed for Euler-angle rates).

Forward kinematics (leg lengths -> pose) is damped Newton iteration on the analytic Jacobian;
the actuator-space workspace is the set of poses whose six lengths lie within the stroke
(:meth:`Platform.in_workspace`, :meth:`HexapodPlatform.dof_range`).

The ``pid`` actuator model reproduces the leg servo of the scale-model hexapod paper
(*Evaluating the Fidelity of a Scale Model Hexapod Motion Simulator*): a PID per leg on a
10-bit leg length, a speed-saturated motor, backlash (:class:`LegServoActuators`).

The file is a little over 500 lines because the platform class is one unit: its kinematics,
their fused forms the MPC's step calls and the workspace queries share the geometry it holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from ..constants import POSE_NAMES
from ..kinematics import rotation_and_derivatives
from ._schema import array, check_keys, fail, number, parse_common, table
from .base import (
    ActuatorLimits,
    ActuatorModel,
    DofLimits,
    Platform,
    PlatformError,
    register_kind,
)
from .legservo import DEFAULT_SERVO, LegServoActuators

__all__ = ["HexapodPlatform", "LegServoActuators", "symmetric_joints", "rotation_and_derivatives",
           "DEFAULT_SERVO"]


def symmetric_joints(radius: float, half_angle: float, centres: tuple[float, ...],
                     z: float = 0.0) -> np.ndarray:
    """Joint pairs on a circle: for each centre angle c, the points at ``c - half_angle`` and
    ``c + half_angle`` (rad), radius ``radius`` (m), height ``z``. Shape (2 len(centres), 3).

    Parameters
    ----------
    radius : float
        Radius of the circle, m.
    half_angle : float
        Half the angle between the two joints of a pair, rad.
    centres : tuple of float
        Centre angle of each pair, rad.
    z : float
        Height of the joints, m.
    """
    pts = []
    for c in centres:
        for a in (c - half_angle, c + half_angle):
            pts.append((radius * math.cos(a), radius * math.sin(a), z))
    return np.array(pts)


@register_kind("hexapod")
@dataclass
class HexapodPlatform(Platform):
    """A Stewart platform: six legs between base joints and platform joints.

    Attributes
    ----------
    name : str
        A label.
    kind : str
        The platform kind (a file's ``kind``).
    dofs : tuple of str
        The pose coordinates the platform can move, in ``POSE_NAMES`` order.
    limits : DofLimits
        Position, velocity and acceleration limits of the DOFs.
    head_position : ndarray, shape (3,)
        Driver's head in the platform frame, m.
    neutral_position : ndarray, shape (3,)
        World position of the platform origin at neutral, m.
    base_joints : ndarray, shape (6, 3)
        Base joint centres in the world frame, m.
    platform_joints : ndarray, shape (6, 3)
        Platform joint centres in the platform frame, m (leg i joins ``base_joints[i]`` and
        ``platform_joints[i]``).
    min_length, max_length : ndarray, shape (6,)
        Joint-to-joint leg length range, m.
    max_velocity : ndarray, shape (6,)
        Leg speed limit, m/s.
    max_acceleration : ndarray, shape (6,)
        Leg acceleration limit, m/s^2 (used by the safety projection's braking bound).
    servo : dict, optional
        Leg servo parameters for the ``pid`` actuator model (keys of :data:`DEFAULT_SERVO`).
    """

    name: str = "hexapod"
    kind: str = "hexapod"
    dofs: tuple[str, ...] = POSE_NAMES
    limits: DofLimits = field(default_factory=DofLimits.unlimited)
    base_joints: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    platform_joints: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    min_length: np.ndarray = field(default_factory=lambda: np.zeros(6))
    max_length: np.ndarray = field(default_factory=lambda: np.ones(6))
    max_velocity: np.ndarray = field(default_factory=lambda: np.ones(6))
    max_acceleration: np.ndarray = field(default_factory=lambda: np.full(6, np.inf))
    servo: dict[str, float] | None = None

    KIND_DOFS: ClassVar[tuple[str, ...]] = POSE_NAMES
    #: Largest condition number of the neutral Jacobian accepted as a non-singular geometry.
    MAX_CONDITION: ClassVar[float] = 1e6

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dofs != POSE_NAMES:
            raise PlatformError(f"hexapod {self.name!r}: a hexapod has all six DOFs")
        for name in ("base_joints", "platform_joints"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] != 6:
                raise PlatformError(f"hexapod {self.name!r}: actuators.{name} needs 6 points of "
                                    f"3 coordinates, got shape {list(a.shape)}")
            setattr(self, name, a.copy())
        for name in ("min_length", "max_length", "max_velocity", "max_acceleration"):
            setattr(self, name, np.broadcast_to(np.asarray(getattr(self, name), float),
                                                (6,)).copy())
        self._act = ActuatorLimits(self.min_length, self.max_length, self.max_velocity,
                                   self.max_acceleration)
        self._base = self.base_joints
        self._plat = self.platform_joints
        self._platT = np.ascontiguousarray(self.platform_joints.T)
        self._offset = self.neutral_position[None, :] - self._base
        self._plat_radius = np.sqrt((self._plat * self._plat).sum(axis=1))
        self._plat_radius_f = self._plat_radius.tolist()
        jac = self.jacobian(np.zeros(6))
        sv = np.linalg.svd(jac, compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
        if not cond < self.MAX_CONDITION:
            raise PlatformError(f"hexapod {self.name!r}: actuators.base_joints/platform_joints: "
                                f"singular geometry at neutral (Jacobian condition number "
                                f"{cond:.3g}); the six legs must constrain all six DOFs")
        l0 = self.inverse_kinematics(np.zeros(6))
        bad = np.flatnonzero((l0 < self.min_length) | (l0 > self.max_length))
        if bad.size:
            i = int(bad[0])
            raise PlatformError(f"hexapod {self.name!r}: neutral_position: leg {i + 1} is "
                                f"{l0[i]:.4f} m at neutral, outside [min_length, max_length] = "
                                f"[{self.min_length[i]}, {self.max_length[i]}]")
        if self.servo is not None:
            unknown = set(self.servo) - set(DEFAULT_SERVO)
            if unknown:
                raise PlatformError(f"hexapod {self.name!r}: servo: unknown key(s) "
                                    f"{sorted(unknown)}")

    # ------------------------------------------------------------------ kinematics
    @property
    def actuator_limits(self) -> ActuatorLimits:
        return self._act

    def leg_vectors(self, pose: np.ndarray) -> np.ndarray:
        """Leg vectors ``d_i`` (world frame, m): (6,) -> (6, 3), (N, 6) -> (N, 6, 3).

        Parameters
        ----------
        pose : ndarray, shape (6,) or (N, 6)
            Pose relative to neutral, m and rad.
        """
        p = np.asarray(pose, dtype=float)
        if p.ndim == 1:
            r = _rot(p[3:])
            return self._plat @ r.T + (self._offset + p[:3])
        r = _rotations(p[:, 3:])
        return self._plat @ r.transpose(0, 2, 1) + (self._offset[None] + p[:, None, :3])

    def inverse_kinematics(self, pose: np.ndarray) -> np.ndarray:
        """Leg lengths (m): (6,) -> (6,), (N, 6) -> (N, 6).

        Parameters
        ----------
        pose : ndarray, shape (6,) or (N, 6)
            Pose relative to neutral, m and rad.
        """
        d = self.leg_vectors(pose)
        return np.sqrt(np.einsum("...i,...i->...", d, d))

    def length_change_bound(self, step: np.ndarray) -> np.ndarray:
        """An upper bound (6,) of how far each leg's length can move between a pose ``p`` and
        any pose ``p + s step``, ``0 <= s <= 1`` (m), whatever ``p``: ``|step_xyz| + |p_i|
        (|step_roll| + |step_pitch| + |step_yaw|)``. The leg vector moves by the translation
        and by ``(R(e') - R(e)) p_i``, and each elementary rotation moves a point by at most
        its angle times its distance from the axis, so ``|R(e') - R(e)| <= sum |e'_k - e_k|``.

        A cheap test that a straight pose segment stays inside the strokes without the
        kinematics of its points (:class:`~mpc_cueing.cueing.mpc.safety.MotionSafety`).

        Parameters
        ----------
        step : ndarray, shape (6,)
            The pose change along the segment, m and rad.
        """
        x, y, z, roll, pitch, yaw = step.tolist()  # (six numbers: plain floats)
        ang = abs(roll) + abs(pitch) + abs(yaw)
        t = math.sqrt(x * x + y * y + z * z)
        return np.array([t + r * ang for r in self._plat_radius_f])

    def chord_deviation_bound(self, step: np.ndarray, start: np.ndarray,
                              end: np.ndarray) -> np.ndarray:
        """An upper bound (6,) of how far each leg's length can leave the chord between its
        ends along the pose segment from ``p`` to ``p + step``, whatever ``p``, given the leg
        lengths ``start`` at ``p`` and ``end`` at ``p + step`` (m): every leg stays within
        ``[min(start, end) - b, max(start, end) + b]`` along the segment.

        Along the segment the leg vector ``d(s)`` moves with ``|d'| <= B``
        (:meth:`length_change_bound`) and ``|d''| <= |p_i| A^2`` (``A = |step_roll| +
        |step_pitch| + |step_yaw|``: each second derivative of the rotation is a product of
        rotations and at most two generators of unit norm). For ``l = |d|``, ``l'' = u . d'' +
        (|d'|^2 - (u . d')^2) / l``, so ``|l''| <= |p_i| A^2 + B^2 / rho`` with ``rho =
        (start + end - B) / 2`` the least length the leg can have on the way; a function whose
        second derivative is bounded by ``K`` on ``[0, 1]`` leaves its chord by at most
        ``K / 8``. Infinite where ``rho <= 0`` (the segment may pass through the joint).

        A second-order test that a straight pose segment stays inside the strokes from the
        kinematics of its two ends (:class:`~mpc_cueing.cueing.mpc.safety.MotionSafety`),
        tighter than sampling its points with the first-order bound when the segment is
        short next to the legs.

        Parameters
        ----------
        step : ndarray, shape (6,)
            The pose change along the segment, m and rad.
        start, end : ndarray, shape (6,)
            The leg lengths at the segment's ends, m.
        """
        # in plain floats: six legs, where numpy's per-call cost would be most of the work
        x, y, z, roll, pitch, yaw = step.tolist()
        ang = abs(roll) + abs(pitch) + abs(yaw)
        t = math.sqrt(x * x + y * y + z * z)
        out = []
        for r, a, b in zip(self._plat_radius_f, start.tolist(), end.tolist(), strict=True):
            rot = r * ang
            first = t + rot
            rho = 0.5 * (a + b - first)
            out.append((rot * ang + first * first / rho) * 0.125 if rho > 0.0 else math.inf)
        return np.array(out)

    def lengths_and_jacobian(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg lengths (6,) and the analytic Jacobian (6, 6) at one pose.

        The rotational columns use ``dl_i / d angle_k = a_k . (R p_i x u_i)`` with ``a_k`` the
        world-frame axis of Euler angle k (yaw: z; pitch: Rz(yaw) y; roll: Rz(yaw) Ry(pitch) x),
        equal to ``u_i . (dR/d angle_k) p_i``.

        Parameters
        ----------
        pose : ndarray, shape (6,)
            Pose relative to neutral, m and rad.
        """
        p = np.asarray(pose, dtype=float)
        e = p[3:].tolist()
        cp, sp = math.cos(e[0]), math.sin(e[0])
        ct, st = math.cos(e[1]), math.sin(e[1])
        cy, sy = math.cos(e[2]), math.sin(e[2])
        r = np.array([[cy * ct, cy * st * sp - sy * cp, cy * st * cp + sy * sp],
                      [sy * ct, sy * st * sp + cy * cp, sy * st * cp - cy * sp],
                      [-st, ct * sp, ct * cp]])
        rp = self._plat @ r.T
        d = rp + (self._offset + p[:3])
        ln = np.sqrt((d * d).sum(axis=1))
        u = d / ln[:, None]
        cross = rp[:, _I1] * u[:, _I2] - rp[:, _I2] * u[:, _I1]
        axes = np.array([[cy * ct, -sy, 0.0], [sy * ct, cy, 0.0], [-st, 0.0, 1.0]])
        jac = np.empty((6, 6))
        jac[:, :3] = u
        jac[:, 3:] = cross @ axes
        return ln, jac

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """Analytic d(leg lengths)/d(pose): (6,) -> (6, 6), (N, 6) -> (N, 6, 6).

        Parameters
        ----------
        pose : ndarray, shape (6,) or (N, 6)
            Pose relative to neutral, m and rad.
        """
        p = np.asarray(pose, dtype=float)
        if p.ndim == 1:
            return self.lengths_and_jacobian(p)[1]
        # the formula of lengths_and_jacobian, vectorised over the poses (closed-form
        # rotation entries: far cheaper than composing elementary rotations for small N)
        r = _rotations(p[:, 3:])
        ct, cy, sy, st = np.cos(p[:, 4]), np.cos(p[:, 5]), np.sin(p[:, 5]), np.sin(p[:, 4])
        rp = self._plat @ r.transpose(0, 2, 1)  # (N, 6, 3): R p_i
        d = rp + (self._offset[None] + p[:, None, :3])
        u = d / np.sqrt((d * d).sum(axis=-1))[..., None]
        cross = rp[..., _I1] * u[..., _I2] - rp[..., _I2] * u[..., _I1]
        axes = np.zeros((p.shape[0], 3, 3))
        axes[:, 0, 0], axes[:, 0, 1] = cy * ct, -sy
        axes[:, 1, 0], axes[:, 1, 1] = sy * ct, cy
        axes[:, 2, 0], axes[:, 2, 2] = -st, 1.0
        jac = np.empty(p.shape[:1] + (6, 6))
        jac[..., :3] = u
        jac[..., 3:] = cross @ axes
        return jac

    def lengths_and_jacobians(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg lengths (N, 6) and the analytic Jacobians (N, 6, 6) at (N, 6) poses in one
        pass (the formula of :meth:`jacobian`; the lengths are its leg norms): a controller
        step that needs both at a handful of poses pays the rotations once.

        Parameters
        ----------
        poses : ndarray, shape (N, 6)
            Poses relative to neutral, m and rad.
        """
        p = np.asarray(poses, dtype=float)
        N = p.shape[0]
        # the trigonometry once for the rotations and the Euler axes (jacobian() takes it
        # twice), and the rotational columns written out (three components, no small
        # stacked products)
        cp, sp = np.cos(p[:, 3]), np.sin(p[:, 3])
        ct, st = np.cos(p[:, 4]), np.sin(p[:, 4])
        cy, sy = np.cos(p[:, 5]), np.sin(p[:, 5])
        r = np.empty((N, 3, 3))
        r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cy * ct, cy * st * sp - sy * cp, cy * st * cp + sy * sp
        r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sy * ct, sy * st * sp + cy * cp, sy * st * cp - cy * sp
        r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -st, ct * sp, ct * cp
        rp = self._plat @ r.transpose(0, 2, 1)  # (N, 6, 3): R p_i
        d = rp + (self._offset[None] + p[:, None, :3])
        ln = np.sqrt((d * d).sum(axis=-1))
        jac = np.empty((N, 6, 6))
        u = jac[..., :3]
        np.divide(d, ln[..., None], out=u)
        rx, ry, rz = rp[..., 0], rp[..., 1], rp[..., 2]
        ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
        cx = ry * uz - rz * uy  # (R p_i x u_i)
        cyy = rz * ux - rx * uz
        jac[..., 5] = rx * uy - ry * ux
        # the roll axis (cy ct, sy ct, -st) is the rotation's first column
        a0, a1 = r[:, 0, 0, None], r[:, 1, 0, None]
        jac[..., 3] = cx * a0 + cyy * a1 - jac[..., 5] * st[:, None]
        jac[..., 4] = cyy * cy[:, None] - cx * sy[:, None]
        return ln, jac

    def lengths_with_jacobians(self, poses: np.ndarray, first: int,
                               count: int) -> tuple[np.ndarray, np.ndarray]:
        """Leg lengths (N, 6) at (N, 6) poses and the Jacobians (count, 6, 6) at
        ``poses[first:first + count]``, in one pass: the same operations as
        :meth:`inverse_kinematics` and :meth:`jacobian` (the same numbers to the last bit),
        the rotations and leg vectors formed once. The safety layer's viability check needs
        both at its braking samples and the lengths at more poses
        (:mod:`~mpc_cueing.platforms.safety`).

        Parameters
        ----------
        poses : ndarray, shape (N, 6)
            Poses relative to neutral, m and rad.
        first, count : int
            The poses that need their Jacobian: ``count`` of them from index ``first``.
        """
        p = np.asarray(poses, dtype=float)
        r, (ct, st, cy, sy) = _rotations_trig(p[:, 3:])
        rp = self._plat @ r.transpose(0, 2, 1)
        d = rp + (self._offset[None] + p[:, None, :3])
        ln = np.sqrt(np.einsum("...i,...i->...", d, d))
        # jacobian()'s formula on the poses that need it (its cosines and sines are the
        # rotations' own: the same functions of the same angles)
        rows = slice(first, first + count)
        rp, d = rp[rows], d[rows]
        ct, st, cy, sy = ct[rows], st[rows], cy[rows], sy[rows]
        u = d / np.sqrt((d * d).sum(axis=-1))[..., None]
        cross = rp[..., _I1] * u[..., _I2] - rp[..., _I2] * u[..., _I1]
        axes = np.zeros((count, 3, 3))
        axes[:, 0, 0], axes[:, 0, 1] = cy * ct, -sy
        axes[:, 1, 0], axes[:, 1, 1] = sy * ct, cy
        axes[:, 2, 0], axes[:, 2, 2] = -st, 1.0
        jac = np.empty((count, 6, 6))
        jac[..., :3] = u
        jac[..., 3:] = cross @ axes
        return ln, jac

    def forward_kinematics(self, lengths: np.ndarray, guess: np.ndarray | None = None,
                           tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
        """The pose (6,) with leg lengths ``lengths`` (6,), by damped Newton iteration from
        ``guess`` (default neutral). See :meth:`Platform.forward_kinematics`.

        Parameters
        ----------
        lengths : array_like, shape (n,)
            Actuator lengths, m.
        guess : array_like, shape (6,), optional
            Start of the iteration (unused where the solution is closed-form).
        tol : float
            Stop when the step is below this, m or rad.
        max_iter : int
            Most iterations.
        """
        target = np.asarray(lengths, dtype=float).reshape(6)
        pose = np.zeros(6) if guess is None else np.array(guess, dtype=float).reshape(6)
        ln, jac = self.lengths_and_jacobian(pose)
        r = ln - target
        cost = float(r @ r)
        for _ in range(max_iter):
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            lam = 1.0
            while True:
                trial = pose + lam * step
                lt, jt = self.lengths_and_jacobian(trial)
                rt = lt - target
                ct = float(rt @ rt)
                if ct <= cost or lam < 1e-4:
                    break
                lam *= 0.5
            pose, r, cost, jac = trial, rt, ct, jt
            if float(np.max(np.abs(lam * step))) < tol:
                return pose
        if math.sqrt(cost) < 1e-9:
            return pose
        raise PlatformError(f"hexapod {self.name!r}: forward kinematics did not converge "
                            f"(residual {math.sqrt(cost):.3g} m)")

    def dof_range(self, dof: str | int, tol: float = 1e-7,
                  search: float | None = None) -> tuple[float, float]:
        """Single-DOF excursion from neutral that the legs allow (ignoring the DOF limits):
        ``(min, max)`` in m or rad, by bisection on the actuator-space workspace.

        Parameters
        ----------
        dof : str or int
            A DOF name or its index in the pose.
        tol : float
            Bisection tolerance, m or rad.
        search : float, optional
            Largest excursion searched, m or rad (default: a size from the geometry).
        """
        j = POSE_NAMES.index(dof) if isinstance(dof, str) else int(dof)
        span = search if search is not None else (2.0 * float(np.max(self._act.stroke))
                                                  if j < 3 else math.pi / 2)
        act = self._act

        def ok(v: float) -> bool:
            p = np.zeros(6)
            p[j] = v
            ln = self.inverse_kinematics(p)
            return bool(np.all(ln >= act.min_length) and np.all(ln <= act.max_length))

        out = []
        for sign in (-1.0, 1.0):
            lo, hi = 0.0, span
            if ok(sign * hi):
                out.append(sign * hi)
                continue
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if ok(sign * mid):
                    lo = mid
                else:
                    hi = mid
            out.append(sign * lo)
        return out[0], out[1]

    def with_saturating_legs(self, margin: float = 4.0,
                             acceleration_margin: float = 10.0) -> HexapodPlatform:
        """This platform with its leg speed left to the motors, as on the scale-model hexapod
        paper's rig.

        On the paper's platform nothing clamps a command: the PID drives each leg's motor at
        full speed until the error closes, so where a command asks for more than the motor's
        speed the leg lags (its Figure 4). The copy keeps the motor speed (``max_velocity``)
        as the ``pid`` servo's saturation (``servo.motor_speed``) and raises the safety
        layer's leg and DOF speed bounds by ``margin`` and its acceleration bounds by
        ``acceleration_margin``, so that the safety layer no longer shapes the command and the
        servo's own dynamics (its proportional loop and speed saturation) are what limit the
        legs. Run it with ``actuator="pid"`` (the other actuator models would move the legs at
        up to the raised bounds).

        Parameters
        ----------
        margin : float
            Factor (> 1) on the leg and DOF speed bounds the safety layer keeps.
        acceleration_margin : float
            Factor (>= 1) on the leg and DOF acceleration bounds.
        """
        if not (margin > 1 and acceleration_margin >= 1):
            raise PlatformError(f"with_saturating_legs: margin must be > 1 and "
                                f"acceleration_margin >= 1, got {margin}, "
                                f"{acceleration_margin}")

        servo = dict(DEFAULT_SERVO)
        servo.update(self.servo or {})
        if not servo.get("motor_speed"):
            servo["motor_speed"] = float(np.min(self.max_velocity))
        lim = self.limits
        relaxed = DofLimits(lim.position.copy(), lim.velocity * margin,
                            lim.acceleration * acceleration_margin)
        return replace(self, name=f"{self.name}-saturating", limits=relaxed,
                       max_velocity=self.max_velocity * margin,
                       max_acceleration=self.max_acceleration * acceleration_margin, servo=servo)

    # ------------------------------------------------------------------ actuator models
    def actuator_models(self) -> dict[str, str]:
        d = super().actuator_models()
        d["pid"] = ("leg servo of the scale-model hexapod paper: PID on the 10-bit leg "
                    "length, speed-saturated motor, backlash (kp, ki, kd, bits, backlash, "
                    "duty_max, substeps, motor_speed)")
        return d

    def actuator_model(self, kind: str = "ideal", **params: Any) -> ActuatorModel:
        if kind == "pid":
            cfg = dict(DEFAULT_SERVO)
            cfg.update(self.servo or {})
            cfg.update(params)
            return LegServoActuators(self, **cfg)
        return super().actuator_model(kind, **params)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        d = self._common_dict()
        act: dict[str, Any] = {
            "base_joints": self.base_joints.tolist(),
            "platform_joints": self.platform_joints.tolist(),
        }
        for name in ("min_length", "max_length", "max_velocity", "max_acceleration"):
            a = getattr(self, name)
            act[name] = float(a[0]) if np.all(a == a[0]) else a.tolist()
        d["actuators"] = act
        if self.servo is not None:
            d["servo"] = {k: (int(v) if k in ("bits", "substeps") else float(v))
                          for k, v in self.servo.items()}
        return d

    @classmethod
    def _from_dict(cls, d: dict[str, Any], source: str) -> HexapodPlatform:
        common = parse_common(d, source, "hexapod", POSE_NAMES, ("actuators", "servo"))
        act = table(d, "actuators", source)
        check_keys(act, ("base_joints", "platform_joints", "min_length", "max_length",
                         "max_velocity", "max_acceleration"), source, "actuators")
        joints = {k: array(act, k, source, "actuators", (6, 3),
                           what="6 points [x, y, z], m") for k in ("base_joints",
                                                                  "platform_joints")}
        lengths = {k: array(act, k, source, "actuators", (6,), broadcast=True, positive=True,
                            finite=(k != "max_acceleration"))
                   for k in ("min_length", "max_length", "max_velocity", "max_acceleration")}
        if np.any(lengths["min_length"] >= lengths["max_length"]):
            raise fail(source, "actuators.min_length", "must be below actuators.max_length")
        servo = None
        if "servo" in d:
            st = table(d, "servo", source)
            check_keys(st, tuple(DEFAULT_SERVO), source, "servo")
            servo = {}
            for k in st:
                servo[k] = number(st, k, source, "servo", nonnegative=True)
            for k in ("bits", "substeps"):
                if k in servo and (servo[k] != int(servo[k]) or servo[k] < 1):
                    raise fail(source, f"servo.{k}", "must be a positive integer")
        try:
            return cls(name=common["name"], head_position=common["head_position"],
                       neutral_position=common["neutral_position"], limits=common["limits"],
                       servo=servo, **joints, **lengths)
        except PlatformError as exc:
            raise PlatformError(f"{source}: {exc}") from None


_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _rot(e: np.ndarray) -> np.ndarray:
    cp, sp = math.cos(e[0]), math.sin(e[0])
    ct, st = math.cos(e[1]), math.sin(e[1])
    cy, sy = math.cos(e[2]), math.sin(e[2])
    return np.array([[cy * ct, cy * st * sp - sy * cp, cy * st * cp + sy * sp],
                     [sy * ct, sy * st * sp + cy * cp, sy * st * cp - cy * sp],
                     [-st, ct * sp, ct * cp]])


def _rotations(euler: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` for (N, 3) angles as (N, 3, 3), entry by entry (the
    kinematics module's composition of elementary rotations costs several times more for
    the handful of poses a controller step needs)."""
    return _rotations_trig(euler)[0]


def _rotations_trig(euler: np.ndarray
                    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`_rotations` and the cosines and sines of pitch and yaw it formed
    ``(cos pitch, sin pitch, cos yaw, sin yaw)``, each (N,)."""
    cp, sp = np.cos(euler[:, 0]), np.sin(euler[:, 0])
    ct, st = np.cos(euler[:, 1]), np.sin(euler[:, 1])
    cy, sy = np.cos(euler[:, 2]), np.sin(euler[:, 2])
    r = np.empty((euler.shape[0], 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cy * ct, cy * st * sp - sy * cp, cy * st * cp + sy * sp
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sy * ct, sy * st * sp + cy * cp, sy * st * cp - cy * sp
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -st, ct * sp, ct * cp
    return r, (ct, st, cy, sy)
