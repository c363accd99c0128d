"""The default MPC's first move against the exact solution of its QP, on every step (issue 21).

The default hexapod MPC (its shipped parameters, Reid & Nahon, 100 Hz, ``hold``, no time
budget) runs once over each scenario and its solver's calls are recorded (as
``benchmarks/soft.py`` records them); they are replayed into the default backend (whitened DAQP,
soft rows), and each step's answer is compared with the exact minimiser of the slack QP it
solved: the solution of the optimality conditions on the answer's active set, kept only where it
satisfies every condition of optimality (:func:`~mpc_cueing.bench.first_move.exact_on_active_set`).
The active set is read from the answer at a row tolerance of 1e-7, then 1e-6, 1e-8, 1e-5, 1e-9
and 1e-4 of the bound, until one set certifies itself (a weakly active row can sit just outside
one tolerance). A step no set certifies gets a bound instead: for a strictly convex QP and a
feasible answer ``x``, ``0.5 (x - x*)' P (x - x*) <= f(x) - g(y)`` for any dual point ``y`` (weak
duality), so each first-move component is within ``sqrt(2 gap (P^-1)_jj)``.

Usage::

    python benchmarks/first_move_exact.py [--scenarios city,lap,slalom] [--output-dir DIR]

Writes ``first_move_exact.md`` and ``.json`` (default ``benchmarks/results``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from soft import record  # noqa: E402

from mpc_cueing import __version__  # noqa: E402
from mpc_cueing._threads import single_threaded_blas  # noqa: E402
from mpc_cueing.bench.first_move import exact_on_active_set  # noqa: E402
from mpc_cueing.bench.report import machine_description, machine_markdown  # noqa: E402
from mpc_cueing.cueing.mpc.qp import make_solver  # noqa: E402

#: Row tolerances at which an answer's active set is read, in the order tried.
ACTIVE_TOLS = (1e-7, 1e-6, 1e-8, 1e-5, 1e-9, 1e-4)


def gap_bound(qp: dict[str, np.ndarray], x: np.ndarray, nd: int) -> float:
    """The weak-duality bound on ``|x[:nd] - x*[:nd]|`` (max over the components), with the
    dual point fitted by least squares on the rows near a bound (signs clipped: any dual point
    of the right signs gives a valid bound)."""
    P, q, A, l, u = qp["P"], qp["q"], qp["A"], qp["l"], qp["u"]
    P_inv = np.linalg.inv(P)
    ax = A @ x
    near = np.flatnonzero((np.abs(ax - u) <= 1e-6 * (1 + np.abs(u)))
                          | (np.abs(ax - l) <= 1e-6 * (1 + np.abs(l))))
    y = np.zeros(A.shape[0])
    if near.size:
        y[near] = np.linalg.lstsq(A[near].T, -(P @ x + q), rcond=None)[0]
    upper = np.abs(ax - u) <= np.abs(ax - l)
    y = np.where(upper, np.maximum(y, 0.0), np.minimum(y, 0.0))
    y = np.where((y > 0) & ~np.isfinite(u), 0.0, y)
    y = np.where((y < 0) & ~np.isfinite(l), 0.0, y)
    w = q + A.T @ y
    g = (-0.5 * w @ P_inv @ w - (np.where(y > 0, y, 0.0) * np.where(np.isfinite(u), u, 0.0)).sum()
         - (np.where(y < 0, y, 0.0) * np.where(np.isfinite(l), l, 0.0)).sum())
    gap = max(0.5 * x @ P @ x + q @ x - g, 0.0)
    return float(np.sqrt(2.0 * gap * np.diag(P_inv)[:nd]).max())


def check(scenario: str) -> dict[str, Any]:
    """One scenario: record, replay into the default backend, compare every step."""
    alg, rec = record(scenario, 0)
    nd = alg.model.nd
    amax = np.asarray(alg.safety.amax, dtype=float)
    P, q, A, l, u, A_mask, P_mask = rec["setup"]
    solver = make_solver("daqp", {}, rec["whiten"])
    solver.setup(P, q, A, l, u, A_mask=A_mask, P_mask=P_mask)
    dense = {"P": P.copy(), "q": q.copy(), "A": A.copy(), "l": l.copy(), "u": u.copy()}
    errs: list[float] = []
    tols: dict[str, int] = {}
    bounded: list[dict[str, Any]] = []
    failed, k = 0, 0
    for kind, arg in rec["calls"]:
        if kind == "warm":
            solver.warm_start(*arg)
            continue
        if kind == "reset":
            solver.reset()
            continue
        k += 1
        for key, v in arg.items():
            if v is not None:
                dense[key] = v
        solver.update(**arg)
        x = solver.solve().x
        if x is None:
            failed += 1
            continue
        for tol in ACTIVE_TOLS:
            exact = exact_on_active_set(dense, x, active_tol=tol)
            if exact is not None:
                tols[f"{tol:g}"] = tols.get(f"{tol:g}", 0) + 1
                errs.append(float(np.max(np.abs(x[:nd] - exact[:nd]) / amax)))
                break
        else:
            bounded.append({"step": k, "bound": gap_bound(dense, x, nd) / float(amax.min())})
    e = np.asarray(errs)
    return {"scenario": scenario, "steps": k, "no_answer": failed, "certified": int(e.size),
            "certified_by_tolerance": tols,
            "max_error": float(e.max()) if e.size else None,
            "median_error": float(np.median(e)) if e.size else None,
            "bounded": bounded}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="city,lap,slalom")
    ap.add_argument("--output-dir", default=str(ROOT / "benchmarks" / "results"))
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    with single_threaded_blas():
        rows = [check(s) for s in a.scenarios.split(",")]
    wall = time.perf_counter() - t0
    out = Path(a.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"command": "python benchmarks/first_move_exact.py --scenarios " + a.scenarios,
           "version": __version__, "machine": machine_description(), "wall_time_s": wall,
           "rows": rows}
    (out / "first_move_exact.json").write_text(json.dumps(doc, indent=1) + "\n")
    lines = ["# The default MPC's first move against the exact QP solution, every step", "",
             f"`{doc['command']}` ({wall:.0f} s): the default hexapod MPC (`hold`, whitened "
             "DAQP with soft rows), every QP of one run per scenario replayed and compared with "
             "the exact minimiser of the slack QP on the answer's active set (certified by "
             "every optimality condition); a step no active set certifies is bounded by the "
             "duality gap. Errors in units of the DOF's acceleration limit.", "",
             "| scenario | steps | certified | first move error median | max "
             "| bounded by the gap (worst bound) | no answer |",
             "|:--|--:|--:|--:|--:|--:|--:|"]
    for r in rows:
        b = r["bounded"]
        worst = f"{len(b)} ({max(x['bound'] for x in b):.1e})" if b else "0"
        med = "-" if r["median_error"] is None else f"{r['median_error']:.1e}"
        mx = "-" if r["max_error"] is None else f"{r['max_error']:.1e}"
        lines.append(f"| {r['scenario']} | {r['steps']} | {r['certified']} | {med} | {mx} | "
                     f"{worst} | {r['no_answer']} |")
    lines += ["", "Active sets certified at each row tolerance: " + "; ".join(
        f"{r['scenario']} " + ", ".join(f"{t}: {n}" for t, n in r["certified_by_tolerance"].items())
        for r in rows) + ".", "", machine_markdown(doc["machine"]), ""]
    (out / "first_move_exact.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
