"""The MPC's prediction model lifted (condensed) over a move-blocked horizon
(:class:`LiftedModel`), the move blocking (:func:`make_blocks`) and the yaw dependence of
everything linear in the model (:func:`at_yaw`). The model itself is
:class:`~mpc_cueing.cueing.mpc.model.PredictionModel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .model import PredictionModel

__all__ = ["LiftedModel", "make_blocks", "at_yaw"]


def make_blocks(horizon_samples: int, n_blocks: int, first: int = 1) -> list[int]:
    """Move blocking: ``n_blocks`` lengths (samples) summing to ``horizon_samples``, the first
    ``first`` samples long and the others growing geometrically (uniform when
    ``n_blocks * first == horizon_samples``).

    Parameters
    ----------
    horizon_samples : int
        Horizon, samples.
    n_blocks : int
        Number of blocks.
    first : int
        Length of the first block, samples.

    Returns
    -------
    list of int
        The block lengths, samples.

    Raises
    ------
    ValueError
        If ``n_blocks`` is not in ``1 .. horizon_samples`` or ``first * n_blocks`` exceeds it.
    """
    H, nb, first = int(horizon_samples), int(n_blocks), int(first)
    if not 1 <= nb <= H:
        raise ValueError(f"n_blocks must be in 1..{H}, got {nb}")
    if first < 1 or first * nb > H:
        raise ValueError(f"first block of {first} samples: n_blocks * first must be <= {H}")
    if nb == 1:
        return [H]
    if first * nb == H:
        return [first] * nb
    # geometric ratio r > 1 with first * sum_{i<nb} r^i = H
    def total(r: float) -> float:
        return first * sum(r ** i for i in range(nb))

    lo, hi = 1.0, 2.0
    while total(hi) < H:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if total(mid) < H:
            lo = mid
        else:
            hi = mid
    raw = first * hi ** np.arange(nb)
    lengths = np.maximum(np.round(raw).astype(int), first)
    lengths[0] = first
    # repair rounding so the lengths sum to H, from the longest blocks
    while lengths.sum() > H:
        i = int(np.argmax(lengths))
        lengths[i] -= 1
    while lengths.sum() < H:
        lengths[-1] += 1
    return [int(x) for x in np.sort(lengths)]


def at_yaw(parts: tuple[tuple[np.ndarray, ...], ...], yaw: float) -> tuple[np.ndarray, ...]:
    """``X0 + cos(yaw) Xc + sin(yaw) Xs`` for each matrix of ``parts``: the yaw dependence of
    the model's linearisation and of everything linear in it.

    Parameters
    ----------
    parts : tuple of three tuples of ndarray
        ``(X0s, Xcs, Xss)``: the constant, cosine and sine parts of each matrix.
    yaw : float
        Platform yaw, rad.

    Returns
    -------
    tuple of ndarray
        One matrix per entry of ``X0s``.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return tuple(x0 + c * xc + s * xs for x0, xc, xs in zip(*parts, strict=True))


