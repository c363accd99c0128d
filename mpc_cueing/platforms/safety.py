"""The safety layer: one acceleration per step, integrated exactly, limited so that every limit
holds at every sample, now and all the way to a stop.

The achieved motion is made consistent by construction. Over each control step of ``dt`` the
platform moves with one constant pose acceleration ``a`` (m/s^2, rad/s^2; Euler-angle
accelerations), so from the state ``(p0, v0)``

    pose = p0 + v0 dt + a dt^2 / 2,    velocity = v0 + a dt,    acceleration = a,

exactly: the reported pose, velocity and acceleration are one piecewise-quadratic trajectory
(``(v_k - v_{k-1}) / dt = a_k`` and ``(p_k - p_{k-1}) / dt = (v_k + v_{k-1}) / 2`` hold to
rounding). Nothing an algorithm declares is trusted on its own:

1. **Tracking** (:func:`tracking_acceleration`). The command's pose and velocity are the target
   at the end of the step, its acceleration a feed-forward. The acceleration is the
   feed-forward plus a correction of the error the feed-forward alone would leave at the end of
   the step, by a discrete-time PD law whose error dynamics have a double pole at
   ``exp(-omega dt)`` (critically damped, :data:`TRACKING_BANDWIDTH`). A command that is already
   consistent (it integrates its own acceleration from the state, as the MPC's does) leaves no
   error, and its acceleration passes unchanged; one whose velocity steps while its
   acceleration does not (a rate limiter) is followed smoothly instead of being replayed.
2. **Limits** (:func:`safe_acceleration`). The acceleration is clipped to the box the per-DOF
   limits give for this step (acceleration; velocity and position at the step's end), then
   accepted only if the state it leads to is *viable*: braking from it along the path
   (every DOF decelerating in proportion to its velocity, all stopping together, as fast as
   the slowest DOF's braking limit allows, :func:`braking_limits`) keeps every limit at
   every sample until the stop:
   DOF positions, velocities and accelerations, actuator lengths, speeds (and the chord
   speeds between samples, what the actuator-length columns show) and accelerations.
   Otherwise the acceleration is moved toward the braking acceleration of the current state
   (bisection on the segment) until the state it leads to is viable.

The braking acceleration is a function of the velocity alone, so the braking from the state it
leads to is the rest of the braking from the current state: a viable state always has a viable
successor (the braking step), and from a viable start (neutral at rest) every limit holds at
every sample whatever the commands. A state that is not viable (one given from outside) brakes.

The tracking is :mod:`~mpc_cueing.platforms.tracking`, the braking
:mod:`~mpc_cueing.platforms.braking`; their names are re-exported here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .braking import braking_acceleration, braking_limits, braking_path, braking_samples
from .tracking import (
    TRACKING_BANDWIDTH,
    approach_acceleration,
    integrate,
    tracking_acceleration,
    tracking_gains,
)
from .types import ActuatorLimits, PlatformInterface

__all__ = ["TRACKING_BANDWIDTH", "tracking_gains", "tracking_acceleration", "random_steps",
           "approach_acceleration", "braking_acceleration", "braking_limits",
           "braking_samples", "safe_acceleration", "integrate",
           "SafetyResult"]

#: Relative slack of the speed and acceleration comparisons: braking at a limit is at the
#: limit to rounding (``Platform.check`` allows more).
_REL = 1e-9

#: Bisection steps of the search toward braking (a relative 2^-9 of the segment).
_BISECTIONS = 9


@dataclass
class SafetyResult:
    """What :func:`safe_acceleration` decided, per state of the batch.

    Attributes
    ----------
    acceleration : ndarray (B, 6)
        The safe acceleration over the step.
    box : ndarray (B, 6, 2)
        The per-DOF acceleration interval the step's own limits allowed.
    fraction : ndarray (B,)
        Where on the segment from braking (0) to the box-clipped request (1) it lies.
    binding : list of str
        ``""`` when the box-clipped request was viable, else the first limit it would have
        exceeded (``"position"``, ``"actuator length"``, ``"actuator velocity"``,
        ``"actuator acceleration"``).
    """

    acceleration: np.ndarray
    box: np.ndarray
    fraction: np.ndarray
    binding: list[str]


def _box(platform: PlatformInterface, p0: np.ndarray, v0: np.ndarray, dt: float) -> np.ndarray:
    """Per-DOF acceleration intervals (B, 6, 2) of the step's own DOF limits: the
    acceleration limit, the velocity limit and the position limits at the step's end."""
    lim = platform.limits
    amax, vmax = lim.acceleration, lim.velocity
    box = np.empty(p0.shape + (2,))
    vdt = v0 * dt
    # (inside safe_acceleration's np.errstate: a state given from outside may be infinite)
    np.maximum(np.maximum(-amax, (-vmax - v0) / dt),
               2.0 * (lim.position[:, 0] - p0 - vdt) / (dt * dt), out=box[..., 0])
    np.minimum(np.minimum(amax, (vmax - v0) / dt),
               2.0 * (lim.position[:, 1] - p0 - vdt) / (dt * dt), out=box[..., 1])
    # np.nan_to_num(nan=0.0) in three ufuncs: NaN -> 0, an infinite bound -> the largest float
    np.copyto(box, 0.0, where=box != box)
    np.minimum(box, _FMAX, out=box)
    np.maximum(box, -_FMAX, out=box)
    lacks = _lacking(platform)
    if lacks is not None:
        box[:, lacks] = 0.0
    return box


