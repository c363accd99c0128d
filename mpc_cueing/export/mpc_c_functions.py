"""The CasADi functions of the generated MPC C, and the controller a C export generates.

Both generated controllers (:mod:`.mpc_codegen` on OSQP's embedded code, :mod:`.mpc_daqp_c`
on DAQP's C sources) are made of the same CasADi-generated functions of a built
:class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`: the QP's linear cost and bounds
(:func:`mpc_functions`), the hexapod's actuator rows (:func:`actuator_functions`), written by
:func:`generate_functions`; :func:`exported_controller` rebuilds a controller on the backend of
the export and checks what the generated code covers. The functions are listed in
:mod:`.mpc_codegen`'s docstring.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..cueing.mpc.model import _rot

__all__ = ["mpc_functions", "actuator_functions", "generate_functions", "exported_controller"]


def _cost_qp(alg: Any, mode: str) -> Any:
    """The QP whose cost the exported controller uses: the hold QP (the perceived-error
    weights for a preview that is the current sample held) in ``hold`` mode when the
    controller has one, else the base QP."""
    if mode == "hold" and getattr(alg, "qp_hold", None) is not None:
        return alg.qp_hold
    return alg.qp


def _solver_of(alg: Any, mode: str) -> Any:
    """``mode``'s solver as the generated code has it: OSQP (whitened or not), without the
    Python controller's PIQP rescue (:mod:`~mpc_cueing.cueing.mpc.rescue`)."""
    solver = alg.solver(mode)
    return getattr(solver, "first", solver)


def _whitening(alg: Any, mode: str) -> np.ndarray | None:
    """The input transformation ``T`` (nu, nu) of ``mode``'s solver when it solves in
    whitened inputs (``x[:nu] = T v``: the generated OSQP works in ``v``), else None."""
    T = getattr(_solver_of(alg, mode), "T", None)
    return None if T is None else np.asarray(T, dtype=float)


def _inner_solver(alg: Any, mode: str) -> Any:
    """The backend solver object holding the problem OSQP generates code for."""
    solver = _solver_of(alg, mode)
    return getattr(solver, "inner", solver)


def _hinge_bounds(alg: Any, lv: Any, uv: Any, s0: Any, z_sim: Any, y_ref: Any) -> tuple[Any, Any]:
    """``lv``, ``uv`` with the false-cue hinge's rows set as
    :meth:`~mpc_cueing.cueing.mpc.qp_step.CondensedStep.false_cue_bounds` sets them, from the
    vehicle's perceived rates ``y_ref`` (K,) over the predicted reference (in thresholds)."""
    qp = alg.qp
    fc = qp.fc
    big = 1e30
    off = ca.mtimes(ca.DM(fc.Phi), s0) + ca.mtimes(ca.DM(fc.Psi), z_sim)
    hi = ca.fmin(ca.fmax(ca.fmax(fc.threshold, y_ref) - off, -big), big)
    lo = ca.fmin(ca.fmax(ca.fmin(-fc.threshold, y_ref) - off, -big), big)
    gh, gl = qp.groups["false_cue_hi"], qp.groups["false_cue_lo"]
    uv = ca.vertcat(uv[:gh.start], hi, uv[gh.stop:])
    lv = ca.vertcat(lv[:gl.start], lo, lv[gl.stop:])
    return lv, uv


