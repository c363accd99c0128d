"""False-cue control in the MPC's cost: perceived rotation below the canals' threshold is free,
rotation beyond it is not (and, optionally, the same for the otoliths' specific force).

Tilt coordination buys a sustained specific force with a rotation of the platform; the
semicircular canals feel that rotation when its perceived rate exceeds their threshold, and a
rotation the vehicle does not make is a false cue (:func:`mpc_cueing.metrics.false_cue_events`).
The quadratic perceived-error cost weighs such a rotation like any other error, so the plan
trades it against force freely. This term adds a hinge: for each rotation channel ``c`` with
a weight and each hinge instant ``k`` of the horizon, a slack ``s_k`` (in perceived thresholds)
with the rows::

    y_k / thr_c - s_k <= hi_k,     y_k / thr_c + s_k >= lo_k,     s_k >= 0,

``y_k`` the simulator's perceived rate (affine in the block inputs), ``hi_k = max(theta,
y_ref_k / thr_c)``, ``lo_k = min(-theta, y_ref_k / thr_c)`` with ``y_ref`` the vehicle's
perceived rate over the predicted reference and ``theta`` the threshold factor. At the
optimum ``s_k`` is the distance of ``y_k`` from the band ``[lo_k, hi_k]``: zero while the
perceived rotation stays below threshold (or between zero and what the vehicle itself does),
linear beyond it. Its cost is ``w_c tau_k (s_k + epsilon s_k^2)`` (``tau_k`` the horizon time
the instant stands for, s): linear, with a small quadratic part (:data:`QUADRATIC`) so the
Hessian stays positive definite for the active-set backend. A rotation the vehicle makes
itself is never penalised by the hinge (the band reaches it), only one of the wrong sign or
one the vehicle does not make, the two kinds the metrics count.

The same rows on a specific-force channel (``force_weight``) penalise a perceived force
beyond the otoliths' threshold that the vehicle does not have: the force a tilt leaves when
the vehicle's has gone, a rail's washout. The channel's ``y`` is then the perceived specific
force's deviation from rest.

A tilt's own dip of f_z is the one false cue these rows cannot see: the prediction model is
linearised about level, where ``d f_z / d theta = 0``, while a held tilt ``theta`` leaves a
perceived f_z deviation of about ``G0 g (1 - cos theta)``, above the f_z threshold beyond
about 14 deg with the Reid-Nahon otoliths. ``G0`` is their peak gain (0.89), not their
static gain (0.4): a tilt held for the seconds of a corner is felt before the otoliths' slow
pole (5.3 s) lets the perceived force fall to the static gain. The deviation is convex in
the tilt, so the hinge takes it as rows on the roll and pitch positions themselves
(``tilt_weight``): ``y = theta_band phi / phi_band`` with ``phi_band`` the angle whose
deviation is ``theta_band`` f_z thresholds, the band ``[-theta_band, theta_band]``, and a
cost per unit of ``y`` beyond it equal to the deviation's slope there in f_z thresholds
(about 2): the tangent of the true deviation at the band's edge, a lower bound of it beyond.
Roll and pitch are hinged apart (a box, not the disc ``phi^2 + theta^2 <= phi_band^2``: a
combined tilt at both edges dips by about twice the threshold before it costs). These rows
read neither perception state (their ``Psi`` and ``Xi`` are zero: the vehicle does not
tilt), so every consumer of the hinge's matrices, the C export too, takes them as they are.

The rotation rows of the perceived output do not depend on the platform's yaw (the canals
read the Euler-angle rates; the yaw linearisation of
:class:`~mpc_cueing.cueing.mpc.model.PredictionModel` rotates the translational
accelerations only), so the rows are built once. The force rows are built once too, at
neutral yaw: on a platform that yaws they are those of the neutral-yaw linearisation (a
hinge of a force in the platform's frame turned by the yaw), which the C export keeps for
the whole QP anyway.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...constants import G as GRAVITY

__all__ = ["FalseCueRows", "QUADRATIC", "false_cue_points", "tilt_band"]

#: Quadratic part of the hinge's cost relative to its linear part, per threshold: the
#: hinge is linear to this fraction over the first threshold beyond the band.
QUADRATIC = 1e-2

#: The channels (indices in f_x .. omega_z) the hinge may act on, in its weights' order.
CHANNELS = (0, 1, 2, 3, 4, 5)


def tilt_band(threshold: float, f_z_threshold: float, gain: float) -> tuple[float, float]:
    """The tilt at which a held tilt's perceived f_z deviation reaches the band, and the
    deviation's slope there.

    Parameters
    ----------
    threshold : float
        The band's half width in perceived thresholds (``theta_band`` > 0).
    f_z_threshold : float
        The perceived f_z threshold, m/s^2 (as the model perceives it).
    gain : float
        The otoliths' gain on f_z (perceived per sensed specific force).

    Returns
    -------
    (float, float)
        ``phi_band``, rad, with ``gain g (1 - cos phi_band) = threshold f_z_threshold``
        (pi/2 when no tilt reaches it), and the slope of the deviation at ``phi_band`` in f_z
        thresholds per unit of ``y = threshold phi / phi_band``.

    Examples
    --------
    >>> phi, slope = tilt_band(1.0, 0.249, 1.0)
    >>> round(float(np.degrees(phi)), 1), round(slope, 2)
    (12.9, 1.99)
    """
    c = 1.0 - threshold * f_z_threshold / (gain * GRAVITY)
    phi = float(np.arccos(np.clip(c, 0.0, 1.0)))
    slope = gain * GRAVITY * np.sin(phi) * phi / (f_z_threshold * threshold)
    return phi, float(slope)


def false_cue_points(blocks: tuple[int, ...] | list[int], n_points: int) -> np.ndarray:
    """The hinge instants: sample 0 (the move applied now), the ends of the blocks, thinned
    geometrically to ``n_points`` when there are more (dense at the start, where the plan is
    applied), and the last sample.

    Parameters
    ----------
    blocks : sequence of int
        The move blocks' lengths, samples.
    n_points : int
        The most block ends kept.

    Returns
    -------
    ndarray of int
        Sample indices, increasing.
    """
    ends = np.cumsum(np.asarray(blocks, int)) - 1
    if ends.size > n_points:
        pick = np.unique(np.round(np.geomspace(1, ends.size, n_points)).astype(int) - 1)
        ends = ends[pick]
    return np.array(sorted({0, int(ends[-1])} | {int(e) for e in ends}), dtype=int)


class FalseCueRows:
    """The hinge's slacks, rows and cost for a lifted model (see the module docstring).

    Parameters
    ----------
    lifted : LiftedModel
        The lifted prediction (its yaw-0 outputs; the rotation rows do not depend on yaw).
    sa : ndarray, shape (nu,)
        Input scaling (``U = sa * U~``) of the condensed QP.
    thresholds : ndarray, shape (6,)
        Perceived thresholds of the six channels (SI, as the model perceives them).
    weights : ndarray, shape (6,)
        Hinge weight of f_x, f_y, f_z, omega_x, omega_y, omega_z (per threshold beyond the
        band, per second); 0 = no hinge on that channel.
    n_points : int
        Hinge instants in the horizon (:func:`false_cue_points`).
    threshold : float
        The band's half width in perceived thresholds (``theta``).
    dt : float
        Control step, s.
    tilt_weight : float
        Cost of a tilt's perceived f_z deviation beyond the band, per f_z threshold, per
        second (see the module docstring); 0 = no tilt rows.
    tilt_states : sequence of int
        The roll and pitch positions' indices in the platform state (none: no tilt rows).
    gain : float
        The otoliths' gain on f_z for a tilt held for seconds (their peak gain).

    Attributes
    ----------
    K : int
        Number of slacks: the perceived channels' (instants x channels, instant-major), then
        the tilt rows' (instants x tilts, instant-major).
    channels : ndarray of int
        The channels (0..5) with a hinge.
    tilt_states : ndarray of int
        The state indices of the hinged tilts.
    tilt_angle : float
        ``phi_band``, rad (:func:`tilt_band`; nan without tilt rows).
    points : ndarray of int
        The hinge instants.
    q : ndarray, shape (K,)
        Linear cost of the slacks (QP convention ``x' P x / 2 + q' x``).
    p_diag : ndarray, shape (K,)
        Diagonal of ``P`` on the slacks.
    """

    def __init__(self, lifted: Any, sa: np.ndarray, thresholds: np.ndarray,
                 weights: np.ndarray, n_points: int, threshold: float, dt: float,
                 tilt_weight: float = 0.0, tilt_states: Any = (),
                 gain: float = 1.0) -> None:
        w = np.asarray(weights, float)
        self.channels = np.array([CHANNELS[i] for i in np.flatnonzero(w > 0)], dtype=int)
        self.points = false_cue_points(lifted.blocks, n_points)
        H = lifted.H
        thr_all = np.asarray(thresholds, float)
        thr = thr_all[self.channels]
        npt, nch = self.points.size, self.channels.size
        k_rate = npt * nch
        self.threshold = float(threshold)
        pts, ch = self.points, self.channels
        inv = np.tile(1.0 / thr, npt)  # (k_rate,), instant-major
        nu, ns, nz = lifted.Gam_e.shape[-1], lifted.Phi_e.shape[-1], lifted.Psi.shape[-1]
        G = [lifted.Gam_e[pts][:, ch, :].reshape(k_rate, nu) * sa[None, :] * inv[:, None]]
        Phi = [lifted.Phi_e[pts][:, ch, :].reshape(k_rate, ns) * inv[:, None]]
        Psi = [lifted.Psi[pts][:, ch, :].reshape(k_rate, nz) * inv[:, None]]
        rows = (6 * pts[:, None] + ch[None, :]).ravel()
        Xi = [lifted.Xi[rows] * inv[:, None]]
        # each instant stands for the horizon time between the midpoints to its neighbours
        t = pts.astype(float)
        edges = np.concatenate([[-0.5], 0.5 * (t[1:] + t[:-1]), [H - 0.5]])
        tau = np.diff(edges) * dt
        wk = [np.repeat(tau, nch) * np.tile(w[ch], npt)]
        self.tilt_states = np.asarray(tilt_states if tilt_weight > 0 else (), dtype=int)
        self.tilt_angle = math.nan
        nt = self.tilt_states.size
        if nt:
            phi, slope = tilt_band(self.threshold, float(thr_all[2]), gain)
            self.tilt_angle = phi
            st = self.tilt_states
            k_tilt = npt * nt
            scale = self.threshold / phi  # y = theta_band tilt / phi_band
            G.append(lifted.Gam_s[pts][:, st, :].reshape(k_tilt, nu) * sa[None, :] * scale)
            Phi.append(lifted.Phi_s[pts][:, st, :].reshape(k_tilt, ns) * scale)
            Psi.append(np.zeros((k_tilt, nz)))
            Xi.append(np.zeros((k_tilt, Xi[0].shape[1])))
            wk.append(np.repeat(tau, nt) * float(tilt_weight) * slope)
        self.G, self.Phi, self.Psi, self.Xi = (np.vstack(a) for a in (G, Phi, Psi, Xi))
        self.K = self.G.shape[0]
        self.q = np.concatenate(wk)
        self.p_diag = 2.0 * QUADRATIC * self.q

    def perceived(self, s0: np.ndarray, z_sim: np.ndarray, x_u: np.ndarray) -> np.ndarray:
        """The simulator's perceived rates at the hinge instants (the prediction the rows
        constrain).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).
        z_sim : ndarray, shape (nz,)
            The simulator's perception state.
        x_u : ndarray, shape (nu,)
            The QP's (scaled) inputs.

        Returns
        -------
        ndarray, shape (K,)
            In perceived thresholds (the tilt rows: ``y``, see the module docstring).
        """
        return self.Phi @ s0 + self.Psi @ z_sim + self.G @ x_u

    def band(self, z_veh: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The band the simulator's perceived rates may take freely.

        Parameters
        ----------
        z_veh : ndarray, shape (nz,)
            The vehicle's perception state.
        r : ndarray, shape (H * 6,)
            The predicted reference deviation from rest over the horizon.

        Returns
        -------
        (ndarray, ndarray)
            ``lo, hi``, shape (K,), in perceived thresholds.
        """
        y_ref = self.Psi @ z_veh + self.Xi @ r
        return np.minimum(-self.threshold, y_ref), np.maximum(self.threshold, y_ref)

    def bounds(self, s0: np.ndarray, z_sim: np.ndarray, z_veh: np.ndarray, r: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """The hinge rows' bounds (the affine part of ``y`` moved to the bound side).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state.
        z_sim, z_veh : ndarray, shape (nz,)
            The simulator's and the vehicle's perception states.
        r : ndarray, shape (H * 6,)
            The predicted reference deviation from rest over the horizon.

        Returns
        -------
        (ndarray, ndarray)
            ``(u_hi, l_lo)``: the upper bound of the ``y - s`` rows and the lower bound of
            the ``y + s`` rows, shape (K,).
        """
        off = self.Phi @ s0 + self.Psi @ z_sim
        lo, hi = self.band(z_veh, r)
        return hi - off, lo - off
