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

from .curve import Path
from .manoeuvre_paths import (
    ConeLane,
    iso3888_1_lanes,
    lane_change_path,
    slalom_path,
    smooth_lateral_profile,
)

__all__ = ["Path", "Straight", "Turn", "path_from_segments", "closed_circuit",
           "smooth_lateral_profile", "ConeLane", "iso3888_1_lanes", "lane_change_path",
           "slalom_path"]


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