_FMAX = float(np.finfo(float).max)


def _lacking(platform: PlatformInterface) -> np.ndarray | None:
    """The pose coordinates the platform lacks (a bool mask), None when it has all six."""
    return _constants(platform)[3]


def _constants(platform: PlatformInterface
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """What every step reads of the platform's fixed limits, formed once per platform
    (cached on it, as :func:`braking_limits` is): the braking limits, where they bound the
    stopping time (finite and positive), those limits with 1 elsewhere (a divisor that needs
    no floating-point error state) and the mask of the lacking coordinates (None: none)."""
    cached = getattr(platform, "_safety_constants", None)
    amax = braking_limits(platform)
    if cached is not None and cached[0] is amax:
        return cached
    ok = np.isfinite(amax) & (amax > 0)
    lacks = ~platform.dof_mask
    out = (amax, ok, np.where(ok, amax, 1.0), lacks if lacks.any() else None)
    try:
        object.__setattr__(platform, "_safety_constants", out)
    except AttributeError:
        pass
    return out


#: the batch index of a single state
_ONE = np.zeros(1, dtype=np.intp)

_FAILURES = ("", "position", "actuator length", "actuator velocity", "actuator acceleration")


def _failure(platform: PlatformInterface, start: np.ndarray, poses: np.ndarray, vels: np.ndarray,
             accs: np.ndarray, dt: float) -> np.ndarray:
    """Per sequence of the batch (each (B, M, 6), from the poses ``start`` (B, 6)), the index
    in :data:`_FAILURES` of the first limit it exceeds (0: none). DOF velocities and
    accelerations hold by construction of the box and the braking; DOF positions, actuator
    lengths, speeds (at the samples, and the chord speeds between them) and accelerations are
    checked at every sample."""
    B, M = poses.shape[:2]
    lim = platform.limits.position
    bad = ((poses < lim[:, 0]) | (poses > lim[:, 1])).any(axis=(1, 2))
    out = bad.astype(int)
    act = platform.actuator_limits
    if act is None:
        return out
    # the actuator checks only for the sequences still passing (the costly part)
    if B == 1:
        if bad[0]:
            return out
        live = _ONE
    else:
        live = np.flatnonzero(~bad)
        if not live.size:
            return out
    fused = getattr(platform, "lengths_with_jacobians", None)
    if fused is None:
        return _failure_actuators(platform, start, poses, vels, accs, dt, out, live)
    return _failure_fused(fused, act, start, poses, vels, accs, dt, out, live)


def _failure_fused(fused: Callable[[np.ndarray, int, int], tuple[np.ndarray, np.ndarray]],
                   act: ActuatorLimits, start: np.ndarray, poses: np.ndarray,
                   vels: np.ndarray, accs: np.ndarray, dt: float, out: np.ndarray,
                   live: np.ndarray) -> np.ndarray:
    """The actuator part of :func:`_failure` on a platform with a fused kinematics pass
    (``lengths_with_jacobians``: the lengths and Jacobians its own kinematics give, to the
    bit): every pose the checks read (the starts, the samples and the curvature's difference
    poses of :meth:`~mpc_cueing.platforms.limits.SafetyLayer.actuator_accelerations`) in one
    call, then the same tests in the same order as :func:`_failure_actuators`, with the same
    numbers."""
    M = poses.shape[1]
    L = live.size
    LM = L * M
    if L == out.size:
        flat_p, flat_v, flat_a = (x.reshape(LM, 6) for x in (poses, vels, accs))
        st = start
    else:
        flat_p, flat_v, flat_a = (x[live].reshape(LM, 6) for x in (poses, vels, accs))
        st = start[live]
    vtop, atop = _actuator_tops(act)
    parts = [st, flat_p]
    if atop is not None:
        # the curvature's central difference along v (actuator_accelerations' step) at
        # every sample: the samples at rest take a step of 1 and their curvature is dropped
        # (actuator_accelerations adds none there)
        speed_max = np.abs(flat_v).max(axis=1)
        moving = speed_max > 1e-9
        h = (1e-4 / np.where(moving, speed_max, 1e-4))[:, None]
        hv = h * flat_v
        parts += [flat_p + hv, flat_p - hv]
    ln_all, jac = fused(np.concatenate(parts), L, LM)
    lengths = ln_all[L:L + LM]
    if L == 1:
        # one sequence: the start's lengths and the samples' are consecutive rows (the chord
        # speeds are their differences), and the first failing test answers
        if ((lengths < act.min_length) | (lengths > act.max_length)).any():
            out[live] = 2
        elif (np.abs((ln_all[1:LM + 1] - ln_all[:LM]) / dt) > vtop).any():
            out[live] = 3
        elif (np.abs(np.einsum("kij,kj->ki", jac, flat_v)) > vtop).any():
            out[live] = 3
        elif atop is not None:
            lacc = np.einsum("kij,kj->ki", jac, flat_a)
            curv = (ln_all[L + LM:L + 2 * LM] - 2.0 * lengths + ln_all[L + 2 * LM:]) / (h * h)
            lacc += np.where(moving[:, None], curv, 0.0)
            if (np.abs(lacc) > atop).any():
                out[live] = 4
        return out
    bad = ((lengths < act.min_length) | (lengths > act.max_length)).reshape(L, -1).any(axis=1)
    # the chord speeds from the start through the samples (np.diff's subtraction)
    seq = np.concatenate([ln_all[:L].reshape(L, 1, -1), lengths.reshape(L, M, -1)], axis=1)
    chord = (seq[:, 1:] - seq[:, :-1]) / dt
    bad2 = (np.abs(chord) > vtop).reshape(L, -1).any(axis=1)
    # the first failing test names the sequence (lengths, chord speeds, speeds, accelerations)
    codes = np.where(bad, 2, np.where(bad2, 3, 0))
    if (bad | bad2).all():
        out[live] = codes
        return out
    speed = np.einsum("kij,kj->ki", jac, flat_v)
    bad3 = (np.abs(speed) > vtop).reshape(L, -1).any(axis=1)
    if atop is not None:
        lacc = np.einsum("kij,kj->ki", jac, flat_a)
        plus, minus = ln_all[L + LM:L + 2 * LM], ln_all[L + 2 * LM:]
        curv = (plus - 2.0 * lengths + minus) / (h * h)
        lacc += np.where(moving[:, None], curv, 0.0)
        bad4 = (np.abs(lacc) > atop).reshape(L, -1).any(axis=1)
        codes = np.where(codes != 0, codes, np.where(bad3, 3, np.where(bad4, 4, 0)))
    else:
        codes = np.where(codes != 0, codes, np.where(bad3, 3, 0))
    out[live] = codes
    return out


def _actuator_tops(act: ActuatorLimits) -> tuple[np.ndarray, np.ndarray | None]:
    """The actuator speed and acceleration bounds the viability check compares with (the
    limits and the relative slack :data:`_REL`; None: no acceleration limit), formed once
    per limits object."""
    cached = _TOPS.get(id(act))
    if cached is None or cached[0] is not act:
        amax = act.max_acceleration
        cached = _TOPS[id(act)] = (act, act.max_velocity * (1 + _REL),
                                   None if np.isinf(amax).all() else amax * (1 + _REL))
        if len(_TOPS) > 64:  # (limits objects of platforms long gone)
            _TOPS.pop(next(iter(_TOPS)))
    return cached[1], cached[2]


_TOPS: dict[int, tuple[ActuatorLimits, np.ndarray, np.ndarray | None]] = {}


def _failure_actuators(platform: PlatformInterface, start: np.ndarray, poses: np.ndarray,
                       vels: np.ndarray, accs: np.ndarray, dt: float, out: np.ndarray,
                       live: np.ndarray) -> np.ndarray:
    """The actuator part of :func:`_failure` through the platform's kinematics calls."""
    act = platform.actuator_limits
    assert act is not None
    M = poses.shape[1]
    L = live.size
    flat_p, flat_v, flat_a = (x[live].reshape(L * M, 6) for x in (poses, vels, accs))
    lengths = np.asarray(platform.inverse_kinematics(flat_p)).reshape(L * M, -1)
    bad = np.any((lengths < act.min_length) | (lengths > act.max_length), axis=1)
    bad = bad.reshape(L, M).any(axis=1)
    out[live[bad]] = 2
    l0 = np.asarray(platform.inverse_kinematics(start[live])).reshape(L, 1, -1)
    vtop = act.max_velocity * (1 + _REL)
    chord = np.diff(np.concatenate([l0, lengths.reshape(L, M, -1)], axis=1), axis=1) / dt
    bad2 = np.any(np.abs(chord) > vtop, axis=(1, 2)) & ~bad
    out[live[bad2]] = 3
    keep = ~(bad | bad2)
    if not keep.any():
        return out
    live, L = live[keep], int(keep.sum())
    rows = np.repeat(keep, M)
    flat_p, flat_v, flat_a, lengths = flat_p[rows], flat_v[rows], flat_a[rows], lengths[rows]
    jac = np.asarray(platform.jacobian(flat_p)).reshape(L * M, act.n, 6)
    speed = np.einsum("kij,kj->ki", jac, flat_v)
    bad = np.any(np.abs(speed) > vtop, axis=1).reshape(L, M).any(axis=1)
    out[live[bad]] = 3
    if np.all(np.isinf(act.max_acceleration)):
        return out
    lacc = platform.actuator_accelerations(flat_p, flat_v, flat_a, jac=jac, lengths=lengths)
    bad4 = np.any(np.abs(lacc) > act.max_acceleration * (1 + _REL), axis=1)
    out[live[bad4.reshape(L, M).any(axis=1) & ~bad]] = 4
    return out


def _viable(platform: PlatformInterface, p0: np.ndarray, v0: np.ndarray, a: np.ndarray,
            dt: float) -> np.ndarray:
    """Per state of the batch (B, 6), the first limit (index in :data:`_FAILURES`, 0: none)
    that the step of ``a`` from ``(p0, v0)`` or the braking after it exceeds."""
    p1, v1 = integrate(p0, v0, a, dt)
    if p1.shape[0] == 1:
        poses, vels, accs = braking_path(p1[0], v1[0], a[0], braking_limits(platform), dt)
        return _failure(platform, p0, poses, vels, accs, dt)
    bp, bv, ba = braking_samples(p1, v1, braking_limits(platform), dt)
    return _failure(platform, p0, np.concatenate([p1[:, None], bp], axis=1),
                    np.concatenate([v1[:, None], bv], axis=1),
                    np.concatenate([a[:, None], ba], axis=1), dt)


def safe_acceleration(platform: PlatformInterface, p0: np.ndarray, v0: np.ndarray,
                      requested: np.ndarray, dt: float) -> SafetyResult:
    """For each state of a batch, the acceleration nearest (along the segment from braking)
    to ``requested`` whose step leads to a viable state (see the module docstring).

    Parameters
    ----------
    platform : PlatformInterface
    p0, v0 : ndarray (B, 6)
        The states at the start of the step.
    requested : ndarray (B, 6)
        The tracking accelerations (non-finite entries are replaced by braking).
    dt : float
        Step, s.
    """
    # one floating-point error state for the whole decision: a state given from outside may
    # be infinite (the box and the braking then hold NaNs and infinities, resolved below)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _safe_acceleration(platform, p0, v0, requested, dt)


def _safe_acceleration(platform: PlatformInterface, p0: np.ndarray, v0: np.ndarray,
                       requested: np.ndarray, dt: float) -> SafetyResult:
    """:func:`safe_acceleration` inside its error state."""
    p0, v0 = np.atleast_2d(p0), np.atleast_2d(v0)
    _, limited, divisor, lacks = _constants(platform)
    # (|v| / a_brake where the limit is finite and positive, 0 elsewhere)
    ratio = np.where(limited, np.abs(v0) / divisor, 0.0)
    brake = -v0 / np.maximum(ratio.max(axis=1), dt)[:, None]
    if lacks is not None:
        brake[:, lacks] = 0.0
    req = np.atleast_2d(requested)
    if not np.isfinite(req).all():
        req = np.where(np.isfinite(req), req, brake)
    elif lacks is not None:
        req = req.copy()
    if lacks is not None:
        req[:, lacks] = 0.0
    box = _box(platform, p0, v0, dt)
    lo, hi = box[..., 0], box[..., 1]
    # a state outside its own limits (given from outside) brakes
    outside = (lo > hi).any(axis=1)
    # (np.clip's order of the two ufuncs, without its wrapper)
    cand = np.minimum(np.maximum(req, lo), hi)
    if outside.any():
        cand[outside] = brake[outside]
    why = _viable(platform, p0, v0, cand, dt)
    any_outside = bool(outside.any())
    acc = cand
    if not any_outside and not why.any():
        # (every request viable, the usual case: nothing to search)
        return SafetyResult(acc, box, np.ones(why.size), [""] * why.size)
    if any_outside:
        why[outside] = 1
    frac = np.where(why == 0, 1.0, 0.0)
    todo = np.flatnonzero((why != 0) & ~outside)
    if todo.size:
        pt, vt, bt, dt_ = p0[todo], v0[todo], brake[todo], cand[todo] - brake[todo]
        lo, hi = np.zeros(todo.size), np.ones(todo.size)
        ok0 = _viable(platform, pt, vt, bt, dt) == 0
        hi[~ok0] = 0.0  # not even braking is viable (rounding, or a state from outside)
        for _ in range(_BISECTIONS):
            live = hi - lo > 0
            if not live.any():
                break
            s = 0.5 * (lo + hi)
            okk = _viable(platform, pt, vt, bt + s[:, None] * dt_, dt) == 0
            lo = np.where(live & okk, s, lo)
            hi = np.where(live & ~okk, s, hi)
        acc[todo] = bt + lo[:, None] * dt_
        frac[todo] = lo
    if any_outside:
        acc[outside] = brake[outside]
    return SafetyResult(acc, box, frac, [_FAILURES[w] for w in why])


def random_steps(platform: PlatformInterface, walks: int, steps: int, seed: int | None = None,
                 dt: float = 0.01) -> dict[str, object]:
    """Drive ``walks`` independent copies of the platform through ``steps`` steps each of
    large random commands through the safety layer, and count the limits the achieved motion
    exceeds (:meth:`Platform.check`): the property the safety layer guarantees, as a
    reproducible experiment.

    Each walk starts at neutral at rest. At every step, with probability 0.2, a new command
    is drawn and then held: pose up to twice the position limits (an unlimited DOF: 1 m or
    rad), velocity up to five times the velocity limit, acceleration up to twenty times the
    acceleration limit (an unlimited one: 100), each entry uniform; a quarter of the commands
    give the pose only, a tenth hold one DOF at a random end of its range. The commands are
    tracked and limited as :meth:`Platform.project` does, for the whole batch at once.

    Parameters
    ----------
    platform : Platform
        The platform whose safety layer is tried.
    walks : int
        Independent walks, run as one batch.
    steps : int
        Steps per walk.
    seed : int, optional
        Seed of the random commands (None: fresh entropy).
    dt : float
        Step, s.

    Returns
    -------
    dict
        ``steps`` (walks x steps), ``clamped`` (steps whose acceleration the limits changed),
        ``binding`` ({what stopped the box-clipped request: count of steps}), ``violations``
        (the count of limit violations), ``by_quantity`` ({(target, quantity): count}) and
        ``worst`` (the largest ``|value| / limit`` over the violations, 0 if none).
    """
    rng = np.random.default_rng(seed)
    lim = platform.limits
    mask = platform.dof_mask
    span = np.where(np.isfinite(lim.position).all(axis=1),
                    np.max(np.abs(lim.position), axis=1), 1.0) * mask
    vspan = np.where(np.isfinite(lim.velocity), lim.velocity, 1.0) * mask
    aspan = np.where(np.isfinite(lim.acceleration), lim.acceleration, 100.0 / 20.0) * mask
    p = np.zeros((walks, 6))
    v = np.zeros((walks, 6))
    cmd_p, cmd_v, cmd_a = np.zeros((walks, 6)), np.zeros((walks, 6)), np.zeros((walks, 6))
    pose_only = np.zeros(walks, dtype=bool)
    hist = np.zeros((3, steps, walks, 6))
    clamped = 0
    binding: dict[str, int] = {}
    for k in range(steps):
        new = rng.random(walks) < 0.2
        n = int(new.sum())
        if n:
            cmd_p[new] = rng.uniform(-2, 2, (n, 6)) * span
            cmd_v[new] = rng.uniform(-5, 5, (n, 6)) * vspan
            cmd_a[new] = rng.uniform(-20, 20, (n, 6)) * aspan
            pose_only[new] = rng.random(n) < 0.25
            edge = new.copy()
            edge[new] = rng.random(n) < 0.1
            if edge.any():
                j = rng.choice(platform.dof_index, size=int(edge.sum()))
                side = rng.integers(0, 2, size=j.size)
                rows = np.flatnonzero(edge)
                cmd_p[rows, j] = lim.position[j, side]
        kp, kv = tracking_gains(float(dt))
        with np.errstate(invalid="ignore"):
            req = (cmd_a + kp * (cmd_p - (p + v * dt + 0.5 * dt * dt * cmd_a))
                   + kv * (cmd_v - (v + dt * cmd_a)))
        if pose_only.any():
            req[pose_only] = approach_acceleration(p[pose_only], v[pose_only],
                                                   cmd_p[pose_only], lim.acceleration, dt)
        res = safe_acceleration(platform, p, v, req, dt)
        a = res.acceleration
        for why in res.binding:
            if why:
                binding[why] = binding.get(why, 0) + 1
        clamped += int(np.sum(np.any(np.abs(a - req) > 1e-9 * (1 + np.abs(req)), axis=1)))
        p, v = integrate(p, v, a, dt)
        hist[0, k], hist[1, k], hist[2, k] = p, v, a
    flat = hist.reshape(3, steps * walks, 6)
    viol = platform.check(flat[0], flat[1], flat[2])
    by: dict[tuple[str, str], int] = {}
    worst = 0.0
    for x in viol:
        by[(x.target, x.quantity)] = by.get((x.target, x.quantity), 0) + 1
        if x.quantity != "position" and x.limit > 0:
            worst = max(worst, abs(x.value) / x.limit)
    return {"steps": walks * steps, "clamped": clamped, "binding": binding,
            "violations": len(viol), "by_quantity": by, "worst": worst}
