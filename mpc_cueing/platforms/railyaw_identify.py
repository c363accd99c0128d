"""Identification of the rail-yaw platform's dynamics from a log (seeds/002, section IV.C).

The paper identifies its RP manipulator (``platforms/railyaw.py``: yaw turret ``q1``, rail
``q2``) by driving it with position profiles and fitting the Lagrange model by least squares:
steps for the dry friction, ramps (constant speeds) for the viscous friction, a chirp for the
inertial parameters, the model being linear in them (its eq. 18-19). Here:

* :func:`excitation` generates those profiles (steps, ramps at several speeds, a chirp on both
  joints at once, so that the coupling terms are excited), within the platform's limits;
* :func:`simulate_log` plays a profile on a simulated platform of known parameters (a
  computed-torque drive with a *nominal* model, torque limits, encoder and torque noise, a
  jittered sample clock): the data the tests and the paper's reproduction identify from;
* :func:`identify_rail_yaw` fits the parameters to a log of motor torques and measured joint
  positions: the positions are smoothed and differentiated by a smoothing spline (which takes
  the jittered time stamps as they are), and the inverse-dynamics equations of both joints,
  linear in the parameter vector ``theta``, are solved by :func:`scipy.optimize.least_squares`
  (bounded, with a robust loss; each joint's equation weighted by its residual scale).

The parameter vector (the paper's eq. 18, extended to a cabin centre of mass off the rail):

    theta = (J0, m2 x_G2, m2, m2 y_G2, K_d1, K_v1, K_d2, K_v2),
    J0 = m1 (x_G1^2 + y_G1^2) + I1zz + I2zz + m2 (x_G2^2 + y_G2^2)

(the turret's yaw inertia with the cabin at ``q2 = 0``). ``m1``, ``x_G1^2 + y_G1^2`` and the
inertias enter the dynamics only through ``J0``: no experiment on this platform separates them,
so :class:`IdentificationResult` keeps the prior's ``m1`` and ``r_g1_sq`` and puts the rest of
``J0`` into ``inertia_zz`` (the paper's table gives them apart; they came from elsewhere).

Log file (CSV, header required, one row per sample; extra columns ignored):

    t, yaw, x, torque_yaw, torque_rail

in s, rad (turret angle ``q1``), m (rail travel ``q2``) and N m (*motor* torques; the joint
efforts are the reduction ratios times these, seeds/002 eq. 14). Joint efforts may be given
instead as ``effort_yaw`` (N m) and ``effort_rail`` (N).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .base import PlatformError
from .railyaw import RailYawDynamics, RailYawParameters, RailYawPlatform

__all__ = ["Excitation", "IdentificationLog", "IdentificationResult", "THETA_NAMES",
           "excitation", "simulate_log", "read_log", "write_log", "identify_rail_yaw",
           "regressor", "theta_of", "add_cli"]

#: Names of the identified parameter vector (see the module docstring).
THETA_NAMES = ("J0", "m2_x_g2", "m2", "m2_y_g2", "yaw_dry_friction", "yaw_viscous_friction",
               "rail_dry_friction", "rail_viscous_friction")
_UNITS = ("kg m^2", "kg m", "kg", "kg m", "N m", "N m s/rad", "N", "N s/m")


# ---------------------------------------------------------------------- excitation
@dataclass(frozen=True)
class Excitation:
    """A joint position profile (the paper's joint order: yaw, rail).

    Attributes
    ----------
    t : ndarray (N,)
        s, uniform.
    q : ndarray (N, 2)
        rad and m.
    qd, qdd : ndarray (N, 2)
        Its first and second derivatives.
    phase : ndarray (N,) of str
        ``steps``, ``ramps`` or ``chirp``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    phase: np.ndarray


def _blend(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic 0 -> 1 over s in [0, 1] with zero end velocity and acceleration."""
    s = np.clip(s, 0.0, 1.0)
    return (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5, 30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4,
            60 * s - 180 * s ** 2 + 120 * s ** 3)


def _moves(points: list[tuple[float, float]], dt: float) -> tuple[np.ndarray, ...]:
    """Piecewise profile through ``(duration s, target)`` moves, each a quintic blend from the
    previous target (a hold when the target repeats): position, velocity, acceleration."""
    q, qd, qdd = [], [], []
    prev = 0.0
    for dur, target in points:
        n = max(1, int(round(dur / dt)))
        s = (np.arange(1, n + 1)) / n
        p, v, a = _blend(s)
        d = target - prev
        q.append(prev + d * p)
        qd.append(d * v / dur)
        qdd.append(d * a / dur ** 2)
        prev = target
    return np.concatenate(q), np.concatenate(qd), np.concatenate(qdd)


def _ramps(half: float, speeds: list[float], accel: float, dt: float) -> tuple[np.ndarray, ...]:
    """Constant-speed sweeps between ``-half`` and ``+half`` at each speed (there and back),
    with blends of acceleration ``accel`` at the ends; starts and ends at 0."""
    pos = 0.0
    out_q, out_v, out_a = [np.zeros(0)], [np.zeros(0)], [np.zeros(0)]
    for v in speeds:
        for target in (-half, half, 0.0):
            dist = abs(target - pos)
            if dist == 0:
                continue
            # trapezoid: accelerate, cruise at v, brake
            ta = v / accel
            if accel * ta * ta >= dist:
                ta = math.sqrt(dist / accel)
                vv = accel * ta
                tc = 0.0
            else:
                vv, tc = v, (dist - accel * ta * ta) / v
            sgn = math.copysign(1.0, target - pos)
            total = 2 * ta + tc
            n = max(1, int(round(total / dt)))
            tt = np.arange(1, n + 1) * (total / n)
            a = np.where(tt < ta, accel, np.where(tt < ta + tc, 0.0, -accel))
            v_ = np.where(tt < ta, accel * tt, np.where(tt < ta + tc, vv,
                                                          vv - accel * (tt - ta - tc)))
            p_ = np.where(tt < ta, 0.5 * accel * tt ** 2,
                          np.where(tt < ta + tc, 0.5 * accel * ta ** 2 + vv * (tt - ta),
                                   dist - 0.5 * accel * np.maximum(total - tt, 0) ** 2))
            out_q.append(pos + sgn * p_)
            out_v.append(sgn * np.maximum(v_, 0.0))
            out_a.append(sgn * a)
            pos = target
    return np.concatenate(out_q), np.concatenate(out_v), np.concatenate(out_a)


def excitation(platform: RailYawPlatform | None = None, dt: float = 0.01, *,
               chirp_duration: float = 40.0, f0: float = 0.1, f1: float = 2.0,
               use: float = 0.8, quick: bool = False) -> Excitation:
    """The paper's identification profiles, one after the other: steps, ramps, chirp.

    * ``steps``: position steps of each joint in turn (quintic, 0.5 s, held 1.5 s) to
      +-25 % and +-50 % of the range: breakaway and the dry friction;
    * ``ramps``: constant-speed sweeps of each joint over half its range at 10 %, 20 %, 40 %
      and 70 % of its speed limit (there and back): the viscous against the dry friction;
    * ``chirp``: both joints at once, ``q_i = A_i(f) sin(phase_i)`` with the frequency rising
      exponentially from ``f0`` to ``f1`` Hz (the rail's from ``1.3 f0`` on: the two are not
      in phase, so the coupling terms are excited), the amplitude the largest the position,
      velocity and acceleration limits allow at each frequency (times ``use``), and the rail
      offset by a slow sweep so the yaw inertia is seen at several rail positions.

    Parameters
    ----------
    platform : RailYawPlatform, optional
        Whose limits the profile respects (default: the ``rail-yaw-2dof`` preset).
    dt : float
        Sample time of the profile, s.
    chirp_duration : float
        s.
    f0, f1 : float
        Chirp start and end frequencies, Hz.
    use : float
        Fraction of each limit used, in (0, 1].
    quick : bool
        Fewer steps and speeds and a chirp of a quarter of the duration (tests).
    """
    if platform is None:
        from . import load_platform
        platform = load_platform("rail-yaw-2dof")  # type: ignore[assignment]
    assert isinstance(platform, RailYawPlatform)
    if not (0 < use <= 1) or not (0 < f0 < f1) or chirp_duration <= 0 or dt <= 0:
        raise ValueError("excitation: need 0 < use <= 1, 0 < f0 < f1, chirp_duration > 0, "
                         "dt > 0")
    lim = platform.limits
    half = np.array([min(-lim.position[5, 0], lim.position[5, 1]),
                     min(-lim.position[0, 0], lim.position[0, 1])]) * use
    vmax = np.array([lim.velocity[5], lim.velocity[0]]) * use
    amax = np.array([lim.acceleration[5], lim.acceleration[0]]) * use
    segments: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
    levels = (0.5, -0.5) if quick else (0.25, 0.5, -0.25, -0.5)
    for j in range(2):
        moves: list[tuple[float, float]] = []
        prev = 0.0
        for lv in (*levels, 0.0):
            d = abs(lv * half[j] - prev)
            # quintic: peak speed 1.875 d / T, peak acceleration 5.774 d / T^2
            dur = max(0.5, 1.875 * d / vmax[j], math.sqrt(5.774 * d / amax[j]))
            moves += [(dur, lv * half[j]), (1.5, lv * half[j])]
            prev = lv * half[j]
        q, v, a = _moves(moves, dt)
        segments.append(("steps", *_place(j, q, v, a)))
    speeds = (0.2, 0.6) if quick else (0.1, 0.2, 0.4, 0.7)
    for j in range(2):
        q, v, a = _ramps(0.5 * half[j] / use, [s * vmax[j] for s in speeds], 0.5 * amax[j], dt)
        segments.append(("ramps", *_place(j, q, v, a)))
    dur = chirp_duration / (4.0 if quick else 1.0)
    n = int(round(dur / dt))
    tt = np.arange(n) * dt
    qc, vc, ac = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    for j, (fa, fb) in enumerate(((f0, f1), (1.3 * f0, f1))):
        k = math.log(fb / fa) / dur
        freq = fa * np.exp(k * tt)
        phase = 2 * math.pi * fa * (np.exp(k * tt) - 1) / k
        w = 2 * math.pi * freq
        room = half[j] * (0.5 if j == 1 else 1.0)  # the rail keeps room for its offset sweep
        amp = np.minimum.reduce([np.full(n, room), vmax[j] / w * 0.7, amax[j] / w ** 2 * 0.7])
        # fade in and out over 2 s so the profile starts and ends at rest
        fade = _blend(np.minimum(tt, dur - tt) / min(2.0, dur / 4))[0]
        qc[:, j] = amp * fade * np.sin(phase)
    offset = 0.4 * half[1] * np.sin(2 * math.pi * tt / dur) ** 2 * np.sign(
        np.sin(2 * math.pi * tt / dur))
    qc[:, 1] += offset
    vc = np.gradient(qc, dt, axis=0)
    ac = np.gradient(vc, dt, axis=0)
    segments.append(("chirp", qc, vc, ac))
    q = np.vstack([s[1] for s in segments])
    qd = np.vstack([s[2] for s in segments])
    qdd = np.vstack([s[3] for s in segments])
    phase_names = np.concatenate([np.full(s[1].shape[0], s[0]) for s in segments])
    t = np.arange(q.shape[0]) * dt
    return Excitation(t, q, qd, qdd, phase_names)


def _place(j: int, q: np.ndarray, v: np.ndarray, a: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = [np.zeros((q.shape[0], 2)) for _ in range(3)]
    for o, x in zip(out, (q, v, a), strict=True):
        o[:, j] = x
    return out[0], out[1], out[2]


# ---------------------------------------------------------------------- logs
@dataclass
class IdentificationLog:
    """Commands and measured motion of the rail-yaw platform.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times, s (strictly increasing; need not be uniform).
    q : ndarray (N, 2)
        Measured joint positions (yaw rad, rail m).
    effort : ndarray (N, 2)
        Joint efforts (yaw N m, rail N) applied from each sample to the next.
    source : str
        Where the log came from (file name), for messages.
    truth : dict, optional
        For a simulated log: the true ``q``, ``qd``, ``qdd`` (N, 2) at the sample times.
    """

    t: np.ndarray
    q: np.ndarray
    effort: np.ndarray
    source: str = "<log>"
    truth: dict[str, np.ndarray] | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.q = np.asarray(self.q, dtype=float).reshape(-1, 2)
        self.effort = np.asarray(self.effort, dtype=float).reshape(-1, 2)
        n = self.t.shape[0]
        if self.q.shape[0] != n or self.effort.shape[0] != n:
            raise PlatformError(f"{self.source}: t, q and effort need the same number of rows")
        if n < 50:
            raise PlatformError(f"{self.source}: {n} samples; identification needs at least 50")
        for name, arr in (("t", self.t), ("q", self.q), ("effort", self.effort)):
            if not np.all(np.isfinite(arr)):
                raise PlatformError(f"{self.source}: column {name!r} has a non-finite value")
        bad = np.flatnonzero(np.diff(self.t) <= 0)
        if bad.size:
            raise PlatformError(f"{self.source}: column 't' must be strictly increasing (row "
                                f"{int(bad[0]) + 2} is not after the one before)")


_REQUIRED = ("t", "yaw", "x")


def read_log(path: str | os.PathLike[str],
             params: RailYawParameters | None = None) -> IdentificationLog:
    """Read a log CSV (module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.
    params : RailYawParameters, optional
        Whose reduction ratios turn motor torques into joint efforts (default: the paper's).

    Raises
    ------
    PlatformError
        A missing column, a cell that is not a finite number, time not increasing, too few
        rows; the message names the file, the row and the column.
    """
    p = Path(path)
    params = params or RailYawParameters()
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise PlatformError(f"{p}: empty file; expected a header t,yaw,x,torque_yaw,"
                                "torque_rail") from None
        rows = [r for r in reader if r and any(c.strip() for c in r)]
    idx = {h: i for i, h in enumerate(header)}
    for c in _REQUIRED:
        if c not in idx:
            raise PlatformError(f"{p}: missing column {c!r} (the header needs t, yaw, x and "
                                "torque_yaw, torque_rail or effort_yaw, effort_rail)")
    if "torque_yaw" in idx and "torque_rail" in idx:
        cols, scale = ("torque_yaw", "torque_rail"), np.array([params.yaw_reduction,
                                                              params.rail_reduction])
    elif "effort_yaw" in idx and "effort_rail" in idx:
        cols, scale = ("effort_yaw", "effort_rail"), np.ones(2)
    else:
        raise PlatformError(f"{p}: missing columns 'torque_yaw' and 'torque_rail' (motor "
                            "torques, N m) or 'effort_yaw' and 'effort_rail' (joint efforts)")
    names = _REQUIRED + cols
    data = np.empty((len(rows), len(names)))
    for k, r in enumerate(rows):
        for j, c in enumerate(names):
            try:
                data[k, j] = float(r[idx[c]])
            except (ValueError, IndexError):
                cell = r[idx[c]] if idx[c] < len(r) else "<missing>"
                raise PlatformError(f"{p}: row {k + 2}, column {c!r}: expected a number, got "
                                    f"{cell!r}") from None
            if not math.isfinite(data[k, j]):
                raise PlatformError(f"{p}: row {k + 2}, column {c!r}: not finite")
    return IdentificationLog(data[:, 0], data[:, [1, 2]], data[:, 3:5] * scale, str(p))


def write_log(log: IdentificationLog, path: str | os.PathLike[str],
              params: RailYawParameters | None = None) -> None:
    """Write ``log`` as CSV with motor torques (the efforts over the reduction ratios).

    Parameters
    ----------
    log : IdentificationLog
    path : str or os.PathLike
        Written through a temporary file (nothing is left on failure).
    params : RailYawParameters, optional
        Reduction ratios (default: the paper's).
    """
    from ..signals import atomic_write

    params = params or RailYawParameters()
    tm = log.effort / np.array([params.yaw_reduction, params.rail_reduction])

    def write(fh: Any) -> None:
        w = csv.writer(fh)
        w.writerow(["t", "yaw", "x", "torque_yaw", "torque_rail"])
        for k in range(log.t.shape[0]):
            w.writerow([repr(float(log.t[k])), repr(float(log.q[k, 0])),
                        repr(float(log.q[k, 1])), repr(float(tm[k, 0])), repr(float(tm[k, 1]))])

    atomic_write(path, write)


def simulate_log(params: RailYawParameters, profile: Excitation, *,
                 nominal: RailYawParameters | None = None, max_effort: np.ndarray | None = None,
                 bandwidth_hz: float = 4.0, encoder_noise: tuple[float, float] = (2e-5, 1e-5),
                 effort_noise: float = 0.005, jitter: float = 0.1, seed: int = 0,
                 substeps: int = 4) -> IdentificationLog:
    """Play ``profile`` on a simulated platform whose true parameters are ``params``.

    The drive is a computed-torque position loop with the *nominal* model (default: the
    paper's parameters) at a natural frequency of ``bandwidth_hz`` (critically damped), on the
    measured positions and their backward-difference speeds, with efforts clipped to
    ``max_effort`` (default: those of the ``rail-yaw-2dof`` preset). The sample clock jitters:
    each period is ``dt (1 + jitter u)``, u uniform in [-1, 1]; the effort computed at a
    sample is held until the next. The plant (true parameters, smoothed dry friction) is
    integrated by RK4 (``substeps`` per period).

    Parameters
    ----------
    params : RailYawParameters
        The simulated platform's true parameters.
    profile : Excitation
        The reference the drive tracks.
    nominal : RailYawParameters, optional
        The drive's model (default: the paper's parameters).
    max_effort : array_like (2,), optional
        Yaw torque (N m) and rail force (N) limits.
    bandwidth_hz : float
        Position loop natural frequency, Hz.
    encoder_noise : (float, float)
        Standard deviations of the measured yaw (rad) and rail (m) positions.
    effort_noise : float
        Standard deviation of the logged effort, as a fraction of ``max_effort`` (the drive's
        current measurement).
    jitter : float
        Relative half-width of the sample period's uniform jitter.
    seed : int
        Seed of the noise and jitter.
    substeps : int
        RK4 steps of the plant per sample period.

    Returns
    -------
    IdentificationLog
        With ``truth`` (the plant's state at the sample times).
    """
    rng = np.random.default_rng(seed)
    nominal = nominal or RailYawParameters()
    plant = RailYawDynamics(params)
    ctrl = RailYawDynamics(nominal)
    if max_effort is None:
        max_effort = np.array([943.1, 4472.7])
    max_effort = np.asarray(max_effort, float).reshape(2)
    dt = float(profile.t[1] - profile.t[0])
    n = profile.t.shape[0]
    periods = dt * (1 + jitter * rng.uniform(-1, 1, n))
    t = np.concatenate([[0.0], np.cumsum(periods[:-1])])
    qr = np.column_stack([np.interp(t, profile.t, profile.q[:, j]) for j in range(2)])
    vr = np.column_stack([np.interp(t, profile.t, profile.qd[:, j]) for j in range(2)])
    ar = np.column_stack([np.interp(t, profile.t, profile.qdd[:, j]) for j in range(2)])
    w = 2 * math.pi * bandwidth_hz
    kp, kd = w * w, 2 * w
    sigma = np.asarray(encoder_noise, float)
    q, qd = profile.q[0].copy(), np.zeros(2)
    q_meas = np.zeros((n, 2))
    effort = np.zeros((n, 2))
    truth = {k: np.zeros((n, 2)) for k in ("q", "qd", "qdd")}
    prev = None
    for k in range(n):
        qm = q + sigma * rng.standard_normal(2)
        vm = np.zeros(2) if prev is None else (qm - prev) / periods[k - 1]
        prev = qm
        tau = (ctrl.mass_matrix(qm) @ (ar[k] + kd * (vr[k] - vm) + kp * (qr[k] - qm))
               + ctrl.coriolis(qm, vm) + ctrl.friction(vm))
        tau = np.clip(tau, -max_effort, max_effort)
        q_meas[k] = qm
        truth["q"][k], truth["qd"][k] = q, qd
        truth["qdd"][k] = plant.forward(q, qd, tau)
        effort[k] = tau + effort_noise * max_effort * rng.standard_normal(2)
        h = periods[k] / substeps
        for _ in range(substeps):
            q, qd = plant.step(q, qd, tau, h)
    return IdentificationLog(t, q_meas, effort, "<simulated>", truth)


# ---------------------------------------------------------------------- identification
def regressor(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The regressors of the two joints' efforts: ``effort = Y theta`` (:data:`THETA_NAMES`;
    the dry friction enters as ``sign(q')`` in columns 4 and 6).

    Parameters
    ----------
    q, qd, qdd : ndarray (N, 2)
        Joint positions, speeds and accelerations (yaw rad, rail m).

    Returns
    -------
    (ndarray (N, 8), ndarray (N, 8))
        ``Y_yaw`` (N m per parameter unit) and ``Y_rail`` (N).
    """
    q2 = q[:, 1]
    v1, v2 = qd[:, 0], qd[:, 1]
    a1, a2 = qdd[:, 0], qdd[:, 1]
    z = np.zeros_like(q2)
    y1 = np.column_stack([a1, 2 * q2 * a1 + 2 * v1 * v2, q2 ** 2 * a1 + 2 * q2 * v1 * v2,
                          -a2, np.sign(v1), v1, z, z])
    y2 = np.column_stack([z, -v1 ** 2, a2 - q2 * v1 ** 2, -a1, z, z, np.sign(v2), v2])
    return y1, y2


def theta_of(params: RailYawParameters) -> np.ndarray:
    """The parameter vector :data:`THETA_NAMES` of a platform's parameters.

    Parameters
    ----------
    params : RailYawParameters
    """
    p = params
    j0 = p.m1 * p.r_g1_sq + p.inertia_zz + p.m2 * (p.x_g2 ** 2 + p.y_g2 ** 2)
    return np.array([j0, p.m2 * p.x_g2, p.m2, p.m2 * p.y_g2, p.yaw_dry_friction,
                     p.yaw_viscous_friction, p.rail_dry_friction, p.rail_viscous_friction])


@dataclass
class IdentificationResult:
    """What :func:`identify_rail_yaw` found.

    Attributes
    ----------
    theta, stderr : ndarray (8,)
        Identified vector :data:`THETA_NAMES` and its standard errors (from the Jacobian and
        the residual variance of each joint's equation).
    params : RailYawParameters
        The platform parameters (``m1``, ``r_g1_sq``, reductions and the friction smoothing
        from the prior; ``inertia_zz`` takes the rest of ``J0``).
    fit : dict
        Per joint (``yaw``, ``rail``): ``rmse`` of the effort (N m, N), ``nrmse`` (over the
        effort's RMS) and ``r2`` on the samples used.
    samples : int
        Samples used (those with a defined speed sign for the joints' friction).
    extras : dict
        ``inertia_zz_raw`` (before clipping at 0, kg m^2) and the solver's ``cost``.
    """

    theta: np.ndarray
    stderr: np.ndarray
    params: RailYawParameters
    fit: dict[str, dict[str, float]]
    samples: int
    extras: dict[str, Any] = field(default_factory=dict)

    def table(self) -> str:
        """Plain-text table of the identified vector."""
        lines = [f"{'parameter':<24}{'value':>14}{'std err':>12}  unit"]
        for name, v, s, u in zip(THETA_NAMES, self.theta, self.stderr, _UNITS,
                                     strict=True):
            lines.append(f"{name:<24}{v:>14.5g}{s:>12.3g}  {u}")
        for j, f in self.fit.items():
            lines.append(f"fit {j}: rmse {f['rmse']:.4g}, nrmse {f['nrmse']:.4f}, "
                         f"r2 {f['r2']:.5f}")
        return "\n".join(lines)


def _smooth(t: np.ndarray, y: np.ndarray, cutoff_hz: float, at: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from scipy.interpolate import make_smoothing_spline

    # the penalty that puts the spline's half-gain point at cutoff_hz: on samples h apart its
    # transfer function is 1 / (1 + lam h w^4) (scipy's penalty on the sum of squares)
    h = float(np.mean(np.diff(t)))
    lam = 1.0 / (h * (2 * math.pi * cutoff_hz) ** 4)
    spl = make_smoothing_spline(t, y, lam=lam)
    x = t if at is None else at
    return spl(x), spl.derivative(1)(x), spl.derivative(2)(x)


def identify_rail_yaw(log: IdentificationLog, prior: RailYawParameters | None = None, *,
                      min_speed: tuple[float, float] = (5e-3, 5e-3),
                      cutoff_hz: float = 12.0,
                      robust: bool = True, trim: float = 0.5,
                      hold: bool = True) -> IdentificationResult:
    """Fit the rail-yaw dynamics to a log by least squares (the paper's section IV.C).

    Parameters
    ----------
    log : IdentificationLog
        Measured joint positions and the joint efforts applied.
    prior : RailYawParameters, optional
        Supplies what the log cannot separate (``m1``, ``r_g1_sq``, the reductions); default
        the paper's.
    min_speed : (float, float)
        Samples where a joint moves slower than this (rad/s, m/s) leave out that joint's
        equation: near zero speed the dry friction's sign is not known from the data.
    cutoff_hz : float
        Bandwidth of the smoothing spline that differentiates the positions, Hz (its penalty
        is set from it and the mean sample time): above the excitation's content, below the
        encoder noise's.
    robust : bool
        Use the ``soft_l1`` loss (outliers of a real log: a dropped sample, a torque spike).
    trim : float
        Seconds dropped at both ends (the spline's derivatives are least accurate there).
    hold : bool
        The effort of a row is applied until the next row (a drive's command log, the
        default); False: it is the effort at the row's instant.

    Returns
    -------
    IdentificationResult
    """
    from scipy.optimize import least_squares

    prior = prior or RailYawParameters()
    t = log.t
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise ValueError(f"identify_rail_yaw: cutoff_hz must be positive, got {cutoff_hz}")
    # an effort held from one sample to the next acts on the motion at the interval's middle
    # (taken at the sample, it would lag the motion by half a period: a bias of the viscous
    # friction by about -m2 w^2 h / 2)
    h = np.diff(t)
    mid = t + 0.5 * np.append(h, h[-1]) if hold else t
    sm = [_smooth(t, log.q[:, j], cutoff_hz, mid) for j in range(2)]
    q = np.column_stack([s[0] for s in sm])
    qd = np.column_stack([s[1] for s in sm])
    qdd = np.column_stack([s[2] for s in sm])
    # the efforts through the same smoothing (parallel filtering): what the positions' filter
    # removed of the motion (the drive's reaction to encoder noise) goes from the efforts too
    effort = np.column_stack([_smooth(t, log.effort[:, j], cutoff_hz)[0] for j in range(2)])
    keep = (t >= t[0] + trim) & (t <= t[-1] - trim)
    y1, y2 = regressor(q, qd, qdd)
    use1 = keep & (np.abs(qd[:, 0]) >= min_speed[0])
    use2 = keep & (np.abs(qd[:, 1]) >= min_speed[1])
    if use1.sum() < 20 or use2.sum() < 20:
        raise PlatformError(f"{log.source}: too few samples where the joints move "
                            f"(yaw {int(use1.sum())}, rail {int(use2.sum())}, need 20 each): "
                            "the log needs motion of both joints (see excitation())")
    a1, b1 = y1[use1], effort[use1, 0]
    a2, b2 = y2[use2], effort[use2, 1]
    # first an ordinary linear fit, for the scale of each equation's residual
    th0 = np.linalg.lstsq(np.vstack([a1 / _rms(b1), a2 / _rms(b2)]),
                          np.concatenate([b1 / _rms(b1), b2 / _rms(b2)]), rcond=None)[0]
    s1 = max(float(np.std(a1 @ th0 - b1)), 1e-9 * _rms(b1))
    s2 = max(float(np.std(a2 @ th0 - b2)), 1e-9 * _rms(b2))
    a = np.vstack([a1 / s1, a2 / s2])
    b = np.concatenate([b1 / s1, b2 / s2])
    lo = np.array([0.0, -np.inf, 0.0, -np.inf, 0.0, 0.0, 0.0, 0.0])
    x0 = np.clip(th0, lo + 1e-9, np.inf)
    res = least_squares(lambda th: a @ th - b, x0, jac=lambda th: a, bounds=(lo, np.inf),
                        loss="soft_l1" if robust else "linear", f_scale=2.0, method="trf")
    th = res.x
    dof = max(1, b.size - th.size)
    cov = np.linalg.pinv(a.T @ a) * float(np.sum((a @ th - b) ** 2)) / dof
    stderr = np.sqrt(np.maximum(np.diag(cov), 0.0))
    fit = {}
    for name, aa, bb in (("yaw", a1, b1), ("rail", a2, b2)):
        r = aa @ th - bb
        rmse = float(np.sqrt(np.mean(r ** 2)))
        fit[name] = {"rmse": rmse, "nrmse": rmse / _rms(bb),
                     "r2": float(1 - np.sum(r ** 2) / np.sum((bb - bb.mean()) ** 2))}
    m2 = float(th[2])
    if m2 <= 0:
        raise PlatformError(f"{log.source}: the fit gives a cabin mass m2 = {m2:g} kg: the "
                            "log does not excite the rail's inertia")
    xg, yg = float(th[1]) / m2, float(th[3]) / m2
    izz = float(th[0]) - prior.m1 * prior.r_g1_sq - m2 * (xg * xg + yg * yg)
    try:
        params = replace(prior, m2=m2, x_g2=xg, y_g2=yg, inertia_zz=max(izz, 0.0),
                         yaw_dry_friction=float(th[4]), yaw_viscous_friction=float(th[5]),
                         rail_dry_friction=float(th[6]), rail_viscous_friction=float(th[7]))
    except PlatformError as exc:
        raise PlatformError(f"{log.source}: identified parameters invalid: {exc}") from None
    return IdentificationResult(th, stderr, params, fit, int(use1.sum() + use2.sum()),
                                {"inertia_zz_raw": izz, "cost": float(res.cost)})


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2))) or 1.0


# ---------------------------------------------------------------------- command line
def add_cli(sub: Any) -> None:
    """Add the ``identify`` subcommand to the ``mpc-cueing`` subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "identify", help="fit the rail-yaw platform's masses, inertia and friction to a log",
        description=("Least-squares identification of the rail-yaw dynamics (seeds/002) from "
                     "a CSV log t,yaw,x,torque_yaw,torque_rail (s, rad, m, motor N m; or "
                     "effort_yaw,effort_rail joint efforts). Prints the parameters and the fit; "
                     "--output writes a platform file with them."))
    p.add_argument("log", nargs="?", metavar="LOG.csv")
    p.add_argument("--platform", default="rail-yaw-2dof",
                   help="preset or FILE.toml giving the prior (reductions, m1, r_g1_sq) and "
                        "the limits of --output/--write-excitation (default rail-yaw-2dof)")
    p.add_argument("--output", metavar="FILE.toml",
                   help="write the platform with the identified [dynamics]")
    p.add_argument("--write-excitation", metavar="FILE.csv",
                   help="write the identification profile (steps, ramps, chirp: t, yaw, x, "
                        "phase) to play on the platform, instead of identifying")
    p.set_defaults(func=_cmd_identify)


def _cmd_identify(args: Any) -> int:
    from ..signals import atomic_write
    from . import load_platform, platform_to_toml

    plat = load_platform(args.platform)
    if not isinstance(plat, RailYawPlatform):
        raise PlatformError(f"--platform {args.platform}: a rail-yaw-2dof platform is needed, "
                            f"got kind {plat.kind!r}")
    if args.write_excitation:
        ex = excitation(plat)

        def write(fh: Any) -> None:
            w = csv.writer(fh)
            w.writerow(["t", "yaw", "x", "phase"])
            for k in range(ex.t.shape[0]):
                w.writerow([f"{ex.t[k]:.6f}", repr(float(ex.q[k, 0])),
                            repr(float(ex.q[k, 1])), ex.phase[k]])

        atomic_write(args.write_excitation, write)
        print(f"wrote {args.write_excitation}: {ex.t.shape[0]} samples, "
              f"{ex.t[-1]:.1f} s")
        return 0
    if not args.log:
        raise PlatformError("identify: give LOG.csv (or --write-excitation FILE.csv)")
    log = read_log(args.log, plat.dynamics_params)
    result = identify_rail_yaw(log, plat.dynamics_params)
    print(result.table())
    if args.output:
        out = replace(plat, dynamics_params=result.params, max_effort=plat.max_effort)
        text = platform_to_toml(out)
        atomic_write(args.output, lambda fh: fh.write(text))
        print(f"wrote {args.output}")
    return 0

