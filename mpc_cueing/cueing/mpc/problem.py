"""The MPC's problem: what the controller solves, built once from platform, perception and
settings.

:class:`MPCProblem` holds the prediction model, the lifted (move-blocked) model, the condensed
QP and the held-preview QP, their dimensions, the constraint matrix at neutral and its
sparsity pattern, the whitening and the blend prediction of held previews. The controller
(:class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`) builds one and solves it every step; the
C exports, the verification replay and the benchmarks read it instead of the controller's
internals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...constants import CHANNELS
from ...perception.base import IdentityPerception, PerceptionModel, default_thresholds
from ...platforms.base import Platform
from .model import LiftedModel, PredictionModel, make_blocks
from .qp import CondensedQP
from .settings import MPCSettings
from .settings_checks import per_channel

__all__ = ["MPCProblem", "six_thresholds"]


def six_thresholds(perception: PerceptionModel) -> np.ndarray:
    """Perceived thresholds on all six channels.

    Parameters
    ----------
    perception : PerceptionModel
        Its ``perceived_thresholds`` on its ``channel_names``.

    Returns
    -------
    ndarray, shape (6,)
        On f_x, f_y, f_z (m/s^2) and omega_x, omega_y, omega_z (rad/s); a channel the model
        lacks has the package default (it is perceived as it is).
    """
    thr = default_thresholds()
    names = tuple(getattr(perception, "channel_names", CHANNELS))
    pt = np.asarray(perception.perceived_thresholds, dtype=float)
    for i, c in enumerate(names):
        thr[CHANNELS.index(c)] = pt[i]
    return thr


def _read_only(a: np.ndarray) -> np.ndarray:
    v = np.array(a, dtype=float)
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """The MPC's prediction model and QPs, with their dimensions and patterns.

    Build it with :meth:`build`. The QP objects are the controller's own (the step
    relinearises their cost about the platform's yaw); the arrays here are read-only copies.

    Attributes
    ----------
    settings : MPCSettings
        The settings it was built from.
    dt : float
        Control step, s.
    perception : PerceptionModel
        The perception model of the cost (identity when none was given).
    horizon_steps : int
        The horizon ``H`` in control steps (the preview the controller reads).
    blocks : ndarray of int
        The move blocks' lengths in steps (they sum to ``H``).
    model : PredictionModel
        The one-step prediction model (platform DOFs and perception).
    lifted : LiftedModel
        The model over the horizon, the inputs held over each block.
    thresholds : ndarray, shape (6,)
        The perceived thresholds that scale the perceived error (:func:`six_thresholds`).
    qp : CondensedQP
        The base QP: its variables are the blocks' DOF accelerations and the slacks.
    qp_hold : CondensedQP or None
        The QP of held previews (the same rows, the ``hold`` weights), or None when those
        weights are the base ones or held previews are not detected.
    constraint_matrix : ndarray, shape (m, n)
        ``A`` at setup, rows scaled to their limits (the actuator rows about neutral; the
        controller relinearises its own copy).
    lower, upper : ndarray, shape (m,)
        The rows' bounds at rest at neutral, infinite bounds at +-1e30 (the backends'
        common stand-in).
    whiten : int
        The number of leading variables the solver works on whitened (their Hessian block the
        identity; 0: none).
    predictor : str
        ``predictor.kind``.
    hold_blend : bool
        Whether held previews are replaced by the blend prediction.
    decay : ndarray, shape (H, 6), or None
        Weight of the current reference deviation over its low-passed value at each horizon
        sample, of the decay or blend prediction (None: the preview is used as given).
    lp_gain : ndarray, shape (6,)
        One-step gains of the low-pass of the reference deviation (of the blend prediction).
    band_gain : ndarray, shape (6,), or None
        One-step gains of the band-limiting low-pass of the blend prediction's decaying part,
        the rest ``dev - lp`` (1 on a channel without one; None: no channel has one, the part
        is the rest itself).
    first : ndarray, shape (H, 6)
        1 on horizon sample 0, else 0: the weights of what the band limit removes (it is in
        the current sample only).
    yaw_step : float
        The yaw change, rad, that relinearises the cost (0: never, or the QP does not depend
        on yaw).
    """

    settings: MPCSettings
    dt: float
    perception: PerceptionModel
    horizon_steps: int
    blocks: np.ndarray
    model: PredictionModel
    lifted: LiftedModel
    thresholds: np.ndarray
    qp: CondensedQP
    qp_hold: CondensedQP | None
    constraint_matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    whiten: int
    predictor: str
    hold_blend: bool
    decay: np.ndarray | None
    lp_gain: np.ndarray
    yaw_step: float
    band_gain: np.ndarray | None = None
    first: np.ndarray | None = None

    @classmethod
    def build(cls, platform: Platform, perception: PerceptionModel | None, dt: float,
              settings: MPCSettings) -> MPCProblem:
        """The problem of ``settings`` on ``platform``.

        Parameters
        ----------
        platform : Platform
            Its DOFs, limits and kinematics.
        perception : PerceptionModel or None
            The perception model of the cost; None: identity.
        dt : float
            Control step, s.
        settings : MPCSettings
            The controller's settings.

        Returns
        -------
        MPCProblem

        Raises
        ------
        ConfigError
            When the horizon or the blocks do not fit the control step.
        """
        H, fb = settings.horizon.steps(dt)
        perception = perception if perception is not None else IdentityPerception()
        blocks = make_blocks(H, settings.horizon.n_blocks, fb)
        model = PredictionModel.build(platform, perception, dt)
        lifted = LiftedModel.build(model, blocks)
        w = settings.weights.to_dict()
        c = settings.constraints.to_dict()
        cfg = {"weights": w,
               "constraints": {**c, "tilt_rate_limit": float(c["tilt_rate_limit"]) or None},
               # a tilt held for seconds (a corner) is felt with about the otoliths' peak
               # gain, their static gain coming only after the slow pole (5 s, Reid-Nahon)
               "false_cue": {**settings.false_cue.to_dict(),
                             "f_z_gain": float(np.asarray(perception.peak_gain)[2])}}
        thr = six_thresholds(perception)
        qp = CondensedQP(model, lifted, platform, cfg, thr)
        l, u = qp.bounds(np.zeros(2 * model.nd))
        hd, pr = settings.hold, settings.predictor
        hpv = np.asarray(hd.perceived, dtype=float)
        htau = per_channel(hd.perceived_decay_time, "hold.perceived_decay_time")
        qp_hold = None
        # the hold QP: the same rows, the perceived error weighted for a preview that is only
        # the current sample held (trust the near horizon, discount the far)
        if hd.detect and pr.kind == "preview" and not (
                np.array_equal(hpv, np.asarray(w["perceived"], dtype=float)) and np.array_equal(
                    np.broadcast_to(htau, (6,)),
                    np.broadcast_to(np.asarray(w["perceived_decay_time"], float), (6,)))):
            wh = {**w, "perceived": hpv.tolist(), "perceived_decay_time": htau.tolist()}
            qp_hold = CondensedQP(model, lifted, platform, {**cfg, "weights": wh}, thr)
        # a blend predictor, for every step (predictor.kind) or only for held previews
        # (hold.predictor): its times come from the table that asks for it
        hold_blend = hd.detect and pr.kind == "preview" and hd.predictor == "blend"
        bt = hd if hold_blend else pr
        tau_d = np.broadcast_to(np.asarray(bt.decay_time, float), (6,))
        decay = (None if pr.kind == "preview" and not hold_blend else
                 np.exp(-np.arange(H)[:, None] * dt / tau_d[None, :]))
        lp_gain = 1.0 - np.exp(-dt / np.broadcast_to(np.asarray(bt.lowpass_time, float), (6,)))
        tb = np.broadcast_to(per_channel(bt.band_time, "band_time"), (6,))
        band_gain = (None if decay is None or not np.any(tb > 0) else
                     np.where(tb > 0, 1.0 - np.exp(-dt / np.where(tb > 0, tb, 1.0)), 1.0))
        first = np.zeros((H, 6))
        first[0] = 1.0
        yaw_step = float(settings.linearisation.yaw_step) if qp.yaw_dependent else 0.0
        return cls(settings=settings, dt=dt, perception=perception, horizon_steps=H,
                   blocks=blocks, model=model, lifted=lifted, thresholds=thr, qp=qp,
                   qp_hold=qp_hold, constraint_matrix=_read_only(qp.A),
                   lower=_read_only(np.clip(l, -1e30, 1e30)),
                   upper=_read_only(np.clip(u, -1e30, 1e30)),
                   whiten=qp.nu if settings.solver.whiten else 0, predictor=pr.kind,
                   hold_blend=bool(hold_blend), decay=decay, lp_gain=lp_gain,
                   yaw_step=yaw_step, band_gain=band_gain, first=first)

    @property
    def n_variables(self) -> int:
        """The QP's variables (the blocks' DOF accelerations, then the slacks)."""
        return int(self.qp.n)

    @property
    def n_constraints(self) -> int:
        """The QP's rows."""
        return int(self.qp.m)

    @property
    def n_inputs(self) -> int:
        """The QP's input variables (``n_blocks`` times the MPC's DOFs)."""
        return int(self.qp.nu)

    @property
    def constraint_mask(self) -> np.ndarray | None:
        """The sparsity pattern of ``A`` over every relinearisation (bool, (m, n)), or None:
        the entries the backends keep room for."""
        return self.qp.A_mask

    @property
    def hessian_mask(self) -> np.ndarray | None:
        """The sparsity pattern of ``P`` over every yaw linearisation (bool, (n, n)), or
        None."""
        return self.qp.P_mask
