"""The C of the MPC's two-stage solve with its certified polish, for the generated controller
(:mod:`~mpc_cueing.export.mpc_codegen`).

A port of :meth:`~mpc_cueing.cueing.mpc.qp.OSQPSolver.solve` (OSQP to ``coarse_eps``, the
polish, OSQP on to the tight tolerance when the polish fails, the polish again) and of
:meth:`~mpc_cueing.cueing.mpc.whiten.WhitenedSolver.polish` (Goldfarb and Idnani's dual
active-set steps from OSQP's guess, then the KKT check on a solve of the final set), step for
step, so the generated controller takes the same decisions as the Python one: the same
active sets, the same certified solves, the same OSQP iterations. It works on a dense
row-major copy of the whitened ``A`` (``MC_MPC_NC * MC_MPC_NX`` doubles, kept up to date
from the CSC values the OSQP solver receives) and on ``MC_MPC_NC``-square work matrices for the
set's Schur complement: about 0.7 MB each on the default hexapod QP. All of it is static; no
allocation at run time.

:func:`polish_header` writes ``mc_mpc_polish_data.h`` (the settings, the Hessian's diagonal,
``A``'s CSC pattern and first values); :data:`POLISH_C` is included in ``mc_mpc.c``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["POLISH_C", "polish_header", "polish_data"]


def polish_data(outer: Any, inner: Any) -> dict[str, Any] | None:
    """What the generated polish needs from a whitened two-stage solver, or None when the
    solver does not polish (one stage, no whitening, or a Hessian that is not diagonal in
    the whitened variables).

    Parameters
    ----------
    outer : WhitenedSolver or QPSolver
        The controller's solver (without its rescue).
    inner : OSQPSolver
        The OSQP solver it holds.
    """
    d = getattr(outer, "_Pw_diag", None)
    if d is None or not getattr(inner, "two_stage", False):
        return None
    pat = inner._pattern
    return {
        "d": np.asarray(d, dtype=float),
        "indptr": np.asarray(pat.indptr, dtype=np.int64),
        "rows": np.asarray(pat.rows, dtype=np.int64),
        "ax0": np.asarray(pat.values(outer.whitened_A), dtype=float),
        "coarse": float(inner._coarse["eps_abs"]),
        "eps_abs": float(inner._tight["eps_abs"]), "eps_rel": float(inner._tight["eps_rel"]),
        "max_iter": int(inner._max_iter), "min_second": int(inner.MIN_SECOND_STAGE),
        "steps_first": int(outer.POLISH_STEPS_FIRST), "steps": int(outer.POLISH_STEPS),
        "feas_tol": float(outer.POLISH_FEAS_TOL), "sign_tol": float(outer.POLISH_SIGN_TOL),
    }


def polish_header(data: dict[str, Any]) -> str:
    """The text of ``mc_mpc_polish_data.h`` for :func:`polish_data`'s ``data``."""
    from .c_header import _array

    def ints(v: np.ndarray) -> str:
        return "{" + ", ".join(str(int(i)) for i in v) + "}"

    return "\n".join([
        "/* the two-stage solve and its certified polish (mpc_cueing; export/polish_c.py) */",
        f"#define MC_MPC_COARSE_EPS {data['coarse']!r}",
        f"#define MC_MPC_EPS_ABS {data['eps_abs']!r}",
        f"#define MC_MPC_EPS_REL {data['eps_rel']!r}",
        f"#define MC_MPC_MAX_ITER {data['max_iter']}",
        f"#define MC_MPC_MIN_SECOND_STAGE {data['min_second']}",
        f"#define MC_MPC_POLISH_STEPS_FIRST {data['steps_first']}",
        f"#define MC_MPC_POLISH_STEPS {data['steps']}",
        f"#define MC_MPC_POLISH_FEAS_TOL {data['feas_tol']!r}",
        f"#define MC_MPC_POLISH_SIGN_TOL {data['sign_tol']!r}",
        f"#define MC_MPC_A_NNZ {data['rows'].size}",
        "/* the whitened Hessian's diagonal */",
        f"static const double MC_MPC_PDIAG[MC_MPC_NX] = {_array(data['d'])};",
        "/* A's CSC pattern (the OSQP solver's) and its values at export */",
        f"static const long MC_MPC_A_COLPTR[MC_MPC_NX + 1] = {ints(data['indptr'])};",
        f"static const long MC_MPC_A_ROWIDX[MC_MPC_A_NNZ] = {ints(data['rows'])};",
        f"static const double MC_MPC_A_X0[MC_MPC_A_NNZ] = {_array(data['ax0'])};",
        "",
    ])


