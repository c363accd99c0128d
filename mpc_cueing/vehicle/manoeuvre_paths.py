"""The reference paths of the standard manoeuvres: the cone lanes of ISO 3888-1
(:func:`iso3888_1_lanes`), a lane change (:func:`lane_change_path`) and a slalom
(:func:`slalom_path`), built on a smooth lateral offset profile
(:func:`smooth_lateral_profile`). The path type is :class:`mpc_cueing.vehicle.curve.Path`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import CubicSpline
from scipy.sparse.linalg import spsolve

from .curve import Path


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
