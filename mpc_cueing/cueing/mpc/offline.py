"""The offline whole-trajectory design of the MPC (:func:`solve_offline`) and its replay
(:class:`OfflinePlan`): the best the MPC's model can do on a platform, a yardstick for the
receding-horizon controller."""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import piqp
import scipy.sparse as sps

from ...perception.base import REST, IdentityPerception, PerceptionModel
from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...signals import Sample, Trajectory
from ..base import ConfigError, CueingAlgorithm, find_tuned, merge_parameters
from .model import PredictionModel
from .problem import six_thresholds
from .qp import _per_dof
from .safety import MotionSafety
from .settings import MPCSettings

__all__ = ["solve_offline", "OfflinePlan", "OFFLINE_PIQP_SETTINGS"]


class OfflinePlan(CueingAlgorithm):
    """Replays a whole-trajectory design of :func:`solve_offline` through the harness.

    The plan is a pose history with its exact derivatives (piecewise-constant DOF
    accelerations integrated exactly); past its end the platform holds the last pose at rest.

    Parameters
    ----------
    platform : Platform
        The platform the design is for.
    dt : float
        Control step, s.
    poses, velocities, accelerations : ndarray, shape (N, 6)
        The design's pose (m, rad) and its derivatives at every control step.
    perception : PerceptionModel, optional
        The perception model of the design.
    info : dict, optional
        The solver's statistics (:func:`solve_offline`).
    """

    name = "mpc-offline"
    description = "offline MPC design of the whole trajectory (replayed)"

    def __init__(self, platform: Platform, dt: float, poses: np.ndarray,
                 velocities: np.ndarray, accelerations: np.ndarray,
                 perception: PerceptionModel | None = None,
                 info: dict[str, Any] | None = None) -> None:
        super().__init__(platform, dt, perception)
        self.poses = np.asarray(poses, float)
        self.velocities = np.asarray(velocities, float)
        self.accelerations = np.asarray(accelerations, float)
        self.info = dict(info or {})
        self.tracking_frequency = 2.0  # Hz, of the correction after a safety-layer change
        # the real-time MPC's move check: a step the safety layer would change is replaced
        # by the layer's own (counted), not left to the platform (a clamp)
        self._safety = MotionSafety(platform, dt, platform.dof_index, 0.2)
        self._projected = 0

    def reset(self, initial: Sample, state: PlatformState) -> None:
        super().reset(initial, state)
        self._projected = 0

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        return {}

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        k = min(sample.k, self.poses.shape[0] - 1)
        if sample.k >= self.poses.shape[0]:
            return PlatformCommand(self.poses[k], np.zeros(6), np.zeros(6))
        p_prev = self.poses[k - 1] if k else np.zeros(6)
        v_prev = self.velocities[k - 1] if k else np.zeros(6)
        if np.allclose(state.pose, p_prev, atol=1e-12) and np.allclose(state.velocity, v_prev,
                                                                        atol=1e-12):
            return self._made_safe(PlatformCommand(self.poses[k], self.velocities[k],
                                                   self.accelerations[k]), state)
        # the safety layer changed an earlier step: track the plan from the achieved state
        # (its acceleration plus a critically damped 2 Hz correction) instead of jumping to it
        w = 2 * np.pi * self.tracking_frequency
        a = (self.accelerations[k] + w * w * (p_prev - state.pose)
             + 2 * w * (v_prev - state.velocity))
        amax = self.platform.limits.acceleration
        a = np.where(np.isfinite(amax), np.clip(a, -amax, amax), a) * self.platform.dof_mask
        v = state.velocity + a * self.dt
        pose = state.pose + state.velocity * self.dt + 0.5 * a * self.dt ** 2
        return self._made_safe(PlatformCommand(pose, v, a), state)

    def _made_safe(self, cmd: PlatformCommand, state: PlatformState) -> PlatformCommand:
        """The step itself when the safety layer leaves it unchanged, else the layer's move
        (:meth:`~.safety.MotionSafety.made_safe`; the same motion as the layer's clamp of
        it, counted as ``projected_moves``): the design holds the strokes and leg speeds
        through a linearisation at its intervals' ends and does not model the layer's
        braking, so near the limits a step can ask more than the layer allows."""
        safe = self._safety.made_safe(cmd, state)
        if safe is not cmd:
            self._projected += 1
        return safe

    def diagnostics(self) -> dict[str, Any]:
        return {**self.info, "projected_moves": self._projected}


