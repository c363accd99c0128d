"""Generated C of the MPC cueing controller: OSQP's code generation for the QP, CasADi's code
generator for the model and vector-update functions, and a small hand-written step function.
(:mod:`.mpc_daqp_c` generates the same controller on DAQP, the Python controller's default
solver, and is the export's default.)

What :func:`export_mpc_c` writes into a directory
-------------------------------------------------
Which QP: the controller may hold two with the same rows, the base QP (for a preview) and
the hold QP (perceived-error weights for a preview that is the current sample held: the
real-time case). ``mode="hold"`` (the default when there is a hold QP) generates the hold
QP's solver and cost, ``mode="preview"`` the base one. In ``hold`` mode the blend prediction
that replaces a held preview (``hold.predictor = "blend"``, the default) is generated too
(``mc_mpc_predictor.h``: the low-pass gains and the decay table); the ``predictor.kind``
predictors are not (the caller passes the preview, or NULL to hold).

``osqp/``
    OSQP 1.x embedded code of the controller's QP (``solver.codegen``, embedded mode 2,
    ``parameters="matrices"``: vector updates every step, matrix values when the actuator rows
    move, and the adaptive rho the Python solver uses, so the iterates are the same), with the
    OSQP sources it needs.
``mc_mpc_functions.c/.h``
    CasADi-generated functions (``casadi.CodeGenerator``):

    * ``mc_mpc_qp_vectors(s0, dz, r, a_prev) -> (q, l, u)``: the QP's linear cost and bounds
      (:meth:`CondensedQP.linear_cost`, :meth:`CondensedQP.bounds`, the infinities clipped to
      1e30 as the controller does);
    * ``mc_mpc_qp_vectors_blend(s0, dz, lp, band, dev, a_prev) -> (q, l, u)`` (``hold``
      mode with the blend prediction): the same for the blend prediction of a held preview,
      from the low-passed, the band-limited and the current reference deviation alone;
    * with the false-cue hinge (``false_cue.weight > 0``,
      :mod:`~mpc_cueing.cueing.mpc.false_cue`, ``MC_MPC_FALSE_CUE`` in ``mc_mpc.h``), both
      take the simulator's and the vehicle's perception states ``z_sim, z_veh`` after
      ``a_prev`` and set the hinge rows' bounds as
      :meth:`CondensedQP.false_cue_bounds` does (the vehicle's perceived rates over the
      predicted reference, in the blend case from the same three sums as the cost), and
      ``q`` carries the hinge slacks' linear cost;
    * ``mc_mpc_first_move(x) -> a0``: the first block's DOF accelerations of a solution;
    * ``mc_mpc_command(s0, a0) -> s1``: the DOF pose and velocity one step of ``a0`` reaches;
    * ``mc_mpc_sensed(pose, velocity, acceleration) -> u``: the exact (nonlinear) motion at the
      head, deviation from rest (the model's ``sensed`` function);
    * ``mc_mpc_perception(z, u) -> z_next`` and ``mc_mpc_steady(u) -> z``: the vestibular
      model's discrete update and its steady state.
``mc_mpc.h``, ``mc_mpc.c``
    ``mc_mpc_reset`` / ``mc_mpc_step``: the controller's step (:meth:`MPCCueing.step`) without
    its safety check and fallbacks: perception states, vectors, OSQP update and solve, first
    move, command. The status of every solve is returned; on a failure the caller must apply
    its own fallback (the Python controller's shifted plan and washout are not generated).
``Makefile``
    ``make`` builds ``libmc_mpc.a`` with gcc.

Actuator rows (``constraints.actuators = true``): for a hexapod they are generated too
(:func:`actuator_functions`: the predicted poses, the legs' inverse kinematics and CasADi
Jacobians, the rows of ``A`` and their bounds, relinearised every ``relinearise_every`` steps
as the Python controller does; ``mc_mpc_reject`` mirrors its choice of the previous plan).
For the other platforms with actuators they are not generated: ``mc_mpc_step`` then takes
the rows' ``A`` values (CSC data of the whole ``A`` of the generated problem: ``A T`` when
the solver whitens, see below) and bounds from the caller (``Ax``,
``l_act``, ``u_act``, NaN for rows to keep; NULL to keep all), which the Python side can
compute (:meth:`~mpc_cueing.cueing.mpc.actuator_rows.ActuatorRows.update`); that path is
compiled but not tested against Python.

Whitened inputs (``solver.whiten = true``, the default): the generated OSQP solves the same
problem as the Python solver, in the inputs ``v`` with ``x[:nu] = T v``
(:mod:`~mpc_cueing.cueing.mpc.whiten`): the generated functions return ``T' q``, the
actuator rows ``A T``, the predictions and the first move from ``v``, so ``mc_mpc_step``'s
interface does not change.

One stage: the generated OSQP solves at the tight tolerance ``eps_abs`` / ``eps_rel``; the
Python controller's exact finish (DAQP from OSQP's active set) is not generated (the DAQP
backend is, by :mod:`.mpc_daqp_c`), so the C controller's first moves are OSQP's at that
tolerance and equal to those of the Python controller on ``solver.backend = "osqp"`` with
``osqp.finish = "none"``.
``mc_mpc_t`` reports each solve's iterations.

Not generated: the controller's safety check of each first move (``Platform.project``) and
its fallbacks (shifted plan, washout), and its solve-time budget: ``mc_mpc_step`` returns the
OSQP status and the caller applies its own check and fallback, calling ``mc_mpc_reject``
when it does not apply the move.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from .._version import __version__
from .c_header import _array
from .mpc_c_functions import (
    _inner_solver,
    actuator_functions,
    exported_controller,
    generate_functions,
    mpc_functions,
)
from .mpc_c_text import C_TEXT, MPC_TEST_PROGRAM, header_text

__all__ = ["export_mpc_c", "mpc_functions", "actuator_functions", "generate_functions",
           "exported_controller", "header_text", "C_TEXT", "MPC_TEST_PROGRAM", "MPC_C_FILES"]

#: The hand-written files of the export.
MPC_C_FILES = ("mc_mpc.h", "mc_mpc.c", "Makefile")


_MAKEFILE = """# Builds libmc_mpc.a: the OSQP embedded solver, the CasADi functions and the step.
CC ?= gcc
CFLAGS ?= -O3 -std=c99
INCLUDES = -Iosqp/inc/public -Iosqp/inc/private -Iosqp -I.
SRCS = $(wildcard osqp/src/*.c) osqp/mc_mpc_workspace.c mc_mpc_functions.c mc_mpc.c
OBJS = $(SRCS:.c=.o)

libmc_mpc.a: $(OBJS)
\tar rcs $@ $^

%.o: %.c
\t$(CC) $(CFLAGS) $(INCLUDES) -c $< -o $@

clean:
\trm -f $(OBJS) libmc_mpc.a
"""


def export_mpc_c(alg: Any, outdir: str | os.PathLike[str], *, score: float | None = None,
                 scenarios: list[str] | None = None, mode: str | None = None) -> Path:
    """Write the generated C of a freshly built MPC controller into ``outdir``.

    Parameters
    ----------
    alg : MPCCueing
        Built with the parameters to export, not yet stepped (the OSQP workspace is generated
        from its solver's current data).
    outdir : path
        Directory (created; an existing generated export in it is replaced).
    score : float, optional
        The parameters' score, written as a comment into the generated files.
    scenarios : list of str, optional
        The scenarios of that score.
    mode : {"hold", "preview"}, optional
        Which of the controller's QPs to generate: ``hold`` (the real-time case, no
        prediction: the hold QP's perceived-error weights, when the controller has a hold QP)
        or ``preview`` (the base QP, for a preview from a predictor on the target). Default
        ``hold`` when the controller has a hold QP, else ``preview``.

    Returns
    -------
    Path
        ``outdir``.

    Notes
    -----
    The generated controller keeps the prediction model linearised about neutral yaw: it
    does not relinearise about the platform's current yaw (``linearisation.yaw_step``), so
    on a platform that yaws it matches a Python controller with ``yaw_step = 0`` (a
    ``UserWarning`` says so when the exported one has it on). Yaw limits of a few tens of
    degrees keep the difference small (cos 20 deg = 0.94); an unlimited yaw needs the Python
    controller. Nor does it carry the Python controller's PIQP rescue (``solver.rescue``): a
    solve that stops short returns OSQP's status (solved inaccurate or the iteration cap) and
    the caller's own policy decides, as with any other status. It solves in one stage at
    OSQP's tight tolerance (see the module docstring), whatever the controller's backend.
    """

    if alg.qp is None:
        raise ValueError("the MPC C export needs a configured MPC controller")
    # the generated solver is OSQP's: the same controller on the OSQP backend
    alg, mode = exported_controller(alg, "osqp", mode)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    osqp_dir = out / "osqp"
    for stale in (osqp_dir, out / "daqp"):  # (a DAQP export's solver too)
        if stale.exists():
            shutil.rmtree(stale)
    (out / "mc_mpc_daqp_data.h").unlink(missing_ok=True)
    inner = _inner_solver(alg, mode)
    # the target solves in one stage, to the tight tolerance (the DAQP finish is Python's)
    saved = inner.tight_settings()
    try:
        inner.native.codegen(str(osqp_dir), parameters="matrices", prefix="mc_mpc_",
                              force_rewrite=True, compile=False)
    finally:
        inner.restore_settings(saved)
    for junk in ("emosqp.c", "setup.py", "bindings.cpp", "CMakeLists.txt", "Makefile"):
        p = osqp_dir / junk
        if p.exists():
            p.unlink()
    funcs = mpc_functions(alg, mode)
    act = actuator_functions(alg, mode)
    if act is not None:
        funcs = funcs + act[0]
    sizes = generate_functions(out, funcs)
    info = act[1] if act is not None else None
    h = header_text(alg, score, list(scenarios or []), info)
    h = h.replace("#define MC_MPC_DT", f"#define MC_MPC_MODE \"{mode}\"\n#define MC_MPC_DT")
    h = h.replace("#define MC_MPC_DT", f"#define MC_MPC_RHO0 {inner.initial_rho!r}  /* rho a "
                  "reset puts back */\n#define MC_MPC_DT")
    if info is not None:
        idx = ", ".join(str(int(i)) for i in info["ax_idx"])
        (out / "mc_mpc_act_data.h").write_text(
            "/* actuator-row data of the generated MPC (mpc_cueing) */\n"
            f"static const double MC_MPC_AX0[MC_MPC_AX_NNZ] = {_array(info['ax0'])};\n"
            f"static const OSQPInt MC_MPC_AX_ACT_IDX[MC_MPC_AX_NACT] = {{{idx}}};\n")
    prediction = alg.hold_prediction() if mode == "hold" else None
    blend = prediction is not None
    h = h.replace("#define MC_MPC_DT", f"#define MC_MPC_HOLD_BLEND {int(blend)}\n#define MC_MPC_DT")
    pred = out / "mc_mpc_predictor.h"
    if blend:
        pred.write_text(
            "/* the low-pass of the blend prediction of a held preview (mpc_cueing; its "
            "decay is in mc_mpc_qp_vectors_blend) */\n"
            f"static const double MC_MPC_LP_GAIN[6] = {_array(prediction[0])};\n")
    elif pred.exists():
        pred.unlink()
    head, _, tail = h.rpartition("#endif\n")
    h = (head + "".join(f"#define MC_MPC_SZ_{k} {v}\n" for k, v in sizes.items())
         + "\n#endif\n" + tail)
    (out / "mc_mpc.h").write_text(h)
    (out / "mc_mpc.c").write_text(C_TEXT.replace("__VERSION__", __version__))
    (out / "Makefile").write_text(_MAKEFILE)
    return out
