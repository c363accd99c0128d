"""Where the OSQP backend's QP time goes, and OSQP against DAQP, on the MPC's own QPs.

The hexapod MPC (Reid & Nahon, 100 Hz, preview ``hold``) runs in the harness on a scenario
and every call its step makes on its QP solver (the whitened one: ``update`` with the new
``q``, ``l``, ``u`` and, after a relinearisation, ``A`` or ``P``) is recorded. The recorded
sequence is then replayed on fresh solvers, one per variant, interleaved step by step in one
process (the order alternating), each step's ``update`` + ``solve`` timed in CPU time
(``time.thread_time_ns``); a variant's solver is reset after an unusable answer, as the
controller does. Per variant: the median, p99, p99.9 and max CPU ms per QP step and the count
over 5 ms; OSQP's iterations, rho updates and matrix updates (``A`` or ``P`` handed to OSQP,
each a refactorisation of its KKT matrix); DAQP's
finishing iterations; and the first move's largest distance, in units of the acceleration
limit, from the exact solution (the DAQP backend's answer to the same QP, ``primal_tol``
1e-8).

Variants (``--variants``, comma-separated):

* ``before``: the two-stage settings before issue 21's speed pass (tolerance 5e-3 with no
  cap on the first stage, every ``A`` change to OSQP at once);
* ``osqp``: the OSQP backend's defaults;
* ``daqp``: the DAQP backend (the default backend; also the reference);
* ``osqp:KEY=VALUE;KEY=VALUE``: the defaults with some of OSQP's settings changed.

With ``--long`` the same comparison (``osqp`` against ``daqp``) is made on a longer-horizon
problem (``--long-params``, by default a 6 s horizon in 32 blocks: twice the default's
inputs and rows), recorded on the DAQP backend.

Usage::

    python benchmarks/osqp_speed.py [--scenario city] [--steps 12001] [--long]
        [--output-dir benchmarks/results]

With ``--output-dir`` the results go to ``osqp_speed.json`` and ``osqp_speed.md`` there;
without, the JSON is printed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing._threads import single_threaded_blas
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.qp import make_solver
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.qp import QPResult, QPSolver, osqp_inside
from mpc_cueing.vehicle import make_scenario

#: the OSQP backend's two-stage settings before the speed pass of issue 21
BEFORE = {"coarse_eps": 5e-3, "coarse_max_iter": 0, "A_refresh_iter": 0}
LONG = {"horizon": 6.0, "n_blocks": 32}


class _Recorder(QPSolver):
    """Passes every call on to the solver the step uses and keeps the updates."""

    def __init__(self, inner: QPSolver, log: list[dict[str, np.ndarray]]) -> None:
        super().__init__(inner.settings)
        self.inner, self.log, self.name = inner, log, inner.name

    def setup(self, *args: Any, **kwargs: Any) -> None:
        raise RuntimeError("the recorder wraps a solver that is set up already")

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, A: np.ndarray | None = None,
               P: np.ndarray | None = None) -> None:
        kw = {"q": q, "l": l, "u": u, "A": A, "P": P}
        self.log.append({k: np.array(v) for k, v in kw.items() if v is not None})
        self.inner.update(q=q, l=l, u=u, A=A, P=P)

    def solve(self) -> QPResult:
        return self.inner.solve()

    def warm_start(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        self.inner.warm_start(x, y)

    def reset(self) -> None:
        self.inner.reset()

    def set_time_limit(self, seconds: float) -> None:
        self.inner.set_time_limit(seconds)


def record(scenario: str, steps: int, params: dict[str, Any]) -> dict[str, Any]:
    """The QP calls of one run (the solver of the held preview, which ``hold`` solves).

    Returns
    -------
    dict
        ``setup`` (what the solver was set up with), ``updates`` (one table per step), the
        number of whitened inputs ``n_u``, the DOFs ``nd`` and the run's wall time.
    """
    platform, perception = load_platform("hexapod"), get_perception("reid-nahon")
    traj = make_scenario(scenario, 0.01).slice(0, steps)
    alg = MPCCueing(platform, 0.01, perception, params)
    pb = alg.problem
    qp = pb.qp_hold if pb.qp_hold is not None else pb.qp
    setup = {"P": np.array(qp.P), "A": np.array(alg.constraint_matrix),
             "l": np.array(pb.lower), "u": np.array(pb.upper), "A_mask": np.array(qp.A_mask),
             "P_mask": np.array(qp.P_mask)}
    log: list[dict[str, np.ndarray]] = []
    alg.wrap_solver("hold", lambda s: _Recorder(s, log))
    t0 = time.perf_counter()
    simulate(alg, platform, traj, perception, preview="hold")
    return {"setup": setup, "updates": log, "n_u": int(alg.problem.whiten),
            "nd": int(alg.model.nd), "wall_s": time.perf_counter() - t0,
            "n": int(qp.n), "m": int(qp.m)}


def _variant(name: str) -> tuple[str, dict[str, Any]]:
    """A variant's backend and settings (see the module docstring)."""
    if name == "before":
        return "osqp", dict(BEFORE)
    if name in ("osqp", "daqp"):
        return name, {}
    if name.startswith("osqp:"):
        st: dict[str, Any] = {}
        for item in name[5:].split(";"):
            key, sep, value = item.partition("=")
            if not sep:
                raise SystemExit(f"--variants: {item!r} in {name!r} is not KEY=VALUE")
            st[key] = json.loads(value)
        return "osqp", st
    raise SystemExit(f"--variants: unknown variant {name!r}; expected before, osqp, daqp or "
                     f"osqp:KEY=VALUE;...")


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "p99.9": float(np.percentile(ms, 99.9)), "max": float(ms.max()),
            "over_5ms": int((ms > 5.0).sum())}


