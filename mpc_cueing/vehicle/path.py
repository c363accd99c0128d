"""Reference paths for the driver model: sampled curves with heading and curvature.

A :class:`Path` is a plane curve in the world frame (x, y horizontal, z up; ISO 8855), sampled
on a uniform arc-length grid, with heading ``psi`` (rad, from +x towards +y) and curvature
``kappa`` (1/m, positive turning left). Paths are built from curvature segments (straights,
arcs, clothoid transitions: :func:`path_from_segments`), from a sampled curve
(:meth:`Path.from_xy`), or for the standard manoeuvres (:func:`iso3888_1_lanes`,
:func:`lane_change_path`, :func:`slalom_path`). A closed path (a circuit) wraps around.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import CubicSpline
from scipy.sparse.linalg import spsolve

__all__ = ["Path", "Straight", "Turn", "path_from_segments", "closed_circuit",
           "smooth_lateral_profile", "ConeLane", "iso3888_1_lanes", "lane_change_path",
           "slalom_path"]


@dataclass(frozen=True, eq=False)
class Path:
    """A plane curve sampled every ``ds`` metres of arc length.

    Attributes
    ----------
    ds : float
        Arc-length step, m.
    x, y : ndarray, shape (M,)
        Position in the world frame, m.
    psi : ndarray, shape (M,)
        Heading (unwrapped), rad.
    kappa : ndarray, shape (M,)
        Curvature, 1/m (positive: turning left).
    closed : bool
        True for a circuit: arc length wraps modulo :attr:`length`, and the last sample
        (at ``s = length``) coincides with the first.
    """

    ds: float
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    closed: bool = False

    @property
    def length(self) -> float:
        """Arc length, m."""
        return self.ds * (self.x.shape[0] - 1)

    @property
    def s(self) -> np.ndarray:
        """Arc length of each sample, m."""
        return self.ds * np.arange(self.x.shape[0])

    @classmethod
    def from_curvature(cls, kappa: np.ndarray, ds: float, x0: float = 0.0, y0: float = 0.0,
                       psi0: float = 0.0, closed: bool = False) -> Path:
        """Integrate a curvature profile sampled every ``ds`` m (trapezoidal heading,
        midpoint position).

        Parameters
        ----------
        kappa : ndarray, shape (M,)
            Curvature at each sample, 1/m (positive: turning left).
        ds : float
            Arc-length step between the samples, m.
        x0, y0 : float
            Start position in the world frame, m.
        psi0 : float
            Start heading, rad (from +x towards +y).
        closed : bool
            Mark the result as a circuit (see :class:`Path`); the caller makes it close.
        """
        kappa = np.asarray(kappa, dtype=float)
        psi = psi0 + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
        mid = 0.5 * (psi[1:] + psi[:-1])
        x = x0 + np.concatenate([[0.0], np.cumsum(np.cos(mid) * ds)])
        y = y0 + np.concatenate([[0.0], np.cumsum(np.sin(mid) * ds)])
        return cls(ds=ds, x=x, y=y, psi=psi, kappa=kappa, closed=closed)

    @classmethod
    def from_xy(cls, x: np.ndarray, y: np.ndarray, ds: float = 0.1) -> Path:
        """Resample a finely sampled smooth curve onto a uniform arc length.

        Parameters
        ----------
        x, y : ndarray, shape (N,)
            The curve in the world frame, m, sampled finely enough for finite-difference
            heading and curvature.
        ds : float
            Arc-length step of the result, m.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        seg = np.hypot(np.diff(x), np.diff(y))
        s = np.concatenate([[0.0], np.cumsum(seg)])
        dx, dy = np.gradient(x, s), np.gradient(y, s)
        ddx, ddy = np.gradient(dx, s), np.gradient(dy, s)
        psi = np.unwrap(np.arctan2(dy, dx))
        kappa = (dx * ddy - dy * ddx) / np.maximum(dx * dx + dy * dy, 1e-12) ** 1.5
        m = int(math.floor(s[-1] / ds)) + 1
        su = ds * np.arange(m)
        return cls(ds=ds, x=np.interp(su, s, x), y=np.interp(su, s, y),
                   psi=np.interp(su, s, psi), kappa=np.interp(su, s, kappa))

    def extended(self, extra: float) -> Path:
        """This open path continued straight along its final heading.

        Parameters
        ----------
        extra : float
            Length added, m; a closed path, or ``extra <= 0``, is returned unchanged.
        """
        if self.closed or extra <= 0:
            return self
        k = int(math.ceil(extra / self.ds))
        d = self.ds * np.arange(1, k + 1)
        psi_end = self.psi[-1]
        return Path(ds=self.ds,
                    x=np.concatenate([self.x, self.x[-1] + d * math.cos(psi_end)]),
                    y=np.concatenate([self.y, self.y[-1] + d * math.sin(psi_end)]),
                    psi=np.concatenate([self.psi, np.full(k, psi_end)]),
                    kappa=np.concatenate([self.kappa, np.zeros(k)]))

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position x, y (m), heading (rad) and curvature (1/m) at arc lengths ``s`` (m).

        A closed path wraps (the heading gains 2 pi per lap); an open one is held at its
        ends.

        Parameters
        ----------
        s : ndarray
            Arc lengths along the path, m.
        """
        s = np.asarray(s, dtype=float)
        grid = self.s
        if self.closed:
            laps = np.floor(s / self.length)
            sw = s - laps * self.length
            turn = self.psi[-1] - self.psi[0]
            return (np.interp(sw, grid, self.x), np.interp(sw, grid, self.y),
                    np.interp(sw, grid, self.psi) + laps * turn, np.interp(sw, grid, self.kappa))
        return (np.interp(s, grid, self.x), np.interp(s, grid, self.y),
                np.interp(s, grid, self.psi), np.interp(s, grid, self.kappa))

    def lateral_offset(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance (m, positive to the left of the path) of points from the path,
        by brute-force nearest sample (for checks, not for the control loop).

        Parameters
        ----------
        x, y : ndarray, shape (N,)
            Points in the world frame, m.
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        out = np.empty_like(x)
        for i in range(x.shape[0]):
            j = int(np.argmin((self.x - x[i]) ** 2 + (self.y - y[i]) ** 2))
            out[i] = (-(x[i] - self.x[j]) * math.sin(self.psi[j])
                      + (y[i] - self.y[j]) * math.cos(self.psi[j]))
        return out


# ---------------------------------------------------------------------- segment paths
@dataclass(frozen=True)
class Straight:
    """A straight path segment.

    Parameters
    ----------
    length : float
        Its length, m.
    """

    length: float


@dataclass(frozen=True)
class Turn:
    """A turn through ``angle`` rad (positive: left) on ``radius`` m, entered and left over
    clothoids of ``transition`` m each (curvature ramps linearly). The heading changes by
    ``angle``; the constant-radius arc is ``|angle| radius - transition`` long.

    Parameters
    ----------
    angle : float
        Heading change, rad (positive: left).
    radius : float
        Radius of the constant-curvature arc, m.
    transition : float
        Length of each clothoid (entry and exit), m; 0 for a plain arc.
    """

    angle: float
    radius: float
    transition: float = 0.0

    def arc_length(self) -> float:
        """Length of the constant-curvature part, m."""
        arc = abs(self.angle) * self.radius - self.transition
        if arc < -1e-9:
            raise ValueError(f"turn of {math.degrees(self.angle):.1f} deg on R = "
                             f"{self.radius} m is too short for clothoids of "
                             f"{self.transition} m")
        return max(arc, 0.0)


def _curvature_profile(segments: Sequence[Straight | Turn],
                       ds: float) -> tuple[np.ndarray, float]:
    """Curvature along the segments (exact piecewise-linear profile) on a uniform grid,
    and the grid step (``ds`` adjusted so the grid ends on the last segment's end)."""
    knots_s = [0.0]
    knots_k = [0.0]
    s = 0.0
    for seg in segments:
        if isinstance(seg, Straight):
            s += seg.length
            knots_s.append(s)
            knots_k.append(0.0)
        else:
            k = math.copysign(1.0 / seg.radius, seg.angle)
            arc = seg.arc_length()
            for length, kk in ((seg.transition, k), (arc, k), (seg.transition, 0.0)):
                s += length
                knots_s.append(s)
                knots_k.append(kk)
    total = knots_s[-1]
    m = int(round(total / ds)) + 1
    grid = np.linspace(0.0, total, m)
    # np.interp with repeated knots (zero-length pieces) keeps the steps where they belong
    return np.interp(grid, np.asarray(knots_s), np.asarray(knots_k)), float(total / (m - 1))


def path_from_segments(segments: Sequence[Straight | Turn], ds: float = 0.1, x0: float = 0.0,
                       y0: float = 0.0, psi0: float = 0.0) -> Path:
    """An open path from straights and turns.

    Parameters
    ----------
    segments : sequence of Straight or Turn
        The pieces, in driving order.
    ds : float
        Wanted arc-length step, m (adjusted slightly so the grid ends on the last segment).
    x0, y0 : float
        Start position in the world frame, m.
    psi0 : float
        Start heading, rad (from +x towards +y).
    """
    kappa, step = _curvature_profile(segments, ds)
    return Path.from_curvature(kappa, step, x0, y0, psi0)


def closed_circuit(segments: Sequence[Straight | Turn], closing: tuple[int, int],
                   ds: float = 0.1) -> Path:
    """A closed circuit from straights and turns whose angles add up to +-2 pi.

    The lengths of the two :class:`Straight` segments at indices ``closing`` are solved for so
    that the path ends where it started (they must not be parallel); the values given for them
    are ignored.

    Parameters
    ----------
    segments : sequence of Straight or Turn
        The pieces, in driving order; the turn angles must add up to +-2 pi.
    closing : tuple of int
        Indices in ``segments`` of the two straights whose lengths close the circuit.
    ds : float
        Wanted arc-length step, m.

    Raises
    ------
    ValueError
        If the turns do not add up to a full turn, or the closing straights come out negative.
    """
    total = sum(seg.angle for seg in segments if isinstance(seg, Turn))
    if abs(abs(total) - 2.0 * math.pi) > 1e-9:
        raise ValueError(f"the turns add up to {math.degrees(total):.3f} deg, not +-360 deg")
    i, j = closing
    segs = list(segments)
    if not (isinstance(segs[i], Straight) and isinstance(segs[j], Straight)):
        raise ValueError("the closing segments must be straights")

    def end_point(li: float, lj: float) -> np.ndarray:
        trial = list(segs)
        trial[i], trial[j] = Straight(li), Straight(lj)
        p = path_from_segments(trial, ds=ds)
        return np.array([p.x[-1], p.y[-1]])

    p0 = end_point(0.0, 0.0)
    ui = end_point(1.0, 0.0) - p0
    uj = end_point(0.0, 1.0) - p0
    li, lj = np.linalg.solve(np.column_stack([ui, uj]), -p0)
    if li <= 0 or lj <= 0:
        raise ValueError(f"closing straights come out as {li:.1f} m and {lj:.1f} m")
    segs[i], segs[j] = Straight(float(li)), Straight(float(lj))
    kappa, step = _curvature_profile(segs, ds)
    p = Path.from_curvature(kappa, step, closed=True)
    # remove the tiny residual of the discrete integration so the circuit closes exactly
    frac = np.linspace(0.0, 1.0, p.x.shape[0])
    return Path(ds=p.ds, x=p.x - frac * (p.x[-1] - p.x[0]), y=p.y - frac * (p.y[-1] - p.y[0]),
                psi=p.psi, kappa=p.kappa, closed=True)


# ---------------------------------------------------------------------- ISO 3888-1
@dataclass(frozen=True)
class ConeLane:
    """A lane marked by cones.

    Parameters
    ----------
    x_start, x_end : float
        Where the lane begins and ends along world x, m.
    y_right, y_left : float
        Lateral positions (world y, positive left) of the right and left cone rows, m.
    """

    x_start: float
    x_end: float
    y_right: float
    y_left: float

    @property
    def centre(self) -> float:
        """Lateral position of the lane centre, m."""
        return 0.5 * (self.y_left + self.y_right)

    @property
    def width(self) -> float:
        """Lane width, m."""
        return self.y_left - self.y_right


def iso3888_1_lanes(vehicle_width: float, x_start: float = 0.0) -> list[ConeLane]:
    """Cone lanes of the ISO 3888-1 double lane change (a left lane change).

    ISO 3888-1:2018 Table 1, with ``b`` the vehicle width: section 1 (entry lane) 15 m long,
    ``1.1 b + 0.25`` wide; section 2, 30 m, free; section 3 (side lane) 25 m long,
    ``1.2 b + 0.25`` wide, offset 3.5 m to the left; section 4, 25 m, free; section 5 (exit
    lane) 15 m long and section 6 another 15 m, ``1.3 b + 0.25`` wide. The offset is read as
    the shift of the right-hand cone row between sections 1 and 3; the right-hand cone rows
    of sections 1, 5 and 6 are aligned (the layout of the standard's figure).

    Parameters
    ----------
    vehicle_width : float
        The car's width ``b``, m.
    x_start : float
        World x of the entry lane's first cones, m.

    Returns
    -------
    list of ConeLane
        Sections 1, 3, 5 and 6 (the free sections 2 and 4 have no cones).
    """
    b = vehicle_width
    w1, w3, w5 = 1.1 * b + 0.25, 1.2 * b + 0.25, 1.3 * b + 0.25
    r1 = -0.5 * w1
    r3 = r1 + 3.5
    x = x_start
    lanes = [ConeLane(x, x + 15.0, r1, r1 + w1)]
    x += 15.0 + 30.0
    lanes.append(ConeLane(x, x + 25.0, r3, r3 + w3))
    x += 25.0 + 25.0
    lanes.append(ConeLane(x, x + 15.0, r1, r1 + w5))
    lanes.append(ConeLane(x + 15.0, x + 30.0, r1, r1 + w5))
    return lanes


def smooth_lateral_profile(x: np.ndarray, target: np.ndarray, weight: np.ndarray,
                           jerk_weight: float = 3.0) -> np.ndarray:
    """The smoothest lateral position ``y(x)`` that stays near ``target`` where it is weighted.

    Minimises ``sum (y'')^2 + jerk_weight sum (y''')^2 + sum weight (y - target)^2`` on the
    uniform grid ``x`` (finite differences; a banded linear system, solved exactly). The
    curvature term stands for the steering effort, the third-derivative term for the steering
    rate: the driver's path.

    Parameters
    ----------
    x : ndarray, shape (M,)
        Uniform grid, m.
    target, weight : ndarray, shape (M,)
        Wanted lateral position (m) and its weight (1/m^4; 0 where free).
    jerk_weight : float
        Weight of the curvature-rate term, m^2.

    Returns
    -------
    ndarray, shape (M,)
    """
    n = x.shape[0]
    step = float(x[1] - x[0])
    e = np.ones(n)
    d2 = sparse.diags([e[:-2], -2.0 * e[:-2], e[:-2]], [0, 1, 2], shape=(n - 2, n)) / step ** 2
    d3 = sparse.diags([-e[:-3], 3.0 * e[:-3], -3.0 * e[:-3], e[:-3]], [0, 1, 2, 3],
                      shape=(n - 3, n)) / step ** 3
    q = (d2.T @ d2 + jerk_weight * (d3.T @ d3) + sparse.diags(weight)).tocsc()
    return spsolve(q, weight * target)


def _path_from_profile(x: np.ndarray, y: np.ndarray, run_out: float, ds: float) -> Path:
    """Resample a lateral profile (cubic spline) finely, continue it straight for ``run_out``
    m at its final lateral position, and build the path."""
    spline = CubicSpline(x, y, bc_type="clamped")
    x_end = float(x[-1])
    xf = np.arange(0.0, x_end + run_out + 0.01, 0.02)
    yf = np.where(xf <= x_end, spline(np.minimum(xf, x_end)), float(y[-1]))
    return Path.from_xy(xf, yf, ds=ds)


def lane_change_path(vehicle_width: float, approach: float = 60.0, run_out: float = 400.0,
                     ds: float = 0.1, centre_weight: float = 0.01,
                     jerk_weight: float = 3.0) -> tuple[Path, list[ConeLane]]:
    """A path through the ISO 3888-1 double lane change, and its cone lanes.

    The lanes start at ``x = approach``. The lateral position of the path (for the car's CG) is
    the :func:`smooth_lateral_profile` that keeps near the lane centres (weight
    ``centre_weight`` inside the lanes), with ``y = 0`` over the first 30 m and on the exit
    lane's centre from 40 m after its end (weight 1 there). The default weights are the
    lightest pull to the lane centres that keeps the whole body inside the cones at the
    ``lane-change`` scenario's 80 km/h, so the path stays as smooth as the lanes allow.

    Parameters
    ----------
    vehicle_width : float
        Of the car, m (sizes the lanes).
    approach : float
        Straight before the entry lane, m.
    run_out : float
        Straight after the last lane, m.
    ds : float
        Arc-length step of the returned path, m.
    centre_weight, jerk_weight : float
        Weights of the lane-centre and the curvature-rate terms, 1/m^4 and m^2.
    """
    lanes = iso3888_1_lanes(vehicle_width, approach)
    x_end = lanes[-1].x_end + 40.0
    x = np.arange(0.0, x_end + 30.0 + 0.125, 0.25)
    target = np.zeros_like(x)
    weight = np.zeros_like(x)
    for lane in lanes:
        inside = (x >= lane.x_start) & (x <= lane.x_end)
        target[inside] = lane.centre
        weight[inside] = centre_weight
    weight[x <= 30.0] = 1.0
    tail = x >= x_end - 1e-9
    weight[tail] = 1.0
    target[tail] = lanes[-1].centre
    y = smooth_lateral_profile(x, target, weight, jerk_weight)
    return _path_from_profile(x, y, run_out, ds), lanes


def slalom_path(cone_spacing: float = 18.0, n_cones: int = 8, clearance: float = 1.0,
                approach: float = 40.0, run_out: float = 300.0, ds: float = 0.1,
                jerk_weight: float = 3.0) -> Path:
    """A slalom through ``n_cones`` cones on the x axis, ``cone_spacing`` m apart, the first at
    ``x = approach``.

    The CG passes each cone at ``clearance`` m to alternate sides (left of the first). Between
    the first and the last cone the path follows the two-harmonic wave
    ``y = A (cos u - b cos 3u)``, ``u = pi (x - x_1) / spacing``, ``A = clearance / (1 - b)``,
    ``b = 0.0175``, which needs less peak curvature than a sine of the same clearance; the
    entry from and the exit to the straight (1.5 spacings each) are the
    :func:`smooth_lateral_profile` joining the two (``approach`` must exceed 1.5 spacings).

    Parameters
    ----------
    cone_spacing : float
        Distance between neighbouring cones along x, m.
    n_cones : int
        Number of cones.
    clearance : float
        Lateral distance of the CG from each cone as it passes, m.
    approach : float
        Straight before the first cone, m.
    run_out : float
        Straight after the exit, m.
    ds : float
        Arc-length step of the returned path, m.
    jerk_weight : float
        Weight of the curvature-rate term of :func:`smooth_lateral_profile`, m^2.
    """
    b3 = 0.0175
    amp = clearance / (1.0 - b3)
    last = approach + cone_spacing * (n_cones - 1)
    lead = 1.5 * cone_spacing
    x_end = last + lead
    x = np.arange(0.0, x_end + 30.0 + 0.125, 0.25)
    u = math.pi * (x - approach) / cone_spacing
    target = np.zeros_like(x)
    weight = np.zeros_like(x)
    weight[(x <= approach - lead) | (x >= x_end - 1e-9)] = 1.0
    inside = (x >= approach - 1e-9) & (x <= last + 1e-9)
    target[inside] = amp * (np.cos(u[inside]) - b3 * np.cos(3.0 * u[inside]))
    weight[inside] = 1.0
    y = smooth_lateral_profile(x, target, weight, jerk_weight)
    return _path_from_profile(x, y, run_out, ds)
