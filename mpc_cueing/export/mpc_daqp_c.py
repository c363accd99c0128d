"""Generated C of the MPC cueing controller on DAQP: the solver the Python controller runs.

:func:`export_mpc_daqp_c` writes the same controller as :func:`~.mpc_codegen.export_mpc_c`
(the CasADi-generated model and vector functions, the hexapod's actuator rows, the blend
prediction of a held preview, the step function) with the QP solved by DAQP's own C sources
(vendored in ``daqp_c/``, the version of the ``daqp`` Python package) instead of OSQP's
embedded code. The generated step does what :class:`~mpc_cueing.qp.daqp_qpif.DAQPSolver`
does inside the Python controller, call for call: the whitened problem is set up once
(``mc_mpc_reset``, the only place that allocates), then every step updates the linear cost
and the bounds (and the actuator rows of ``A`` when their relinearisation changed them),
keeping DAQP's working set from the last solve, and solves. A working set whose rows are
dependent is retried from the equality rows, a failed solve resets it, as in Python. So the
generated controller's first moves are the Python controller's on the DAQP backend (its
default), and its iterations are DAQP's.

With ``solver.daqp.soft_slacks`` (the default) the Python solver hands the slack variables of
the soft rows to DAQP as its soft rows (weight ``1 / P_jj`` each): the same optimum with a third
of the variables. The generated DAQP does the same (``MC_DAQP_SOFT``, ``MC_DAQP_NX`` variables, the
soft bits and weights in ``mc_daqp_data.h``); the slacks' entries of the solution, which
nothing of the step reads, stay zero.

What it writes into a directory
-------------------------------
``daqp/``
    DAQP's C sources and headers (MIT, see ``daqp/LICENSE`` and ``daqp/SOURCE.md``).
``mc_mpc_daqp_data.h``
    The whitened QP at setup (the nonzeros of the Hessian and of ``A``, the initial cost and
    bounds) and the DAQP settings of the controller (``solver.daqp``), with its time budget
    ``solver.max_time_ms`` as DAQP's ``time_limit``.
``mc_mpc_functions.c/.h``, ``mc_mpc.h``, ``mc_mpc.c``
    As in :mod:`~.mpc_codegen`; ``mc_mpc_step`` returns DAQP's exit flag (1: optimal).
``Makefile``
    ``make`` builds ``libmc_mpc.a`` for the target's baseline instruction set, ``make
    NATIVE=1`` for the building machine's (``-march=native``). The step's time is in DAQP's
    dense products (``M v`` of the new cost, ``M u`` of each iteration), sums over the
    variables that the compiler vectorises only when it may reorder them:
    ``MATH_FLAGS`` (``-fassociative-math`` and the flags it needs, not ``-ffast-math``: NaN
    and infinity keep their meaning) lets it, at the price of differences at the rounding
    level; ``make MATH_FLAGS=`` keeps IEEE order.

The time budget needs ``-DPROFILING`` (the Makefile's default ``DAQP_FLAGS``; on a target
without POSIX clocks, build with ``DAQP_FLAGS=`` and no budget). Not generated, as in the
OSQP export: the Python controller's safety check of each move, its fallbacks and its PIQP
rescue; the caller checks the status and calls ``mc_mpc_reject`` when it does not apply a
move.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from .c_header import _array
from .mpc_c_functions import (
    _solver_of,
    actuator_functions,
    exported_controller,
    generate_functions,
    mpc_functions,
)
from .mpc_c_text import C_TEXT, MPC_TEST_PROGRAM, header_text

__all__ = ["export_mpc_daqp_c", "DAQP_SOURCES", "MPC_DAQP_TEST_PROGRAM"]

#: The vendored DAQP C sources (``src/``, ``include/``, ``LICENSE``, ``SOURCE.md``).
DAQP_SOURCES = Path(__file__).resolve().parent / "daqp_c"

# DAQP's sense bits (constants.h): active, lower bound, immutable (an equality row)
_ACTIVE, _IMMUTABLE = 1, 4

_DAQP_STATE = r"""
#include "api.h"
#include "utils.h"
#include "mc_mpc_daqp_data.h"

/* The whitened QP as DAQP holds it (dense, row-major; with soft rows, without the slack
   variables: the first MC_DAQP_NX of the problem's), its working set and its result (the
   slacks, which nothing downstream reads, stay zero in x). */
