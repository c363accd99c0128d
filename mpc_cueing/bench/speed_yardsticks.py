"""The speed suite's yardsticks (:mod:`mpc_cueing.bench.speed`): a recorder of the QPs the MPC
solves in a run (:class:`QPRecorder`), and the same QPs re-solved, in the same process and in
the same order, by other routes (OSQP again, PIQP, CasADi's conic interface, CVXPY with
parameters, do-mpc with IPOPT; :func:`run_yardsticks`), each timed as a ratio to the in-run
time and its first move compared with a tight PIQP solution.

The file is a little over 500 lines because the recorder and the routes that replay its QPs
are one measurement: each route reads the recorder's records in the same way.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sps
from tqdm import tqdm

from ..cueing.mpc.qp import OSQP_DEFAULTS, make_solver

__all__ = ["QPRecorder", "run_yardsticks", "yardstick_routes",
           "YARDSTICK_PARAMETERS"]

#: MPC parameters of the run whose QPs the other routes solve
#: (see :func:`~mpc_cueing.bench.speed.run_speed`).
YARDSTICK_PARAMETERS: dict[str, Any] = {"linearisation": {"yaw_step": 0.0}}


class QPRecorder:
    """Wraps a :class:`~mpc_cueing.cueing.mpc.qp.QPSolver`: passes every call through and keeps
    a copy of the QPs solved in a window of steps, with the wrapped solver's time.

    Parameters
    ----------
    inner : QPSolver
        The MPC's backend, already set up, that every call is passed to.
    P : ndarray
        The Hessian at setup (replaced by an update before the window; an update inside the
        window ends the window, so every recorded QP has the same ``P``).
    A : ndarray
        The constraint matrix at setup.
    start, count : int
        The window: solves ``start .. start + count - 1`` (counted from 0).
    """

    def __init__(self, inner: Any, P: np.ndarray, A: np.ndarray, start: int, count: int
                 ) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", "")
        self.settings = getattr(inner, "settings", {})
        self.P = np.array(P, float)
        self._A = np.array(A, float)
        self._q: np.ndarray | None = None
        self._l: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self.start, self.count = start, count
        self.k = 0
        self._A_changed = False
        self._update_ms = 0.0
        self._update_cpu_ms = 0.0
        self.records: list[dict[str, Any]] = []

    def setup(self, *args: Any, **kw: Any) -> None:  # pragma: no cover - not re-setup
        """Pass a setup through (the MPC sets its solver up before it is wrapped).

        Parameters
        ----------
        *args, **kw
            The arguments of :meth:`~mpc_cueing.qp.base.QPSolver.setup`.
        """
        self.inner.setup(*args, **kw)

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        """Keep a copy of the new data and pass the update through, timed.

        A new ``P`` before the window replaces the recorded Hessian; one inside the window
        ends the window (every recorded QP has the same ``P``).

        Parameters
        ----------
        q : ndarray, shape (n,), optional
            New linear cost.
        l, u : ndarray, shape (m,), optional
            New row bounds.
        A : ndarray, shape (m, n), optional
            New constraint values (dense, on the setup's structure).
        P : ndarray, shape (n, n), optional
            New Hessian values.
        """
        if P is not None:
            # the yardsticks solve every recorded QP with one P: a new P (the MPC relinearised
            # about the yaw) before the window replaces it, one inside the window ends it
            if self.records:
                self.count = min(self.count, self.k - self.start)
            else:
                self.P = np.array(P, float)
        if q is not None:
            self._q = np.array(q, float)
        if l is not None:
            self._l = np.array(l, float)
        if u is not None:
            self._u = np.array(u, float)
        if A is not None:
            self._A = np.array(A, float)
        self._A_changed = A is not None
        t0, c0 = time.perf_counter(), time.thread_time()
        self.inner.update(q=q, l=l, u=u, A=A, P=P)
        self._update_ms = (time.perf_counter() - t0) * 1e3
        self._update_cpu_ms = (time.thread_time() - c0) * 1e3

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        """Pass a warm start through.

        Parameters
        ----------
        x : ndarray, shape (n,)
            Primal point.
        y : ndarray, shape (m,), optional
            Row multipliers (OSQP's sign).
        """
        self.inner.warm_start(x, y)

    def solve(self) -> Any:
        """Solve with the wrapped solver, timed; inside the window, record the QP.

        A record holds ``q``, ``l``, ``u``, ``A``, the wall and thread-CPU times of the
        solve and of the update before it (ms), the iterations, status and solution.

        Returns
        -------
        QPResult
            The wrapped solver's result, unchanged.
        """
        t0, c0 = time.perf_counter(), time.thread_time()
        res = self.inner.solve()
        ms = (time.perf_counter() - t0) * 1e3
        cpu = (time.thread_time() - c0) * 1e3
        if self.start <= self.k < self.start + self.count and self._q is not None:
            self.records.append({"q": self._q, "l": self._l, "u": self._u, "A": self._A.copy(),
                                 "A_changed": self._A_changed,
                                 "ms": ms + self._update_ms,
                                 "cpu_ms": cpu + self._update_cpu_ms, "solve_ms": ms,
                                 "update_ms": self._update_ms,
                                 "iterations": res.iterations, "status": res.status,
                                 "x": None if res.x is None else np.array(res.x)})
        self.k += 1
        return res


def _first_move(alg: Any, x: np.ndarray) -> np.ndarray:
    return np.asarray(alg.qp.accelerations(x))[0]


def _osqp_route(alg: Any, P: np.ndarray, first: dict[str, Any],
                settings: dict[str, Any]) -> Callable[..., Any]:
    # the controller's formulation: whitened inputs when it solves with them (the settings
    # this interface has: the yardsticks' tables carry other solvers' keys too)
    own = {k: v for k, v in settings.items() if k in OSQP_DEFAULTS}
    s = make_solver("osqp", own, alg.problem.whiten)
    s.setup(P, first["q"], first["A"], first["l"], first["u"], A_mask=alg.qp.A_mask)

    def solve(r: dict[str, Any]) -> np.ndarray | None:
        s.update(q=r["q"], l=r["l"], u=r["u"], A=r["A"] if r["A_changed"] else None)
        return s.solve().x
    return solve


def _piqp_route(alg: Any, P: np.ndarray, first: dict[str, Any],
                settings: dict[str, Any] | None = None) -> Callable[..., Any]:
    s = make_solver("piqp", settings)
    s.setup(P, first["q"], first["A"], first["l"], first["u"])

    def solve(r: dict[str, Any]) -> np.ndarray | None:
        s.update(q=r["q"], l=r["l"], u=r["u"], A=r["A"] if r["A_changed"] else None)
        return s.solve().x
    return solve


def _casadi_route(plugin: str, alg: Any, P: np.ndarray, first: dict[str, Any],
                  settings: dict[str, Any]) -> Callable[..., Any]:
    mask = alg.qp.A_mask if getattr(alg.qp, "A_mask", None) is not None else first["A"] != 0
    Psp = ca.DM(P).sparsity()
    csc = sps.csc_matrix(mask.astype(float))
    Asp = ca.Sparsity(mask.shape[0], mask.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    osqp_eps = {k: v for k, v in settings.items()
                if k in ("eps_abs", "eps_rel", "max_iter")}
    if plugin == "osqp":
        st = {k: OSQP_DEFAULTS[k] for k in ("eps_abs", "eps_rel", "max_iter")}
        st.update(osqp_eps)
        opts = {"osqp": {**st, "verbose": False, "polish": False}, "warm_start_primal": True,
                "error_on_fail": False}
    else:
        opts = {"printLevel": "none", "error_on_fail": False, "sparse": False}
    S = ca.conic("bench_qp", plugin, {"h": Psp, "a": Asp}, opts)
    state: dict[str, Any] = {"x0": np.zeros(P.shape[0])}
    Pdm = ca.DM(P)

    maskT = mask.T

    def solve(r: dict[str, Any]) -> np.ndarray | None:
        a = ca.DM(Asp, r["A"].T[maskT])  # the values in CasADi's column-major order
        sol = S(h=Pdm, g=r["q"], a=a, lba=np.maximum(r["l"], -1e20),
                uba=np.minimum(r["u"], 1e20), x0=state["x0"])
        x = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(x)):
            return None
        state["x0"] = x
        return x
    return solve


def _finite_rows(records: list[dict[str, Any]], big: float = 1e19) -> np.ndarray:
    """Rows with a finite bound in at least one record."""
    fin = np.zeros(records[0]["l"].shape[0], bool)
    for r in records:
        fin |= (r["l"] > -big) | (r["u"] < big)
    return fin


def _cvxpy_route(solver: str, alg: Any, P: np.ndarray, records: list[dict[str, Any]]
                 ) -> Callable[..., Any]:
    import cvxpy as cp

    n = P.shape[0]
    rows = _finite_rows(records)
    m = int(rows.sum())
    x = cp.Variable(n)
    qpar = cp.Parameter(n)
    Apar = cp.Parameter((m, n))
    lpar = cp.Parameter(m)
    upar = cp.Parameter(m)
    Psym = 0.5 * (P + P.T)
    obj = 0.5 * cp.quad_form(x, cp.psd_wrap(Psym)) + qpar @ x
    prob = cp.Problem(cp.Minimize(obj), [Apar @ x >= lpar, Apar @ x <= upar])
    kw: dict[str, Any] = {}
    if solver == "OSQP":
        kw = {"eps_abs": OSQP_DEFAULTS["eps_abs"], "eps_rel": OSQP_DEFAULTS["eps_rel"],
              "max_iter": OSQP_DEFAULTS["max_iter"], "polish": False}
    big = 1e6  # a bound that no row reaches, where one side is infinite

    def solve(r: dict[str, Any]) -> np.ndarray | None:
        qpar.value = r["q"]
        Apar.value = r["A"][rows]
        lpar.value = np.maximum(r["l"][rows], -big)
        upar.value = np.minimum(r["u"][rows], big)
        prob.solve(solver=solver, warm_start=True, **kw)
        return None if x.value is None else np.array(x.value)
    solve(records[0])  # compile (DPP canonicalisation) outside the timing
    return solve


def _dompc_route(alg: Any, P: np.ndarray, records: list[dict[str, Any]]) -> Callable[..., Any]:
    """The QP as a one-stage do-mpc problem solved by IPOPT.

    do-mpc needs a dynamic model: a dummy scalar state ``s`` with ``s+ = s``; the QP's decision
    vector is the stage input ``u``; ``q``, ``A``, ``l``, ``u`` are time-varying parameters; the
    stage cost is ``0.5 u' P u + q' u``; the rows ``l <= A u <= u`` are two sets of nonlinear
    (here linear) inequality constraints, soft-free.
    """
    import do_mpc

    n = P.shape[0]
    rows = _finite_rows(records)
    m = int(rows.sum())
    model = do_mpc.model.Model("discrete", "SX")
    s = model.set_variable("_x", "s")
    z = model.set_variable("_u", "z", shape=(n, 1))
    qv = model.set_variable("_tvp", "qv", shape=(n, 1))
    Av = model.set_variable("_tvp", "Av", shape=(m, n))
    lv = model.set_variable("_tvp", "lv", shape=(m, 1))
    uv = model.set_variable("_tvp", "uv", shape=(m, 1))
    model.set_rhs("s", s)
    model.set_expression("cost", 0.5 * ca.mtimes([z.T, ca.DM(0.5 * (P + P.T)), z])
                         + ca.mtimes(qv.T, z))
    model.set_expression("row_hi", ca.mtimes(Av, z) - uv)
    model.set_expression("row_lo", lv - ca.mtimes(Av, z))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = 1
    mpc.settings.t_step = 1.0
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                                "ipopt.tol": 1e-8}
    mpc.set_objective(lterm=model.aux["cost"], mterm=ca.DM(0.0))
    mpc.set_nl_cons("row_hi", model.aux["row_hi"], ub=0.0)
    mpc.set_nl_cons("row_lo", model.aux["row_lo"], ub=0.0)
    big = 1e6
    current: dict[str, Any] = {"r": records[0]}
    tmpl = mpc.get_tvp_template()

    def tvp_fun(t_now: float) -> Any:
        r = current["r"]
        for k in range(mpc.settings.n_horizon + 1):
            tmpl["_tvp", k, "qv"] = r["q"]
            tmpl["_tvp", k, "Av"] = r["A"][rows]
            tmpl["_tvp", k, "lv"] = np.maximum(r["l"][rows], -big)
            tmpl["_tvp", k, "uv"] = np.minimum(r["u"][rows], big)
        return tmpl

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    mpc.x0 = np.zeros(1)
    mpc.set_initial_guess()

    def solve(r: dict[str, Any]) -> np.ndarray | None:
        current["r"] = r
        u0 = mpc.make_step(np.zeros(1))
        return np.asarray(u0).ravel()
    return solve


def yardstick_routes() -> dict[str, tuple[str | None, str]]:
    """route name -> (Python package it needs or None, description)."""
    return {
        "osqp (replay)": (None, "OSQP again through the package's wrapper, warm started"),
        "piqp": ("piqp", "PIQP, dense interior point (the package's second backend)"),
        "casadi qpsol osqp": ("casadi", "casadi.qpsol / conic with the osqp plugin"),
        "casadi qpsol qpoases": ("casadi", "casadi.qpsol / conic with the qpoases plugin"),
        "cvxpy osqp": ("cvxpy", "CVXPY with parameters (DPP), OSQP underneath"),
        "cvxpy clarabel": ("cvxpy", "CVXPY with parameters (DPP), Clarabel underneath"),
        "do-mpc ipopt": ("do_mpc", "do-mpc one-stage problem, IPOPT"),
    }


def _make_route(name: str, alg: Any, P: np.ndarray, records: list[dict[str, Any]],
                settings: dict[str, Any] | None = None) -> Callable[..., Any]:
    first = records[0]
    settings = dict(settings or {})
    if name == "osqp (replay)":
        return _osqp_route(alg, P, first, settings)
    if name == "piqp":
        return _piqp_route(alg, P, first)
    if name.startswith("casadi qpsol "):
        return _casadi_route(name.split()[-1], alg, P, first, settings)
    if name.startswith("cvxpy "):
        return _cvxpy_route(name.split()[-1].upper(), alg, P, records)
    if name == "do-mpc ipopt":
        return _dompc_route(alg, P, records)
    raise ValueError(f"unknown route {name!r}")


def _have(package: str | None) -> str | None:
    """None when importable, else the reason it is not."""
    if package is None:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # do-mpc warns about its optional features
            importlib.import_module(package)
    except ImportError as exc:
        return (f"{package} not installed ({exc.name}); pip install 'mpc-cueing[bench]'")
    return None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence Python warnings and the C-level stdout (qpOASES' banner, IPOPT's header)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def run_yardsticks(alg: Any, rec: QPRecorder, routes: list[str] | None = None,
                   progress: bool | None = None, budget_s: float = 20.0,
                   min_qps: int = 5) -> dict[str, Any]:
    """Solve the recorded QPs by every route; ratios to the in-run OSQP time, first-move
    errors against a tight PIQP solution.

    Parameters
    ----------
    alg : MPCCueing
        The controller that solved them (for the first move and the limits).
    rec : QPRecorder
        The recorder of the run, with its recorded QPs (the first one is each route's
        untimed warm-up).
    routes : list of str, optional
        Names of :func:`yardstick_routes` (default: all).
    progress : bool, optional
        A tqdm bar over the routes when true.
    budget_s : float
        A route stops after this much solving time (having solved at least ``min_qps``); its
        ratios are over the QPs it solved, each against the baseline of the same QP.
    min_qps : int
        QPs a route solves before the budget may stop it.

    Returns
    -------
    dict
        The problem's size, the in-run baseline's times (ms) and per route its status
        (``ok``, ``skipped`` with the reason when its package or plugin is missing,
        ``error``), wall and CPU times (ms), ratios to the baseline, first-move errors
        (fraction of the acceleration limit) and failures; or ``status: error`` when too
        few QPs were recorded.
    """
    records = rec.records
    if not records:
        return {"status": "error", "reason": "no QP recorded (run too short?)"}
    P = rec.P
    dofs = alg.model.dofs
    amax = np.asarray(alg.platform.limits.acceleration)[dofs]
    # reference: PIQP to tight tolerance, every QP solved from its own setup
    ref = []
    for r in records:
        r_solve = _piqp_route(alg, P, r, {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 500})
        ref.append(r_solve(r))
    if len(records) < 2:
        return {"status": "error", "reason": "fewer than 2 QPs recorded (run too short?)"}
    base_ms = np.array([r["ms"] for r in records])
    base_cpu = np.maximum(np.array([r.get("cpu_ms", r["ms"]) for r in records]), 1e-3)
    out: dict[str, Any] = {"n_qps": len(records) - 1, "n_variables": int(P.shape[0]),
                           "n_constraints": int(records[0]["A"].shape[0]),
                           "baseline": "osqp (in-run)",
                           "baseline_ms": _stats(base_ms[1:]), "routes": {}}
    in_run_err = [_move_err(alg, r["x"], x_ref, amax)
                  for r, x_ref in zip(records[1:], ref[1:], strict=True)]
    out["baseline_cpu_ms"] = _stats(base_cpu[1:])
    out["routes"]["osqp (in-run)"] = {"status": "ok", "ms": _stats(base_ms[1:]),
                                      "cpu_ms": _stats(base_cpu[1:]),
                                      "ratio": {"median": 1.0, "worst": 1.0},
                                      "cpu_ratio": {"median": 1.0, "worst": 1.0},
                                      "first_move_error": _stats(in_run_err, nan_ok=True),
                                      "description": "the MPC's own solves in the run"}
    names = routes or list(yardstick_routes())
    bar = None
    if progress:
        bar = tqdm(total=len(names), desc="yardsticks", unit="route")
    for name in names:
        pkg, desc = yardstick_routes()[name]
        why = _have(pkg)
        if why is None and name.startswith("casadi qpsol "):
            if not ca.has_conic(name.split()[-1]):
                why = f"CasADi has no {name.split()[-1]} plugin"
        if why is not None:
            out["routes"][name] = {"status": "skipped", "reason": why, "description": desc}
            if bar is not None:
                bar.update(1)
            continue
        try:
            ms, cpu, errs, fails = [], [], [], 0
            with _quiet():
                solve = _make_route(name, alg, P, records,
                                    getattr(rec.inner, "settings", None))
                solve(records[0])  # warm-up (setup, compilation): not timed
                for r, x_ref in zip(records[1:], ref[1:], strict=True):
                    t0, c0 = time.perf_counter(), time.thread_time()
                    x = solve(r)
                    cpu.append((time.thread_time() - c0) * 1e3)
                    ms.append((time.perf_counter() - t0) * 1e3)
                    if x is None:
                        fails += 1
                    errs.append(_move_err(alg, x, x_ref, amax))
                    if len(ms) >= min_qps and sum(ms) > 1e3 * budget_s:
                        break
            ms_a = np.array(ms)
            base = base_ms[1:1 + len(ms)]
            ratio = ms_a / base
            cpu_ratio = np.array(cpu) / base_cpu[1:1 + len(ms)]
            out["routes"][name] = {
                "status": "ok", "description": desc, "ms": _stats(ms_a),
                "cpu_ms": _stats(cpu),
                "cpu_ratio": {"median": float(np.median(cpu_ratio)),
                              "worst": float(cpu_ratio.max())},
                "ratio": {"median": float(np.median(ratio)), "worst": float(ratio.max()),
                          "of_medians": float(np.median(ms_a) / np.median(base)),
                          "of_maxima": float(ms_a.max() / base.max())},
                "first_move_error": _stats(errs, nan_ok=True), "failures": fails,
                "n_qps": len(ms)}
        except Exception as exc:  # noqa: BLE001 - a route failing is reported, not fatal
            out["routes"][name] = {"status": "error", "description": desc,
                                   "reason": f"{type(exc).__name__}: {exc}"[:300]}
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return out


def _move_err(alg: Any, x: np.ndarray | None, x_ref: np.ndarray | None,
              amax: np.ndarray) -> float:
    """max over DOFs of |first-move difference| / acceleration limit (nan when undefined)."""
    if x is None or x_ref is None:
        return math.nan
    d = np.abs(_first_move(alg, x) - _first_move(alg, x_ref))
    scale = np.where(np.isfinite(amax) & (amax > 0), amax, 1.0)
    return float(np.max(d / scale))


def _stats(v: Any, nan_ok: bool = False, steps: bool = False) -> dict[str, Any]:
    """Median, p99 and max of ``v``; with ``steps`` (per-step times, ms) also p99.9 and the
    counts of steps over 5 ms and 10 ms (the 100 Hz deadline)."""
    a = np.asarray(v, float)
    if nan_ok:
        a = a[np.isfinite(a)]
    if a.size == 0:
        return {"median": None, "p99": None, "max": None}
    out: dict[str, Any] = {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
                           "max": float(a.max())}
    if steps:
        out["p99.9"] = float(np.percentile(a, 99.9))
        out["over_5ms"] = int(np.count_nonzero(a > 5.0))
        out["over_10ms"] = int(np.count_nonzero(a > 10.0))
    return out


# ---------------------------------------------------------------------- the suite