@dataclass(frozen=True, eq=False)
class LiftedModel:
    """The prediction over ``H`` samples as affine maps of the block inputs.

    With ``U`` the block accelerations (``nb * nd``, block-major), ``s0`` the platform state
    before the step (``2 nd``), ``dz = z_sim - z_veh`` the difference of the simulator's and
    the vehicle's perception states and ``r`` the reference deviation over the horizon
    (``H * 6``, sample-major), for samples ``i = 0 .. H-1`` (``i = 0`` is the move applied now):

    * platform state ``s_i = Phi_s[i] s0 + Gam_s[i] U``;
    * perceived error ``e_i = y_sim_i - y_ref_i = Phi_e[i] s0 + Psi[i] dz + Gam_e[i] U
      - Xi[i] r``;
    * acceleration ``a_i = M[i] U``.

    Attributes
    ----------
    blocks : tuple of int
        Block lengths, samples.
    block_of_sample : ndarray of int, shape (H,)
    Phi_s, Gam_s : ndarray, shapes (H, 2 nd, 2 nd), (H, 2 nd, nu)
    Phi_e, Psi, Gam_e : ndarray, shapes (H, 6, 2 nd), (H, 6, nz), (H, 6, nu)
    Xi : ndarray, shape (H * 6, H * 6)
        Lower block-triangular map of the reference deviation to its perceived deviation
        (from a zero perception state).
    yaw_parts : tuple of ndarray or None
        ``(Phi_e0, Gam_e0, Phi_ec, Gam_ec, Phi_es, Gam_es)``: ``Phi_e`` and ``Gam_e`` are linear
        in the model's ``(Cs, Ds)``, so with :attr:`PredictionModel.yaw_parts` they are
        ``X0 + cos(psi) Xc + sin(psi) Xs`` about yaw ``psi`` (see :meth:`outputs_at`); None when
        the model does not depend on the yaw.
    """

    blocks: tuple[int, ...]
    block_of_sample: np.ndarray
    Phi_s: np.ndarray
    Gam_s: np.ndarray
    Phi_e: np.ndarray
    Psi: np.ndarray
    Gam_e: np.ndarray
    Xi: np.ndarray
    yaw_parts: tuple[np.ndarray, ...] | None = None

    def outputs_at(self, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi_e, Gam_e)`` of the model linearised about rest at a platform yaw.

        Parameters
        ----------
        yaw : float
            Platform yaw, rad.

        Returns
        -------
        Phi_e, Gam_e : ndarray
            The perceived outputs' maps of the initial state and of the block inputs.
        """
        if self.yaw_parts is None:
            return self.Phi_e, self.Gam_e
        P0, G0, Pc, Gc, Ps, Gs = self.yaw_parts
        Phi_e, Gam_e = at_yaw(((P0, G0), (Pc, Gc), (Ps, Gs)), yaw)
        return Phi_e, Gam_e

    @property
    def H(self) -> int:
        return int(self.block_of_sample.size)

    @property
    def nb(self) -> int:
        return len(self.blocks)

    @classmethod
    def build(cls, model: PredictionModel, blocks: list[int]) -> LiftedModel:
        """Lift ``model`` over ``sum(blocks)`` samples by propagating the affine maps.

        Parameters
        ----------
        model : PredictionModel
            The one-step model.
        blocks : list of int
            Move-block lengths, samples (:func:`make_blocks`).

        Returns
        -------
        LiftedModel
        """
        H = int(sum(blocks))
        bos = np.repeat(np.arange(len(blocks)), blocks)
        Phi_s, Gam_s, Phi_e, Psi, Gam_e = _lift(model, blocks, model.Cs, model.Ds)
        yaw_parts: tuple[np.ndarray, ...] | None = None
        if model.yaw_parts is not None:
            C0, Cc, Csn, D0, Dc, Dsn = model.yaw_parts
            yaw_parts = ()
            for C, D in ((C0, D0), (Cc, Dc), (Csn, Dsn)):
                _, _, Pe, _, Ge = _lift(model, blocks, C, D)
                yaw_parts += (Pe, Ge)
        # reference: y_ref_i = Cz z_i + Dz r_i, z_{i+1} = Az z_i + Bz r_i (z_0 = z_veh, which is
        # in Psi through dz); Xi maps r to the forced part
        Xi = np.zeros((H * 6, H * 6))
        # impulse responses h_0 = Dz, h_k = Cz Az^{k-1} Bz
        h = np.zeros((H, 6, 6))
        h[0] = model.Dz
        P = model.Bz.copy()
        for k in range(1, H):
            h[k] = model.Cz @ P
            P = model.Az @ P
        for i in range(H):
            for j in range(i + 1):
                Xi[6 * i:6 * i + 6, 6 * j:6 * j + 6] = h[i - j]
        return cls(tuple(int(b) for b in blocks), bos, Phi_s, Gam_s, Phi_e, Psi, Gam_e, Xi,
                   yaw_parts)

    def block_map(self, nd: int) -> np.ndarray:
        """The map from the block inputs ``U`` to each sample's acceleration.

        Parameters
        ----------
        nd : int
            DOFs per block.

        Returns
        -------
        ndarray, shape (H, nd, nb * nd)
            ``M[i] @ U`` is sample ``i``'s acceleration.
        """
        H, nb = self.H, self.nb
        M = np.zeros((H, nd, nb * nd))
        for i, b in enumerate(self.block_of_sample):
            M[i, :, b * nd:(b + 1) * nd] = np.eye(nd)
        return M


def _lift(model: PredictionModel, blocks: list[int], Cs: np.ndarray, Ds: np.ndarray
          ) -> tuple[np.ndarray, ...]:
    """``Phi_s, Gam_s, Phi_e, Psi, Gam_e`` of :class:`LiftedModel` with the sensed-motion
    matrices ``Cs``, ``Ds`` (the outputs are linear in them)."""
    nd, nz = model.nd, model.nz
    ns = 2 * nd
    H = int(sum(blocks))
    nb = len(blocks)
    nu = nb * nd
    bos = np.repeat(np.arange(nb), blocks)
    Phi_s = np.zeros((H, ns, ns))
    Gam_s = np.zeros((H, ns, nu))
    Phi_e = np.zeros((H, 6, ns))
    Psi = np.zeros((H, 6, nz))
    Gam_e = np.zeros((H, 6, nu))
    # propagated: s (ns x [s0 | U]), z (nz x [s0 | dz | U])
    S_s0, S_U = np.eye(ns), np.zeros((ns, nu))
    Z_s0, Z_dz, Z_U = np.zeros((nz, ns)), np.eye(nz), np.zeros((nz, nu))
    for i in range(H):
        Msel = np.zeros((nd, nu))
        b = bos[i]
        Msel[:, b * nd:(b + 1) * nd] = np.eye(nd)
        S_s0 = model.As @ S_s0
        S_U = model.As @ S_U + model.Bs @ Msel
        Phi_s[i], Gam_s[i] = S_s0, S_U
        U_s0 = Cs @ S_s0
        U_U = Cs @ S_U + Ds @ Msel
        Phi_e[i] = model.Cz @ Z_s0 + model.Dz @ U_s0
        Psi[i] = model.Cz @ Z_dz
        Gam_e[i] = model.Cz @ Z_U + model.Dz @ U_U
        Z_s0 = model.Az @ Z_s0 + model.Bz @ U_s0
        Z_dz = model.Az @ Z_dz
        Z_U = model.Az @ Z_U + model.Bz @ U_U
    return Phi_s, Gam_s, Phi_e, Psi, Gam_e