static DAQPWorkspace mc_daqp_work;
static DAQPProblem mc_daqp_qp;
static double mc_daqp_H[MC_DAQP_NX * MC_DAQP_NX], mc_daqp_A[MC_MPC_NC * MC_DAQP_NX];
static double mc_daqp_f[MC_DAQP_NX], mc_daqp_bl[MC_MPC_NC], mc_daqp_bu[MC_MPC_NC];
static double mc_daqp_x[MC_MPC_NX], mc_daqp_lam[MC_MPC_NC];
static int mc_daqp_sense[MC_MPC_NC], mc_daqp_sense0[MC_MPC_NC], mc_daqp_eq[MC_MPC_NC];
static int mc_daqp_ready = 0, mc_daqp_solved = 0, mc_daqp_setup_flag = 0;

/* One DAQP update (DAQPSolver.update): an explicit sense replaces the working set; a new A
   keeps the one the last solve ended on. */
static void mc_daqp_update(int mask, int *sense)
{
    if (sense) {
        mc_daqp_qp.sense = sense;
        mask |= DAQP_UPDATE_sense;
    } else if (mask & (DAQP_UPDATE_Rinv | DAQP_UPDATE_M)) {
        mc_daqp_qp.sense = mc_daqp_solved ? mc_daqp_work.sense : mc_daqp_sense;
        mask |= DAQP_UPDATE_sense;
    }
    if (mask) daqp_update_ldp(mask, &mc_daqp_work, &mc_daqp_qp);
}

/* The working set of the equality rows alone (DAQPSolver.reset). */
static void mc_daqp_reset_set(void)
{
    memcpy(mc_daqp_sense, mc_daqp_sense0, sizeof mc_daqp_sense);
    mc_daqp_update(0, mc_daqp_sense);
}

/* The working set of the equality rows alone: hard rows with l >= u, and the soft bit of
   the soft rows (DAQPSolver's _sense0). */
static void mc_daqp_sense_of_eq(void)
{
    for (int i = 0; i < MC_MPC_NC; ++i)
        mc_daqp_sense0[i] = (mc_daqp_eq[i] ? (DAQP_ACTIVE | DAQP_IMMUTABLE) : 0)
                            | MC_DAQP_SOFT_BITS[i];
}

/* Equality rows of the current bounds; a change of them resets the working set. */
static int mc_daqp_eq_changed(void)
{
    int changed = 0;
    for (int i = 0; i < MC_MPC_NC; ++i) {
        int eq = (mc_daqp_bu[i] - mc_daqp_bl[i]) <= 0.0 && !MC_DAQP_SOFT_BITS[i];
        if (eq != mc_daqp_eq[i]) changed = 1;
        mc_daqp_eq[i] = eq;
    }
    if (changed) mc_daqp_sense_of_eq();
    return changed;
}