def replay(rec: dict[str, Any], names: list[str]) -> dict[str, Any]:
    """Replay the recorded steps on one fresh solver per variant, interleaved."""
    su, n_u, nd = rec["setup"], rec["n_u"], rec["nd"]
    solvers = []
    for name in names:
        backend, st = _variant(name)
        s = make_solver(backend, st, n_u)
        s.setup(su["P"], np.zeros(su["P"].shape[0]), su["A"], su["l"], su["u"],
                A_mask=su["A_mask"], P_mask=su["P_mask"])
        solvers.append(s)
    ups = rec["updates"]
    N, V = len(ups), len(solvers)
    cpu = np.zeros((V, N))
    first = np.full((V, N, nd), np.nan)
    iters = np.zeros((V, N), int)
    rho = np.zeros((V, N), int)
    fin_it = np.zeros((V, N), int)
    pushes = np.zeros(V, int)
    unfinished = np.zeros(V, int)
    failures = np.zeros(V, int)
    cores = [osqp_inside(s) for s in solvers]
    for i, c in enumerate(cores):
        if c is not None:
            push = c._push  # (counted, not changed)

            def counted(P: Any = None, i: int = i, push: Any = push) -> None:
                pushes[i] += 1
                push(P)

            c._push = counted  # type: ignore[method-assign]
    clock = time.thread_time_ns
    for k, kw in enumerate(ups):
        for i in (range(V) if k % 2 == 0 else reversed(range(V))):
            s = solvers[i]
            c0 = clock()
            s.update(**kw)
            r = s.solve()
            cpu[i, k] = clock() - c0
            iters[i, k] = r.iterations
            core = cores[i]
            if core is not None:
                info = core.info
                rho[i, k] = 0 if info is None else int(info.rho_updates)
                fin_it[i, k] = core.last_finish_iterations if core.finished else -1
                unfinished[i] += not core.finished
            if r.x is not None:
                first[i, k] = r.x[:nd]
            if not r.ok:
                failures[i] += 1
                s.reset()
    ref = names.index("daqp") if "daqp" in names else None
    out: dict[str, Any] = {}
    for i, name in enumerate(names):
        row: dict[str, Any] = {"cpu_ms": _stats(cpu[i] / 1e6),
                               "iterations_median": float(np.median(iters[i])),
                               "iterations_p99": float(np.percentile(iters[i], 99)),
                               "iterations_max": int(iters[i].max()),
                               "failures": int(failures[i])}
        if cores[i] is not None:
            done = fin_it[i][fin_it[i] >= 0]
            row.update({"rho_updates": int(rho[i].sum()), "matrix_updates": int(pushes[i]),
                        "unfinished": int(unfinished[i]),
                        "finish_iterations_mean": float(done.mean()) if done.size else 0.0,
                        "finish_iterations_max": int(done.max()) if done.size else 0})
        if ref is not None and i != ref:
            err = np.abs(first[i] - first[ref]).max(axis=1)  # (x is in units of a_max)
            row["first_move_error_max"] = float(np.nanmax(err))
            row["first_move_over_1e-6"] = int((~(err <= 1e-6)).sum())
        out[name] = row
    return {"steps": N, "variants": out}


