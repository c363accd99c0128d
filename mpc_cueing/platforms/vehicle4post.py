"""The vehicle body as the motion platform (seeds/000): a car on four hydraulic wheel actuators.

DOFs: heave ``z``, ``roll`` and ``pitch`` of the chassis (the platform origin is the chassis
centre of gravity, at the world position ``neutral_position`` in the neutral pose); the
"actuators" are the four wheel-actuator strokes (m, 0 = the initial actuator position of
Table III), corners ordered front-left, front-right, rear-left, rear-right.

Model (seeds/000 Fig. 7, eq. 6-16), linearised for small angles as in the paper:

* five bodies: the chassis (mass ``m``, roll and pitch inertias ``I_xx``, ``I_yy``) and four
  wheels with carriers (``m_w``), moving vertically only;
* massless suspension spring ``k_s`` and damper ``d_s`` between the chassis attachment point and
  the wheel; massless tyre spring ``k_t`` (and damper ``d_t``, 0 in Table III) between the wheel
  and the actuator;
* chassis attachment heights ``z_c,i = z + y_i roll - x_i pitch`` (ISO 8855 signs: positive roll
  lowers the right side ``y < 0``, positive pitch lowers the nose ``x > 0``), corner positions
  ``x_i = (l_f, l_f, -l_r, -l_r)``, ``y_i = (b, -b, b, -b)``;
* gravity is balanced at the initial state by the spring preloads (the unloaded spring lengths
  of eq. 9-10 follow from the static corner loads), so all equations below are deviations:

      F_s,i = k_s (w_i - z_c,i) + d_s (w_i' - z_c,i')          (suspension, up on the chassis)
      F_t,i = k_t (q_i - w_i) + d_t (q_i' - w_i')              (tyre, up on the wheel)
      m z'' = sum F_s,   I_xx roll'' = sum y_i F_s,   I_yy pitch'' = -sum x_i F_s
      m_w w_i'' = F_t,i - F_s,i

**Inverse model** (imposed heave, roll, pitch and their derivatives -> strokes): the suspension
forces that realise the imposed accelerations (the minimum-norm solution of the three chassis
equations, which has no warp component: four corners, three DOFs), the suspension deflection
``e = w - z_c`` from ``d_s e' + k_s e = F_s`` (integrated exactly for piecewise-linear force),
the wheel motion ``w = z_c + e``, the tyre force ``F_t = m_w w'' + F_s`` and the stroke
``q = w + F_t / k_t`` (with tyre damping: ``d_t r' + k_t r = F_t``, ``q = w + r``). The jerk of
the imposed motion enters through ``e''``.

**Road excitation** (seeds/000 sec. III: high-frequency road excitation and low-frequency
body motion are superposed at the actuators): :func:`superpose_road` adds the road height
under each wheel to the inverse model's strokes. The model is linear, so the direct model
driven by the sum moves the body by the imposed motion plus the car's own response to that
road, as on the road itself.

**Direct model**: the same linear equations as a 14-state system driven by the strokes,
integrated exactly for piecewise-linear strokes (first-order hold).

**Hydraulics** (eq. 11-12): per actuator a two-stage servo valve as a second-order system with
hysteresis, ``x_v'' + 2 zeta w_v x_v' + w_v^2 x_v = w_v^2 (K_v u / u_max - h sign(x_v'))``, a
differential cylinder ``m_p x_p'' = p_A A - alpha p_B A - F_ext - F_fric`` with chamber
pressures from flow continuity through the valve's four (turbulent) orifices, constant supply
pressure; and a saturated PI controller on the stroke error (seeds/000 Fig. 4). Table III does
not give any hydraulic number: every value of :class:`HydraulicParameters` is a documented
choice.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
from scipy import linalg

from ..constants import G
from ._schema import array, check_keys, fail, number, parse_common, table
from .base import (
    ActuatorLimits,
    ActuatorModel,
    DofLimits,
    Platform,
    PlatformCommand,
    PlatformError,
    PlatformState,
    command_state,
    register_kind,
)

__all__ = ["VehicleParameters", "VerticalVehicleModel", "InverseResult", "HydraulicParameters",
           "HydraulicActuatorModel", "PIController", "FourPostPlatform", "HydraulicActuators",
           "simulate_stroke_control", "superpose_road", "CORNERS"]

#: Corner order of the four wheel actuators.
CORNERS: tuple[str, ...] = ("front-left", "front-right", "rear-left", "rear-right")
_DOFS = ("z", "roll", "pitch")


def _check_params(obj: Any, positive: tuple[str, ...], where: str) -> None:
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (int, float)):
            if not math.isfinite(v):
                raise PlatformError(f"{where}.{f.name} must be finite, got {v}")
            if f.name in positive and not v > 0:
                raise PlatformError(f"{where}.{f.name} must be positive, got {v}")
            if v < 0 and f.name not in ("actuator_height",):
                raise PlatformError(f"{where}.{f.name} must be >= 0, got {v}")


@dataclass(frozen=True)
class VehicleParameters:
    """The five-body vertical vehicle model (seeds/000 Table III, plus documented choices).

    Attributes
    ----------
    suspension_stiffness : float
        ``k_s``, N/m (Table III: 17000).
    tyre_stiffness : float
        ``k_t``, N/m (Table III: 85000).
    suspension_damping : float
        ``d_s``, N s/m (Table III: 5401).
    tyre_damping : float
        ``d_t``, N s/m. Not in Table III (its Fig. 7 draws only a tyre spring): 0.
    body_mass : float
        Chassis (sprung) mass, kg. Table III's "vehicle mass" 1300 kg, read as the sprung mass
        (the wheels are separate bodies).
    wheel_mass : float
        Wheel plus carrier, kg (Table III: 30).
    roll_inertia : float
        ``I_xx`` of the chassis about its CG, kg m^2. Not given. 450 kg m^2: a roll radius of
        gyration of 0.59 m, inside the 400-600 kg m^2 that the NHTSA inertia measurements
        (Heydinger et al., SAE 1999-01-1336) report for 1200-1500 kg passenger cars.
    pitch_inertia : float
        ``I_yy``, kg m^2. Not given. 1787 kg m^2 = ``m l_f l_r``: a dynamic index
        ``k_y^2 / (l_f l_r)`` of 1, "usually near unity for passenger cars" (Gillespie,
        Fundamentals of Vehicle Dynamics, SAE 1992, sec. 5); it also decouples front and rear
        ride.
    chassis_attachment_height : float
        Initial height of the suspension attachment point at the chassis, m (Table III: 0.547).
    wheel_attachment_height : float
        Initial height of the attachment point at the wheel centre, m (Table III: 0.345).
    actuator_height : float
        Initial actuator position, m (Table III: 0).
    front_axle : float
        ``l_f``, front axle to CG, m (Table III: 1.116).
    rear_axle : float
        ``l_r``, rear axle to CG, m (Table III: 1.232).
    half_track : float
        ``b``, lateral distance of a wheel from the centre plane, m. Table III prints "track
        width 0.656 m", which we read (as SEEDS.md does) as the half track of the equations:
        a 1.312 m track, typical of a 1300 kg car.
    cg_height : float
        Height of the CG over the actuator plane at the initial state, m. Not given; 0.55 m,
        level with the chassis attachment points (0.547 m), typical of a sedan. It is only the
        neutral position of the platform origin (the linear model does not need it).
    gravity : float
        m/s^2 (Table III: 9.81).
    """

    suspension_stiffness: float = 17000.0
    tyre_stiffness: float = 85000.0
    suspension_damping: float = 5401.0
    tyre_damping: float = 0.0
    body_mass: float = 1300.0
    wheel_mass: float = 30.0
    roll_inertia: float = 450.0
    pitch_inertia: float = 1787.4
    chassis_attachment_height: float = 0.547
    wheel_attachment_height: float = 0.345
    actuator_height: float = 0.0
    front_axle: float = 1.116
    rear_axle: float = 1.232
    half_track: float = 0.656
    cg_height: float = 0.55
    gravity: float = G

    def __post_init__(self) -> None:
        _check_params(self, ("suspension_stiffness", "tyre_stiffness", "body_mass",
                             "wheel_mass", "roll_inertia", "pitch_inertia", "front_axle",
                             "rear_axle", "half_track", "gravity"), "vehicle")
        if self.chassis_attachment_height <= self.wheel_attachment_height:
            raise PlatformError("vehicle.chassis_attachment_height must be above "
                                "vehicle.wheel_attachment_height")

    @property
    def corner_x(self) -> np.ndarray:
        """Longitudinal corner positions from the CG, m (FL, FR, RL, RR)."""
        return np.array([self.front_axle, self.front_axle, -self.rear_axle, -self.rear_axle])

    @property
    def corner_y(self) -> np.ndarray:
        """Lateral corner positions, m (y left)."""
        b = self.half_track
        return np.array([b, -b, b, -b])

    @property
    def corner_matrix(self) -> np.ndarray:
        """``T`` (4, 3): chassis attachment displacements = ``T @ (z, roll, pitch)``."""
        return np.column_stack([np.ones(4), self.corner_y, -self.corner_x])

    @property
    def static_suspension_forces(self) -> np.ndarray:
        """Suspension preloads at the initial state, N: the chassis weight split by the axle
        distances, ``m g l_r / (2 L)`` front and ``m g l_f / (2 L)`` rear."""
        wb = self.front_axle + self.rear_axle
        w = self.body_mass * self.gravity
        f, r = w * self.rear_axle / (2 * wb), w * self.front_axle / (2 * wb)
        return np.array([f, f, r, r])

    @property
    def static_tyre_forces(self) -> np.ndarray:
        """Tyre (= actuator) loads at the initial state, N."""
        return self.static_suspension_forces + self.wheel_mass * self.gravity

    @property
    def unloaded_suspension_length(self) -> np.ndarray:
        """Unloaded suspension spring length, m (seeds/000 eq. 10): the initial attachment
        distance plus the static compression."""
        return (self.chassis_attachment_height - self.wheel_attachment_height
                + self.static_suspension_forces / self.suspension_stiffness)

    @property
    def unloaded_tyre_length(self) -> np.ndarray:
        """Unloaded tyre spring length, m (seeds/000 eq. 9)."""
        return (self.wheel_attachment_height - self.actuator_height
                + self.static_tyre_forces / self.tyre_stiffness)


@dataclass
class InverseResult:
    """Output of :meth:`VerticalVehicleModel.inverse` (all (N, 4) per corner unless noted).

    Attributes
    ----------
    t : ndarray (N,)
    strokes, stroke_rates : actuator strokes (m) and their rates (m/s)
    wheel, wheel_rate : wheel-centre displacement from the initial state, m and m/s
    suspension_force, tyre_force : deviations from the static preloads, N
    x0 : ndarray (14,)
        The direct model's initial state consistent with the imposed motion.
    """

    t: np.ndarray
    strokes: np.ndarray
    stroke_rates: np.ndarray
    wheel: np.ndarray
    wheel_rate: np.ndarray
    suspension_force: np.ndarray
    tyre_force: np.ndarray
    x0: np.ndarray


class VerticalVehicleModel:
    """Direct and inverse vertical dynamics of the five-body model (see the module docstring).

    State ``x`` (14,): ``(z, roll, pitch, w_1..w_4, z', roll', pitch', w_1'..w_4')`` in m, rad,
    m/s, rad/s (deviations from the initial state); input ``(q_1..q_4, q_1'..q_4')``.
    """

    def __init__(self, params: VehicleParameters | None = None) -> None:
        self.params = p = params if params is not None else VehicleParameters()
        self.T = p.corner_matrix
        self.Mb = np.diag([p.body_mass, p.roll_inertia, p.pitch_inertia])
        # minimum-norm map from chassis wrench (force, roll moment, pitch moment) to corner forces
        self.force_map = self.T @ np.linalg.inv(self.T.T @ self.T)
        ks, ds, kt, dt_ = (p.suspension_stiffness, p.suspension_damping, p.tyre_stiffness,
                           p.tyre_damping)
        mbi = np.linalg.inv(self.Mb)
        a = np.zeros((14, 14))
        b = np.zeros((14, 8))
        a[:7, 7:] = np.eye(7)
        t = self.T
        # chassis: Mb a = T^T [ks (w - T y) + ds (w' - T y')]
        a[7:10, 0:3] = -mbi @ t.T @ (ks * t)
        a[7:10, 3:7] = mbi @ t.T * ks
        a[7:10, 7:10] = -mbi @ t.T @ (ds * t)
        a[7:10, 10:14] = mbi @ t.T * ds
        # wheels: m_w w'' = kt (q - w) + dt (q' - w') - ks (w - T y) - ds (w' - T y')
        mw = p.wheel_mass
        a[10:14, 0:3] = ks * t / mw
        a[10:14, 3:7] = -(ks + kt) * np.eye(4) / mw
        a[10:14, 7:10] = ds * t / mw
        a[10:14, 10:14] = -(ds + dt_) * np.eye(4) / mw
        b[10:14, 0:4] = kt * np.eye(4) / mw
        b[10:14, 4:8] = dt_ * np.eye(4) / mw
        self.A, self.B = a, b
        self._disc: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ direct model
    def derivatives(self, x: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None
                    ) -> np.ndarray:
        """``x'`` for strokes ``q`` (4,) and stroke rates ``qd`` (needed if ``d_t > 0``)."""
        u = np.concatenate([q, np.zeros(4) if qd is None else qd])
        return self.A @ x + self.B @ u

    def tyre_forces(self, x: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None
                    ) -> np.ndarray:
        """Tyre force deviations ``k_t (q - w) + d_t (q' - w')`` (N) — the dynamic part of the
        load on each actuator."""
        p = self.params
        x = np.asarray(x, dtype=float)
        f = p.tyre_stiffness * (q - x[..., 3:7])
        if p.tyre_damping:
            f = f + p.tyre_damping * ((0.0 if qd is None else qd) - x[..., 10:14])
        return f

    def suspension_forces(self, x: np.ndarray) -> np.ndarray:
        """Suspension force deviations on the chassis, N (..., 4)."""
        p = self.params
        x = np.asarray(x, dtype=float)
        zc = x[..., 0:3] @ self.T.T
        zcd = x[..., 7:10] @ self.T.T
        return (p.suspension_stiffness * (x[..., 3:7] - zc)
                + p.suspension_damping * (x[..., 10:14] - zcd))

    def static_state(self, pose3: np.ndarray | None = None) -> np.ndarray:
        """The state at rest with the chassis at ``(z, roll, pitch)``: no spring deflection."""
        x = np.zeros(14)
        if pose3 is not None:
            x[0:3] = pose3
            x[3:7] = self.T @ np.asarray(pose3, dtype=float)
        return x

    def discretise(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact first-order-hold discretisation: ``x+ = Ad x + B0 u_k + B1 u_{k+1}`` for an
        input linear over the step."""
        key = float(dt)
        if key not in self._disc:
            n, m = 14, 8
            big = np.zeros((n + 2 * m, n + 2 * m))
            big[:n, :n] = self.A * dt
            big[:n, n:n + m] = self.B * dt
            big[n:n + m, n + m:] = np.eye(m)
            e = linalg.expm(big)
            phi, g1, g2 = e[:n, :n], e[:n, n:n + m], e[:n, n + m:]
            self._disc[key] = (phi, g1 - g2, g2)
        return self._disc[key]

    def simulate(self, t: np.ndarray, strokes: np.ndarray, stroke_rates: np.ndarray | None = None,
                 x0: np.ndarray | None = None) -> np.ndarray:
        """Direct model driven by sampled strokes (N, 4) on a uniform time grid ``t`` (N,);
        exact for strokes linear between samples. Returns the state history (N, 14)."""
        t = np.asarray(t, dtype=float)
        q = np.asarray(strokes, dtype=float)
        if t.ndim != 1 or q.shape != (t.size, 4):
            raise ValueError("simulate: t must be (N,) and strokes (N, 4)")
        dt = float(t[1] - t[0])
        if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=1e-12):
            raise ValueError("simulate: the time grid must be uniform")
        if stroke_rates is None:
            stroke_rates = np.gradient(q, dt, axis=0)
        u = np.hstack([q, stroke_rates])
        phi, b0, b1 = self.discretise(dt)
        x = np.empty((t.size, 14))
        x[0] = self.static_state(None) if x0 is None else x0
        for k in range(t.size - 1):
            x[k + 1] = phi @ x[k] + b0 @ u[k] + b1 @ u[k + 1]
        return x

    # ------------------------------------------------------------------ inverse model
    def corner_forces(self, acc3: np.ndarray) -> np.ndarray:
        """Suspension forces (N, ..., 4) that give the chassis accelerations
        ``(z'', roll'', pitch'')``: the minimum-norm (warp-free) solution."""
        return (np.asarray(acc3, dtype=float) @ self.Mb) @ self.force_map.T

    def inverse(self, t: np.ndarray, pose3: np.ndarray, rate3: np.ndarray | None = None,
                acc3: np.ndarray | None = None, jerk3: np.ndarray | None = None,
                e0: np.ndarray | None = None) -> InverseResult:
        """Strokes that impose a chassis motion (seeds/000 eq. 6-10).

        Parameters
        ----------
        t : ndarray (N,)
            Uniform time grid, s.
        pose3 : ndarray (N, 3)
            Imposed heave (m), roll and pitch (rad) of the chassis, from the initial state.
        rate3, acc3, jerk3 : ndarray (N, 3), optional
            Their first three time derivatives; missing ones are taken by central differences
            of the previous (give them analytically for accuracy).
        e0 : ndarray (4,), optional
            Initial suspension deflection (default: consistent with a start at rest, 0).

        Returns
        -------
        InverseResult
        """
        p = self.params
        t = np.asarray(t, dtype=float)
        y = np.asarray(pose3, dtype=float).reshape(t.size, 3)
        dt = float(t[1] - t[0])
        yd = np.gradient(y, dt, axis=0) if rate3 is None else np.asarray(rate3, float)
        ydd = np.gradient(yd, dt, axis=0) if acc3 is None else np.asarray(acc3, float)
        yddd = np.gradient(ydd, dt, axis=0) if jerk3 is None else np.asarray(jerk3, float)
        fs = self.corner_forces(ydd)
        fsd = self.corner_forces(yddd)
        e = _first_order_response(fs, p.suspension_stiffness, p.suspension_damping, dt,
                                  np.zeros(4) if e0 is None else e0)
        if p.suspension_damping > 0:
            ed = (fs - p.suspension_stiffness * e) / p.suspension_damping
            edd = (fsd - p.suspension_stiffness * ed) / p.suspension_damping
        else:
            ed = fsd / p.suspension_stiffness
            edd = np.gradient(ed, dt, axis=0)
        zc, zcd, zcdd = y @ self.T.T, yd @ self.T.T, ydd @ self.T.T
        w, wd, wdd = zc + e, zcd + ed, zcdd + edd
        ft = p.wheel_mass * wdd + fs
        ftd = np.gradient(ft, dt, axis=0)
        if p.tyre_damping > 0:
            r = _first_order_response(ft, p.tyre_stiffness, p.tyre_damping, dt,
                                      ft[0] / p.tyre_stiffness)
            rd = (ft - p.tyre_stiffness * r) / p.tyre_damping
        else:
            r = ft / p.tyre_stiffness
            rd = ftd / p.tyre_stiffness
        q = w + r
        qd = wd + rd
        x0 = np.concatenate([y[0], w[0], yd[0], wd[0]])
        return InverseResult(t, q, qd, w, wd, fs, ft, x0)


def superpose_road(result: InverseResult, road: np.ndarray) -> InverseResult:
    """The inverse model's strokes with the road excitation superposed (seeds/000 sec. III).

    Parameters
    ----------
    result : InverseResult
        Strokes that impose the body motion (:meth:`VerticalVehicleModel.inverse`).
    road : ndarray (N, 4)
        Road height under each wheel (FL, FR, RL, RR), m, on ``result.t`` (a trajectory's
        ``road`` column: 0 where the car started).

    Returns
    -------
    InverseResult
        ``strokes + road`` and ``stroke_rates + d(road)/dt`` (central differences); the
        wheel, force and initial-state fields are those of the imposed motion alone.
    """
    r = np.asarray(road, dtype=float)
    if r.shape != result.strokes.shape:
        raise ValueError(f"superpose_road: road must have shape {result.strokes.shape} (one "
                         f"height per wheel and sample, m), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("superpose_road: road heights must be finite")
    dt = float(result.t[1] - result.t[0])
    rate = np.gradient(r, dt, axis=0)
    return InverseResult(result.t, result.strokes + r, result.stroke_rates + rate,
                         result.wheel, result.wheel_rate, result.suspension_force,
                         result.tyre_force, result.x0)


def _first_order_response(f: np.ndarray, k: float, d: float, dt: float,
                          e0: np.ndarray) -> np.ndarray:
    """Solve ``d e' + k e = f`` on a grid, exactly for ``f`` linear between samples."""
    f = np.asarray(f, dtype=float)
    if d <= 0:
        return f / k
    lam = k / d
    ex = math.exp(-lam * dt)
    c0 = (1 - ex) / lam
    c1 = dt / lam - (1 - ex) / lam ** 2
    b_prev = (c0 - c1 / dt) / d
    b_next = (c1 / dt) / d
    e = np.empty_like(f)
    e[0] = e0
    for k_ in range(f.shape[0] - 1):
        e[k_ + 1] = ex * e[k_] + b_prev * f[k_] + b_next * f[k_ + 1]
    return e


# ---------------------------------------------------------------------------- hydraulics
@dataclass(frozen=True)
class HydraulicParameters:
    """Servo valve and differential cylinder of one wheel actuator (seeds/000 eq. 11-12).

    seeds/000 gives the model but no numbers; these are chosen for a four-post road simulator
    of a 1300 kg car (corner loads about 3.5 kN static, speeds up to 1 m/s), from catalogue
    values of industrial servo hydraulics.

    Attributes
    ----------
    supply_pressure : float
        Pa. 21 MPa (210 bar), the usual industrial supply.
    tank_pressure : float
        Pa. 0 (return line at atmospheric, gauge pressure).
    bulk_modulus : float
        Effective oil bulk modulus, Pa. 1.2 GPa: mineral oil (1.4-1.6 GPa) lowered by hose
        compliance and entrained air, the usual design value.
    piston_area : float
        Full-bore area ``A_A``, m^2. 1.963e-3: a 50 mm bore (5.2 times the static corner load
        at the 21 MPa supply, margin for dynamic loads).
    area_ratio : float
        ``alpha = A_B / A_A``. 0.686: a 28 mm rod in the 50 mm bore (ISO 3320 sizes).
    dead_volume : float
        Oil volume per chamber at the stroke end (lines, manifold), m^3. 0.2e-3 (0.2 L).
    moving_mass : float
        Piston, rod and wheel pan, kg. 25.
    viscous_friction : float
        Seal viscous friction, N s/m. 2000.
    coulomb_friction : float
        Seal Coulomb friction, N. 150 (low-friction servo-cylinder seals).
    leakage : float
        Internal leakage across the piston, m^3/(s Pa). 2e-12 (0.12 L/min at 10 MPa).
    valve_frequency : float
        Servo-valve natural frequency ``omega_v``, rad/s. 2 pi 80: a two-stage flapper-nozzle
        valve of 100 L/min class (-90 deg phase near 80-100 Hz in Moog's 760/D765 catalogues).
    valve_damping : float
        ``zeta``. 0.7.
    valve_gain : float
        ``K_v``: normalised spool opening per normalised input. 1.
    valve_hysteresis : float
        ``h``, normalised. 0.003 (catalogue "hysteresis < 0.3 %" of a two-stage valve).
    nominal_flow : float
        Rated flow at full opening and ``nominal_pressure_drop``, m^3/s. 1.667e-3 (100 L/min):
        1 m/s extension of the 50 mm piston needs 118 L/min at 35 bar per land, and the rated
        flow rises with the square root of the available drop.
    nominal_pressure_drop : float
        Total valve pressure drop (both lands) for the rated flow, Pa. 7 MPa (70 bar, the
        catalogue rating).
    u_max : float
        Valve input for full opening, V (seeds/000: 1 V).
    stroke : float
        Cylinder stroke, m (0.2: the preset's +-0.1 m about mid-stroke).
    """

    supply_pressure: float = 21e6
    tank_pressure: float = 0.0
    bulk_modulus: float = 1.2e9
    piston_area: float = math.pi / 4 * 0.05 ** 2
    area_ratio: float = 1.0 - (28.0 / 50.0) ** 2
    dead_volume: float = 0.2e-3
    moving_mass: float = 25.0
    viscous_friction: float = 2000.0
    coulomb_friction: float = 150.0
    leakage: float = 2e-12
    valve_frequency: float = 2 * math.pi * 80.0
    valve_damping: float = 0.7
    valve_gain: float = 1.0
    valve_hysteresis: float = 0.003
    nominal_flow: float = 100.0 / 60000.0
    nominal_pressure_drop: float = 7e6
    u_max: float = 1.0
    stroke: float = 0.2

    def __post_init__(self) -> None:
        _check_params(self, ("supply_pressure", "bulk_modulus", "piston_area", "area_ratio",
                             "dead_volume", "moving_mass", "valve_frequency", "valve_damping",
                             "valve_gain", "nominal_flow", "nominal_pressure_drop", "u_max",
                             "stroke"), "hydraulics")
        if self.area_ratio > 1:
            raise PlatformError("hydraulics.area_ratio must be <= 1 (A_B <= A_A)")
        if self.tank_pressure >= self.supply_pressure:
            raise PlatformError("hydraulics.tank_pressure must be below supply_pressure")

    @property
    def flow_coefficient(self) -> float:
        """Orifice coefficient ``K_q`` with ``Q = K_q x_v sqrt(dp_land)``, m^3/(s sqrt(Pa))."""
        return self.nominal_flow / math.sqrt(self.nominal_pressure_drop / 2)


def _sqrt_signed(dp: np.ndarray, eps: float = 1e5) -> np.ndarray:
    """``sign(dp) sqrt(|dp|)`` made smooth within ``|dp| < eps`` (Pa): the usual laminar
    transition of an orifice near zero pressure drop."""
    return dp / np.sqrt(np.sqrt(dp * dp + eps * eps))


class HydraulicActuatorModel:
    """Servo valve plus differential cylinder, vectorised over ``n`` actuators.

    State per actuator (``(6, n)`` array): spool position ``x_v`` (normalised), spool velocity
    (1/s), piston position ``x_p`` about mid-stroke (m), piston velocity (m/s), chamber
    pressures ``p_A``, ``p_B`` (Pa). Chamber A (full bore) lifts: ``x_v > 0`` connects A to
    supply and B to tank.
    """

    def __init__(self, params: HydraulicParameters | None = None, n: int = 4) -> None:
        self.p = params if params is not None else HydraulicParameters()
        self.n = int(n)
        self.kq = self.p.flow_coefficient

    def equilibrium(self, load: np.ndarray, position: np.ndarray | None = None) -> np.ndarray:
        """A state at rest holding the external ``load`` (N, (n,)), valve closed: ``p_B`` at
        half supply and ``p_A`` balancing the load (the chambers are closed by the valve)."""
        p = self.p
        s = np.zeros((6, self.n))
        if position is not None:
            s[2] = position
        s[5] = 0.5 * (p.supply_pressure + p.tank_pressure)
        s[4] = (np.asarray(load, float) + p.moving_mass * G) / p.piston_area + p.area_ratio * s[5]
        if np.any(s[4] >= p.supply_pressure):
            raise PlatformError("hydraulics: the load exceeds what the cylinder can hold at the "
                                "supply pressure (increase piston_area or supply_pressure)")
        return s

    def derivatives(self, s: np.ndarray, u: np.ndarray, load: np.ndarray) -> np.ndarray:
        """``s'`` (6, n) for valve inputs ``u`` (V, (n,)) and external loads (N, (n,), pushing
        the piston down; include the static tyre load).

        Orifice flows are ``K_q x_v sign(dp) sqrt(|dp|)`` (smoothed within 1 bar); the spool
        stops at full opening; hysteresis enters as ``-h tanh(x_v' / 0.01)``; seal friction is
        viscous plus Coulomb (``tanh(v / 1 mm/s)``); a stiff damped contact (1e7 N/m,
        1.6e4 N s/m: about critically damped with the moving mass, and stable for RK4 at 1 ms)
        acts beyond the stroke ends. Written per actuator in plain floats: the arrays are tiny
        and this runs at every integration substep.
        """
        p = self.p
        wv = p.valve_frequency
        w2, zw2 = wv * wv, 2.0 * p.valve_damping * wv
        kv = p.valve_gain / p.u_max
        hy = p.valve_hysteresis
        ps, pt = p.supply_pressure, p.tank_pressure
        kq = self.kq
        aa = p.piston_area
        ab = p.area_ratio * aa
        half, stroke, v0 = 0.5 * p.stroke, p.stroke, p.dead_volume
        beta, leak = p.bulk_modulus, p.leakage
        bv, fc, mp = p.viscous_friction, p.coulomb_friction, p.moving_mass
        g_m = mp * G
        rows = []
        cols = s.T.tolist()
        ul = u.tolist() if np.ndim(u) else [float(u)] * self.n
        ll = load.tolist() if np.ndim(load) else [float(load)] * self.n
        sq = _sqrt_signed_f
        for i, (xv, vv, xp, vp, pa, pb) in enumerate(cols):
            av = w2 * (kv * ul[i] - hy * math.tanh(vv * 100.0) - xv) - zw2 * vv
            if (xv >= 1.0 and av > 0.0) or (xv <= -1.0 and av < 0.0):
                av = -vv * 1e4
            xo = 1.0 if xv > 1.0 else (-1.0 if xv < -1.0 else xv)
            if xo >= 0.0:
                qa = kq * xo * sq(ps - pa)
                qb = kq * xo * sq(pb - pt)
            else:
                qa = kq * xo * sq(pa - pt)
                qb = kq * xo * sq(ps - pb)
            ea = min(max(half + xp, 0.0), stroke)
            eb = min(max(half - xp, 0.0), stroke)
            ql = leak * (pa - pb)
            dpa = beta / (v0 + aa * ea) * (qa - aa * vp - ql)
            dpb = beta / (v0 + ab * eb) * (-qb + ab * vp + ql)
            fric = bv * vp + fc * math.tanh(vp * 1e3)
            over = xp - half if xp > half else (xp + half if xp < -half else 0.0)
            stop = 1e7 * over + (1.6e4 * vp if over != 0.0 else 0.0)
            ap = (pa * aa - pb * ab - ll[i] - g_m - fric - stop) / mp
            rows.append((vv, av, vp, ap, dpa, dpb))
        return np.array(rows).T


def _sqrt_signed_f(dp: float, eps: float = 1e5) -> float:
    """Scalar :func:`_sqrt_signed`."""
    return dp / math.sqrt(math.sqrt(dp * dp + eps * eps))


@dataclass
class PIController:
    """Saturated PI controller on the stroke error (seeds/000 Fig. 4), one per actuator.

    ``u = kp e + ki int(e) + kff q_ref'``, clipped to ``+-u_max`` (V); the integrator stops
    while the output is saturated in the direction of the error (anti-windup).

    Attributes
    ----------
    kp : float
        V/m (default 30: a 45 rad/s position loop with the preset's valve and cylinder, well
        below the 500 rad/s valve and 850 rad/s oil-column resonances).
    ki : float
        V/(m s) (default 150, the integral corner at 5 rad/s).
    kff : float
        Velocity feed-forward, V s/m (default 0: seeds/000 uses PI only).
    u_max : float
        Saturation, V (1 V).
    """

    kp: float = 30.0
    ki: float = 150.0
    kff: float = 0.0
    u_max: float = 1.0
    integral: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        if min(self.kp, self.ki, self.kff) < 0 or self.u_max <= 0:
            raise PlatformError("controller gains must be >= 0 and u_max > 0")

    def reset(self, n: int = 4) -> None:
        self.integral = np.zeros(n)

    def update(self, error: np.ndarray, dt: float,
               ref_rate: np.ndarray | float = 0.0) -> np.ndarray:
        """Valve voltage for a stroke error (m); advances the integrator by ``dt``."""
        raw = self.kp * error + self.ki * self.integral + self.kff * ref_rate
        u = np.clip(raw, -self.u_max, self.u_max)
        grow = ~(((raw > self.u_max) & (error > 0)) | ((raw < -self.u_max) & (error < 0)))
        self.integral = self.integral + np.where(grow, error * dt, 0.0)
        return u


def simulate_stroke_control(t: np.ndarray, reference: np.ndarray,
                            hydraulics: HydraulicParameters | None = None,
                            controller: PIController | None = None,
                            load: np.ndarray | float = 3500.0,
                            substeps: int = 10) -> dict[str, np.ndarray]:
    """The PI stroke loop on the valve and cylinder alone, against a constant external load.

    Parameters
    ----------
    t : ndarray (N,)
        Uniform grid, s.
    reference : ndarray (N, n)
        Desired strokes about mid-stroke, m.
    load : float or (n,)
        External load on each piston, N (default 3.5 kN, a static corner load of the preset).
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    dict
        ``stroke`` (N, n), ``voltage`` (N, n), ``pressure_a``, ``pressure_b`` (N, n), Pa.
    """
    t = np.asarray(t, dtype=float)
    ref = np.atleast_2d(np.asarray(reference, dtype=float))
    if ref.shape[0] != t.size:
        ref = ref.T
    n = ref.shape[1]
    hyd = HydraulicActuatorModel(hydraulics, n)
    pi = controller if controller is not None else PIController()
    pi.reset(n)
    ld = np.broadcast_to(np.asarray(load, float), (n,))
    s = hyd.equilibrium(ld, ref[0])
    out = {k: np.zeros((t.size, n)) for k in ("stroke", "voltage", "pressure_a",
                                              "pressure_b")}
    out["stroke"][0] = s[2]
    out["pressure_a"][0], out["pressure_b"][0] = s[4], s[5]
    dt = float(t[1] - t[0])
    h = dt / substeps
    for k in range(t.size - 1):
        rate = (ref[k + 1] - ref[k]) / dt
        for j in range(substeps):
            r = ref[k] + (j / substeps) * (ref[k + 1] - ref[k])
            u = pi.update(r - s[2], h, rate)
            s = _rk4(lambda x, u=u: hyd.derivatives(x, u, ld), s, h)
        out["voltage"][k + 1] = u
        out["stroke"][k + 1] = s[2]
        out["pressure_a"][k + 1], out["pressure_b"][k + 1] = s[4], s[5]
    return out


def _rk4(f: Any, x: np.ndarray, h: float) -> np.ndarray:
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


# ---------------------------------------------------------------------------- the platform
@register_kind("vehicle-4post")
@dataclass
class FourPostPlatform(Platform):
    """The car body on four wheel actuators: heave, roll and pitch (seeds/000).

    :meth:`inverse_kinematics` gives the *quasi-static* strokes (the body at rest in the
    pose: no spring deflection, ``q = z_c = z + y_i roll - x_i pitch``), which is what the
    position limits and the safety projection use. The strokes that impose a *motion* depend
    on its derivatives (suspension dynamics): :meth:`dynamic_strokes` (the inverse model), and
    the ``hydraulic`` actuator model drives the full chain (its piston strokes are its
    ``last_strokes``). So a run's ``lengths`` are quasi-static strokes; seeds/000's strokes
    (its Fig. 11) are :meth:`dynamic_strokes` of the run's pose, velocity and acceleration,
    with the road excitation added by :func:`superpose_road`. The cueing algorithm
    ``human-centred-000`` commands the (perceived) body motion, never strokes.

    Attributes
    ----------
    vehicle : VehicleParameters
    hydraulics : HydraulicParameters
    controller : dict
        PI gains ``kp``, ``ki``, ``kff`` of the stroke controller (:class:`PIController`).
    min_stroke, max_stroke, max_velocity, max_acceleration : ndarray (4,)
        Stroke range about the initial position (m), speed (m/s), acceleration (m/s^2).
    """

    name: str = "vehicle-4post"
    kind: str = "vehicle-4post"
    dofs: tuple[str, ...] = _DOFS
    limits: DofLimits = field(default_factory=lambda: DofLimits.unlimited(_DOFS))
    vehicle: VehicleParameters = field(default_factory=VehicleParameters)
    hydraulics: HydraulicParameters = field(default_factory=HydraulicParameters)
    controller: dict[str, float] = field(default_factory=lambda: {"kp": 30.0, "ki": 150.0,
                                                                  "kff": 0.0})
    min_stroke: np.ndarray = field(default_factory=lambda: np.full(4, -0.1))
    max_stroke: np.ndarray = field(default_factory=lambda: np.full(4, 0.1))
    max_velocity: np.ndarray = field(default_factory=lambda: np.full(4, 1.0))
    max_acceleration: np.ndarray = field(default_factory=lambda: np.full(4, 20.0))

    KIND_DOFS: ClassVar[tuple[str, ...]] = _DOFS

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dofs != _DOFS:
            raise PlatformError(f"vehicle-4post {self.name!r}: the DOFs are z, roll, pitch")
        for name in ("min_stroke", "max_stroke", "max_velocity", "max_acceleration"):
            setattr(self, name, np.broadcast_to(np.asarray(getattr(self, name), float),
                                                (4,)).copy())
        if np.any(self.min_stroke > 0) or np.any(self.max_stroke < 0):
            raise PlatformError(f"vehicle-4post {self.name!r}: actuators: the stroke range "
                                "must contain 0 (the initial actuator position)")
        self._act = ActuatorLimits(self.min_stroke, self.max_stroke, self.max_velocity,
                                   self.max_acceleration)
        unknown = set(self.controller) - {"kp", "ki", "kff"}
        if unknown:
            raise PlatformError(f"vehicle-4post {self.name!r}: controller: unknown key(s) "
                                f"{sorted(unknown)}")
        PIController(**self.controller)
        reach = float(np.max(np.maximum(self.max_stroke, -self.min_stroke)))
        if 0.5 * self.hydraulics.stroke < reach - 1e-12:
            raise PlatformError(f"vehicle-4post {self.name!r}: hydraulics.stroke "
                                f"{self.hydraulics.stroke} m does not cover the actuator stroke "
                                f"range (the cylinder is centred on the initial position)")
        self.model = VerticalVehicleModel(self.vehicle)
        jac = np.zeros((4, 6))
        jac[:, 2:5] = self.model.T
        self._jac = jac
        self._pinv = np.linalg.pinv(self.model.T)

    @property
    def actuator_limits(self) -> ActuatorLimits:
        return self._act

    def inverse_kinematics(self, pose: np.ndarray) -> np.ndarray:
        """Quasi-static strokes (m): (6,) -> (4,), (N, 6) -> (N, 4)."""
        p = np.asarray(pose, dtype=float)
        return p[..., 2:5] @ self.model.T.T

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """Constant d(strokes)/d(pose): (6,) -> (4, 6), (N, 6) -> (N, 4, 6)."""
        p = np.asarray(pose, dtype=float)
        return np.broadcast_to(self._jac, p.shape[:-1] + (4, 6)).copy()

    def lengths_and_jacobian(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(pose, dtype=float)
        return self.model.T @ p[2:5], self._jac.copy()

    def forward_kinematics(self, lengths: np.ndarray, guess: np.ndarray | None = None,
                           tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
        """Least-squares pose (heave, roll, pitch) of four quasi-static strokes (exact when they
        have no warp)."""
        pose = np.zeros(6)
        pose[2:5] = self._pinv @ np.asarray(lengths, dtype=float).reshape(4)
        return pose

    def dynamic_strokes(self, t: np.ndarray, poses: np.ndarray,
                        velocities: np.ndarray | None = None,
                        accelerations: np.ndarray | None = None,
                        jerks: np.ndarray | None = None) -> InverseResult:
        """The inverse vehicle model on pose histories (N, 6): the strokes that impose the
        motion (see :meth:`VerticalVehicleModel.inverse`)."""
        sel = slice(2, 5)

        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else np.asarray(a, dtype=float)[:, sel]

        return self.model.inverse(t, np.asarray(poses, float)[:, sel], cut(velocities),
                                  cut(accelerations), cut(jerks))

    # ------------------------------------------------------------------ actuator models
    def actuator_models(self) -> dict[str, str]:
        d = super().actuator_models()
        d["hydraulic"] = ("inverse vehicle model -> PI stroke control -> servo valve and "
                          "cylinder -> direct vehicle model (substeps, kp, ki, kff)")
        return d

    def actuator_model(self, kind: str = "ideal", **params: Any) -> ActuatorModel:
        if kind == "hydraulic":
            return HydraulicActuators(self, **params)
        return super().actuator_model(kind, **params)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        d = self._common_dict()
        act: dict[str, Any] = {}
        for name in ("min_stroke", "max_stroke", "max_velocity", "max_acceleration"):
            a = getattr(self, name)
            act[name] = float(a[0]) if np.all(a == a[0]) else a.tolist()
        d["actuators"] = act
        d["vehicle"] = {k: float(v) for k, v in asdict(self.vehicle).items()}
        d["hydraulics"] = {k: float(v) for k, v in asdict(self.hydraulics).items()}
        d["controller"] = {k: float(v) for k, v in self.controller.items()}
        return d

    @classmethod
    def _from_dict(cls, d: dict[str, Any], source: str) -> FourPostPlatform:
        common = parse_common(d, source, "vehicle-4post", _DOFS,
                              ("actuators", "vehicle", "hydraulics", "controller"))
        act = table(d, "actuators", source)
        check_keys(act, ("min_stroke", "max_stroke", "max_velocity", "max_acceleration"),
                   source, "actuators")
        vals = {k: array(act, k, source, "actuators", (4,), broadcast=True,
                         positive=k.startswith("max_v") or k.startswith("max_a"),
                         finite=(k != "max_acceleration"))
                for k in ("min_stroke", "max_stroke", "max_velocity", "max_acceleration")}
        if np.any(vals["min_stroke"] > 0) or np.any(vals["max_stroke"] < 0):
            raise fail(source, "actuators.min_stroke", "the stroke range must contain 0")
        sub = {}
        for tname, klass in (("vehicle", VehicleParameters), ("hydraulics",
                                                              HydraulicParameters)):
            t = table(d, tname, source, required=False)
            names = [f.name for f in fields(klass)]
            check_keys(t, names, source, tname)
            kw = {k: number(t, k, source, tname) for k in t}
            try:
                sub[tname] = klass(**kw)
            except PlatformError as exc:
                raise PlatformError(f"{source}: {exc}") from None
        ctl = table(d, "controller", source, required=False)
        check_keys(ctl, ("kp", "ki", "kff"), source, "controller")
        controller = {"kp": 30.0, "ki": 150.0, "kff": 0.0}
        controller.update({k: number(ctl, k, source, "controller", nonnegative=True)
                           for k in ctl})
        try:
            return cls(name=common["name"], head_position=common["head_position"],
                       neutral_position=common["neutral_position"], limits=common["limits"],
                       vehicle=sub["vehicle"], hydraulics=sub["hydraulics"],
                       controller=controller, **vals)
        except PlatformError as exc:
            raise PlatformError(f"{source}: {exc}") from None


class HydraulicActuators(ActuatorModel):
    """The seeds/000 control chain as the harness's actuator model for the 4-post platform.

    Each harness step: the commanded chassis motion (pose, velocity, acceleration; jerk by a
    backward difference) goes through the inverse vehicle model (its suspension-deflection
    state integrated step by step) to desired strokes; a PI controller per wheel drives the
    servo valve and cylinder; the cylinder pushes the wheel through the tyre spring (the tyre
    force is the cylinder's external load) and the chassis follows through the direct model.
    Everything is integrated together by RK4 at ``substeps`` per step. The simulated chassis
    motion is the target the achieved state tracks through the safety layer
    (:class:`~mpc_cueing.platforms.base.ActuatorModel`): one consistent, feasible trajectory
    whose lengths are the strokes of its pose; the piston strokes are ``last_strokes``.

    Parameters
    ----------
    platform : FourPostPlatform
    substeps : int
        RK4 steps per harness step (default 10: 1 kHz at 100 Hz).
    kp, ki, kff : float, optional
        Override the platform's controller gains.
    """

    def __init__(self, platform: FourPostPlatform, substeps: int = 10,
                 kp: float | None = None, ki: float | None = None,
                 kff: float | None = None) -> None:
        if int(substeps) < 1:
            raise PlatformError("hydraulic actuator model: substeps must be >= 1")
        self.platform = platform
        self.substeps = int(substeps)
        gains = dict(platform.controller)
        for k, v in (("kp", kp), ("ki", ki), ("kff", kff)):
            if v is not None:
                gains[k] = v
        self.pi = PIController(u_max=platform.hydraulics.u_max, **gains)
        self.model = platform.model
        self.hyd = HydraulicActuatorModel(platform.hydraulics, 4)
        self.reset(platform.neutral_state())

    def reset(self, state: PlatformState) -> None:
        vp = self.model.params
        pose3 = np.asarray(state.pose, float)[2:5]
        self._x = self.model.static_state(pose3)
        self._x[7:10] = np.asarray(state.velocity, float)[2:5]
        self._x[10:14] = self.model.T @ self._x[7:10]
        q = self.model.T @ pose3
        self._h = self.hyd.equilibrium(vp.static_tyre_forces, q)
        self._h[3] = self._x[10:14]
        self.pi.reset(4)
        self._e = np.zeros(4)
        self._r = np.zeros(4)
        self._ft = np.zeros(4)
        self._prev = (np.asarray(state.pose, float).copy(), np.asarray(state.velocity,
                                                                         float).copy(),
                      np.asarray(state.acceleration, float).copy())
        self._qref = q.copy()
        self._state = state.copy()
        self._state.lengths = q.copy()
        self._ref_state = (state.reference.copy() if state.reference is not None
                           else state.copy())
        self._state.reference = None

    def _desired_stroke(self, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                        jerk: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the inverse model's suspension deflection to the new sample and return the
        desired strokes and their rates."""
        p = self.model.params
        fs0 = self.model.corner_forces(self._prev[2][2:5])
        fs = self.model.corner_forces(acc[2:5])
        fsd = self.model.corner_forces(jerk[2:5])
        e = _first_order_response(np.vstack([fs0, fs]), p.suspension_stiffness,
                                  p.suspension_damping, dt, self._e)[1]
        self._e = e
        ed = ((fs - p.suspension_stiffness * e) / p.suspension_damping
              if p.suspension_damping > 0 else fsd / p.suspension_stiffness)
        edd = ((fsd - p.suspension_stiffness * ed) / p.suspension_damping
               if p.suspension_damping > 0 else np.zeros(4))
        t = self.model.T
        w = t @ pose[2:5] + e
        wd = t @ vel[2:5] + ed
        wdd = t @ acc[2:5] + edd
        ft = p.wheel_mass * wdd + fs
        if p.tyre_damping > 0:
            r = _first_order_response(np.vstack([self._ft, ft]), p.tyre_stiffness,
                                      p.tyre_damping, dt, self._r)[1]
            self._r = r
        else:
            r = ft / p.tyre_stiffness
        self._ft = ft
        return w + r, wd

    def step(self, command: PlatformCommand, dt: float) -> PlatformState:
        self._ref_state = command_state(self.platform, command, self._ref_state, dt)
        pose = command.pose
        vel = command.velocity if command.velocity is not None else (pose - self._prev[0]) / dt
        acc = (command.acceleration if command.acceleration is not None
               else (vel - self._prev[1]) / dt)
        jerk = (acc - self._prev[2]) / dt
        q_new, _ = self._desired_stroke(pose, vel, acc, jerk, dt)
        q_old = self._qref
        rate = (q_new - q_old) / dt
        h = dt / self.substeps
        vp = self.model.params
        static_load = vp.static_tyre_forces
        model, hyd, pi = self.model, self.hyd, self.pi
        z = np.concatenate([self._x, self._h.reshape(-1)])

        def f(zz: np.ndarray, u: np.ndarray) -> np.ndarray:
            x = zz[:14]
            hs = zz[14:].reshape(6, 4)
            q, qd = hs[2], hs[3]
            load = static_load + model.tyre_forces(x, q, qd)
            return np.concatenate([model.derivatives(x, q, qd),
                                   hyd.derivatives(hs, u, load).reshape(-1)])

        for j in range(self.substeps):
            r = q_old + (j / self.substeps) * (q_new - q_old)
            u = pi.update(r - z[14 + 8:14 + 12], h, rate)
            z = _rk4(lambda zz, u=u: f(zz, u), z, h)
        self._x = z[:14]
        self._h = z[14:].reshape(6, 4)
        self._qref = q_new
        self._prev = (pose.copy(), np.asarray(vel, float).copy(), np.asarray(acc, float).copy())
        xdot = model.derivatives(self._x, self._h[2], self._h[3])
        out_pose = np.zeros(6)
        out_vel = np.zeros(6)
        out_acc = np.zeros(6)
        out_pose[2:5] = self._x[0:3]
        out_vel[2:5] = self._x[7:10]
        out_acc[2:5] = xdot[7:10]
        self.last_voltage = u
        self.last_strokes = self._h[2].copy()
        # the chassis motion is smooth; the achieved state tracks it through the safety layer
        return self._achieve(PlatformCommand(out_pose, out_vel, out_acc), dt, self._ref_state)