/* Set the QP up once (allocates); later resets keep DAQP's state, as the Python solver's. */
static int mc_daqp_setup(void)
{
    if (mc_daqp_ready) return 0;
    memset(mc_daqp_H, 0, sizeof mc_daqp_H);
    memset(mc_daqp_A, 0, sizeof mc_daqp_A);
    for (int i = 0; i < MC_MPC_H_NNZ; ++i) mc_daqp_H[MC_MPC_H_IDX[i]] = MC_MPC_H_VAL[i];
    for (int i = 0; i < MC_MPC_A_NNZ; ++i) mc_daqp_A[MC_MPC_A_DENSE[i]] = MC_MPC_A0[i];
    memcpy(mc_daqp_f, MC_MPC_F0, sizeof mc_daqp_f);
    memcpy(mc_daqp_bl, MC_MPC_L0, sizeof mc_daqp_bl);
    memcpy(mc_daqp_bu, MC_MPC_U0, sizeof mc_daqp_bu);
    for (int i = 0; i < MC_MPC_NC; ++i)
        mc_daqp_eq[i] = (mc_daqp_bu[i] - mc_daqp_bl[i]) <= 0.0 && !MC_DAQP_SOFT_BITS[i];
    mc_daqp_sense_of_eq();
    memcpy(mc_daqp_sense, mc_daqp_sense0, sizeof mc_daqp_sense);
    mc_daqp_qp.n = MC_DAQP_NX; mc_daqp_qp.m = MC_MPC_NC; mc_daqp_qp.ms = 0;
    mc_daqp_qp.H = mc_daqp_H; mc_daqp_qp.f = mc_daqp_f; mc_daqp_qp.A = mc_daqp_A;
    mc_daqp_qp.bupper = mc_daqp_bu; mc_daqp_qp.blower = mc_daqp_bl;
    mc_daqp_qp.sense = mc_daqp_sense;
    mc_daqp_qp.break_points = NULL; mc_daqp_qp.nh = 0; mc_daqp_qp.problem_type = 0;
    allocate_daqp_settings(&mc_daqp_work);
    double t_setup = 0.0;
    int flag = setup_daqp_main(&mc_daqp_qp, &mc_daqp_work, &t_setup, 0);
    if (flag < 0) return flag;
    DAQPSettings *st = mc_daqp_work.settings;
    st->primal_tol = MC_DAQP_PRIMAL_TOL; st->dual_tol = MC_DAQP_DUAL_TOL;
    st->iter_limit = MC_DAQP_ITER_LIMIT; st->cycle_tol = MC_DAQP_CYCLE_TOL;
    st->pivot_tol = MC_DAQP_PIVOT_TOL; st->zero_tol = MC_DAQP_ZERO_TOL;
    st->eps_prox = MC_DAQP_EPS_PROX; st->time_limit = MC_DAQP_TIME_LIMIT;
#if MC_DAQP_SOFT
    /* the slacks' weights (1 / their Hessian entry), as DAQPSolver.setup gives them */
    static double rho[MC_MPC_NC];
    memcpy(rho, MC_DAQP_RHO, sizeof rho);
    if (!daqp_set_soft_weights(&mc_daqp_work, rho, rho, NULL, NULL))
        return DAQP_EXIT_UNSUPPORTED;  /* (DAQP built with DAQP_NO_SOFT_WEIGHTS) */
#endif
    mc_daqp_ready = 1;
    return 0;
}

/* One solve (DAQPSolver.solve): a dependent initial set is retried from the equality rows;
   the iterations of both count. */
