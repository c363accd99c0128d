"""Exact batch evaluation of the classical washout: the harness result without the step loop.

The classical washout is linear filters plus a sequential tilt limiter, and with ideal
actuators the harness follows its command through the safety layer's tracking correction,
with nothing else, whenever the safety layer has nothing to clamp. So when no clamp is
needed the closed-loop run equals:

1. every linear block (:class:`~mpc_cueing.cueing.filters.StateSpaceFilter`) run over the whole
   input at once with :func:`scipy.signal.lfilter` on its discrete transfer function, from the
   same trim (a block with a steady state is fed the deviation from its first input and its
   steady output is added back; a block with an integrator starts from zero state, as
   :meth:`StateSpaceFilter.reset` does);
2. the algorithm's own tilt limiters stepped in a loop (the only sequential part);
3. the pose, velocity and acceleration assembled exactly as :meth:`ClassicalWashout.step` does,
   then followed from neutral at rest by the safety layer's tracking acceleration, integrated
   exactly (the achieved motion of an unclamped run; a short sequential loop);
4. a vectorised copy of every test :meth:`Platform.project` makes (per-DOF velocity, braking
   bound, acceleration band and position; actuator stroke, chord and instantaneous speed and
   braking bound; the command's own velocity and acceleration against the limits), with a
   relative margin of 1e-9 so that rounding never lets through a step the harness would clamp;
5. the head motion (``platform.head_motion``, as in the harness) and the perception model
   on it.

Every evaluation also runs the algorithm's own ``reset``/``step`` over the first
:data:`CHECK_SAMPLES` samples of the first scenario and compares: should the classical
implementation change so that the batch no longer reproduces it, the evaluator warns and falls
back to the step loop (still without the harness's per-step safety projection), so the tuner
stays exact.

If step 4 finds any step the harness would clamp, the run is infeasible and the number of such
steps grades the penalty. The result agrees with :func:`mpc_cueing.harness.simulate` to
rounding (about 1e-12 relative in the score), which ``tests/test_tuning_fast.py`` checks.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import signal

from ..constants import G
from ..cueing.classical import ClassicalWashout
from ..platforms.base import Platform, PlatformState
from ..platforms.safety import integrate, tracking_acceleration

if TYPE_CHECKING:
    from .evaluation import Evaluator

__all__ = ["fast_path", "classical_batch", "classical_inputs", "step_loop",
           "feasibility_failures", "FastRun", "CHECK_SAMPLES", "CHECK_TOL"]

#: Relative margin of the batch feasibility test.
MARGIN = 1e-9


class FastRun:
    """One scenario evaluated by the batch path.

    Parameters
    ----------
    perceived : ndarray, shape (N, 6)
        The simulator's perceived motion at the head (meaningful when ``bad_steps == 0``):
        the perception model's outputs of specific force and angular velocity.
    bad_steps : int
        Steps the safety layer would have clamped.
    pose, velocity, acceleration : ndarray, shape (N, 6)
        The achieved pose relative to neutral (m, rad) and its first and second
        derivatives (m/s, rad/s; m/s^2, rad/s^2).
    """

    __slots__ = ("perceived", "bad_steps", "pose", "velocity", "acceleration")

    def __init__(self, perceived: np.ndarray, bad_steps: int, pose: np.ndarray,
                 velocity: np.ndarray, acceleration: np.ndarray) -> None:
        self.perceived = perceived
        self.bad_steps = bad_steps
        self.pose = pose
        self.velocity = velocity
        self.acceleration = acceleration


def _block_outputs(block: Any, u: np.ndarray) -> np.ndarray:
    """All outputs (N, m) of a StateSpaceFilter over ``u`` from its trim at ``u[0]``."""
    n = u.shape[0]
    out = np.empty((n, len(block.outputs)))
    x_ss = block.steady_state(float(u[0]))
    has_trim = np.any(x_ss != 0.0)
    if has_trim:
        y_ss = block.cad @ x_ss + block.dd * u[0]
        du = u - u[0]
    else:
        y_ss = np.zeros(len(block.outputs))
        du = u
    for j in range(len(block.outputs)):
        sos = _sos(block, j)
        out[:, j] = (signal.sosfilt(sos, du) if sos is not None else 0.0) + y_ss[j]
    return out


def _sos(block: Any, j: int) -> np.ndarray | None:
    """Second-order sections of output ``j`` (``y_k = C x_k + D u_k`` in the block's
    end-of-interval output form ``cad``, ``dd``, from zero state); None for a zero output.
    Sections keep the rounding of poles near ``z = 1`` (slow washouts) small."""
    cache = block.__dict__.setdefault("_fast_sos", {})
    if j not in cache:
        num, den = signal.ss2tf(block.ad, block.bd.reshape(-1, 1), block.cad[j:j + 1],
                                np.array([[block.dd[j]]]))
        num = np.atleast_1d(np.squeeze(num))
        den = np.atleast_1d(np.squeeze(den))
        num, den = num / den[0], den / den[0]
        cache[j] = None if not np.any(num != 0.0) else signal.tf2sos(num, den)
    return cache[j]


def _tilt_loop(target: np.ndarray, limiter: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run a tilt limiter (the algorithm's own :class:`~mpc_cueing.cueing.classical.
    TiltLimiter`, a fresh copy) over a whole target sequence; (angle, rate, acceleration)."""
    n = target.shape[0]
    ang, rate, acc = np.empty(n), np.empty(n), np.empty(n)
    step = limiter.step
    for k, tk in enumerate(target.tolist()):
        ang[k], rate[k], acc[k] = step(tk)
    return ang, rate, acc


