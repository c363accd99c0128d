"""The path type of the driver model (:class:`Path`): a plane curve in the world frame (x, y
horizontal, z up; ISO 8855), sampled on a uniform arc-length grid, with heading and curvature;
closed (a circuit) or open. The ways to build one are in :mod:`mpc_cueing.vehicle.path`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