def mpc_functions(alg: Any, mode: str = "preview") -> list[Any]:
    """The CasADi functions of a built :class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`
    (see the module docstring); the cost of ``mode``'s QP (:func:`_cost_qp`).

    Parameters
    ----------
    alg : MPCCueing
        The built controller.
    mode : {"preview", "hold"}
        Which of its QPs: the base QP (a preview from a predictor) or the hold QP.

    Returns
    -------
    list of casadi.Function
        The functions the generated C is made of.
    """
    qp, m = alg.qp, alg.model
    qc = _cost_qp(alg, mode)
    nd, nz, H = m.nd, m.nz, alg.H
    n = qp.n
    nu = qp.nu
    s0 = ca.MX.sym("s0", 2 * nd)
    dz = ca.MX.sym("dz", nz)
    r = ca.MX.sym("r", 6 * H)
    ap = ca.MX.sym("a_prev", nd)
    T = _whitening(alg, mode)
    # in whitened inputs the linear cost is T' q and the first move T[:nd] v
    Tq = np.eye(nu) if T is None else T.T
    # the slacks' linear cost: the false-cue hinge's (its slacks first), the soft rows' zero
    q_slack = np.zeros(n - nu)
    fc = qp.fc
    if fc is not None:
        q_slack[:qp.n_fc] = fc.q
    qv = (ca.mtimes(ca.DM(Tq @ qc.Q_s), s0) + ca.mtimes(ca.DM(Tq @ qc.Q_z), dz)
          + ca.mtimes(ca.DM(Tq @ qc.Q_r), r) + ca.mtimes(ca.DM(Tq @ qc.Q_a), ap))
    if n > nu:
        qv = ca.vertcat(qv, ca.DM(q_slack))
    off = ca.mtimes(ca.DM(qp.F), s0)
    big = 1e30
    lo = np.clip(np.asarray(qp.L0, dtype=float), -big, big)
    hi = np.clip(np.asarray(qp.U0, dtype=float), -big, big)
    lv = ca.fmin(ca.fmax(ca.DM(lo) - off, -big), big)
    uv = ca.fmin(ca.fmax(ca.DM(hi) - off, -big), big)
    # with the hinge, its rows' bounds read both perception states (the simulator's for its
    # own prediction, the vehicle's for the band), passed after the others
    zs, zv = ca.MX.sym("z_sim", nz), ca.MX.sym("z_veh", nz)
    extra, extra_names = ([zs, zv], ["z_sim", "z_veh"]) if fc is not None else ([], [])
    lr, ur = lv, uv
    if fc is not None:
        y_ref = ca.mtimes(ca.DM(fc.Psi), zv) + ca.mtimes(ca.DM(fc.Xi), r)
        lr, ur = _hinge_bounds(alg, lv, uv, s0, zs, y_ref)
    f_vec = ca.Function("mc_mpc_qp_vectors", [s0, dz, r, ap, *extra], [qv, lr, ur],
                        ["s0", "dz", "r", "a_prev", *extra_names], ["q", "l", "u"])
    blend = []
    prediction = alg.hold_prediction() if mode == "hold" else None
    if prediction is not None:
        # the held preview's blend r = lp + decay band + first (dev - lp - band) enters q
        # linearly: Q_r r = (sum_k Q_r,k) lp + (sum_k Q_r,k diag(decay_k)) band
        # + Q_r,0 (dev - lp - band), three (nu, 6) matrices instead of the (nu, 6 H) product
        # with the horizon's reference (band = dev - lp without a band limit: the last is 0)
        decay = np.asarray(prediction[1], dtype=float)
        Qr = np.asarray(Tq @ qc.Q_r, dtype=float).reshape(nu, H, 6)
        M_lp, M_dev, M_0 = Qr.sum(axis=1), np.einsum("nki,ki->ni", Qr, decay), Qr[:, 0, :]
        lp, band, dev = ca.MX.sym("lp", 6), ca.MX.sym("band", 6), ca.MX.sym("dev", 6)
        qb = (ca.mtimes(ca.DM(Tq @ qc.Q_s), s0) + ca.mtimes(ca.DM(Tq @ qc.Q_z), dz)
              + ca.mtimes(ca.DM(M_lp), lp) + ca.mtimes(ca.DM(M_dev), band)
              + ca.mtimes(ca.DM(M_0), dev - lp - band) + ca.mtimes(ca.DM(Tq @ qc.Q_a), ap))
        if n > nu:
            qb = ca.vertcat(qb, ca.DM(q_slack))
        lb, ub = lv, uv
        if fc is not None:  # the same three sums of the hinge's Xi r
            Xi = np.asarray(fc.Xi, dtype=float).reshape(fc.K, H, 6)
            y_ref = (ca.mtimes(ca.DM(fc.Psi), zv) + ca.mtimes(ca.DM(Xi.sum(axis=1)), lp)
                     + ca.mtimes(ca.DM(np.einsum("kji,ji->ki", Xi, decay)), band)
                     + ca.mtimes(ca.DM(Xi[:, 0, :]), dev - lp - band))
            lb, ub = _hinge_bounds(alg, lv, uv, s0, zs, y_ref)
        blend = [ca.Function("mc_mpc_qp_vectors_blend", [s0, dz, lp, band, dev, ap, *extra],
                             [qb, lb, ub],
                             ["s0", "dz", "lp", "band", "dev", "a_prev", *extra_names],
                             ["q", "l", "u"])]
    x = ca.MX.sym("x", n)
    sa = np.asarray(qp.sa, dtype=float).reshape(-1)[:nd]
    first = x[:nd] if T is None else ca.mtimes(ca.DM(T[:nd, :]), x[:nu])
    f_move = ca.Function("mc_mpc_first_move", [x], [first * ca.DM(sa)], ["x"], ["a0"])
    a0 = ca.MX.sym("a0", nd)
    f_cmd = ca.Function("mc_mpc_command", [s0, a0],
                        [ca.mtimes(ca.DM(m.As), s0) + ca.mtimes(ca.DM(m.Bs), a0)],
                        ["s0", "a0"], ["s1"])
    pose, vel, acc = (ca.SX.sym(nm, 6) for nm in ("pose", "velocity", "acceleration"))
    f_sensed = ca.Function("mc_mpc_sensed", [pose, vel, acc], [m.sensed(pose, vel, acc)],
                           ["pose", "velocity", "acceleration"], ["u"])
    z = ca.MX.sym("z", nz)
    u6 = ca.MX.sym("u", 6)
    Az = np.asarray(m.Az, dtype=float).reshape(nz, nz)
    Bz = np.asarray(m.Bz, dtype=float).reshape(nz, 6)
    f_perc = ca.Function("mc_mpc_perception", [z, u6],
                         [ca.mtimes(ca.DM(Az), z) + ca.mtimes(ca.DM(Bz), u6)], ["z", "u"],
                         ["z_next"])
    Mss = (np.linalg.solve(np.eye(nz) - Az, Bz) if nz else np.zeros((0, 6)))
    f_ss = ca.Function("mc_mpc_steady", [u6], [ca.mtimes(ca.DM(Mss), u6)], ["u"], ["z"])
    return [f_vec, *blend, f_move, f_cmd, f_sensed, f_perc, f_ss]