#: the polish and the two-stage solve (included in ``mc_mpc.c`` when ``MC_MPC_POLISH``)
POLISH_C = r"""
/* ---- the two-stage solve and its certified polish (export/polish_c.py) ---- */
#include <math.h>
#include "mc_mpc_polish_data.h"
#define NX MC_MPC_NX
#define NC MC_MPC_NC
#define MC_SCHUR_REG 1e-13

static double pa_A[NC * NX];           /* whitened A, dense, row-major */
static double pa_S[NC * NC];           /* the set's Schur complement (leading dimension NC) */
static double pa_F[NC * NC];           /* its factor */
static long pa_act[NC];
static int pa_side[NC], pa_eq[NC];
static double pa_y[NC], pa_ya[NC], pa_z[NC], pa_rhs[NC], pa_r[NC], pa_sp[NC];
static long pa_piv[NC];
static double pa_v[NX], pa_qd[NX], pa_apd[NX], pa_dz[NX];

/* A from its CSC values on the solver's pattern */
static void pa_set_A(const double *Ax)
{
    memset(pa_A, 0, sizeof pa_A);
    for (long j = 0; j < NX; ++j)
        for (long p = MC_MPC_A_COLPTR[j]; p < MC_MPC_A_COLPTR[j + 1]; ++p)
            pa_A[MC_MPC_A_ROWIDX[p] * NX + j] = Ax[p];
}

static double pa_dot(const double *a, const double *b, long n)
{
    double s = 0.0;
    for (long i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

/* x = S^-1 b for the m-square S (Cholesky; LU with partial pivoting when S is not
   numerically definite, as the Python polish). Returns 0, or -1 on a singular S. */
static int pa_solve(long m, const double *b, double *x)
{
    int ok = 1;
    for (long i = 0; i < m && ok; ++i)
        for (long j = 0; j <= i; ++j) {
            double s = pa_S[i * NC + j];
            for (long k = 0; k < j; ++k) s -= pa_F[i * NC + k] * pa_F[j * NC + k];
            if (i == j) {
                if (!(s > 0.0)) { ok = 0; break; }
                pa_F[i * NC + i] = sqrt(s);
            } else {
                pa_F[i * NC + j] = s / pa_F[j * NC + j];
            }
        }
    if (ok) {
        for (long i = 0; i < m; ++i) {
            double s = b[i];
            for (long k = 0; k < i; ++k) s -= pa_F[i * NC + k] * x[k];
            x[i] = s / pa_F[i * NC + i];
        }
        for (long i = m - 1; i >= 0; --i) {
            double s = x[i];
            for (long k = i + 1; k < m; ++k) s -= pa_F[k * NC + i] * x[k];
            x[i] = s / pa_F[i * NC + i];
        }
        return 0;
    }
    for (long i = 0; i < m; ++i) {
        for (long j = 0; j < m; ++j) pa_F[i * NC + j] = pa_S[i * NC + j];
        x[i] = b[i];
    }
    for (long c = 0; c < m; ++c) {
        long p = c;
        for (long i = c + 1; i < m; ++i)
            if (fabs(pa_F[i * NC + c]) > fabs(pa_F[p * NC + c])) p = i;
        if (pa_F[p * NC + c] == 0.0) return -1;
        pa_piv[c] = p;
        if (p != c) {
            for (long j = 0; j < m; ++j) {
                double t = pa_F[c * NC + j]; pa_F[c * NC + j] = pa_F[p * NC + j];
                pa_F[p * NC + j] = t;
            }
            double t = x[c]; x[c] = x[p]; x[p] = t;
        }
        for (long i = c + 1; i < m; ++i) {
            double f = pa_F[i * NC + c] / pa_F[c * NC + c];
            for (long j = c; j < m; ++j) pa_F[i * NC + j] -= f * pa_F[c * NC + j];
            x[i] -= f * x[c];
        }
    }
    for (long i = m - 1; i >= 0; --i) {
        double s = x[i];
        for (long j = i + 1; j < m; ++j) s -= pa_F[i * NC + j] * x[j];
        x[i] = s / pa_F[i * NC + i];
    }
    return 0;
}

/* S of the rows act[0..m) from scratch */
static void pa_schur(long m)
{
    for (long i = 0; i < m; ++i) {
        const double *ai = pa_A + pa_act[i] * NX;
        for (long j = 0; j <= i; ++j) {
            const double *aj = pa_A + pa_act[j] * NX;
            double s = 0.0;
            for (long k = 0; k < NX; ++k) s += ai[k] * aj[k] / MC_MPC_PDIAG[k];
            pa_S[i * NC + j] = pa_S[j * NC + i] = s;
        }
        pa_S[i * NC + i] += MC_SCHUR_REG;
    }
}

/* take the i-th row of the set out (of act, S and, when given, a vector over the set) */
static void pa_drop(long *m, long i, double *vec)
{
    for (long a = i; a + 1 < *m; ++a) {
        pa_act[a] = pa_act[a + 1];
        if (vec) vec[a] = vec[a + 1];
    }
    for (long a = 0; a < *m; ++a)
        for (long b = i; b + 1 < *m; ++b) pa_S[a * NC + b] = pa_S[a * NC + b + 1];
    for (long a = i; a + 1 < *m; ++a)
        for (long b = 0; b + 1 < *m; ++b) pa_S[a * NC + b] = pa_S[(a + 1) * NC + b];
    *m -= 1;
}

/* v = -D^-1 (q + A_a' ya) */
static void pa_primal(long m, const double *ya)
{
    for (long k = 0; k < NX; ++k) pa_v[k] = -pa_qd[k];
    for (long i = 0; i < m; ++i) {
        const double *ai = pa_A + pa_act[i] * NX;
        for (long k = 0; k < NX; ++k) pa_v[k] -= ai[k] * ya[i] / MC_MPC_PDIAG[k];
    }
}

static void pa_Av(const double *v, double *z)
{
    for (long i = 0; i < NC; ++i) z[i] = pa_dot(pa_A + i * NX, v, NX);
}

/* the set of pa_side / pa_eq in index order into pa_act, its S and the right-hand side of
   its multipliers' solve (pa_rhs); returns its size */
static long pa_collect(const double *l, const double *u)
{
    long m = 0;
    for (long i = 0; i < NC; ++i)
        if (pa_side[i] != 0 || pa_eq[i]) pa_act[m++] = i;
    if (m) pa_schur(m);
    for (long i = 0; i < m; ++i) {
        long a = pa_act[i];
        pa_rhs[i] = -pa_dot(pa_A + a * NX, pa_qd, NX) - (pa_side[a] < 0 ? l[a] : u[a]);
    }
    return m;
}

/* the minimiser on the set: act, m, ya, v */
static int pa_on_set(const double *l, const double *u, long *m)
{
    *m = pa_collect(l, u);
    if (*m && pa_solve(*m, pa_rhs, pa_ya)) return -1;
    pa_primal(*m, pa_ya);
    return 0;
}

/* Goldfarb-Idnani from the set pa_side (WhitenedSolver.polish, _dual_active_set): 0 and
   the optimal set in pa_act / pa_ya / pa_v / pa_z, or -1 */
static int pa_dual_active_set(const double *q, const double *l, const double *u, int steps,
                              long *m_out)
{
    long m = 0;
    int k = 0;
    for (long i = 0; i < NX; ++i) pa_qd[i] = q[i] / MC_MPC_PDIAG[i];
    for (long i = 0; i < NC; ++i)
        if (pa_eq[i]) pa_side[i] = 0;
    m = pa_collect(l, u);
    if (m) {
        for (;;) {  /* the wrong-sign rows leave, the worst first */
            if (pa_solve(m, pa_rhs, pa_ya)) return -1;
            long w = 0;
            for (long i = 1; i < m; ++i)
                if (pa_side[pa_act[i]] * pa_ya[i] < pa_side[pa_act[w]] * pa_ya[w]) w = i;
            if (!(pa_side[pa_act[w]] * pa_ya[w] < -MC_MPC_POLISH_SIGN_TOL)) break;
            if (++k > steps) return -1;
            pa_side[pa_act[w]] = 0;
            pa_drop(&m, w, pa_rhs);
        }
    }
    pa_primal(m, pa_ya);
    for (long i = 0; i < NC; ++i) pa_y[i] = 0.0;
    for (long i = 0; i < m; ++i) pa_y[pa_act[i]] = pa_ya[i];
    int exact = 1;
    for (;;) {
        pa_Av(pa_v, pa_z);
        long p = -1;
        double worst = -INFINITY;
        for (long i = 0; i < NC; ++i) {
            double vi = fmax(l[i] - pa_z[i], pa_z[i] - u[i]);
            if (pa_side[i] != 0 || pa_eq[i]) vi = 0.0;
            if (vi > worst) { worst = vi; p = i; }
        }
        if (worst <= MC_MPC_POLISH_FEAS_TOL) {
            if (!exact) {
                if (pa_on_set(l, u, &m)) return -1;
                pa_Av(pa_v, pa_z);
            }
            *m_out = m;
            return 0;
        }
        exact = 0;
        double sig = l[p] - pa_z[p] > 0 ? -1.0 : 1.0;
        double bp = sig < 0 ? l[p] : u[p];
        const double *ap = pa_A + p * NX;
        for (long j = 0; j < NX; ++j) pa_apd[j] = ap[j] / MC_MPC_PDIAG[j];
        double yp = 0.0;
        for (;;) {
            if (++k > steps) return -1;
            /* the primal direction keeps the set's rows at their bounds */
            for (long i = 0; i < m; ++i) pa_sp[i] = pa_dot(pa_A + pa_act[i] * NX, pa_apd, NX);
            if (m && pa_solve(m, pa_sp, pa_r)) return -1;
            for (long j = 0; j < NX; ++j) pa_dz[j] = pa_apd[j];
            for (long i = 0; i < m; ++i) {
                const double *ai = pa_A + pa_act[i] * NX;
                for (long j = 0; j < NX; ++j) pa_dz[j] -= ai[j] * pa_r[i] / MC_MPC_PDIAG[j];
            }
            double curv = pa_dot(ap, pa_dz, NX);
            double t_full = curv > 1e-14 ? sig * (pa_dot(ap, pa_v, NX) - bp) / curv : INFINITY;
            double t_drop = INFINITY;
            long w = -1;
            for (long i = 0; i < m; ++i) {
                double rate = sig * pa_side[pa_act[i]] * pa_r[i];
                double ratio = rate > 1e-14 ? pa_side[pa_act[i]] * pa_y[pa_act[i]] / rate
                                            : INFINITY;
                if (w < 0 || ratio < t_drop) { t_drop = ratio; w = i; }
            }
            if (m) t_drop = fmax(t_drop, 0.0);
            double t = fmin(t_full, t_drop);
            if (!isfinite(t)) return -1;  /* nothing can remove the violation */
            for (long j = 0; j < NX; ++j) pa_v[j] -= t * sig * pa_dz[j];
            for (long i = 0; i < m; ++i) pa_y[pa_act[i]] -= t * sig * pa_r[i];
            yp += t;
            if (t_full <= t_drop) {
                pa_side[p] = (int)sig;
                pa_y[p] = sig * yp;
                for (long i = 0; i < m; ++i) pa_S[i * NC + m] = pa_S[m * NC + i] = pa_sp[i];
                pa_S[m * NC + m] = pa_dot(ap, pa_apd, NX) + MC_SCHUR_REG;
                pa_act[m++] = p;
                break;
            }
            pa_side[pa_act[w]] = 0;
            pa_y[pa_act[w]] = 0.0;
            pa_drop(&m, w, 0);
        }
    }
}

/* The certified exact solution from OSQP's pair (v, y) into out, or -1 */
static int pa_polish(const double *v, const double *y, const double *q, const double *l,
                     const double *u, int last, double *out)
{
    for (long j = 0; j < NX; ++j) if (!isfinite(v[j])) return -1;
    for (long i = 0; i < NC; ++i) if (!isfinite(y[i])) return -1;
    pa_Av(v, pa_z);
    for (long i = 0; i < NC; ++i) {
        pa_eq[i] = (u[i] - l[i]) <= 1e-12;
        pa_side[i] = (pa_z[i] - l[i] < -y[i] && !pa_eq[i]) ? -1
                     : ((u[i] - pa_z[i] < y[i] && !pa_eq[i]) ? 1 : 0);
    }
    long m = 0;
    if (pa_dual_active_set(q, l, u, last ? MC_MPC_POLISH_STEPS : MC_MPC_POLISH_STEPS_FIRST,
                           &m))
        return -1;
    const double tol = MC_MPC_POLISH_FEAS_TOL;
    for (long i = 0; i < m; ++i) {
        long a = pa_act[i];
        double b = pa_side[a] < 0 ? l[a] : u[a];
        if (fabs(pa_z[a] - b) > tol) return -1;  /* the solve is too inexact */
        if (pa_side[a] * pa_ya[i] < -MC_MPC_POLISH_SIGN_TOL) return -1;
    }
    for (long i = 0; i < NC; ++i)
        if (pa_z[i] < l[i] - tol || pa_z[i] > u[i] + tol) return -1;
    memcpy(out, pa_v, sizeof pa_v);
    return 0;
}

static int pa_infeasible(OSQPInt st)
{
    return st == OSQP_PRIMAL_INFEASIBLE || st == OSQP_PRIMAL_INFEASIBLE_INACCURATE
           || st == OSQP_DUAL_INFEASIBLE || st == OSQP_DUAL_INFEASIBLE_INACCURATE;
}

/* OSQPSolver.solve's two stages: the status (OSQP_SOLVED when certified), the solution in
   x_out (the certified one, else OSQP's last iterate), total iterations and stages */
static int pa_two_stage(const double *q, const double *l, const double *u, double *x_out,
                        long *iters, int *stages, int *certified)
{
    OSQPSettings *st = mc_mpc_solver.settings;
    osqp_solve(&mc_mpc_solver);
    OSQPInt status = mc_mpc_solver.info->status_val;
    *iters = (long)mc_mpc_solver.info->iter;
    *stages = 1;
    *certified = 0;
    if (!pa_infeasible(status)) {
        long left = MC_MPC_MAX_ITER - *iters;
        int go_on = left >= MC_MPC_MIN_SECOND_STAGE;
        *certified = !pa_polish(mc_mpc_solver.solution->x, mc_mpc_solver.solution->y, q, l, u,
                                !go_on, x_out);
        if (!*certified && !go_on) {
            double tight = MC_MPC_EPS_ABS > MC_MPC_EPS_REL ? MC_MPC_EPS_ABS : MC_MPC_EPS_REL;
            if (status == OSQP_SOLVED && MC_MPC_COARSE_EPS <= 10 * tight)
                status = OSQP_SOLVED_INACCURATE;
            else if (status == OSQP_SOLVED || status == OSQP_SOLVED_INACCURATE)
                status = OSQP_MAX_ITER_REACHED;
        } else if (!*certified) {
            st->eps_abs = MC_MPC_EPS_ABS; st->eps_rel = MC_MPC_EPS_REL; st->max_iter = left;
            osqp_solve(&mc_mpc_solver);
            st->eps_abs = st->eps_rel = MC_MPC_COARSE_EPS; st->max_iter = MC_MPC_MAX_ITER;
            status = mc_mpc_solver.info->status_val;
            *iters += (long)mc_mpc_solver.info->iter;
            *stages = 2;
            if (!pa_infeasible(status))
                *certified = !pa_polish(mc_mpc_solver.solution->x, mc_mpc_solver.solution->y,
                                        q, l, u, 1, x_out);
        }
    }
    if (*certified) return OSQP_SOLVED;
    memcpy(x_out, mc_mpc_solver.solution->x, sizeof(double) * NX);
    return (int)status;
}
#undef NX
#undef NC
"""
