"""DAQP's soft rows against the explicit slack variables, on the MPC's own QPs (issue 21).

The default hexapod MPC (its shipped parameters, Reid & Nahon, 100 Hz, ``hold``, no time
budget) runs once over a scenario, and every call it makes to its solver (``update`` with
``q``, ``l``, ``u`` and, when they change, ``A`` and ``P``; ``warm_start``; ``reset``) is
recorded. The recorded calls are then replayed into one whitened DAQP solver per variant, set
up on the same QP, step by step and interleaved (the variants take turns at going first), so
that each solves exactly the same sequence of problems on the same machine at the same moment.
Per variant: the CPU time (``thread_time``) of each update and each solve, their sum per step
(median, p99, p99.9, max), the median update by kind (vectors only; a new ``A`` after an
actuator relinearisation; a new ``P`` after a yaw relinearisation), and the largest
difference of the first move from the exact solution of the slack QP, in units of the
acceleration limit: the minimiser of the optimality conditions on the active set of a
variant's answer, kept only where it satisfies every condition of optimality
(:func:`~mpc_cueing.bench.first_move.exact_on_active_set`).

Variants: ``slacks`` (the 198 slack variables as DAQP variables, ``soft_slacks = false``,
``primal_tol`` 1e-8: the default before) and ``soft`` (DAQP's soft rows, the default).

Usage::

    python benchmarks/soft.py [--scenario city] [--steps N]

Writes ``benchmarks/results/soft.md`` and ``.json`` (``--output``).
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

from mpc_cueing import __version__  # noqa: E402
from mpc_cueing._threads import single_threaded_blas  # noqa: E402
from mpc_cueing.bench.first_move import exact_on_active_set  # noqa: E402
from mpc_cueing.bench.report import machine_description, machine_markdown  # noqa: E402
from mpc_cueing.bench.runner import load_trajectory  # noqa: E402
from mpc_cueing.cueing import make_algorithm  # noqa: E402
from mpc_cueing.cueing.mpc.qp import make_solver  # noqa: E402
from mpc_cueing.export import resolve_parameters  # noqa: E402
from mpc_cueing.harness import simulate  # noqa: E402
from mpc_cueing.perception import get_perception  # noqa: E402
from mpc_cueing.platforms import load_platform  # noqa: E402

DT = 0.01
VARIANTS = {"slacks": {"soft_slacks": False, "primal_tol": 1e-8}, "soft": {}}


def record(scenario: str, steps: int) -> tuple[Any, dict[str, Any]]:
    """Run the default MPC once; its solver's setup data and every call it made."""
    plat = load_platform("hexapod")
    per = get_perception("reid-nahon")
    params, _, _ = resolve_parameters("mpc", plat, None)
    params = json.loads(json.dumps(params or {}))
    params.setdefault("solver", {})["max_time_ms"] = 0.0
    alg = make_algorithm("mpc", plat, DT, per, params)
    traj = load_trajectory(scenario, DT)
    if steps:
        traj = traj.slice(0, steps)
    pb = alg.problem
    qp = pb.qp_hold if pb.qp_hold is not None else pb.qp
    solver = alg.solver("hold" if pb.qp_hold is not None else "preview")
    rec: dict[str, Any] = {"setup": (np.array(qp.P), np.zeros(qp.n),
                                     np.array(alg.constraint_matrix), np.array(pb.lower),
                                     np.array(pb.upper), qp.A_mask, qp.P_mask),
                           "calls": [], "whiten": pb.whiten}
    calls = rec["calls"]
    inner_update, inner_warm, inner_reset = solver.update, solver.warm_start, solver.reset

    def update(**kw: Any) -> None:
        calls.append(("update", {k: None if v is None else np.array(v) for k, v in kw.items()}))
        inner_update(**kw)

    def warm_start(x: Any, y: Any = None) -> None:
        calls.append(("warm", (np.array(x), None if y is None else np.array(y))))
        inner_warm(x, y)

    def reset() -> None:
        calls.append(("reset", None))
        inner_reset()

    solver.update, solver.warm_start, solver.reset = update, warm_start, reset
    simulate(alg, plat, traj, per, preview="hold")
    return alg, rec