def _hexapod_geometry(platform: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(platform joints (6, 3), neutral minus base joints (6, 3)) of a hexapod, else None."""
    if getattr(platform, "kind", "") != "hexapod":
        return None
    plat = np.asarray(platform.platform_joints, dtype=float)
    offset = (np.asarray(platform.neutral_position, dtype=float)[None, :]
              - np.asarray(platform.base_joints, dtype=float))
    return plat, offset


def actuator_functions(alg: Any, mode: str = "preview",
                       pattern: tuple[np.ndarray, np.ndarray] | None = None
                       ) -> tuple[list[Any], dict[str, Any]] | None:
    """CasADi functions of the actuator-row linearisation of a hexapod MPC (None when the QP
    has no actuator rows or the platform is not a hexapod):

    * ``mc_mpc_act_linearise(s0, x_prev, use_prev) -> (p_bar, lengths, jac, jac_v, v_bar)``:
      the DOF look-ahead poses predicted at the constraint points from the previous accepted
      solution (or ``s0``'s pose held, ``use_prev = 0``), the leg lengths there (inverse
      kinematics) and their Jacobians w.r.t. the DOFs (by CasADi's AD), row-major ``(point,
      leg, dof)``; the Jacobians at the predicted poses themselves (``jac_v``, for the speed
      rows) and the predicted DOF velocities ``v_bar``;
    * ``mc_mpc_act_matrix(jac, jac_v) -> Ax_act``: the actuator rows' entries of ``A`` in the
      CSC order of the solver's pattern (indices in ``info["ax_idx"]``);
    * ``mc_mpc_act_bounds(s0, p_bar, lengths, jac, jac_v, jac_v_now, v_bar) -> (l_act,
      u_act)``: their bounds (rows ``info["row0"]`` on), as
      :meth:`CondensedQP.actuator_rows` computes them (the speed rows exact at the
      prediction).

    Parameters
    ----------
    alg : MPCCueing
        The built controller.
    mode : {"preview", "hold"}
        Which of its solvers holds the rows (their ``A`` in whitened inputs when it whitens).
    pattern : (ndarray, ndarray), optional
        (rows, cols) of the entries of ``A`` in the order the generated solver holds them
        (CSC order of a sparse solver's pattern); by default that of ``mode``'s OSQP solver.

    Returns
    -------
    (list of casadi.Function, dict) or None
        The three functions and the rows' ``info`` (``ax_idx``: the actuator entries' indices
        in the pattern, ``row0``, ``n_rows``, ``npt``, ``na``, ``ax0``: the pattern's values at
        setup, ``relin``: the relinearisation period in steps).
    """
    qp, m = alg.qp, alg.model
    geom = _hexapod_geometry(alg.platform)
    if not qp.na or geom is None:
        return None
    plat, offset = geom
    nd, nu, n = m.nd, qp.nu, qp.n
    dofs = [int(d) for d in m.dofs]
    na = qp.na
    gl, gv = qp.groups["actuator_length"], qp.groups["actuator_speed"]
    if gl.stop != gv.start:
        raise ValueError("actuator rows are not contiguous")
    Gp, Gv = np.asarray(qp._Gp_pts), np.asarray(qp._Gv_pts)
    Php, Phv = np.asarray(qp._Phi_p_pts), np.asarray(qp._Phi_v_pts)
    Gx, Phx = np.asarray(qp._Gx_pts), np.asarray(qp._Phi_x_pts)
    T = _whitening(alg, mode)
    if T is not None:  # the solution and the rows are in the whitened inputs v: G T v
        Gp, Gv, Gx = (np.einsum("kdn,nm->kdm", G, T) for G in (Gp, Gv, Gx))
    npt = Gp.shape[0]
    s0 = ca.SX.sym("s0", 2 * nd)
    xp = ca.SX.sym("x_prev", n)
    use = ca.SX.sym("use_prev")
    pds, lens, jacs, jacvs, vbs = [], [], [], [], []
    for k in range(npt):
        pred = ca.mtimes(ca.DM(Gp[k]), xp[:nu]) + ca.mtimes(ca.DM(Php[k]), s0)
        pk = ca.if_else(use > 0.5, pred, s0[:nd])
        pos_k = ca.if_else(use > 0.5, ca.mtimes(ca.DM(Gx[k]), xp[:nu])
                           + ca.mtimes(ca.DM(Phx[k]), s0), s0[:nd])
        vel_k = ca.if_else(use > 0.5, ca.mtimes(ca.DM(Gv[k]), xp[:nu])
                           + ca.mtimes(ca.DM(Phv[k]), s0), s0[nd:])
        q = ca.SX.sym("q", nd)
        pose = [ca.SX(0)] * 6
        for j, d in enumerate(dofs):
            pose[d] = q[j]
        rot = _rot(pose[3], pose[4], pose[5])
        ls = []
        for i in range(plat.shape[0]):
            dvec = (ca.mtimes(rot, ca.DM(plat[i])) + ca.DM(offset[i])
                    + ca.vertcat(pose[0], pose[1], pose[2]))
            ls.append(ca.norm_2(dvec))
        lq = ca.vertcat(*ls)
        jq = ca.jacobian(lq, q)
        fk = ca.Function("leg", [q], [lq, jq])
        lk, jk = fk(pk)
        _, jvk = fk(pos_k)
        pds.append(pk)
        lens.append(lk)
        jacs.append(ca.reshape(jk.T, na * nd, 1))  # row-major (leg, dof)
        jacvs.append(ca.reshape(jvk.T, na * nd, 1))
        vbs.append(vel_k)
    f_lin = ca.Function("mc_mpc_act_linearise", [s0, xp, use],
                        [ca.vertcat(*pds), ca.vertcat(*lens), ca.vertcat(*jacs),
                         ca.vertcat(*jacvs), ca.vertcat(*vbs)],
                        ["s0", "x_prev", "use_prev"],
                        ["p_bar", "lengths", "jac", "jac_v", "v_bar"])
    jac = ca.SX.sym("jac", npt * na * nd)
    jac_v = ca.SX.sym("jac_v", npt * na * nd)
    jac_v_now = ca.SX.sym("jac_v_now", npt * na * nd)
    v_bar = ca.SX.sym("v_bar", npt * nd)

    def J(k: int, m_: Any = jac) -> Any:  # (na, nd)
        return ca.reshape(m_[k * na * nd:(k + 1) * na * nd], nd, na).T

    half, lo, hi, spd = (np.asarray(v, dtype=float) for v in (qp.len_half, qp.len_lo,
                                                              qp.len_hi, qp.spd))
    rows_len = [ca.mtimes(ca.diag(ca.DM(1.0 / half)), ca.mtimes(J(k), ca.DM(Gp[k])))
                for k in range(npt)]
    rows_spd = [ca.mtimes(ca.diag(ca.DM(1.0 / spd)), ca.mtimes(J(k, jac_v), ca.DM(Gv[k])))
                for k in range(npt)]
    A_act = ca.vertcat(*rows_len, *rows_spd)  # (2 npt na, nu)
    if pattern is None:
        solver = _inner_solver(alg, mode)
        pattern = (np.asarray(solver.constraint_pattern.rows),
                   np.asarray(solver.constraint_pattern.cols))
    pattern_rows, pattern_cols = (np.asarray(v) for v in pattern)
    sel = np.flatnonzero((pattern_rows >= gl.start) & (pattern_rows < gv.stop)
                         & (pattern_cols < nu))
    entries = [A_act[int(pattern_rows[i]) - gl.start, int(pattern_cols[i])] for i in sel]
    f_A = ca.Function("mc_mpc_act_matrix", [jac, jac_v], [ca.vertcat(*entries)],
                      ["jac", "jac_v"], ["Ax_act"])
    pb = ca.SX.sym("p_bar", npt * nd)
    ln = ca.SX.sym("lengths", npt * na)
    l_len, u_len, l_spd, u_spd = [], [], [], []
    for k in range(npt):
        pp = ca.mtimes(ca.DM(Php[k]), s0)
        base = ln[k * na:(k + 1) * na] + ca.mtimes(J(k), pp - pb[k * nd:(k + 1) * nd])
        l_len.append((ca.DM(lo) - base) / ca.DM(half))
        u_len.append((ca.DM(hi) - base) / ca.DM(half))
        vv = ca.mtimes(ca.DM(Phv[k]), s0)
        vb = v_bar[k * nd:(k + 1) * nd]
        sv = (ca.mtimes(J(k, jac_v), vv)
              + ca.mtimes(J(k, jac_v_now) - J(k, jac_v), vb)) / ca.DM(spd)
        l_spd.append(-1.0 - sv)
        u_spd.append(1.0 - sv)
    f_b = ca.Function("mc_mpc_act_bounds", [s0, pb, ln, jac, jac_v, jac_v_now, v_bar],
                      [ca.vertcat(*l_len, *l_spd), ca.vertcat(*u_len, *u_spd)],
                      ["s0", "p_bar", "lengths", "jac", "jac_v", "jac_v_now", "v_bar"],
                      ["l_act", "u_act"])
    outer = _solver_of(alg, mode)
    A_now = outer.whitened_A if T is not None else alg.constraint_matrix
    ax0 = np.asarray(A_now, dtype=float)[pattern_rows, pattern_cols]
    info = {"ax_idx": sel, "row0": gl.start, "n_rows": gv.stop - gl.start, "npt": npt,
            "na": na, "ax0": ax0,
            "relin": int(alg.parameters.get("constraints", {}).get("relinearise_every", 1))}
    return [f_lin, f_A, f_b], info


def generate_functions(out: Path, funcs: list[Any]) -> dict[str, int]:
    """Write ``mc_mpc_functions.c/.h`` (CasADi's code generator) of ``funcs`` into ``out``.

    Parameters
    ----------
    out : Path
        The export directory.
    funcs : list of casadi.Function
        The functions to generate (:func:`mpc_functions`, :func:`actuator_functions`).

    Returns
    -------
    dict
        The largest work-array sizes over them (``ARG``, ``RES``, ``IW``, ``W``), for the
        step's ``MC_MPC_SZ_*`` defines.
    """
    cwd = os.getcwd()
    try:
        os.chdir(out)
        gen = ca.CodeGenerator("mc_mpc_functions.c", {"with_header": True,
                                                      "casadi_real": "double",
                                                      "casadi_int": "long long int"})
        for f in funcs:
            gen.add(f)
        gen.generate()
    finally:
        os.chdir(cwd)
    return {"ARG": max(f.sz_arg() for f in funcs), "RES": max(f.sz_res() for f in funcs),
            "IW": max(1, max(f.sz_iw() for f in funcs)),
            "W": max(1, max(f.sz_w() for f in funcs))}


def exported_controller(alg: Any, backend: str, mode: str | None) -> tuple[Any, str]:
    """The controller a C export generates, and its mode: ``alg`` itself, or rebuilt with the
    same parameters on ``backend`` when it runs another.

    Parameters
    ----------
    alg : MPCCueing
        The controller to export.
    backend : {"daqp", "osqp"}
        The QP solver of the generated C.
    mode : {"hold", "preview"} or None
        The QP to generate; None: ``hold`` when the controller has a hold QP, else ``preview``.

    Returns
    -------
    (MPCCueing, str)

    Raises
    ------
    ValueError
        For a predictor other than ``preview`` or a mode other than ``hold``/``preview``.
    """
    if alg.backend != backend:
        params = alg.parameters
        params["solver"]["backend"] = backend
        alg = type(alg)(alg.platform, alg.dt, alg.perception, params)
    if alg.predictor_kind != "preview":
        raise ValueError(f"the MPC C export covers the 'preview' predictor (the caller passes "
                         f"the preview, or NULL to hold the sample); got "
                         f"{alg.predictor_kind!r}")
    if mode is None:
        mode = "hold" if getattr(alg, "qp_hold", None) is not None else "preview"
    if mode not in ("hold", "preview"):
        raise ValueError(f"mode must be 'hold' or 'preview', got {mode!r}")
    if alg.yaw_step:
        warnings.warn("the generated MPC is linearised about neutral yaw; it reproduces the "
                      "controller with linearisation.yaw_step = 0, not this one's "
                      f"{alg.yaw_step} rad relinearisation", UserWarning, stacklevel=3)
    if alg.state_relinearised:
        warnings.warn("the generated MPC keeps the model linearised at rest; it reproduces "
                      "the controller with linearisation.state_every = 0 and "
                      "state_threshold = 0, not this one's relinearisation along the "
                      "predicted motion", UserWarning, stacklevel=3)
    return alg, mode
