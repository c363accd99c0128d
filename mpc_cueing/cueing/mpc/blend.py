"""The blend prediction of the reference over the horizon, and the filter state it carries.

A preview that carries no prediction (``hold.predictor = "blend"``), or every preview
(``predictor.kind = "blend"``), is replaced by: the low-passed reference deviation held over
the horizon, plus the band-limited rest (a first-order low-pass of ``dev - lp``) decaying,
plus what the band limit removes on horizon sample 0 only (see
:class:`~mpc_cueing.cueing.mpc.preview_settings.HoldSettings`). The two low-passes run on every
control step, whichever preview the step gets, so that a held preview after a true one starts
from the reference's recent past. The gains are :class:`~.problem.MPCProblem`'s.
"""

from __future__ import annotations

import numpy as np

from .qp import CondensedQP

__all__ = ["BlendPrediction"]


class BlendPrediction:
    """The blend prediction's filter state (the low-pass and the band limit) and its use.

    Deviations are from rest, ``(f - (0, 0, g), omega)`` in the channel order f_x, f_y, f_z,
    omega_x, omega_y, omega_z (m/s^2, rad/s).

    Parameters
    ----------
    lp_gain : ndarray, shape (6,)
        One-step gains of the low-pass of the reference deviation.
    decay : ndarray, shape (H, 6)
        Weight of the band-limited rest at each horizon sample.
    band_gain : ndarray, shape (6,), or None
        One-step gains of the band limit of the rest ``dev - lp`` (1 on a channel without
        one); None: no channel has one, the decaying part is the rest itself.
    first : ndarray, shape (H, 6)
        1 on horizon sample 0, else 0: where what the band limit removes is kept.

    Attributes
    ----------
    lp : ndarray, shape (6,)
        The low-passed reference deviation (after the first :meth:`update`).
    band : ndarray, shape (6,)
        The band-limited rest (zeros while ``band_gain`` is None).
    """

    def __init__(self, lp_gain: np.ndarray, decay: np.ndarray, band_gain: np.ndarray | None,
                 first: np.ndarray) -> None:
        self.lp_gain, self.decay, self.band_gain, self.first = lp_gain, decay, band_gain, first
        self.lp = np.zeros(6)
        self.band = np.zeros(6)

    def update(self, ref_dev: np.ndarray, start: bool) -> None:
        """Advance both low-passes by one control step on the reference deviation.

        Parameters
        ----------
        ref_dev : ndarray, shape (6,)
            The current reference sample's deviation from rest.
        start : bool
            Whether this is a run's first step: the low-pass starts at this sample (the
            harness starts the perception in the steady state of the first sample), the band
            limit at zero.
        """
        if start:
            self.lp = ref_dev.copy()
            self.band = np.zeros(6)
        self.lp = self.lp + self.lp_gain * (ref_dev - self.lp)
        if self.band_gain is not None:
            # the band limit of the rest (a channel without one: the rest, exactly)
            rest = ref_dev - self.lp
            self.band = np.where(self.band_gain == 1.0, rest, self.band
                                 + self.band_gain * (rest - self.band))

    def __call__(self, ref_dev: np.ndarray) -> np.ndarray:
        """The prediction ``r`` over the horizon, flattened.

        Parameters
        ----------
        ref_dev : ndarray, shape (6,)
            The current reference sample's deviation from rest.

        Returns
        -------
        ndarray, shape (H * 6,)
            Horizon sample by sample: the low-passed deviation held, the band-limited rest
            decaying, what the band limit removes in horizon sample 0 only.
        """
        if self.band_gain is None:
            return (self.lp[None, :] + self.decay * (ref_dev - self.lp)[None, :]).ravel()
        return (self.lp[None, :] + self.decay * self.band[None, :]
                + self.first * (ref_dev - self.lp - self.band)[None, :]).ravel()

    def linear_term(self, qc: CondensedQP, ref_dev: np.ndarray) -> np.ndarray:
        """``Q_r r`` of the prediction, from the QP's horizon sums of ``Q_r`` (three products
        with (nu, 6) matrices instead of one with the whole ``r``).

        Parameters
        ----------
        qc : CondensedQP
            The QP whose cost takes the prediction (at its current linearisation).
        ref_dev : ndarray, shape (6,)
            The current reference sample's deviation from rest.

        Returns
        -------
        ndarray, shape (nu,)
            The reference's part of the cost's linear term.
        """
        S, D = qc.reference_sums(self.decay)
        if self.band_gain is None:
            return S @ self.lp + D @ (ref_dev - self.lp)
        return (S @ self.lp + D @ self.band
                + qc.reference_sums(self.first)[1] @ (ref_dev - self.lp - self.band))

    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of the gains, as the C export takes them.

        Returns
        -------
        (lp_gain, decay, band_gain)
            ``lp_gain`` (6,), ``decay`` (H, 6), ``band_gain`` (6,) (ones when there is no
            band limit: ``band = dev - lp``).
        """
        band = np.ones(6) if self.band_gain is None else np.array(self.band_gain, float)
        return np.array(self.lp_gain, dtype=float), np.array(self.decay, dtype=float), band