#: PIQP settings of :func:`solve_offline`. The lower limits on PIQP's regularisation are
#: raised from its defaults (1e-10, and 1e-13 for its fine-tuning near the end): on the long
#: problems of short intervals the KKT system degenerated at the defaults and the iterates
#: diverged to the iteration cap. The hexapod's city (6,001 intervals, 270,084 variables) stalled
#: with the fine-tuning at 1e-13 for 200 and for 500 iterations; at 1e-10 it solves in 21.
OFFLINE_PIQP_SETTINGS: dict[str, Any] = {"eps_abs": 1e-7, "eps_rel": 1e-8, "max_iter": 200,
                                         "reg_lower_limit": 1e-8,
                                         "reg_finetune_lower_limit": 1e-10, "verbose": False}


def solve_offline(platform: Platform, perception: PerceptionModel | None,
                  trajectory: Trajectory, parameters: Mapping[str, Any] | None = None,
                  interval: float = 0.02, passes: int = 5,
                  speed_margin: float = 0.1) -> OfflinePlan:
    """The whole trajectory as one QP: the best the MPC's model can do on this platform.

    Decision variables: the DOF accelerations, constant over intervals of ``interval`` s, and
    the combined state (platform DOF position and velocity, simulator perception state) at
    the interval boundaries, linked by the exact composite of the control-step model (sparse
    equality rows). The cost is the receding-horizon controller's
    (:class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`, the same weights, from
    ``parameters``), evaluated at *every* control step inside each interval against the
    vehicle's perceived motion over the whole trajectory, plus the terminal set (at rest) at
    the end. Constraints
    (hard: the problem is always feasible, staying at neutral satisfies them): input box, DOF
    positions and velocities at the boundaries, actuator lengths and speeds linearised about
    neutral in the first pass and about the previous pass's poses afterwards (``passes``).
    Solved by PIQP (sparse interior point; ADMM is not accurate enough on a problem this long;
    :data:`OFFLINE_PIQP_SETTINGS`).

    The default interval, 0.02 s, is two control steps at 100 Hz: the design is then within
    about a percent of the one on the control step at a fraction of its solve time, while a
    longer interval cannot follow short events such as a road's bumps
    (``benchmarks/README.md``).

    Parameters
    ----------
    platform : Platform
    perception : PerceptionModel or None
        Default: identity.
    trajectory : Trajectory
        Uniformly sampled reference; its ``dt`` is the control step.
    parameters : dict, optional
        :class:`~mpc_cueing.cueing.mpc.controller.MPCCueing` parameters (only ``weights``,
        ``constraints.margin``, ``constraints.terminal`` and ``constraints.actuators`` are
        used).
    interval : float
        Input interval, s (a multiple of ``dt``).
    passes : int
        Actuator relinearisations (1 = about neutral only).
    speed_margin : float
        Fraction of the leg speed limit kept free (the speed rows hold at the interval
        boundaries only, and the leg Jacobian moves in between).

    Returns
    -------
    OfflinePlan
        An algorithm that replays the design through the harness; ``info`` holds the solver
        statistics (``status``: ``solved``, or ``partial`` when a later pass failed and the
        design is the last solved pass's, with a ``UserWarning``).

    Raises
    ------
    RuntimeError
        When PIQP does not solve the first pass (there is no design at all).
    """
    t_start = time.perf_counter()
    perception = perception or IdentityPerception()
    dt = trajectory.dt
    # the platform's shipped MPC table, as the controller has it (MPCCueing.__init__)
    tuned = find_tuned("mpc", platform).parameters
    p = merge_parameters(merge_parameters(MPCSettings().to_dict(), tuned), parameters)
    w, c = p["weights"], p["constraints"]
    m_int = int(round(interval / dt))
    if m_int < 1 or abs(m_int * dt - interval) > 1e-9:
        raise ConfigError(f"solve_offline: interval must be a multiple of dt = {dt}")
    model = PredictionModel.build(platform, perception, dt)
    nd, nz = model.nd, model.nz
    ns = 2 * nd
    nx = ns + nz
    N = trajectory.n
    n_int = -(-N // m_int)
    dofs = model.dofs
    lim = platform.limits
    pos = lim.position[dofs]
    vmax = lim.velocity[dofs]
    amax = lim.acceleration[dofs]
    half = 0.5 * (pos[:, 1] - pos[:, 0])
    pscale = np.where(np.isfinite(half) & (half > 0), half, 1.0)
    vscale = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0)
    ascale = np.where(np.isfinite(amax) & (amax > 0), amax, 1.0)
    # one interval: xi = (s_prev, z) -> outputs at its m_int steps and the next xi
    Fx = np.zeros((m_int, 6 + ns, nx))
    Fu = np.zeros((m_int, 6 + ns, nd))
    Xs, Xu = np.eye(nx), np.zeros((nx, nd))
    for i in range(m_int):
        S_x = model.As @ Xs[:ns]
        S_u = model.As @ Xu[:ns] + model.Bs
        U_x = model.Cs @ S_x
        U_u = model.Cs @ S_u + model.Ds
        Z_x, Z_u = Xs[ns:], Xu[ns:]
        Fx[i, :6] = model.Cz @ Z_x + model.Dz @ U_x
        Fu[i, :6] = model.Cz @ Z_u + model.Dz @ U_u
        Fx[i, 6:], Fu[i, 6:] = S_x, S_u
        Xs = np.vstack([S_x, model.Az @ Z_x + model.Bz @ U_x])
        Xu = np.vstack([S_u, model.Az @ Z_u + model.Bz @ U_u])
    Aint, Bint = Xs, Xu
    # reference perceived over the trajectory (the vehicle through the same model)
    ref = trajectory.reference
    ref_p = np.zeros((n_int * m_int, 6))
    yv = np.asarray(_perceive_six(model, ref - REST))
    ref_p[:N] = yv
    ref_p[N:] = yv[-1]
    thr = six_thresholds(perception)
    We = np.asarray(w["perceived"], float) / thr ** 2 * dt
    Ws = np.concatenate([_per_dof(w["position"], dofs) / pscale ** 2,
                         _per_dof(w["velocity"], dofs) / vscale ** 2]) * dt
    Wa = _per_dof(w["acceleration"], dofs) / ascale ** 2 * dt * m_int
    Wj = _per_dof(w["jerk"], dofs) / ascale ** 2 / (m_int * dt)
    Wt = np.concatenate([_per_dof(w["terminal_position"], dofs) / pscale ** 2,
                         _per_dof(w["terminal_velocity"], dofs) / vscale ** 2])
    # per-interval quadratic in (xi_n, a_n): sum_i |Fx xi + Fu a - r_i|^2_W
    Wrow = np.concatenate([We, Ws])
    Hxx = np.einsum("ikx,k,iky->xy", Fx, Wrow, Fx)
    Hxu = np.einsum("ikx,k,iku->xu", Fx, Wrow, Fu)
    Huu = np.einsum("iku,k,ikv->uv", Fu, Wrow, Fu) + np.diag(Wa)
    # variable layout: [xi_0 .. xi_n_int, a_0 .. a_{n_int-1}]
    nX = (n_int + 1) * nx
    nU = n_int * nd
    nvar = nX + nU
    ix = lambda n: slice(n * nx, (n + 1) * nx)  # noqa: E731
    iu = lambda n: slice(nX + n * nd, nX + (n + 1) * nd)  # noqa: E731
    Pb = sps.lil_matrix((nvar, nvar))
    qv = np.zeros(nvar)
    Hblk = np.block([[Hxx, Hxu], [Hxu.T, Huu]])
    rows_idx = np.concatenate
    for n in range(n_int):
        idx = rows_idx([np.arange(n * nx, (n + 1) * nx), np.arange(nX + n * nd, nX + (n + 1) * nd)])
        Pb[np.ix_(idx, idx)] = Pb[np.ix_(idx, idx)] + Hblk if False else Hblk
        r = ref_p[n * m_int:(n + 1) * m_int]  # (m_int, 6)
        gx = -np.einsum("ikx,k,ik->x", Fx[:, :6], We, r)
        gu = -np.einsum("iku,k,ik->u", Fu[:, :6], We, r)
        qv[ix(n)] += 2 * gx
        qv[iu(n)] += 2 * gu
    P = sps.csc_matrix(Pb) * 2.0
    # jerk between intervals and the terminal cost
    Dj = sps.lil_matrix((nvar, nvar))
    for n in range(1, n_int):
        a, b = iu(n), iu(n - 1)
        for j in range(nd):
            ia, ib = a.start + j, b.start + j
            Dj[ia, ia] += Wj[j]
            Dj[ib, ib] += Wj[j]
            Dj[ia, ib] -= Wj[j]
            Dj[ib, ia] -= Wj[j]
    T = sps.lil_matrix((nvar, nvar))
    last = ix(n_int)
    for j in range(ns):
        T[last.start + j, last.start + j] = Wt[j]
    P = (P + 2.0 * sps.csc_matrix(Dj) + 2.0 * sps.csc_matrix(T)).tocsc()
    P = sps.triu(P, format="csc")
    # equalities: xi_0 = (0, z_sim0), xi_{n+1} = Aint xi_n + Bint a_n
    z0 = model.steady_state(np.zeros(6))
    Aeq = sps.lil_matrix(((n_int + 1) * nx, nvar))
    beq = np.zeros((n_int + 1) * nx)
    Aeq[0:nx, 0:nx] = np.eye(nx)
    beq[ns:nx] = z0
    for n in range(n_int):
        r0 = (n + 1) * nx
        Aeq[r0:r0 + nx, ix(n + 1)] = np.eye(nx)
        Aeq[r0:r0 + nx, ix(n)] = -Aint
        Aeq[r0:r0 + nx, iu(n)] = -Bint
    Aeq = sps.csc_matrix(Aeq)
    margin = float(c["margin"])
    # bounds on variables: positions and velocities at boundaries, accelerations
    x_l = np.full(nvar, -np.inf)
    x_u = np.full(nvar, np.inf)
    fin = np.isfinite(pos).all(axis=1)
    cb = np.where(np.isfinite(amax) & np.isfinite(vmax), dt + vscale / (2 * ascale), 0.0)
    for n in range(1, n_int + 1):
        s_ = ix(n).start
        x_l[s_:s_ + nd] = np.where(fin, pos[:, 0] + margin * pscale, -np.inf)
        x_u[s_:s_ + nd] = np.where(fin, pos[:, 1] - margin * pscale, np.inf)
        x_l[s_ + nd:s_ + ns] = -vmax * (1 - margin)
        x_u[s_ + nd:s_ + ns] = vmax * (1 - margin)
    for n in range(n_int):
        x_l[iu(n)] = -amax
        x_u[iu(n)] = amax
    # the harness starts the simulator's perception in the steady state of its first sample:
    # keep the first interval at rest so that this start is the neutral one the model assumes
    x_l[iu(0)] = 0.0
    x_u[iu(0)] = 0.0
    if c["terminal"] == "rest":
        s_ = ix(n_int).start
        x_l[s_ + nd:s_ + ns] = 0.0
        x_u[s_ + nd:s_ + ns] = 0.0
    # braking look-ahead rows: p + c v inside the position limits (see CondensedQP)
    idx_b = np.flatnonzero(fin & (cb > 0))
    Gb = sps.lil_matrix((n_int * idx_b.size, nvar))
    hbl = np.zeros(n_int * idx_b.size)
    hbu = np.zeros(n_int * idx_b.size)
    r = 0
    for n in range(1, n_int + 1):
        s_ = ix(n).start
        for j in idx_b:
            Gb[r, s_ + j] = 1.0
            Gb[r, s_ + nd + j] = cb[j]
            hbl[r] = pos[j, 0] + margin * pscale[j]
            hbu[r] = pos[j, 1] - margin * pscale[j]
            r += 1
    Gb = sps.csc_matrix(Gb)
    act = platform.actuator_limits if c["actuators"] else None
    cl = 0.0
    if act is not None and np.all(np.isfinite(act.max_acceleration)):
        cl = dt + float(np.max(act.max_velocity / (2 * act.max_acceleration)))
    pbar = np.zeros((n_int + 1, nd))
    info: dict[str, Any] = {"intervals": n_int, "variables": nvar, "passes": [],
                            "status": "solved"}
    sol = None
    for _ in range(max(1, passes) if act is not None else 1):
        G = None
        hl = hu = None
        if act is not None:
            full = np.zeros((n_int + 1, 6))
            full[:, dofs] = pbar
            L = np.atleast_2d(platform.inverse_kinematics(full))
            J = platform.jacobian(full)
            if np.ndim(J) != 3:
                J = np.stack([platform.jacobian(q) for q in full])
            J = J[:, :, dofs]
            na = act.n
            Gl = sps.lil_matrix((2 * na * n_int, nvar))
            hl = np.zeros(2 * na * n_int)
            hu = np.zeros(2 * na * n_int)
            lhalf = 0.5 * (act.max_length - act.min_length)
            for n in range(1, n_int + 1):
                r0 = 2 * na * (n - 1)
                s_ = ix(n).start
                Gl[r0:r0 + na, s_:s_ + nd] = J[n]
                Gl[r0:r0 + na, s_ + nd:s_ + ns] = cl * J[n]
                base = L[n] - J[n] @ pbar[n]
                hl[r0:r0 + na] = act.min_length + margin * lhalf - base
                hu[r0:r0 + na] = act.max_length - margin * lhalf - base
                Gl[r0 + na:r0 + 2 * na, s_ + nd:s_ + ns] = J[n]
                hl[r0 + na:r0 + 2 * na] = -act.max_velocity * (1 - speed_margin)
                hu[r0 + na:r0 + 2 * na] = act.max_velocity * (1 - speed_margin)
            G = sps.csc_matrix(Gl)
        if idx_b.size:
            G = Gb if G is None else sps.vstack([Gb, G], format="csc")
            hl = hbl if hl is None else np.concatenate([hbl, hl])
            hu = hbu if hu is None else np.concatenate([hbu, hu])
        solver = piqp.SparseSolver()
        for key, value in OFFLINE_PIQP_SETTINGS.items():
            setattr(solver.settings, key, value)
        solver.setup(P, qv, Aeq, beq, G, hl, hu, x_l, x_u)
        t0 = time.perf_counter()
        status = solver.solve()
        info["passes"].append({"status": str(status), "iterations": int(solver.result.info.iter),
                               "time_s": time.perf_counter() - t0})
        if status != piqp.PIQP_SOLVED:
            what = (f"solve_offline: PIQP stopped with {status} after "
                    f"{int(solver.result.info.iter)} iterations on pass {len(info['passes'])} "
                    f"({n_int} intervals of {interval} s, {nvar} variables)")
            if sol is None:
                raise RuntimeError(f"{what}: no design (try a longer interval)")
            warnings.warn(f"{what}: the design is the previous pass's", UserWarning,
                          stacklevel=2)
            info["status"] = "partial"
            break
        sol = np.array(solver.result.x)
        pbar = np.stack([sol[ix(n)][:nd] for n in range(n_int + 1)])
    assert sol is not None
    a_int = np.stack([sol[iu(n)] for n in range(n_int)])
    a_fine = np.repeat(a_int, m_int, axis=0)[:N]
    poses = np.zeros((N, 6))
    vels = np.zeros((N, 6))
    accs = np.zeros((N, 6))
    s = np.zeros(ns)
    for k in range(N):
        s = model.As @ s + model.Bs @ a_fine[k]
        poses[k, dofs], vels[k, dofs], accs[k, dofs] = s[:nd], s[nd:], a_fine[k]
    info["time_s"] = time.perf_counter() - t_start
    return OfflinePlan(platform, dt, poses, vels, accs, perception, info)


def _perceive_six(model: PredictionModel, u: np.ndarray) -> np.ndarray:
    """The model's perceived deviation (N, 6) of a deviation input (N, 6), from the steady
    state of the first sample (the harness convention)."""
    z = model.steady_state(u[0])
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        out[k] = model.Cz @ z + model.Dz @ u[k]
        z = model.Az @ z + model.Bz @ u[k]
    return out
