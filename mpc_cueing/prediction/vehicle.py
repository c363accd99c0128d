"""The vehicle-model predictor: the reference over the horizon from the car's state and the
driver's inputs, by running the toolkit's single-track model forward.

A driving simulator knows more than the current sample of the motion at the head: the state
of its vehicle and what the driver does with the wheel and the pedals. From the trajectory's
optional columns (``v_x``, ``beta``, ``steer``, ``throttle``, ``brake``, and ``attitude`` and
``road`` when present, see ``CONVENTIONS.md``) this predictor rebuilds the state of the
planar single-track model of :mod:`mpc_cueing.vehicle.model` (forward and lateral speed, yaw
rate, drive/brake force) and of the linear ride model of :mod:`mpc_cueing.vehicle.vertical`,
holds or extrapolates the driver's inputs (:class:`DriverModel`) and integrates both over the
horizon, then maps the result to the six head channels with
:func:`mpc_cueing.vehicle.model.head_motion`.

The planar model is that of :func:`~mpc_cueing.vehicle.model.simulate_vehicle` (Pacejka tyres
per wheel at quasi-static loads, friction ellipse, brake balance with EBD, resistances, the
low-speed kinematic blend, Heun steps) written once as a CasADi function of the whole
horizon (``mapaccum``), so that one prediction is one call of compiled-once code. The ride
model is advanced exactly (first-order hold) with the planar accelerations of the step's
start and of Heun's predictor stage.

What is not known at run time is estimated causally: the drive force's lag behind the pedals
is run alongside the trajectory, the ride model's state is the ride model run on the
predicted accelerations and the measured road, and the prediction is shifted so that its
first row is the measured sample. The shift, the measured sample's offset from the model,
has two parts that continue differently. Its slow part, a first-order low-pass of the
offset (``offset_time``), is the model's bias (parameters that differ from the car that
produced the data, what the columns leave out): it is held over the horizon. The rest is what
the model cannot know ahead: a rough road's jolts in the forces and the rotations (the road
columns give the wheels' heights now, not those to come) and a logger's noise. It decays
within ``offset_decay_time``, so that a jolt of one sample is not predicted to last the
horizon, which would make the MPC tilt and move for a force that is already gone.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..constants import G
from ..signals import Sample, Trajectory
from ..vehicle.model import V_DYN, V_KIN, head_motion
from ..vehicle.params import MID_SIZE_CAR, VehicleParams
from ..vehicle.vertical import RideModel

__all__ = ["DRIVER_COLUMNS", "has_driver_inputs", "DriverModel", "VehiclePredictor"]

#: The trajectory columns the vehicle-model predictor needs.
DRIVER_COLUMNS: tuple[str, ...] = ("v_x", "beta", "steer", "throttle", "brake")

#: Planar state: v_x, v_y, r (m/s, m/s, rad/s), drive/brake force F (N), and the previous
#: step's a_x, a_y (m/s^2) for the load transfer.
_NX = 6
#: Per-step outputs of the horizon function: a_x, a_y, yaw rate, yaw acceleration, heave
#: acceleration, roll, pitch, roll rate, pitch rate, roll acceleration, pitch acceleration.
_NOUT = 11


def has_driver_inputs(trajectory: Trajectory) -> bool:
    """Whether ``trajectory`` has every column of :data:`DRIVER_COLUMNS`.

    Parameters
    ----------
    trajectory : Trajectory
    """
    return all(getattr(trajectory, c, None) is not None for c in DRIVER_COLUMNS)


@dataclass(frozen=True)
class DriverModel:
    """How the driver's inputs continue over the horizon.

    Attributes
    ----------
    steer_rate_time : float
        s (default 3.0); 0: the road-wheel angle is held. Positive: the angle goes on at its
        current rate (the difference of the last two samples), the rate decaying as
        ``exp(-t / T)``: a steering movement that has begun goes on, and the angle moves by
        at most the rate times ``T``. The horizon's far part is faded into the held-preview
        blend anyway (:data:`mpc_cueing.preview.VEHICLE_TRUST_TIME`), so what this time sets
        is mostly the first second; the longer, the better the MPC did on the lane change,
        the slalom and the step steer (``benchmarks/README.md``, "Prediction").
    pedal_rate_time : float
        s; the same for the pedals (0: held).
    """

    steer_rate_time: float = 3.0
    pedal_rate_time: float = 0.0

    def __post_init__(self) -> None:
        for key in ("steer_rate_time", "pedal_rate_time"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"DriverModel.{key}: expected a number of seconds >= 0, "
                                 f"got {v!r}")

    def extend(self, now: float, rate: float, t: np.ndarray, time: float) -> np.ndarray:
        """An input's values over the horizon.

        Parameters
        ----------
        now : float
            Its current value.
        rate : float
            Its current rate, per s.
        t : ndarray
            Horizon times, s from now.
        time : float
            The rate's decay time, s (0: the value is held).
        """
        if time <= 0.0 or rate == 0.0:
            return np.full(t.shape, now)
        return now + rate * time * (1.0 - np.exp(-t / time))


#: CasADi's just-in-time compilation of the model step (the C compiler of the machine); the
#: virtual machine runs the step several times slower.
_JIT: dict[str, Any] = {"jit": True, "compiler": "shell", "jit_name": "mpc_cueing_vehicle",
                        "jit_temp_suffix": True, "jit_cleanup": False,
                        "jit_options": {"flags": ["-O2"], "verbose": False, "cleanup": False}}


def _build_horizon(params: VehicleParams, h: float, n: int, jit: bool = True) -> Any:
    """The CasADi function ``(x0 (20): planar state and ride state, inputs (3, n): road-wheel
    angle, throttle, brake, road (4)) -> (states (20, n) after each step, outputs (11, n) at
    each step's start)`` of ``n`` Heun steps of ``h`` s."""
    p = params
    m, iz = p.mass, p.yaw_inertia
    lf, lr = p.l_f, p.l_r
    wb = lf + lr
    tf2, tr2 = 0.5 * p.track_front, 0.5 * p.track_rear
    kf_share = p.roll_stiffness_share_front
    lt_f = m * p.h_cg * kf_share / p.track_front
    lt_r = m * p.h_cg * (1.0 - kf_share) / p.track_rear
    fzf0 = m * G * lr / wb
    fzr0 = m * G * lf / wb
    lt_x = m * p.h_cg / wb
    tyf, tyr = p.tyre_front, p.tyre_rear
    bal = p.brake_balance_front
    fwd = p.front_wheel_drive
    c_aero = 0.5 * p.air_density * p.drag_coefficient * p.frontal_area
    f_roll = p.rolling_resistance * m * G
    tau_f = p.force_time_constant
    f_drive, p_drive, f_brake = p.max_drive_force, p.max_drive_power, p.max_brake_force

    def wheel(fz: Any, tyre: Any) -> tuple[Any, Any]:
        fz = ca.fmax(fz, 50.0)
        mu = tyre.mu0 * (1.0 - tyre.mu_load_sens * (fz / tyre.fz0 - 1.0))
        mu = ca.fmin(ca.fmax(mu, 0.5 * tyre.mu0), 1.5 * tyre.mu0)
        d = mu * fz
        return d, tyre.c_max * ca.sin(2.0 * ca.atan(fz / tyre.fz_c)) / (tyre.shape_c * d)

    def resist(vx: Any) -> Any:
        return c_aero * vx * vx + f_roll * ca.fmin(vx / 0.5, 1.0)

    def lateral(d: Any, b: Any, x: Any, alpha: Any, tyre: Any) -> Any:
        q = b * alpha
        return d * ca.sqrt(ca.fmax(0.0, 1.0 - (x / d) ** 2)) * ca.sin(
            tyre.shape_c * ca.atan(q - tyre.curvature_e * (q - ca.atan(q))))

    def deriv(vx: Any, vy: Any, r: Any, dl: Any, fx: Any, c: tuple[Any, ...]) -> tuple[Any, ...]:
        d_fl, b_fl, d_fr, b_fr, d_rl, b_rl, d_rr, b_rr, bal_r, w_dyn = c
        vxe = ca.fmax(vx, 1.0)
        af = dl - ca.atan((vy + lf * r) / vxe)
        ar = -ca.atan((vy - lr * r) / vxe)
        drive = fx >= 0.0
        xf = ca.if_else(drive, 0.5 * fx if fwd else 0.0, 0.5 * (1.0 - bal_r) * fx)
        xr = ca.if_else(drive, 0.0 if fwd else 0.5 * fx, 0.5 * bal_r * fx)
        x_fl = ca.fmin(ca.fmax(xf, -d_fl), d_fl)
        x_fr = ca.fmin(ca.fmax(xf, -d_fr), d_fr)
        x_rl = ca.fmin(ca.fmax(xr, -d_rl), d_rl)
        x_rr = ca.fmin(ca.fmax(xr, -d_rr), d_rr)
        y_fl = lateral(d_fl, b_fl, x_fl, af, tyf)
        y_fr = lateral(d_fr, b_fr, x_fr, af, tyf)
        y_rl = lateral(d_rl, b_rl, x_rl, ar, tyr)
        y_rr = lateral(d_rr, b_rr, x_rr, ar, tyr)
        cd, sd = ca.cos(dl), ca.sin(dl)
        xfa, yfa = x_fl + x_fr, y_fl + y_fr
        ffx = xfa * cd - yfa * sd
        ffy = xfa * sd + yfa * cd
        fxt = ffx + x_rl + x_rr - resist(vx)
        fyt = ffy + y_rl + y_rr
        mz = (lf * ffy - lr * (y_rl + y_rr)
              + tf2 * ((x_fr - x_fl) * cd - (y_fr - y_fl) * sd) + tr2 * (x_rr - x_rl))
        dvx = fxt / m + r * vy
        dvx = w_dyn * dvx + (1.0 - w_dyn) * (xfa * cd + x_rl + x_rr - resist(vx)) / m
        return dvx, fyt / m - r * vx, mz / iz, fxt, fyt

    ride = RideModel.from_params(p)
    A, B = ride.state_space()
    phi, b_now, b_next = _foh(A, B, h)

    x = ca.SX.sym("x", _NX)
    z = ca.SX.sym("z", 14)
    u = ca.SX.sym("u", 3)
    road = ca.SX.sym("road", 4)
    vx, vy, r, F, ax_prev, ay_prev = (x[i] for i in range(_NX))
    dl, thr, brk = u[0], u[1], u[2]
    f_max = ca.fmin(f_drive, p_drive / ca.fmax(vx, 1.0))
    f_cmd = ca.fmin(ca.fmax(thr * f_max - brk * f_brake, -f_brake), f_max)
    dfx = lt_x * ax_prev
    dyf, dyr = lt_f * ay_prev, lt_r * ay_prev
    fz_rl = 0.5 * (fzr0 + dfx) - dyr
    fz_rr = 0.5 * (fzr0 + dfx) + dyr
    d_fl, b_fl = wheel(0.5 * (fzf0 - dfx) - dyf, tyf)
    d_fr, b_fr = wheel(0.5 * (fzf0 - dfx) + dyf, tyf)
    d_rl, b_rl = wheel(fz_rl, tyr)
    d_rr, b_rr = wheel(fz_rr, tyr)
    bal_r = ca.fmin(1.0 - bal, 0.95 * (fz_rl + fz_rr) / (fzf0 + fzr0))
    w_dyn = ca.fmin(ca.fmax((vx - V_KIN) / (V_DYN - V_KIN), 0.0), 1.0)
    coef = (d_fl, b_fl, d_fr, b_fr, d_rl, b_rl, d_rr, b_rr, bal_r, w_dyn)
    a1, b1, c1, fxt1, fyt1 = deriv(vx, vy, r, dl, F, coef)
    df1 = (f_cmd - F) / tau_f
    vx2, vy2, r2, F2 = vx + h * a1, vy + h * b1, r + h * c1, F + h * df1
    a2, b2, c2, fxt2, fyt2 = deriv(ca.fmax(vx2, 0.0), vy2, r2, dl, F2, coef)
    df2 = (f_cmd - F2) / tau_f
    vxn = ca.fmax(vx + 0.5 * h * (a1 + a2), 0.0)
    vyn = vy + 0.5 * h * (b1 + b2)
    rn = r + 0.5 * h * (c1 + c2)
    Fn = F + 0.5 * h * (df1 + df2)
    stopped = ca.logic_and(vxn <= 0.0, fxt1 < 0.0)
    axn = ca.if_else(stopped, 0.0, fxt1 / m)
    ayn = fyt1 / m
    # the low-speed kinematic blend after the step (as the vehicle model does)
    w2 = ca.fmin(ca.fmax((vxn - V_KIN) / (V_DYN - V_KIN), 0.0), 1.0)
    r_kin = vxn * ca.tan(dl) / wb
    kin = w_dyn < 1.0
    vyn = ca.if_else(kin, w2 * vyn + (1.0 - w2) * lr * r_kin, vyn)
    rn = ca.if_else(kin, w2 * rn + (1.0 - w2) * r_kin, rn)
    ayn = ca.if_else(kin, w2 * ayn + (1.0 - w2) * vxn * r_kin, ayn)
    # the planar accelerations now and at Heun's predictor stage drive the ride model
    ax_k = ca.if_else(w_dyn < 1.0, a1 - r * vy, fxt1 / m)
    ay_k = ca.if_else(w_dyn < 1.0, b1 + r * vx, fyt1 / m)
    # (the road is held over the horizon: its columns of the two input matrices add up)
    zn = (_dm(phi) @ z + _dm(b_now[:, :4] + b_next[:, :4]) @ road
          + _dm(b_now[:, 4:]) @ ca.vertcat(ax_k, ay_k)
          + _dm(b_next[:, 4:]) @ ca.vertcat(fxt2 / m, fyt2 / m))
    # heave, roll and pitch accelerations: rows of the continuous model
    qdd = (_dm(A[7:10]) @ z + _dm(B[7:10, :4]) @ road
           + _dm(B[7:10, 4:]) @ ca.vertcat(ax_k, ay_k))
    out = ca.vertcat(ax_k, ay_k, r, c1, qdd[0], z[1], z[2], z[8], z[9], qdd[1], qdd[2])
    xz = ca.vertcat(x, z)
    xzn = ca.vertcat(vxn, vyn, rn, Fn, axn, ayn, zn)
    step = ca.Function("step", [xz, u, road], [xzn, out])
    if jit:
        # the generated C file and the library in a folder of their own, removed once loaded
        folder = tempfile.mkdtemp(prefix="mpc_cueing_jit_")
        opts = dict(_JIT, jit_options=dict(_JIT["jit_options"], directory=folder))
        try:
            step = ca.Function("step_jit", step.sx_in(), step.call(step.sx_in()), opts)
        except Exception:  # noqa: BLE001 - no working C compiler: the virtual machine runs it
            pass
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    return step.mapaccum("horizon", n)


def _dm(a: np.ndarray) -> Any:
    """A constant matrix for CasADi without its exact zeros (fewer instructions)."""
    a = np.where(np.abs(a) > 0.0, a, 0.0)
    return ca.DM(ca.sparsify(ca.DM(a)))


def _foh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order-hold discretisation: ``x+ = phi x + b_now u + b_next u+``."""
    n, mm = A.shape[0], B.shape[1]
    big = np.zeros((n + 2 * mm, n + 2 * mm))
    big[:n, :n] = A * h
    big[:n, n:n + mm] = B * h
    big[n:n + mm, n + mm:] = np.eye(mm)
    e = expm(big)
    phi, g0, g1 = e[:n, :n], e[:n, n:n + mm], e[:n, n + mm:]
    return phi, g0 - g1, g1


class VehiclePredictor:
    """Predicts the six head channels over the horizon from the vehicle's state and the
    driver's inputs (module docstring).

    Call :meth:`predict` once per control step, in order, with every sample: it keeps the
    estimates (drive-force lag, ride state) that a step needs from the steps before.

    Parameters
    ----------
    dt : float
        Control step, s.
    n : int
        Rows of a prediction (row 0 is the current sample).
    params : VehicleParams
        The car the predictor assumes (default the scenario library's).
    stride : int
        Control steps per model step (default 2: the model is integrated at ``stride * dt``
        and its rows interpolated linearly in between; 1: every control step).
    driver : DriverModel, optional
        How the inputs continue (default: ``DriverModel()``, the steering's movement goes
        on, the pedals are held).
    offset_time : float
        Time constant of the low-pass that takes the held part (the model's bias) out of the
        measured sample's offset from the model, s (default 0.3; module docstring). 0: the
        whole offset is held over the horizon. Short enough to follow a bias that changes
        with the manoeuvre (a pedal step: ``tests/test_predictors.py``), long against a
        road's jolts.
    offset_decay_time : float
        Time constant in which the rest of the offset decays over the horizon, s (default
        0.03). On ``rpz-3dof``'s bumpy road, where the offset held whole made the MPC worse
        than the classical, the shorter this time the better the run
        (``benchmarks/README.md``, "Prediction").
    """

    def __init__(self, dt: float, n: int, params: VehicleParams = MID_SIZE_CAR,
                 stride: int = 2, driver: DriverModel | None = None,
                 offset_time: float = 0.3, offset_decay_time: float = 0.03) -> None:
        if not (dt > 0 and n >= 1 and stride >= 1):
            raise ValueError(f"VehiclePredictor: expected dt > 0, n >= 1 and stride >= 1, got "
                             f"dt = {dt!r}, n = {n!r}, stride = {stride!r}")
        for key, v in (("offset_time", offset_time), ("offset_decay_time", offset_decay_time)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"VehiclePredictor: {key} expected a number of seconds >= 0, "
                                 f"got {v!r}")
        self.dt, self.n, self.params, self.stride = float(dt), int(n), params, int(stride)
        self.driver = driver or DriverModel()
        self.offset_time, self.offset_decay_time = float(offset_time), float(offset_decay_time)
        self.h = self.dt * self.stride
        self.n_model = -(-(self.n - 1) // self.stride) + 1
        self._horizon = _build_horizon(params, self.h, self.n_model)
        ride = RideModel.from_params(params)
        self._ride = ride
        A, B = ride.state_space()
        self._phi, self._b_now, self._b_next = _foh(A, B, self.dt)
        self._t_model = self.h * np.arange(self.n_model)
        self._t_rows = self.dt * np.arange(self.n)
        # the low-pass's gain per step (1: no low-pass, the offset is held whole) and how
        # the rest of the offset continues over the rows (column vector)
        self._off_gain = 1.0 - math.exp(-self.dt / offset_time) if offset_time > 0 else 1.0
        t_rows = self._t_rows[:, None]
        self._off_decay = (np.exp(-t_rows / offset_decay_time) if offset_decay_time > 0
                           else (t_rows == 0.0).astype(float))
        self.reset()

    def reset(self) -> None:
        """Forget the estimates (a new run)."""
        self._k = 0
        self._F = 0.0
        self._a_prev = np.zeros(2)
        self._z: np.ndarray | None = None
        self._u_prev: np.ndarray | None = None
        self._last: dict[str, float] | None = None
        self._offset_lp: np.ndarray | None = None
        self.last_outputs: np.ndarray | None = None

    # ------------------------------------------------------------------ state
    def _inputs(self, sample: Sample) -> tuple[float, float, float, float, float, float,
                                                np.ndarray]:
        e = sample.extras
        missing = [c for c in DRIVER_COLUMNS if c not in e]
        if missing:
            raise KeyError(f"vehicle predictor: the sample has no {', '.join(missing)} "
                           f"(expected the columns {', '.join(DRIVER_COLUMNS)})")
        vx = max(float(e["v_x"]), 0.0)
        vy = vx * math.tan(float(e["beta"]))
        att = np.asarray(e.get("attitude", np.zeros(3)), dtype=float)
        phi, theta = float(att[0]), float(att[1])
        w = sample.omega
        # body rates -> yaw (Euler) rate: omega_y sin(phi) + omega_z cos(phi) = psi' cos(theta)
        r = (float(w[1]) * math.sin(phi) + float(w[2]) * math.cos(phi)) / math.cos(theta)
        road = np.asarray(e.get("road", np.zeros(4)), dtype=float)
        return vx, vy, r, float(e["steer"]), float(e["throttle"]), float(e["brake"]), road

    def _force_command(self, vx: float, thr: float, brk: float) -> float:
        p = self.params
        f_max = min(p.max_drive_force, p.max_drive_power / max(vx, 1.0))
        return min(max(thr * f_max - brk * p.max_brake_force, -p.max_brake_force), f_max)

    def predict(self, sample: Sample) -> np.ndarray:
        """The predicted reference rows ``k .. k + n - 1``, shape (n, 6), row 0 the sample.

        Parameters
        ----------
        sample : Sample
            The current sample, with the extras of :data:`DRIVER_COLUMNS` (and ``attitude``
            and ``road`` when the trajectory has them).
        """
        vx, vy, r, steer, thr, brk, road = self._inputs(sample)
        tau = self.params.force_time_constant
        f_cmd = self._force_command(vx, thr, brk)
        if self._k == 0:
            self._F = f_cmd
        else:
            # the drive force's lag behind the pedals, run alongside (exact for a held command)
            self._F = f_cmd + (self._F - f_cmd) * math.exp(-self.dt / tau)
        last = self._last
        d = self.driver
        tm = self._t_model
        if last is None:
            delta = np.full(tm.shape, steer)
            thr_s, brk_s = np.full(tm.shape, thr), np.full(tm.shape, brk)
        else:
            delta = d.extend(steer, (steer - last["steer"]) / self.dt, tm, d.steer_rate_time)
            thr_s = d.extend(thr, (thr - last["throttle"]) / self.dt, tm, d.pedal_rate_time)
            brk_s = d.extend(brk, (brk - last["brake"]) / self.dt, tm, d.pedal_rate_time)
        self._last = {"steer": steer, "throttle": thr, "brake": brk}
        x0 = np.array([vx, vy, r, self._F, self._a_prev[0], self._a_prev[1]])
        if self._z is None:
            # first sample: the loads at this step's accelerations, the ride in equilibrium
            out0 = self._first_outputs(x0, delta, thr_s, brk_s, road)
            x0[4:6] = out0[:2]
            self._z = self._ride.equilibrium(np.concatenate([road, out0[:2]]))
        u = np.vstack([np.clip(delta, -self.params.max_steer, self.params.max_steer),
                       np.clip(thr_s, 0.0, 1.0), np.clip(brk_s, 0.0, 1.0)])
        xz0 = np.concatenate([x0, self._z])
        res = self._horizon(xz0, u, road)
        out = np.asarray(res[1])  # (11, n_model)
        self.last_outputs = out
        # advance the estimates by one control step with this step's accelerations
        a_now = out[:2, 0]
        u_now = np.concatenate([road, a_now])
        if self._u_prev is not None:
            self._z = self._phi @ self._z + self._b_now @ self._u_prev + self._b_next @ u_now
        self._u_prev = u_now
        self._a_prev = a_now.copy()
        self._k += 1
        rows = self._head(out)
        if self.stride > 1:
            rows = np.column_stack([np.interp(self._t_rows, tm, rows[:, j]) for j in range(6)])
        else:
            rows = rows[:self.n]
        # the measured sample is the truth now: the offset's slow part is held, the rest
        # decays (module docstring)
        offset = sample.reference - rows[0]
        lp = self._offset_lp
        lp = offset.copy() if lp is None else lp + self._off_gain * (offset - lp)
        self._offset_lp = lp
        # (in place: rows is this call's own array)
        rows += lp
        rows += self._off_decay * (offset - lp)
        rows[0] = sample.reference  # (exactly: the sums above may round in their last bit)
        return rows

    def _first_outputs(self, x0: np.ndarray, delta: np.ndarray, thr: np.ndarray,
                       brk: np.ndarray, road: np.ndarray) -> np.ndarray:
        z = self._ride.equilibrium(np.concatenate([road, np.zeros(2)]))
        x = x0.copy()
        for _ in range(3):
            u = np.vstack([delta, thr, brk])
            out = np.asarray(self._horizon(np.concatenate([x, z]), u, road)[1])[:, 0]
            x[4:6] = out[:2]
        return out

    def _head(self, out: np.ndarray) -> np.ndarray:
        """Head channels (n_model, 6) of the model's outputs (11, n_model)."""
        a_h = np.column_stack([out[0], out[1], out[4]])
        f, omega = head_motion(a_h, out[5], out[6], out[7], out[8], out[2], out[9], out[10],
                               out[3], self.params.head_position)
        return np.hstack([f, omega])