#: Blocks of the classical washout whose first input is its trim point (the high-pass
#: translation and rotation channels start at rest: their constant initial part is not cued);
#: the tilt low-passes (3, 4) are trimmed at the full initial force.
_BIASED_BLOCKS = (0, 1, 2, 5, 6, 7)


def classical_inputs(alg: Any, reference: np.ndarray) -> np.ndarray:
    """The eight filter-block inputs of a classical washout over a whole reference.

    ``f_x, f_y, f_z - g``, the scaled tilt forces (x, y), the three rates; each block with
    a steady state is fed its deviation from its first input (its trim point), as the
    algorithm's reset trims it.

    Parameters
    ----------
    alg : ClassicalWashout
        The algorithm (its tilt scale is read).
    reference : ndarray, shape (N, 6)
        Specific force at the head (m/s^2, with gravity) and angular velocity (rad/s), body
        frame.

    Returns
    -------
    ndarray, shape (N, 8)
        The inputs, one column per block of the algorithm's filter bank.
    """
    f, w = reference[:, :3], reference[:, 3:]
    ts = alg.tilt_scale
    u = np.column_stack([f[:, 0], f[:, 1], f[:, 2] - G, ts * f[:, 0], ts * f[:, 1], w[:, 0],
                         w[:, 1], w[:, 2]])
    bias = np.zeros(8)
    bias[list(_BIASED_BLOCKS)] = u[0, list(_BIASED_BLOCKS)]
    return u - bias


