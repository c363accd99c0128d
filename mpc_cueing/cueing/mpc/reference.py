"""The vehicle's reference over the MPC's horizon, as the QP's cost takes it.

The harness gives each step a preview window (``oracle``, ``hold`` or ``decay``);
``predictor.kind`` says whether it is used as given (``preview``) or replaced by a prediction
from the current sample (``decay``, ``blend``), and ``hold`` what is done with a preview that
is the current sample held (:class:`~mpc_cueing.cueing.mpc.preview_settings.HoldSettings`). The
reference prediction ``r`` (H * 6) enters the cost only through ``Q_r r``: a held or decaying
``r`` (one deviation per channel, held or times a fixed decay) takes it from the horizon sums
of ``Q_r`` (:meth:`~.qp.CondensedQP.reference_sums`) without forming ``r``.
"""

from __future__ import annotations

import numpy as np

from ...perception.base import REST
from ...signals import Sample
from .blend import BlendPrediction
from .problem import MPCProblem
from .qp import CondensedQP

__all__ = ["ReferencePrediction"]


class ReferencePrediction:
    """How each step's reference over the horizon is predicted, and the state that carries.

    Deviations are from rest, ``(f - (0, 0, g), omega)`` in the channel order f_x, f_y, f_z,
    omega_x, omega_y, omega_z (m/s^2, rad/s).

    Parameters
    ----------
    problem : MPCProblem
        The problem (its horizon, ``predictor``, ``hold_blend`` and the prediction's gains).
    hold_detect : bool
        ``hold.detect``: whether a held preview is recognised.

    Attributes
    ----------
    kind : str
        ``predictor.kind``.
    decay : ndarray, shape (H, 6), or None
        The decay or blend prediction's weights over the horizon.
    blend : BlendPrediction or None
        The blend prediction and its filters (for every step, or only for held previews).
    """

    def __init__(self, problem: MPCProblem, hold_detect: bool) -> None:
        pb = problem
        self.H, self.kind, self.decay = pb.horizon_steps, pb.predictor, pb.decay
        self._hold_detect, self._hold_blend = bool(hold_detect), pb.hold_blend
        self.blend = (BlendPrediction(pb.lp_gain, pb.decay, pb.band_gain, pb.first)
                      if pb.decay is not None and (pb.predictor == "blend" or pb.hold_blend)
                      else None)

    def observe(self, ref_dev: np.ndarray, start: bool) -> None:
        """Run the blend prediction's filters on this step's sample (on every step, whichever
        preview it gets).

        Parameters
        ----------
        ref_dev : ndarray, shape (6,)
            The current reference sample's deviation from rest.
        start : bool
            Whether this is a run's first step.
        """
        if self.blend is not None:
            self.blend.update(ref_dev, start)

    def classify(self, sample: Sample, preview: np.ndarray | None
                 ) -> tuple[str, np.ndarray | None, bool]:
        """What this step's prediction is.

        Parameters
        ----------
        sample : Sample
            The current reference sample.
        preview : ndarray, shape (>= H, 6), or None
            The harness's preview window (the reference, not its deviation; None: none, the
            current sample held).

        Returns
        -------
        (kind, preview, held)
            ``kind``: ``preview`` (used as given), ``held``, ``decay`` or ``blend``;
            ``preview``: the window cut to the horizon (as given when it is not used);
            ``held``: whether it is the current sample held (its weights are the hold QP's).
        """
        kind = self.kind
        held = False
        if kind == "preview":
            if preview is None:
                preview = np.repeat(sample.reference[None, :], self.H, axis=0)
            preview = np.asarray(preview, dtype=float)[:self.H]
            held = self._hold_detect and bool((preview == preview[0]).all())
            if held and self._hold_blend:
                kind = "blend"
            elif held:
                kind = "held"
        return kind, preview, held

    def terms(self, kind: str, qc: CondensedQP, preview: np.ndarray | None,
              ref_dev: np.ndarray, whole: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The reference's part of the cost: ``r`` whole, or ``Q_r r`` from the horizon sums.

        Parameters
        ----------
        kind : str
            As :meth:`classify` gives it.
        qc : CondensedQP
            The QP the step solves, at its current linearisation (``Q_r`` moves with it).
        preview : ndarray, shape (H, 6), or None
            As :meth:`classify` gives it.
        ref_dev : ndarray, shape (6,)
            The current reference sample's deviation from rest.
        whole : bool
            Whether ``r`` is needed whole even when the sums give ``Q_r r`` (the false-cue
            rows and the state linearisation read it).

        Returns
        -------
        (r, qr)
            ``r`` (H * 6,) or None; ``qr`` (nu,): ``Q_r r`` when ``r`` is held or decaying,
            else None.
        """
        r = qr = None
        if kind == "preview":
            assert preview is not None
            r = (preview - REST).ravel()
        elif kind == "held":
            assert preview is not None
            qr = qc.reference_sums()[0] @ (preview[0] - REST)
        elif kind == "decay":
            qr = qc.reference_sums(self.decay)[1] @ ref_dev
        else:  # blend: the low-passed deviation held, the band-limited rest decaying
            assert self.blend is not None
            qr = self.blend.linear_term(qc, ref_dev)
        if r is None and whole:
            if kind == "blend":
                assert self.blend is not None
                r = self.blend(ref_dev)
            elif kind == "decay":
                r = (self.decay * ref_dev[None, :]).ravel()
            else:
                assert preview is not None
                r = np.tile(preview[0] - REST, self.H)
        return r, qr

    def hold_prediction(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The gains of the blend prediction that replaces a held preview.

        Returns
        -------
        (lp_gain, decay, band_gain) or None
            As :meth:`.blend.BlendPrediction.gains`; None when held previews are not replaced.
        """
        if not self._hold_blend or self.blend is None:
            return None
        return self.blend.gains()