static int mc_daqp_solve(long *iterations)
{
    DAQPResult res;
    memset(&res, 0, sizeof res);
    res.x = mc_daqp_x; res.lam = mc_daqp_lam;
    daqp_solve(&res, &mc_daqp_work);
    mc_daqp_solved = 1;
    *iterations = res.iter;
    if (res.exitflag == DAQP_EXIT_OVERDETERMINED_INITIAL) {
        mc_daqp_reset_set();
        daqp_solve(&res, &mc_daqp_work);
        *iterations += res.iter;
    }
    for (int i = 0; i < MC_DAQP_NX; ++i)
        if (!(mc_daqp_x[i] == mc_daqp_x[i])) return DAQP_EXIT_NONCONVEX; /* non-finite */
#if MC_DAQP_SOFT
    /* the softened rows are the problem's own slack rows: their optimum is the problem's */
    if (res.exitflag == DAQP_EXIT_SOFT_OPTIMAL) return DAQP_EXIT_OPTIMAL;
#endif
    return res.exitflag;
}
"""

# (template fragment of mpc_codegen's step, DAQP's replacement)
_REPLACEMENTS = [
    # the OSQP reset after an unusable solve (DAQP's own is in its solve)
    ("    if (status != OSQP_SOLVED && status != OSQP_SOLVED_INACCURATE) {\n"
     "        /* as the Python controller after an unusable solve: what OSQP holds (its "
     "iterate,\n"
     "           its adapted rho) must not seed the next solve */\n"
     "        static const OSQPFloat zx[MC_MPC_NX] = {0}, zy[MC_MPC_NC] = {0};\n"
     "        osqp_warm_start(&mc_mpc_solver, zx, zy);\n"
     "        osqp_update_rho(&mc_mpc_solver, MC_MPC_RHO0);\n"
     "    }\n", ""),
    ('/* MPC cueing step over the OSQP and CasADi generated code',
     '/* MPC cueing step over DAQP and the CasADi generated code'),
    ('#include "osqp.h"\n#include "mc_mpc_workspace.h"\n#include "mc_mpc_functions.h"\n'
     '#include "mc_mpc.h"\n',
     '#include "mc_mpc_functions.h"\n#include "mc_mpc.h"\n' + _DAQP_STATE),
    ('#if MC_MPC_ACT_GENERATED\n    s->has_prev = 0;',
     '    mc_daqp_setup_flag = mc_daqp_setup();\n#if MC_MPC_ACT_GENERATED\n    s->has_prev = 0;'),
    ('    static double r[6 * MC_MPC_H_SAMPLES];\n',
     '    if (!mc_daqp_ready)  /* no reset yet, or its setup failed */\n'
     '        return mc_daqp_setup_flag ? mc_daqp_setup_flag : DAQP_EXIT_UNSUPPORTED;\n'
     '    static double r[6 * MC_MPC_H_SAMPLES];\n'),
    ('    int relin;\n', '    int relin, a_changed = 0;\n'),
    ('            for (int i = 0; i < MC_MPC_AX_NACT; ++i) mc_mpc_Ax[MC_MPC_AX_ACT_IDX[i]] = '
     'axa[i];\n',
     '            for (int i = 0; i < MC_MPC_AX_NACT; ++i) {\n'
     '                long d = MC_MPC_A_DENSE[MC_MPC_AX_ACT_IDX[i]];\n'
     '                if (mc_daqp_A[d] != axa[i]) a_changed = 1;\n'
     '                mc_daqp_A[d] = axa[i];\n'
     '                mc_mpc_Ax[MC_MPC_AX_ACT_IDX[i]] = axa[i];\n'
     '            }\n'),
    ('    if (Ax) {\n        osqp_update_data_mat(&mc_mpc_solver, OSQP_NULL, OSQP_NULL, 0, Ax, '
     'OSQP_NULL,\n                             mc_mpc_solver.work->data->A->nzmax);\n    }\n',
     '    int a_changed = 0;\n'
     '    if (Ax)\n'
     '        for (int i = 0; i < MC_MPC_A_NNZ; ++i)\n'
     '            if (mc_daqp_A[MC_MPC_A_DENSE[i]] != Ax[i]) {\n'
     '                mc_daqp_A[MC_MPC_A_DENSE[i]] = Ax[i];\n'
     '                a_changed = 1;\n'
     '            }\n'),
    ('    osqp_update_data_vec(&mc_mpc_solver, q, l, u);\n'
     '#if MC_MPC_ACT_GENERATED\n    if (relin) {\n'
     '        osqp_update_data_mat(&mc_mpc_solver, OSQP_NULL, OSQP_NULL, 0, mc_mpc_Ax, OSQP_NULL,\n'
     '                             MC_MPC_AX_NNZ);\n    }\n#endif\n'
     '    osqp_solve(&mc_mpc_solver);\n'
     '    int status = (int)mc_mpc_solver.info->status_val;\n'
     '    const double *xsol = mc_mpc_solver.solution->x;\n'
     '    s->iterations = (long)mc_mpc_solver.info->iter; s->stages = 1; s->certified = 0;\n',
     '#if !MC_MPC_HAS_ACTUATOR_ROWS\n    int a_changed = 0;\n#endif\n'
     '    memcpy(mc_daqp_f, q, sizeof mc_daqp_f);  /* (the soft slacks\' zero cost left out) */\n'
     '    memcpy(mc_daqp_bl, l, sizeof mc_daqp_bl);\n'
     '    memcpy(mc_daqp_bu, u, sizeof mc_daqp_bu);\n'
     '    int eq_changed = mc_daqp_eq_changed();\n'
     '    if (eq_changed) memcpy(mc_daqp_sense, mc_daqp_sense0, sizeof mc_daqp_sense);\n'
     '    mc_daqp_update(DAQP_UPDATE_v | DAQP_UPDATE_d | (a_changed ? DAQP_UPDATE_M : 0),\n'
     '                   eq_changed ? mc_daqp_sense : NULL);\n'
     '    long iterations = 0;\n'
     '    int status = mc_daqp_solve(&iterations);\n'
     '    const double *xsol = mc_daqp_x;\n'
     '    s->iterations = iterations; s->stages = 1; s->certified = 0;\n'
     '    /* a failed solve must not seed the next (MPCCueing._reset_solver) */\n'
     '    if (status != DAQP_EXIT_OPTIMAL && status != DAQP_EXIT_SOFT_OPTIMAL) '
     'mc_daqp_reset_set();\n'),
    ('    if (status == OSQP_SOLVED || status == OSQP_SOLVED_INACCURATE) {',
     '    if (status == DAQP_EXIT_OPTIMAL || status == DAQP_EXIT_SOFT_OPTIMAL) {'),
]

_HEADER_REPLACEMENTS = [
    ("    long iterations;  /* the last solve's OSQP iterations (both stages) */",
     "    long iterations;  /* the last solve's DAQP iterations */"),
    ("    int stages, certified;  /* 1 and 0: one OSQP stage, no exact finish */",
     "    int stages, certified;  /* 1 and 0: one DAQP solve (exact on its working set) */"),
    (" * the command it reaches. Returns the status in OSQP's codes (1 = solved: with the\n"
     " * two-stage solve, a certified solve; see s->certified); on any other value the outputs\n"
     " * hold the solver's last iterate and the caller must fall back. */",
     " * the command it reaches. Returns DAQP's exit flag (1 = optimal; constants.h); on any\n"
     " * other value the outputs hold the solver's last iterate and the caller must fall back\n"
     " * (the next solve starts from the equality rows' working set). */"),
]

_MAKEFILE = """# Builds libmc_mpc.a: DAQP, the CasADi functions and the step.
#   make              portable (the target's baseline instruction set)
#   make NATIVE=1     for the building machine's own (-march=native: AVX2/FMA where it has them)
CC ?= gcc
CFLAGS ?= -O3 -std=c99
# The step's time is in DAQP's dense products (M v, M u: sums over the variables). They
# vectorise only when the compiler may reorder the sums, which moves the answer at the
# rounding level and nothing else (NaN and infinity stay as they are). Empty: IEEE order.
MATH_FLAGS ?= -fno-math-errno -fassociative-math -fno-signed-zeros -fno-trapping-math
ifeq ($(NATIVE),1)
ARCH_FLAGS ?= -march=native
endif
# PROFILING: DAQP's time limit (POSIX clock_gettime); empty on a target without it
DAQP_FLAGS ?= -DPROFILING -D_POSIX_C_SOURCE=200112L
INCLUDES = -Idaqp/include -I.
SRCS = $(wildcard daqp/src/*.c) mc_mpc_functions.c mc_mpc.c
OBJS = $(SRCS:.c=.o)

libmc_mpc.a: $(OBJS)
\tar rcs $@ $^

%.o: %.c
\t$(CC) $(CFLAGS) $(MATH_FLAGS) $(ARCH_FLAGS) $(DAQP_FLAGS) $(INCLUDES) -c $< -o $@

clean:
\trm -f $(OBJS) libmc_mpc.a
"""

#: The OSQP export's test program, without the OSQP headers (it only needs ``mc_mpc.h``).
MPC_DAQP_TEST_PROGRAM = MPC_TEST_PROGRAM.replace(
    '#include "osqp.h"\n#include "mc_mpc_workspace.h"\n', "")


def _replace_all(text: str, pairs: list[tuple[str, str]], what: str) -> str:
    for old, new in pairs:
        if old not in text:
            raise RuntimeError(f"mpc_daqp_c: the {what} of mpc_codegen changed; its fragment "
                               f"{old[:60]!r} is gone (update _REPLACEMENTS)")
        text = text.replace(old, new)
    return text


def _daqp_solver(alg: Any, mode: str) -> tuple[Any, Any]:
    """(the whitened outer solver or None, the DAQP solver) of ``mode``."""
    solver = _solver_of(alg, mode)
    inner = getattr(solver, "inner", solver)
    if getattr(inner, "name", "") != "daqp":
        raise ValueError("export_mpc_daqp_c needs the controller on solver.backend = 'daqp'")
    return (solver if solver is not inner else None), inner


def _soft_rows(inner: Any) -> tuple[int, np.ndarray, np.ndarray]:
    """(DAQP's variables, the soft bit per row, the soft weight per row) of the DAQP solver:
    with ``solver.daqp.soft_slacks`` its slack variables are soft rows of DAQP and the
    variables it keeps must be the problem's first ones (the generated functions' ``x``
    then starts with DAQP's, and the slacks, which only their own rows read, stay zero)."""
    A = np.asarray(inner.A)
    m, nk = A.shape
    bits = np.zeros(m, dtype=int)
    rho = np.full(m, 1e-6)
    if getattr(inner, "_soft", False):
        if not np.array_equal(np.asarray(inner._keep), np.arange(nk)):
            raise ValueError("the DAQP C export needs the slack variables after all others "
                             "(solver.daqp.soft_slacks with another layout of the QP)")
        bits[np.asarray(inner._rows)] = 8  # DAQP's soft bit (constants.h)
        rho = np.asarray(inner._rho, dtype=float)
    return nk, bits, rho


def _pattern(inner: Any, outer: Any) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) in CSC order of ``A``'s structural nonzeros as the DAQP solver holds it
    (the whitened causal structure, and any value off it; without the slack columns when
    they are soft rows, which are the last ones)."""
    A = np.asarray(inner.A)
    mask = A != 0
    if outer is not None and getattr(outer, "A_mask", None) is not None:
        mask = mask | np.asarray(outer.A_mask, dtype=bool)[:, :A.shape[1]]
    cols, rows = np.nonzero(mask.T)
    return rows, cols


def _data_header(alg: Any, inner: Any, rows: np.ndarray, cols: np.ndarray) -> str:
    H, A = np.asarray(inner.H), np.asarray(inner.A)
    n = H.shape[0]
    h_idx = np.flatnonzero(H.ravel())
    st = inner.backend_settings
    budget = alg.time_budget
    dense = rows.astype(np.int64) * n + cols
    nk, bits, rho = _soft_rows(inner)
    lines = [
        "/* The whitened QP at setup and the DAQP settings (mpc_cueing; mpc_daqp_c.py) */",
        f"#define MC_MPC_H_NNZ {h_idx.size}",
        f"#define MC_MPC_A_NNZ {rows.size}",
        f"static const long MC_MPC_H_IDX[MC_MPC_H_NNZ] = {{{', '.join(map(str, h_idx))}}};",
        f"static const double MC_MPC_H_VAL[MC_MPC_H_NNZ] = {_array(H.ravel()[h_idx])};",
        "/* A's nonzeros in CSC order, and their offsets in the dense row-major A */",
        f"static const double MC_MPC_A0[MC_MPC_A_NNZ] = {_array(A[rows, cols])};",
        f"static const long MC_MPC_A_DENSE[MC_MPC_A_NNZ] = {{{', '.join(map(str, dense))}}};",
        f"static const double MC_MPC_F0[MC_MPC_NX] = {_array(np.asarray(inner.f))};",
        f"static const double MC_MPC_L0[MC_MPC_NC] = {_array(np.asarray(inner.lower))};",
        f"static const double MC_MPC_U0[MC_MPC_NC] = {_array(np.asarray(inner.upper))};",
        f"#define MC_DAQP_PRIMAL_TOL {float(st.primal_tol)!r}",
        f"#define MC_DAQP_DUAL_TOL {float(st.dual_tol)!r}",
        f"#define MC_DAQP_ITER_LIMIT {int(st.iter_limit)}",
        f"#define MC_DAQP_CYCLE_TOL {int(st.cycle_tol)}",
        f"#define MC_DAQP_PIVOT_TOL {float(st.pivot_tol)!r}",
        f"#define MC_DAQP_ZERO_TOL {float(st.zero_tol)!r}",
        f"#define MC_DAQP_EPS_PROX {float(st.eps_prox)!r}",
        f"#define MC_DAQP_TIME_LIMIT {budget!r}  /* s; solver.max_time_ms (0: none) */",
        "/* solver.daqp.soft_slacks: the slack variables as DAQP's soft rows, weights 1 / "
        "their Hessian entry */",
        f"#define MC_DAQP_SOFT {int(bits.any())}",
        f"#define MC_DAQP_NX {nk}  /* DAQP's variables: the problem's first ones */",
        f"static const int MC_DAQP_SOFT_BITS[MC_MPC_NC] = {{{', '.join(map(str, bits))}}};",
    ]
    if bits.any():
        lines.append(f"static const double MC_DAQP_RHO[MC_MPC_NC] = {_array(rho)};")
    return "\n".join(lines) + "\n"


