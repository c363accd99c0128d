"""The MPC's condensed quadratic program (:class:`CondensedQP`) and the solver the controller
builds for it (:func:`make_solver`).

Here is the assembly of :class:`CondensedQP` (the cost and every row group, built from the
same lifted matrices); what it does per control step is its base
:class:`~mpc_cueing.cueing.mpc.qp_step.CondensedStep`, its yaw linearisation
:class:`~mpc_cueing.cueing.mpc.yaw_cost.YawCost`.

The backends themselves (DAQP, OSQP, PIQP) live in :mod:`mpc_cueing.qp`, one module each;
here they are composed for the cueing problem: in whitened inputs
(:class:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver`) and, optionally, with a PIQP rescue
of the solves OSQP stops short on (:class:`~mpc_cueing.cueing.mpc.rescue.RescuedSolver`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...qp import (
    BACKENDS,
    DAQP_DEFAULTS,
    OSQP_DEFAULTS,
    PIQP_DEFAULTS,
    DAQPSolver,
    OSQPSolver,
    PIQPSolver,
    QPResult,
    QPSolver,
    SparsePattern,
    make_backend,
)
from .false_cue import FalseCueRows
from .qp_step import CondensedStep
from .rescue import RESCUE_DEFAULTS, RescuedSolver
from .whiten import WhitenedSolver
from .yaw_cost import YawCost

__all__ = ["QPResult", "QPSolver", "OSQPSolver", "PIQPSolver", "DAQPSolver", "make_solver",
           "SparsePattern", "OSQP_DEFAULTS", "PIQP_DEFAULTS", "DAQP_DEFAULTS", "CondensedQP",
           "perceived_discount"]


def make_solver(backend: str, settings: dict[str, Any] | None = None,
                whiten: int = 0, rescue: dict[str, Any] | None = None) -> QPSolver:
    """A QP solver by name, optionally whitened and rescued.

    Parameters
    ----------
    backend : str
        ``daqp``, ``osqp`` or ``piqp`` (:data:`mpc_cueing.qp.BACKENDS`).
    settings : dict, optional
        The backend's settings (over its defaults).
    whiten : int
        With ``whiten > 0``, the solver works on the problem with its first ``whiten``
        variables whitened (:class:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver`).
    rescue : dict, optional
        PIQP settings over :data:`~mpc_cueing.cueing.mpc.rescue.RESCUE_DEFAULTS`: solves that
        stop short are solved again by PIQP
        (:class:`~mpc_cueing.cueing.mpc.rescue.RescuedSolver`).

    Returns
    -------
    QPSolver

    Raises
    ------
    ValueError
        For an unknown backend.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown QP backend {backend!r}; expected one of "
                         f"{', '.join(BACKENDS)}")
    solver = make_backend(backend, settings)
    if whiten:
        solver = WhitenedSolver(solver, whiten)
    if rescue is not None:
        solver = RescuedSolver(solver, PIQPSolver({**RESCUE_DEFAULTS, **rescue}))
    return solver


# ---------------------------------------------------------------------- the condensed QP
@dataclass
class _RowGroup:
    """Rows of one kind: name, row range, whether they carry a slack."""

    name: str
    start: int
    stop: int
    soft: bool


class CondensedQP(YawCost, CondensedStep):
    """The cueing QP, condensed in the move-blocked accelerations, assembled once.

    Decision variables ``x = (U~, delta)``: the block accelerations scaled by each DOF's
    acceleration limit (``U = a_max U~``, so the input box is ``|U~| <= 1``), then the false-cue
    hinge's slacks when it is on (``n_fc``, :mod:`~mpc_cueing.cueing.mpc.false_cue`), then one
    slack per soft constraint row (in units of that row's limit).

    Cost (the weights: :class:`~mpc_cueing.cueing.mpc.settings.WeightSettings`)::

        sum_i dt [ e_i' We e_i + s_i' Ws s_i + a_i' Wa a_i ]       perceived error, washout, effort
        + sum_b  (U_b - U_{b-1})' Wj (U_b - U_{b-1}) / dt_b       jerk (U_{-1}: the achieved acc.)
        + s_{H-1}' Wt s_{H-1}                                     terminal cost
        + rho sum delta^2 (+ rho_terminal on the terminal rows)   soft constraints

    Constraints, at the ``points`` (sample indices of the horizon):
    input box (hard); DOF position with a braking look-ahead (``p + c v`` inside the limits,
    ``c = dt + v_max / (2 a_max)``: a linear inner bound of the safety layer's braking rule, so
    the platform can always stop) and velocity (soft, optional tilt-rate bound on roll and
    pitch velocity); actuator lengths (with the same look-ahead on the legs) and speeds
    through the platform Jacobian linearised about the predicted plan (soft; bounds updated
    every step, slopes every ``relinearise_every`` steps); terminal set: at rest (velocity 0)
    inside the position limits at the last sample (soft, heavier). Soft rows read
    ``l <= a' U~ + delta <= u``.

    Parameters
    ----------
    model : PredictionModel
        The one-step prediction model.
    lifted : LiftedModel
        The model over the horizon's blocks.
    platform : Platform
        Its limits and actuators give the rows.
    config : dict
        ``weights``, ``constraints`` and ``false_cue`` tables of the controller's parameters
        (validated by :class:`~mpc_cueing.cueing.mpc.settings.MPCSettings`).
    perceived_thresholds : ndarray, shape (6,)
        Threshold of each perceived channel (SI): the error unit of the cost.
    """

    def __init__(self, model: Any, lifted: Any, platform: Any, config: dict[str, Any],
                 perceived_thresholds: np.ndarray) -> None:
        self.model, self.lifted, self.platform = model, lifted, platform
        w, c = config["weights"], config["constraints"]
        dt = model.dt
        nd, nz = model.nd, model.nz
        ns = 2 * nd
        H, nb = lifted.H, lifted.nb
        nu = nb * nd
        self.nd, self.nz, self.ns, self.H, self.nb, self.nu = nd, nz, ns, H, nb, nu
        dofs = model.dofs
        lim = platform.limits
        pos = lim.position[dofs].astype(float)
        # the model is linearised about level: an unlimited tilt gets the model's domain as
        # its (soft) limit, or the plan tilts to where the linear model mistakes the force
        tilt_domain = float(c.get("model_tilt_limit") or np.inf)
        for j, d in enumerate(dofs):
            if d in (3, 4):
                pos[j] = np.where(np.isfinite(pos[j]), pos[j],
                                  np.array([-tilt_domain, tilt_domain]))
        vmax = lim.velocity[dofs].astype(float)
        amax = lim.acceleration[dofs].astype(float)
        half = 0.5 * (pos[:, 1] - pos[:, 0])
        self.pos_scale = np.where(np.isfinite(half) & (half > 0), half, 1.0)
        self.vel_scale = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0)
        self.acc_scale = np.where(np.isfinite(amax) & (amax > 0), amax, 1.0)
        sa = np.tile(self.acc_scale, nb)  # U = sa * U~
        self.sa = sa
        # ---------------- cost on U~
        thr = np.asarray(perceived_thresholds, float)
        We = np.asarray(w["perceived"], float) / thr ** 2
        self._Wev = (perceived_discount(w.get("perceived_decay_time", 0.0), H, dt)
                     * We[None, :]).ravel() * dt
        # the perceived-error terms depend on the yaw the model is linearised about
        # (PredictionModel.linearisation): P_e, Q_s_e and Q_z, Q_r, kept apart from the rest
        self.yaw = 0.0
        self._Xi, self._Psi = lifted.Xi, lifted.Psi.reshape(H * 6, nz)
        if lifted.yaw_parts is not None:
            parts = lifted.yaw_parts
            self._Q_zr_parts = [self._linear_terms(parts[2 * k + 1]) for k in range(3)]
            # P_e and Q_s_e are bilinear in the lifted outputs, whose yaw dependence is
            # X0 + cos X_c + sin X_s: their nine products, so that a relinearisation costs a
            # few additions instead of a (nu, 6H) x (6H, nu) product inside a control step
            Ges = [parts[2 * k + 1].reshape(H * 6, nu) * sa for k in range(3)]
            Phis = [parts[2 * k].reshape(H * 6, ns) for k in range(3)]
            GWs = [(g * self._Wev[:, None]).T for g in Ges]
            self._P_e_parts = [[gw @ g for g in Ges] for gw in GWs]
            self._Qs_e_parts = [[gw @ ph for ph in Phis] for gw in GWs]
            self._P_buf, self._P_tmp = np.empty((nu, nu)), np.empty((nu, nu))
            # Q_r's horizon sums per yaw part (reference_sums): linear in Q_r, so a
            # relinearisation combines three (nu, 6) sums instead of summing (nu, 6 H)
            self._Qr_parts = [2.0 * self._Q_zr_parts[k][1] for k in range(3)]
            self._Qr_part_sums = [q.reshape(nu, H, 6).sum(axis=1) for q in self._Qr_parts]
            self._Qr_part_decays: dict[int, tuple[Any, list[np.ndarray]]] = {}
        P_e, Qs_e, Q_z, Q_r = self._perception_terms(lifted.Phi_e, lifted.Gam_e)
        P = np.zeros((nu, nu))
        self.Q_s = np.zeros((nu, ns))
        ws = np.concatenate([_per_dof(w["position"], dofs) / self.pos_scale ** 2,
                             _per_dof(w["velocity"], dofs) / self.vel_scale ** 2])
        Gs = lifted.Gam_s.reshape(H * ns, nu) * sa
        Wsv = np.tile(ws, H) * dt
        P += Gs.T @ (Gs * Wsv[:, None])
        self.Q_s += (Gs * Wsv[:, None]).T @ lifted.Phi_s.reshape(H * ns, ns)
        wt = np.concatenate([_per_dof(w["terminal_position"], dofs) / self.pos_scale ** 2,
                             _per_dof(w["terminal_velocity"], dofs) / self.vel_scale ** 2])
        GT = lifted.Gam_s[-1] * sa
        P += GT.T @ (GT * wt[:, None])
        self.Q_s += (GT * wt[:, None]).T @ lifted.Phi_s[-1]
        wa = _per_dof(w["acceleration"], dofs) / self.acc_scale ** 2
        blen = np.asarray(lifted.blocks, float)
        P += np.diag(np.repeat(blen * dt, nd) * np.tile(wa, nb) * sa ** 2)
        # jerk: (U_b - U_{b-1}) / dt_b, weight wj / amax^2 (jerk in a_max per second)
        wj = _per_dof(w["jerk"], dofs) / self.acc_scale ** 2
        Dm = np.zeros((nu, nu))
        dtb = np.empty(nb)
        for b in range(nb):
            Dm[b * nd:(b + 1) * nd, b * nd:(b + 1) * nd] = np.eye(nd)
            if b:
                Dm[b * nd:(b + 1) * nd, (b - 1) * nd:b * nd] = -np.eye(nd)
            dtb[b] = dt if b == 0 else 0.5 * (blen[b] + blen[b - 1]) * dt
        Wj = np.repeat(1.0 / dtb, nd) * np.tile(wj, nb)
        Dm = Dm * sa
        P += Dm.T @ (Dm * Wj[:, None])
        # the first difference is against the achieved acceleration a_prev: q += -Dm0' Wj a_prev
        self.Q_a = -(Dm[:nd].T * Wj[:nd])  # (nu, nd)
        P = 0.5 * (P + P.T)
        self._P_rest, self._Qs_rest = P, self.Q_s
        #: the horizon sums of Q_r (:meth:`reference_sums`), by decay array; reset with Q_r
        self._ref_sums: dict[Any, tuple[Any, ...]] = {}
        P = P + 0.5 * (P_e + P_e.T)
        self.Q_s = self.Q_s + Qs_e
        self.Q_z, self.Q_r = Q_z, Q_r
        # braking look-ahead: p + c v stays inside the limits, c = dt + v_max / (2 a_max), a
        # linear inner bound of the safety layer's braking rule v dt + v^2 / (2 a_max) <= d
        self.brake_time = np.where(np.isfinite(amax) & np.isfinite(vmax),
                                   dt + self.vel_scale / (2 * self.acc_scale), 0.0)
        # ---------------- constraint points
        self.points = _constraint_points(lifted, int(c["points"]))
        pts = self.points
        npt = pts.size
        margin = float(c["margin"])
        rows: list[_RowGroup] = []
        A_blocks: list[np.ndarray] = []
        L: list[np.ndarray] = []
        U: list[np.ndarray] = []
        F: list[np.ndarray] = []  # bound offset per s0: l = L - F s0
        Gs3 = lifted.Gam_s * sa  # (H, ns, nu)

        def add(name: str, a: Any, lo: Any, hi: Any, f: Any, soft: bool) -> None:
            """Append one group of rows: A z in [lo - f s0, hi - f s0]."""
            start = sum(len(b) for b in L)
            a, lo = np.asarray(a, dtype=float), np.asarray(lo, dtype=float)
            rows.append(_RowGroup(name, start, start + lo.shape[0], soft))
            A_blocks.append(a)
            L.append(lo)
            U.append(np.asarray(hi, dtype=float))
            F.append(np.asarray(f, dtype=float))

        # input box, hard
        inf_a = ~np.isfinite(np.tile(amax, nb))
        add("input", np.eye(nu), np.where(inf_a, -np.inf, -1.0), np.where(inf_a, np.inf, 1.0),
            np.zeros((nu, ns)), False)
        # DOF positions
        fin_p = np.isfinite(pos).all(axis=1)
        idx_p = np.flatnonzero(fin_p)
        if idx_p.size:
            a_rows, lo, hi, f_rows = [], [], [], []
            for i in pts:
                for j in idx_p:
                    R = self.pos_scale[j]
                    mg = margin * R
                    cb = self.brake_time[j]
                    a_rows.append((Gs3[i, j] + cb * Gs3[i, nd + j]) / R)
                    lo.append((pos[j, 0] + mg) / R)
                    hi.append((pos[j, 1] - mg) / R)
                    f_rows.append((lifted.Phi_s[i, j] + cb * lifted.Phi_s[i, nd + j]) / R)
            add("position", a_rows, lo, hi, f_rows, True)
        # DOF velocities (tilt-rate limit on roll and pitch if given)
        vlim = vmax.copy()
        tilt = c.get("tilt_rate_limit")
        if tilt is not None:
            for j, d in enumerate(dofs):
                if d in (3, 4):
                    vlim[j] = min(vlim[j], float(tilt))
        idx_v = np.flatnonzero(np.isfinite(vlim))
        if idx_v.size:
            a_rows, lo, hi, f_rows = [], [], [], []
            for i in pts:
                for j in idx_v:
                    S = self.vel_scale[j]
                    a_rows.append(Gs3[i, nd + j] / S)
                    lo.append(-vlim[j] * (1 - margin) / S)
                    hi.append(vlim[j] * (1 - margin) / S)
                    f_rows.append(lifted.Phi_s[i, nd + j] / S)
            add("velocity", a_rows, lo, hi, f_rows, True)
        # terminal set: at rest at the last sample (position limits are in the points)
        if c["terminal"] == "rest":
            i = H - 1
            a_rows = [Gs3[i, nd + j] / self.vel_scale[j] for j in range(nd)]
            f_rows = [lifted.Phi_s[i, nd + j] / self.vel_scale[j] for j in range(nd)]
            add("terminal", a_rows, np.zeros(nd), np.zeros(nd), f_rows, True)
        # actuators (values filled every step)
        act = platform.actuator_limits if c["actuators"] else None
        self.act = act
        if act is not None and act.n:
            na = act.n
            self.na = na
            n_len = npt * na
            for name in ("actuator_length", "actuator_speed"):
                add(name, np.zeros((n_len, nu)), np.zeros(n_len), np.zeros(n_len),
                    np.zeros((n_len, ns)), True)
            self.len_half = 0.5 * (act.max_length - act.min_length)
            self.len_lo = act.min_length + margin * self.len_half
            self.len_hi = act.max_length - margin * self.len_half
            self.spd = act.max_velocity * (1 - margin)
        else:
            self.na = 0
        self.groups = {g.name: g for g in rows}
        A_U = np.vstack(A_blocks)
        m = A_U.shape[0]
        soft_rows = np.concatenate([np.arange(g.start, g.stop) for g in rows if g.soft]
                                   ) if any(g.soft for g in rows) else np.zeros(0, int)
        n_soft = soft_rows.size
        self.n_soft = n_soft
        # false-cue hinge (false_cue.py), three rows per slack. Its slacks come before the
        # soft rows' ones: the soft slacks, which DAQP takes as soft rows, are then the last
        # variables, and the variables DAQP keeps the first ones (as its C export needs)
        fc = config.get("false_cue") or {}
        fcw = np.concatenate([np.broadcast_to(np.asarray(fc.get(key, 0.0), float), (3,))
                              for key in ("force_weight", "weight")])
        tilt_w = float(fc.get("tilt_weight", 0.0))
        self.fc = (FalseCueRows(lifted, sa, thr, fcw, int(fc.get("points", 16)),
                                float(fc.get("threshold", 1.0)), dt, tilt_w,
                                [j for j, d in enumerate(dofs) if d in (3, 4)],
                                float(fc.get("f_z_gain", 1.0)))
                   if np.any(fcw > 0) or tilt_w > 0 else None)
        K = self.fc.K if self.fc is not None else 0
        self.n_fc = K
        n = nu + K + n_soft
        self.n, self.m = n, m + 3 * K
        A = np.zeros((m + 3 * K, n))
        A[:m, :nu] = A_U
        A[soft_rows, nu + K + np.arange(n_soft)] = 1.0
        if self.fc is not None:
            cols = nu + np.arange(K)
            for k, (name, sign) in enumerate((("false_cue_hi", -1.0), ("false_cue_lo", 1.0))):
                r0 = m + k * K
                A[r0:r0 + K, :nu] = self.fc.G
                A[r0 + np.arange(K), cols] = sign
                rows.append(_RowGroup(name, r0, r0 + K, False))
            A[m + 2 * K + np.arange(K), cols] = 1.0
            rows.append(_RowGroup("false_cue_slack", m + 2 * K, m + 3 * K, False))
            inf = np.full(K, np.inf)
            L += [-inf, -np.full(K, self.fc.threshold), np.zeros(K)]
            U += [np.full(K, self.fc.threshold), inf, inf]
            F += [np.zeros((K, ns))] * 3
            self.groups = {g.name: g for g in rows}
            m = m + 3 * K
        self.A = A
        mask = A != 0
        # structural pattern of the actuator rows: every DOF of the blocks up to the point
        if self.na:
            last_block = lifted.block_of_sample[pts]
            for gname in ("actuator_length", "actuator_speed"):
                g = self.groups[gname]
                for k in range(pts.size):
                    r0 = g.start + k * self.na
                    mask[r0:r0 + self.na, :(last_block[k] + 1) * nd] = True
        self.A_mask = mask
        self.L0 = np.concatenate(L)
        self.U0 = np.concatenate(U)
        self.F = np.vstack(F)
        rho = float(c["soft_penalty"])
        soft_w = np.full(n_soft, rho)
        if "terminal" in self.groups:
            g = self.groups["terminal"]
            k0 = int(np.searchsorted(soft_rows, g.start))
            soft_w[k0:k0 + nd] = float(c["terminal_penalty"])
        self.P = np.zeros((n, n))
        self.P[:nu, :nu] = 2.0 * P
        self.P[nu:, nu:] = np.diag(np.concatenate(
            [self.fc.p_diag if self.fc is not None else [], 2.0 * soft_w]))
        self.Q_s, self.Q_z, self.Q_r, self.Q_a = (2.0 * self.Q_s, 2.0 * self.Q_z,
                                                  2.0 * self.Q_r, 2.0 * self.Q_a)
        #: whether Q_r is the yaw linearisation's (its sums then come from the parts')
        self._Qr_yaw = self.lifted.yaw_parts is not None
        # upper triangle of the input block and the slack diagonal: the structure P keeps when
        # the yaw linearisation moves (OSQP's Px updates need a fixed pattern)
        self.P_mask = np.zeros((n, n), dtype=bool)
        self.P_mask[:nu, :nu] = np.triu(np.ones((nu, nu), dtype=bool))
        self.P_mask[nu:, nu:] = np.eye(n_soft + K, dtype=bool)
        # actuator helpers
        act_lim = platform.actuator_limits if c["actuators"] else None
        if act_lim is not None and act_lim.n and np.all(np.isfinite(act_lim.max_acceleration)):
            self.act_brake_time = dt + float(np.max(act_lim.max_velocity
                                                    / (2 * act_lim.max_acceleration)))
        else:
            self.act_brake_time = 0.0
        # leg length rows use the braking look-ahead pose p + c v
        self._Gp_pts = Gs3[pts][:, :nd, :] + self.act_brake_time * Gs3[pts][:, nd:, :]
        self._Gv_pts = Gs3[pts][:, nd:, :]
        self._Gx_pts = Gs3[pts][:, :nd, :]
        self._Phi_x_pts = lifted.Phi_s[pts][:, :nd, :]
        self._Phi_p_pts = (lifted.Phi_s[pts][:, :nd, :]
                           + self.act_brake_time * lifted.Phi_s[pts][:, nd:, :])
        self._Phi_v_pts = lifted.Phi_s[pts][:, nd:, :]
        # the three predictions stacked, (3 npt nd, nu) and (3 npt nd, 2 nd): the controller
        # needs all three every step, and one product costs less than six small ones
        self._G_pred = np.concatenate([self._Gp_pts, self._Gx_pts, self._Gv_pts]
                                      ).reshape(-1, nu)
        self._Phi_pred = np.concatenate([self._Phi_p_pts, self._Phi_x_pts, self._Phi_v_pts]
                                        ).reshape(-1, 2 * nd)


def perceived_discount(decay_time: Any, H: int, dt: float) -> np.ndarray:
    """Horizon-position weights of the perceived error: ``exp(-t_i / T_c)`` per channel.

    Parameters
    ----------
    decay_time : float or sequence of 6 floats
        ``T_c``, s, one for every channel or one per channel; 0 = no discount on it.
    H : int
        The horizon in samples.
    dt : float
        The sample time, s.

    Returns
    -------
    ndarray, shape (H, 6)
    """
    tau = np.broadcast_to(np.asarray(decay_time, dtype=float), (6,))
    t = np.arange(H)[:, None] * dt
    with np.errstate(divide="ignore"):
        return np.where(tau > 0, np.exp(-t / np.where(tau > 0, tau, 1.0)), 1.0)


def _per_dof(value: Any, dofs: np.ndarray) -> np.ndarray:
    """A scalar or a 6-vector (x, y, z, roll, pitch, yaw) restricted to ``dofs``."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return np.full(dofs.size, float(v))
    return v[dofs]


def _constraint_points(lifted: Any, n_points: int) -> np.ndarray:
    """Sample indices where the state constraints are imposed: the applied sample (0), the
    ends of the blocks, then the midpoints of the first blocks while fewer than ``n_points``;
    with more block ends than ``n_points``, the ends thinned with a roughly geometric spacing
    (dense at the start, where the plan is applied). The last sample is always included."""
    ends = np.cumsum(lifted.blocks) - 1
    if ends.size > n_points:
        pick = np.unique(np.round(np.geomspace(1, ends.size, n_points)).astype(int) - 1)
        ends = ends[pick]
    pts = set(int(e) for e in ends) | {0, int(lifted.H - 1)}
    starts = np.concatenate([[0], np.cumsum(lifted.blocks)[:-1]])
    for s0, b in zip(starts, lifted.blocks, strict=True):
        if len(pts) >= n_points:
            break
        if b >= 4:
            pts.add(int(s0 + b // 2))
    return np.array(sorted(pts), dtype=int)