def _markdown(res: dict[str, Any]) -> str:
    lines = []
    for key, title in (("default", "default problem"), ("long", "long horizon")):
        if key not in res:
            continue
        r = res[key]
        lines += [f"## {title}: {r['problem']} ({r['steps']} QPs, {r['scenario']})", "",
                  "| variant | median | p99 | p99.9 | max | >5 ms | OSQP it. median/max | "
                  "rho upd. | matrix upd. | finish it. mean/max | first move max err. |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, v in r["variants"].items():
            c = v["cpu_ms"]
            lines.append(
                f"| {name} | {c['median']:.3f} | {c['p99']:.3f} | {c['p99.9']:.3f} | "
                f"{c['max']:.3f} | {c['over_5ms']} | {v['iterations_median']:.0f}/"
                f"{v['iterations_max']} | {v.get('rho_updates', '-')} | "
                f"{v.get('matrix_updates', '-')} | "
                + (f"{v['finish_iterations_mean']:.2f}/{v['finish_iterations_max']}"
                   if "finish_iterations_mean" in v else "-")
                + f" | {v.get('first_move_error_max', 0.0):.1e} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--steps", type=int, default=12001, help="samples from the start")
    ap.add_argument("--variants", default="before,osqp,daqp",
                    help="comma-separated (see the module docstring)")
    ap.add_argument("--long", action="store_true", help="also the long-horizon comparison")
    ap.add_argument("--long-steps", type=int, default=3000)
    ap.add_argument("--long-params", default=json.dumps(LONG), help="MPC parameters, JSON")
    ap.add_argument("--output-dir", type=Path, default=None)
    a = ap.parse_args(argv)
    names = [v for v in a.variants.split(",") if v]
    if "daqp" not in names:
        names.append("daqp")  # (the exact reference)
    res: dict[str, Any] = {}
    with single_threaded_blas():
        rec = record(a.scenario, a.steps, {"solver": {"backend": "osqp"}})
        res["default"] = {"scenario": a.scenario, "problem": f"{rec['n']} variables x "
                          f"{rec['m']} rows", **replay(rec, names)}
        if a.long:
            params = json.loads(a.long_params)
            rec = record(a.scenario, a.long_steps, {**params, "solver": {"backend": "daqp"}})
            res["long"] = {"scenario": a.scenario, "params": params,
                           "problem": f"{rec['n']} variables x {rec['m']} rows",
                           **replay(rec, ["osqp", "daqp"])}
    if a.output_dir is None:
        print(json.dumps(res, indent=1))
    else:
        a.output_dir.mkdir(parents=True, exist_ok=True)
        (a.output_dir / "osqp_speed.json").write_text(json.dumps(res, indent=1))
        (a.output_dir / "osqp_speed.md").write_text(
            "# OSQP backend: QP step time (`benchmarks/osqp_speed.py`)\n\n"
            "CPU ms per QP step (update + solve), replayed interleaved.\n\n"
            + _markdown(res))
    print(_markdown(res), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