def classical_batch(alg: Any, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The achieved motion of a classical washout over a reference, without the step loop.

    The filters run over the whole input at once, the tilt limiters in a loop, and the
    command is followed from neutral at rest by the safety layer's tracking correction, as
    a clamp-free harness run from the algorithm's reset at neutral.

    Parameters
    ----------
    alg : ClassicalWashout
        The algorithm; its state is left untouched.
    reference : ndarray, shape (N, 6)
        Specific force at the head (m/s^2, with gravity) and angular velocity (rad/s), body
        frame, on the algorithm's grid.

    Returns
    -------
    pose, velocity, acceleration : ndarray, shape (N, 6)
        The achieved pose relative to neutral (m, rad) and its derivatives.

    Raises
    ------
    TypeError
        If ``alg`` is not a :class:`~mpc_cueing.cueing.classical.ClassicalWashout`.
    """
    if not isinstance(alg, ClassicalWashout):
        raise TypeError("classical_batch needs a ClassicalWashout")
    u = classical_inputs(alg, reference)
    outs = [_block_outputs(b, u[:, i]) for i, b in enumerate(alg.bank.filters)]
    x, y, z, lpx, lpy, rr, pr, yr = outs
    max_sin = alg.tilt_max_sin
    tgt_pitch = -np.arcsin(np.clip(lpx[:, 0] / G, -max_sin, max_sin))
    tgt_roll = np.arcsin(np.clip(lpy[:, 0] / G, -max_sin, max_sin))
    # fresh copies of the limiters at neutral, as reset() from the harness's neutral state
    # leaves them
    lim_p, lim_r = copy.copy(alg.tilt_pitch), copy.copy(alg.tilt_roll)
    lim_p.reset(0.0)
    lim_r.reset(0.0)
    th, th_r, th_a = _tilt_loop(tgt_pitch, lim_p)
    ph, ph_r, ph_a = _tilt_loop(tgt_roll, lim_r)
    pose = np.column_stack([x[:, 0], y[:, 0], z[:, 0], ph + rr[:, 0], th + pr[:, 0], yr[:, 0]])
    vel = np.column_stack([x[:, 1], y[:, 1], z[:, 1], ph_r + rr[:, 1], th_r + pr[:, 1],
                           yr[:, 1]])
    acc = np.column_stack([x[:, 2], y[:, 2], z[:, 2], ph_a + rr[:, 2], th_a + pr[:, 2],
                           yr[:, 2]])
    m = alg.dof_mask
    return _tracked(pose * m, vel * m, acc * m, alg.dt)


def _tracked(pose: np.ndarray, vel: np.ndarray, acc: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The achieved motion (pose, velocity, acceleration, each (N, 6)) of a command history
    that the safety layer does not need to clamp: from neutral at rest, each step's tracking
    acceleration (:func:`mpc_cueing.platforms.safety.tracking_acceleration`, what
    :meth:`Platform.project` requests) integrated exactly, as the harness integrates it. The
    classical's filter outputs are not exactly one trajectory, so the harness follows them
    through the tracking correction, and so must the batch."""
    n = pose.shape[0]
    out_p, out_v, out_a = np.empty_like(pose), np.empty_like(vel), np.empty_like(acc)
    p, v = np.zeros(6), np.zeros(6)
    for k in range(n):
        a, _ = tracking_acceleration(p, v, pose[k], vel[k], acc[k], dt)
        p, v = integrate(p, v, a, dt)
        out_p[k], out_v[k], out_a[k] = p, v, a
    return out_p, out_v, out_a


def step_loop(alg: Any, trajectory: Any, n: int | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The algorithm's own ``reset``/``step`` over the first samples: the batch's reference.

    Each command is followed by the safety layer's tracking correction, and the algorithm
    is fed the state a clamp-free harness run would feed it (the achieved motion, at rest
    at neutral first).

    Parameters
    ----------
    alg : CueingAlgorithm
        The algorithm, built for its platform (reset here).
    trajectory : Trajectory
        The vehicle's motion, on the algorithm's grid.
    n : int, optional
        Samples to run (default all).

    Returns
    -------
    pose, velocity, acceleration : ndarray, shape (n, 6)
        The achieved pose relative to neutral (m, rad) and its derivatives.
    """
    n = trajectory.n if n is None else min(n, trajectory.n)
    plat = alg.platform
    state = plat.neutral_state()
    alg.reset(trajectory.sample(0), state)
    out = np.zeros((3, n, 6))
    no_lengths = np.zeros(0)
    p, v = np.zeros(6), np.zeros(6)
    for k in range(n):
        cmd = alg.step(trajectory.sample(k), None, state)
        a, _ = tracking_acceleration(p, v, cmd.pose, cmd.velocity, cmd.acceleration, alg.dt)
        p, v = integrate(p, v, a, alg.dt)
        out[0, k], out[1, k], out[2, k] = p, v, a
        state = PlatformState(p.copy(), v.copy(), a.copy(), no_lengths)
    return out[0], out[1], out[2]


def _braking(distance: np.ndarray, amax: np.ndarray | float, dt: float) -> np.ndarray:
    """Largest speed toward a limit ``distance`` away that can still stop with ``amax``:
    ``2 d / (dt + sqrt(dt^2 + 2 d / amax))`` (the safety layer's bound)."""
    d = np.maximum(np.asarray(distance, dtype=float), 0.0)
    amax = np.asarray(amax, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = 2.0 * d / (dt + np.sqrt(dt * dt + 2.0 * d / amax))
    return np.where(np.isinf(d), np.inf, v)


def feasibility_failures(platform: Platform, pose: np.ndarray, vel: np.ndarray,
                         acc: np.ndarray, dt: float, margin: float = MARGIN) -> np.ndarray:
    """Which steps of a command history the safety layer would change.

    All tests of :meth:`Platform.project` vectorised, for a history that starts from the
    neutral state at rest (the harness's start), each tightened by ``margin``.

    Parameters
    ----------
    platform : Platform
        The rig whose DOF and actuator limits are tested.
    pose : ndarray, shape (N, 6)
        Pose relative to neutral, m and rad.
    vel : ndarray, shape (N, 6)
        Its velocity, m/s and rad/s.
    acc : ndarray, shape (N, 6)
        Its acceleration, m/s^2 and rad/s^2.
    dt : float
        Control step, s.
    margin : float
        Relative margin every limit is tightened by, so that rounding never lets through a
        step the harness would clamp.

    Returns
    -------
    ndarray of bool, shape (N,)
        True at the steps that would be clamped.
    """
    n = pose.shape[0]
    s = 1.0 - margin
    lim = platform.limits
    mask = platform.dof_mask
    bad = np.zeros(n, dtype=bool)
    bad |= np.any(pose[:, ~mask] != 0.0, axis=1) | np.any(~np.isfinite(pose), axis=1)
    p0 = np.vstack([np.zeros((1, 6)), pose[:-1]])
    v0 = np.vstack([np.zeros((1, 6)), vel[:-1]])
    vreq = (pose - p0) / dt
    for j in np.flatnonzero(mask):
        lo, hi = lim.position[j]
        vmax, amax = lim.velocity[j], lim.acceleration[j]
        vr = vreq[:, j]
        bad |= np.abs(vr) > vmax * s
        if math.isfinite(amax):
            bad |= vr > _braking(hi - p0[:, j], amax, dt) * s
            bad |= -vr > _braking(p0[:, j] - lo, amax, dt) * s
            bad |= np.abs(vr - v0[:, j]) > amax * dt * s
        if math.isfinite(hi):
            bad |= pose[:, j] > hi - margin * abs(hi)
        if math.isfinite(lo):
            bad |= pose[:, j] < lo + margin * abs(lo)
        bad |= np.abs(vel[:, j]) > vmax * s
        bad |= ~(np.abs(acc[:, j]) <= amax * s)
    act = platform.actuator_limits
    if act is not None:
        lengths = np.atleast_2d(platform.inverse_kinematics(pose))
        l0 = np.vstack([platform.inverse_kinematics(np.zeros(6))[None, :], lengths[:-1]])
        stroke_tol = margin * (act.max_length - act.min_length)
        bad |= np.any(lengths > act.max_length - stroke_tol, axis=1)
        bad |= np.any(lengths < act.min_length + stroke_tol, axis=1)
        chord = (lengths - l0) / dt
        vmax = act.max_velocity
        bad |= np.any(np.abs(chord) > vmax * s, axis=1)
        up = _braking(act.max_length - l0, act.max_acceleration, dt)
        down = _braking(l0 - act.min_length, act.max_acceleration, dt)
        bad |= np.any(chord > up * s, axis=1) | np.any(-chord > down * s, axis=1)
        jac = platform.jacobian(pose)
        if jac.ndim == 2:
            jac = np.broadcast_to(jac, (n,) + jac.shape)
        inst = np.einsum("kij,kj->ki", jac, vreq)
        bad |= np.any(np.abs(inst) > vmax * s, axis=1)
        bad |= np.any(np.abs(np.einsum("kij,kj->ki", jac, vel)) > vmax * s, axis=1)
    return bad


#: Samples of the first scenario on which every batch evaluation is checked against the
#: algorithm's own step loop (the start, where the trim logic acts).
CHECK_SAMPLES = 300
#: Largest difference (m, rad and their rates) the check accepts: rounding of the transfer
#: functions of the slow washouts a tuner explores reaches the order of 1e-7; a change of the
#: algorithm's structure shows as 1e-4 or more.
CHECK_TOL = 1e-6


def _classical_fast(evaluator: Evaluator, parameters: Mapping[str, Any] | None) -> list[FastRun]:
    out = []
    alg = evaluator.build(parameters)  # the batch leaves the algorithm's state untouched
    use_loop = getattr(evaluator, "_fast_mismatch", False)
    for i, traj in enumerate(evaluator.all_runs):
        if use_loop:
            pose, vel, acc = step_loop(alg, traj)
        else:
            pose, vel, acc = classical_batch(alg, traj.reference)
            if i == 0:
                ref = step_loop(evaluator.build(parameters), traj, CHECK_SAMPLES)
                k = ref[0].shape[0]
                diff = max(float(np.max(np.abs(a[:k] - b))) for a, b in
                           zip((pose, vel), ref[:2], strict=True))
                if not diff <= CHECK_TOL:
                    warnings.warn(f"classical batch path differs from the step loop by {diff:.3g}"
                                  "; evaluating with the step loop from now on", stacklevel=2)
                    evaluator._fast_mismatch = True
                    use_loop = True
                    pose, vel, acc = step_loop(alg, traj)
        bad = feasibility_failures(evaluator.platform, pose, vel, acc, traj.dt)
        nbad = int(np.count_nonzero(bad))
        f, om = evaluator.platform.head_motion(pose, vel, acc)
        ps = evaluator.perception.perceive_array(np.hstack([f, om]), traj.dt)
        out.append(FastRun(ps, nbad, pose, vel, acc))
    return out


_FAST: dict[str, Callable[[Evaluator, Mapping[str, Any] | None], list[FastRun]]] = {
    "classical": _classical_fast,
}


def fast_path(algorithm: str, platform: Platform) -> Callable[..., list[FastRun]] | None:
    """The batch evaluator of an algorithm, if it has one.

    Parameters
    ----------
    algorithm : str
        Registry name (only ``classical`` has one).
    platform : Platform
        The platform (no path depends on it yet; part of the interface).

    Returns
    -------
    callable or None
        ``evaluate(evaluator, parameters) -> list of FastRun`` (the scenarios, then the
        constraint runs), or None.
    """
    del platform
    return _FAST.get(algorithm)
