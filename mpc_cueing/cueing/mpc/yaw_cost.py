"""The yaw linearisation of the MPC's perceived-error cost: the part of
:class:`~mpc_cueing.cueing.mpc.qp.CondensedQP` that moves ``P``, ``Q_s``, ``Q_z`` and ``Q_r``
with the yaw the model is linearised about (:meth:`YawCost.set_yaw`), and the horizon sums
of ``Q_r`` that a held or decaying reference takes instead of ``Q_r`` itself
(:meth:`YawCost.reference_sums`).

Everything here is linear (``Q_z``, ``Q_r``) or bilinear (``P``, ``Q_s``) in the lifted outputs,
whose yaw dependence is ``X0 + cos X_c + sin X_s``; the parts are formed once by the QP's
assembly, so a relinearisation inside a control step adds a few matrices.
"""

from __future__ import annotations

import math

import numpy as np

from .lifted import at_yaw

__all__ = ["YawCost"]


class YawCost:
    """The yaw-dependent cost terms of :class:`~mpc_cueing.cueing.mpc.qp.CondensedQP` (a
    base class of it: the attributes are the QP's, set by its assembly)."""

    def _linear_terms(self, Ge_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q_z``, ``Q_r`` (before the factor 2) of a lifted ``Gam_e``: linear in it."""
        Ge_w = (Ge_raw.reshape(self.H * 6, self.nu) * self.sa * self._Wev[:, None]).T
        return Ge_w @ self._Psi, -(Ge_w @ self._Xi)

    def _perception_terms(self, Phi_e: np.ndarray, Gam_e: np.ndarray
                          ) -> tuple[np.ndarray, ...]:
        """``P_e, Q_s_e, Q_z, Q_r`` (before the factor 2) of the perceived-error cost for the
        lifted outputs ``Phi_e``, ``Gam_e``; ``Q_z``, ``Q_r`` from the precomputed yaw parts
        when there are some (a product with the (6H, 6H) ``Xi`` is too slow for a step)."""
        H, nu = self.H, self.nu
        Ge = Gam_e.reshape(H * 6, nu) * self.sa
        Ge_w = (Ge * self._Wev[:, None]).T  # (nu, 6H)
        P_e = Ge_w @ Ge
        Qs_e = Ge_w @ Phi_e.reshape(H * 6, self.ns)
        if self.lifted.yaw_parts is None:
            Q_z, Q_r = Ge_w @ self._Psi, -(Ge_w @ self._Xi)
        else:
            Q_z, Q_r = at_yaw(tuple(self._Q_zr_parts), self.yaw)
        return P_e, Qs_e, Q_z, Q_r

    @property
    def yaw_dependent(self) -> bool:
        """Whether :meth:`set_yaw` can change the problem."""
        return self.lifted.yaw_parts is not None

    def set_yaw(self, yaw: float) -> None:
        """Relinearise the perceived-error cost about a platform yaw.

        ``P`` (on :attr:`P_mask`), ``Q_s``, ``Q_z`` and ``Q_r`` change, the constraints do not
        (they are on the DOF coordinates). A no-op on a model without yaw dependence.

        Parameters
        ----------
        yaw : float
            The platform's yaw, rad.
        """
        if not self.yaw_dependent:
            return
        self.yaw = float(yaw)
        w = (1.0, math.cos(self.yaw), math.sin(self.yaw))
        # P = 2 (P_rest + sym(P_e)), the sums in the order of the plain formula (the same
        # numbers) but in the QP's buffers: no temporaries of (nu, nu) but one
        nu = self.nu
        P_e, tmp = self._P_buf, self._P_tmp
        P_e.fill(0.0)
        for i in range(3):
            for j in range(3):
                np.multiply(self._P_e_parts[i][j], w[i] * w[j], out=tmp)
                P_e += tmp
        np.add(P_e, P_e.T, out=tmp)
        tmp *= 0.5
        tmp += self._P_rest
        np.multiply(tmp, 2.0, out=self.P[:nu, :nu])
        Qs_e = sum(w[i] * w[j] * self._Qs_e_parts[i][j] for i in range(3) for j in range(3))
        self.Q_s = 2.0 * (self._Qs_rest + Qs_e)
        self.Q_z = 2.0 * (self._Q_zr_parts[0][0] + w[1] * self._Q_zr_parts[1][0]
                          + w[2] * self._Q_zr_parts[2][0])
        # Q_r (nu, 6 H) is only formed when read: a held or decaying reference takes its
        # horizon sums, combined from the parts' (reference_sums)
        self._Q_r = None
        self._Qr_yaw = True
        self._ref_sums = {}

    @property
    def Q_r(self) -> np.ndarray:
        """The reference's linear cost ``q += Q_r r`` (nu, 6 H), at the current
        linearisation (formed on first read after :meth:`set_yaw`)."""
        if self._Q_r is None:
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            p0, pc, ps = self._Qr_parts
            self._Q_r = p0 + c * pc + s * ps
        return self._Q_r

    @Q_r.setter
    def Q_r(self, value: np.ndarray) -> None:
        # (another linearisation writes it: its sums come from it from now on)
        self._Q_r = value
        self._Qr_yaw = False
        self._ref_sums = {}

    def reference_sums(self, decay: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray | None]:
        """``Q_r`` summed over the horizon, and weighted by ``decay`` and summed.

        ``Q_r r`` of a reference that is one deviation held (``r_i = c``) is ``S c``, of a
        decaying one (``r_i = decay_i * c``) ``D c``: a step then costs a (nu, 6) product
        instead of the (nu, 6 H) one. Kept until :meth:`set_yaw` changes ``Q_r``.

        Parameters
        ----------
        decay : ndarray, shape (H, 6), optional
            Per-sample weights of a decaying reference.

        Returns
        -------
        S : ndarray, shape (nu, 6)
            ``Q_r`` summed over the horizon.
        D : ndarray, shape (nu, 6) or None
            ``Q_r`` weighted by ``decay`` and summed; None without ``decay``.
        """
        cache = self._ref_sums
        key = None if decay is None else id(decay)
        hit = cache.get(key)
        if hit is None or hit[0] is not decay:
            if self._Qr_yaw:
                sums, decays = self._Qr_part_sums, None
                if decay is not None:
                    got = self._Qr_part_decays.get(key)
                    if got is None or got[0] is not decay:
                        got = self._Qr_part_decays[key] = (
                            decay, [_decay_sum(q, decay, self.nu, self.H)
                                    for q in self._Qr_parts])
                    decays = got[1]
                c, s = math.cos(self.yaw), math.sin(self.yaw)
                S = sums[0] + c * sums[1] + s * sums[2]
                D = (None if decays is None else decays[0] + c * decays[1] + s * decays[2])
            else:
                Qr3 = self.Q_r.reshape(self.nu, self.H, 6)
                S = Qr3.sum(axis=1)
                D = None if decay is None else _decay_sum(self.Q_r, decay, self.nu, self.H)
            hit = cache[key] = (decay, S, D)
        return hit[1], hit[2]


def _decay_sum(Q_r: np.ndarray, decay: np.ndarray, nu: int, H: int) -> np.ndarray:
    """``sum_h Q_r[:, h, c] decay[h, c]`` (nu, 6) of a (nu, 6 H) ``Q_r``: one matrix product
    with the decay spread on a (6 H, 6) block column (einsum's loop costs far more)."""
    E = np.zeros((H, 6, 6))
    idx = np.arange(6)
    E[:, idx, idx] = decay
    return Q_r @ E.reshape(H * 6, 6)