def replay(rec: dict[str, Any], nd: int) -> dict[str, Any]:
    """The recorded calls into each variant, interleaved; times and first-move errors."""
    P, q, A, l, u, A_mask, P_mask = rec["setup"]
    solvers = {}
    for name, st in VARIANTS.items():
        s = make_solver("daqp", st, rec["whiten"])
        s.setup(P, q, A, l, u, A_mask=A_mask, P_mask=P_mask)
        solvers[name] = s
    names = list(solvers)
    dense = {"P": P.copy(), "q": q.copy(), "A": A.copy(), "l": l.copy(), "u": u.copy()}
    out: dict[str, dict[str, list]] = {n: {"update": [], "solve": [], "err": []} for n in names}
    kinds, uncertified, k = [], 0, 0
    for kind, arg in rec["calls"]:
        order = names[k % len(names):] + names[:k % len(names)]
        if kind == "warm":
            for n in order:
                solvers[n].warm_start(*arg)
            continue
        if kind == "reset":
            for n in order:
                solvers[n].reset()
            continue
        k += 1
        kinds.append("P" if arg["P"] is not None else "A" if arg["A"] is not None else "v")
        for key, v in arg.items():
            if v is not None:
                dense[key] = v
        xs = {}
        for n in order:
            c0 = time.thread_time()
            solvers[n].update(**arg)
            c1 = time.thread_time()
            r = solvers[n].solve()
            c2 = time.thread_time()
            out[n]["update"].append((c1 - c0) * 1e3)
            out[n]["solve"].append((c2 - c1) * 1e3)
            xs[n] = r.x
        exact = None
        for n in names:
            if xs[n] is not None:
                exact = exact_on_active_set(dense, xs[n])
                if exact is not None:
                    break
        if exact is None:
            uncertified += 1
            continue
        for n in names:
            e = np.inf if xs[n] is None else float(np.max(np.abs(xs[n][:nd] - exact[:nd])))
            out[n]["err"].append(e)
    kinds_a = np.array(kinds)
    res: dict[str, Any] = {"steps": k, "uncertified": uncertified, "variants": {}}
    for n in names:
        up, so = np.array(out[n]["update"]), np.array(out[n]["solve"])
        tot = up + so
        res["variants"][n] = {
            "settings": VARIANTS[n], "median_ms": float(np.median(tot)),
            "p99_ms": float(np.percentile(tot, 99)), "p99.9_ms": float(np.percentile(tot, 99.9)),
            "max_ms": float(tot.max()), "update_median_ms": float(np.median(up)),
            "solve_median_ms": float(np.median(so)),
            "update_by_kind_median_ms": {kd: float(np.median(up[kinds_a == kd]))
                                         for kd in "vAP" if np.any(kinds_a == kd)},
            "first_move_error_max": float(max(out[n]["err"], default=np.nan)),
            "steps_over_1e-9": int(np.sum(np.array(out[n]["err"]) > 1e-9))}
    return res


def markdown(res: dict[str, Any], scenario: str) -> str:
    """The results as the report's table."""
    lines = [f"# DAQP: soft rows against the slack variables ({scenario}, {res['steps']} QPs)",
             "", machine_markdown(machine_description()), "",
             "CPU ms per QP (update + solve), the MPC's recorded QPs replayed interleaved; "
             "first-move error in a_max from the exact solution of the slack QP "
             f"({res['uncertified']} QPs without a certified one left out).", "",
             "| variant | median | p99 | p99.9 | max | update | solve | update: v / A / P | "
             "first move err | > 1e-9 |", "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|"]
    for n, v in res["variants"].items():
        kinds = " / ".join(f"{v['update_by_kind_median_ms'].get(kd, float('nan')):.3f}"
                           for kd in "vAP")
        lines.append(f"| {n} | {v['median_ms']:.4f} | {v['p99_ms']:.3f} | {v['p99.9_ms']:.3f} "
                     f"| {v['max_ms']:.3f} | {v['update_median_ms']:.4f} | "
                     f"{v['solve_median_ms']:.4f} | {kinds} | {v['first_move_error_max']:.1e} "
                     f"| {v['steps_over_1e-9']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (see the module docstring); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--steps", type=int, default=0, help="first N steps only (0: all)")
    ap.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/soft",
                    help="output path without suffix (.md and .json are written)")
    args = ap.parse_args(argv)
    with single_threaded_blas():
        alg, rec = record(args.scenario, args.steps)
        res = replay(rec, alg.model.nd)
    res.update(scenario=args.scenario, version=__version__, machine=machine_description())
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.with_suffix(".json").write_text(json.dumps(res, indent=2) + "\n")
    md = markdown(res, args.scenario)
    args.output.with_suffix(".md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