def export_mpc_daqp_c(alg: Any, outdir: str | os.PathLike[str], *,
                      score: float | None = None, scenarios: list[str] | None = None,
                      mode: str | None = None) -> Path:
    """Write the generated C of a freshly built MPC controller, solved by DAQP, into ``outdir``.

    Parameters
    ----------
    alg : MPCCueing
        Built with the parameters to export, not yet stepped (the QP at setup is taken from
        its DAQP solver). A controller on another backend is rebuilt on DAQP with the same
        parameters.
    outdir : path
        Directory (created; an existing generated export in it is replaced).
    score, scenarios
        Written into ``mc_mpc.h``'s comment.
    mode : {"hold", "preview"}, optional
        Which of the controller's QPs to generate (see :func:`~.mpc_codegen.export_mpc_c`).

    Returns
    -------
    Path
        ``outdir``.

    Raises
    ------
    ValueError
        For a controller that is not an MPC, a predictor other than ``preview``, a mode
        other than ``hold``/``preview``, or soft rows whose slacks are not the QP's last
        variables.
    """

    if getattr(alg, "qp", None) is None:
        raise ValueError("the MPC C export needs a configured MPC controller")
    alg, mode = exported_controller(alg, "daqp", mode)
    outer, inner = _daqp_solver(alg, mode)
    rows, cols = _pattern(inner, outer)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("osqp", "daqp"):
        if (out / stale).exists():
            shutil.rmtree(out / stale)
    shutil.copytree(DAQP_SOURCES / "src", out / "daqp" / "src")
    shutil.copytree(DAQP_SOURCES / "include", out / "daqp" / "include")
    for f in ("LICENSE", "SOURCE.md"):
        shutil.copyfile(DAQP_SOURCES / f, out / "daqp" / f)
    funcs = mpc_functions(alg, mode)
    act = actuator_functions(alg, mode, pattern=(rows, cols))
    if act is not None:
        funcs = funcs + act[0]
    sizes = generate_functions(out, funcs)
    info = act[1] if act is not None else None
    h = header_text(alg, score, list(scenarios or []), info)
    h = _replace_all(h, _HEADER_REPLACEMENTS, "header")
    prediction = alg.hold_prediction() if mode == "hold" else None
    blend = prediction is not None
    h = h.replace("#define MC_MPC_DT", f"#define MC_MPC_MODE \"{mode}\"\n"
                  f"#define MC_MPC_SOLVER \"daqp\"\n#define MC_MPC_HOLD_BLEND {int(blend)}\n"
                  "#define MC_MPC_DT")
    head, _, tail = h.rpartition("#endif\n")
    h = (head + "".join(f"#define MC_MPC_SZ_{k} {v}\n" for k, v in sizes.items())
         + "\n#endif\n" + tail)
    (out / "mc_mpc.h").write_text(h)
    (out / "mc_mpc_daqp_data.h").write_text(_data_header(alg, inner, rows, cols))
    act_data = out / "mc_mpc_act_data.h"
    if info is not None:
        idx = ", ".join(str(int(i)) for i in info["ax_idx"])
        act_data.write_text(
            "/* actuator-row data of the generated MPC (mpc_cueing) */\n"
            f"static const double MC_MPC_AX0[MC_MPC_AX_NNZ] = {_array(info['ax0'])};\n"
            f"static const long MC_MPC_AX_ACT_IDX[MC_MPC_AX_NACT] = {{{idx}}};\n")
    elif act_data.exists():
        act_data.unlink()
    pred = out / "mc_mpc_predictor.h"
    if blend:
        pred.write_text(
            "/* the low-pass of the blend prediction of a held preview (mpc_cueing; its "
            "decay is in mc_mpc_qp_vectors_blend) */\n"
            f"static const double MC_MPC_LP_GAIN[6] = {_array(prediction[0])};\n")
    elif pred.exists():
        pred.unlink()
    c_text = _replace_all(C_TEXT, _REPLACEMENTS, "step template")
    (out / "mc_mpc.c").write_text(c_text.replace("__VERSION__", __version__))
    (out / "Makefile").write_text(_MAKEFILE)
    return out
