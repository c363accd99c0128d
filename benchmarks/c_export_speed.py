"""Step time of the generated C MPC (DAQP and OSQP), and its first moves against Python's.

The default hexapod MPC (its shipped parameters, Reid & Nahon, 100 Hz, hold mode: the real-time
case) runs in Python in the harness on each scenario, recording the states it was fed; the
generated C (``mpc-cueing export --algorithm mpc --format c``) replays those states, step by
step, in one ordinary run per scenario. Every ``mc_mpc_step`` call is timed with
``clock_gettime(CLOCK_MONOTONIC)``, and so is the classical washout's generated C step
(``export --algorithm classical --format c``) on the same sample right after it: the noise
floor of the same run. Reported per solver and scenario: median, p99, p99.9, max of the step,
the steps over 0.1 / 1 / 5 ms, the classical's median and max, DAQP's iterations, and the
largest difference of the first move from Python's, in units of the acceleration limit; and
of the Python run itself its score and its step time (the harness's ``solve_ms``).

On DAQP, ``--soft off,on`` runs the controller with ``solver.daqp.soft_slacks`` off and on (the
198 slack variables as DAQP's soft rows, the default), Python and C each: the two rows of a
scenario are the same controller but for that setting, their scores and step times side by
side.

The library is built with its ``Makefile``'s flags (portable ``-O3``, the reassociating math
flags that let the compiler vectorise DAQP's products), ``--native`` adds ``-march=native``,
``--cflags`` replaces ``CFLAGS``.

Usage::

    python benchmarks/c_export_speed.py                        # city, DAQP and OSQP
    python benchmarks/c_export_speed.py --scenarios city,lap,brake --solvers daqp --soft off,on

Writes ``benchmarks/results/c_export_speed.md`` and ``.json`` (``--output``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mpc_cueing import __version__  # noqa: E402
from mpc_cueing.bench.report import machine_description, machine_markdown  # noqa: E402
from mpc_cueing.cueing import make_algorithm  # noqa: E402
from mpc_cueing.export import resolve_parameters  # noqa: E402
from mpc_cueing.export.c_header import write_header  # noqa: E402
from mpc_cueing.export.mpc_codegen import export_mpc_c  # noqa: E402
from mpc_cueing.export.mpc_daqp_c import export_mpc_daqp_c  # noqa: E402
from mpc_cueing.export.mpc_verify import (  # noqa: E402
    build_program,
    record_python_run,
    run_program,
)
from mpc_cueing.metrics import compute_metrics  # noqa: E402
from mpc_cueing.perception import get_perception  # noqa: E402
from mpc_cueing.platforms import load_platform  # noqa: E402
from mpc_cueing.vehicle import make_scenario  # noqa: E402

DT = 0.01

#: The replay program with the timing: per step the status, iterations, the first move, then
#: the MPC step's and the classical step's time in ns.
TIMING_PROGRAM = r"""
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "mc_mpc.h"
#include "classical.h"

static long long now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 4) return 2;
    int n = atoi(argv[3]);
    FILE *fr = fopen(argv[1], "r"), *fs = fopen(argv[2], "r");
    if (!fr || !fs) { perror("input"); return 2; }
    double *ref = malloc(sizeof(double) * 6 * n);
    for (int k = 0; k < n; ++k)
        for (int i = 0; i < 6; ++i)
            if (fscanf(fr, "%lf", ref + 6 * k + i) != 1) return 3;
    double st[19], a0[MC_MPC_ND], cp[6], cv[6], ca[6], pp[6], pv[6], pa[6];
    mc_mpc_t s;
    cl_classical_t c;
    mc_mpc_reset(&s, ref);
    cl_classical_reset(&c, ref, ref + 3, 0.0, 0.0);
    for (int k = 0; k < n; ++k) {
        for (int i = 0; i < 19; ++i)
            if (fscanf(fs, "%lf", st + i) != 1) { fprintf(stderr, "short state\n"); return 2; }
        long long t0 = now_ns();
        int status = mc_mpc_step(&s, ref + 6 * k, NULL, st, st + 6, st + 12, NULL, NULL, NULL,
                                 a0, cp, cv, ca);
        long long t1 = now_ns();
        cl_classical_step(&c, ref + 6 * k, ref + 6 * k + 3, pp, pv, pa);
        long long t2 = now_ns();
        if (st[18] == 1.0) mc_mpc_reject(&s, 0);
        else if (st[18] == 2.0) mc_mpc_reject(&s, 1);
        printf("%d %ld %d %d", status, s.iterations, s.stages, s.certified);
        for (int j = 0; j < MC_MPC_ND; ++j) printf(" %.17g", a0[j]);
        printf(" %lld %lld\n", t1 - t0, t2 - t1);
    }
    free(ref);
    return 0;
}
"""


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "p99.9": float(np.percentile(ms, 99.9)), "max": float(ms.max()),
            "over_0.1ms": int(np.sum(ms > 0.1)), "over_1ms": int(np.sum(ms > 1.0)),
            "over_5ms": int(np.sum(ms > 5.0))}


def _cases(solvers: list[str], soft: list[bool]) -> list[tuple[str, bool]]:
    """(solver, soft_slacks) of each row: the soft setting is DAQP's."""
    return [(sv, sf) for sv in solvers for sf in (soft if sv == "daqp" else [False])]


def run(scenarios: list[str], solvers: list[str], cflags: str | None,
        soft: list[bool] | None = None, make_args: list[str] | None = None) -> list[dict]:
    """One row per (solver, soft setting, scenario): step statistics, noise floor, first-move
    agreement, the Python run's score and step time."""
    plat = load_platform("hexapod")
    per = get_perception("reid-nahon")
    params, _, source = resolve_parameters("mpc", plat, None)
    params = dict(params or {})
    cl_params, _, _ = resolve_parameters("classical", plat, None)
    refs = {scen: make_scenario(scen, dt=DT).reference for scen in scenarios}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        # the generated C does not depend on the input: one export and build per case
        for solver, soft_on in _cases(solvers, soft or [True]):
            p = {**params, "solver": {**(params.get("solver") or {}), "backend": solver},
                 # the generated controller keeps the neutral-yaw linearisation
                 "linearisation": {**(params.get("linearisation") or {}), "yaw_step": 0.0}}
            if solver == "osqp":  # the generated OSQP solves in one stage, to eps
                p["solver"]["osqp"] = {**p["solver"].get("osqp", {}), "finish": "none"}
                # and has no time budget (OSQP's embedded code keeps no clock): a Python
                # solve cut by the budget would reset its solver where the C one goes on
                p["solver"]["max_time_ms"] = 0.0
            else:
                p["solver"]["daqp"] = {**p["solver"].get("daqp", {}), "soft_slacks": soft_on}
            alg = make_algorithm("mpc", plat, DT, per, p)
            export = export_mpc_daqp_c if solver == "daqp" else export_mpc_c
            tag = f"{solver}{'-soft' if soft_on else ''}"
            t0 = time.perf_counter()
            out = export(alg, Path(tmp) / tag, mode="hold")
            write_header(out / "classical.h",
                         make_algorithm("classical", plat, DT, per, cl_params),
                         platform=plat, prefix="CL_")
            inc = [out, out / "daqp" / "include"] if solver == "daqp" else [
                out, out / "osqp", out / "osqp/inc/public", out / "osqp/inc/private"]
            print(f"{tag}: building the generated C ...", file=sys.stderr)
            exe = build_program(out, TIMING_PROGRAM, inc, cflags=cflags, make_args=make_args)
            print(f"{tag}: built in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
            for scen, ref in refs.items():
                print(f"{scen}: Python run ({tag}, {ref.shape[0]} steps) ...", file=sys.stderr)
                py = record_python_run(make_algorithm("mpc", plat, DT, per, p), plat, ref,
                                       per, "hold", dt=DT)
                print(f"{scen}: generated C ({tag}) ...", file=sys.stderr)
                out_rows = run_program(exe, ref, py.state, hold=True)
                nd = alg.model.nd
                status = np.array([int(r[0]) for r in out_rows])
                iters = np.array([int(r[1]) for r in out_rows])
                moves = np.array([[float(v) for v in r[4:4 + nd]] for r in out_rows])
                mpc_ms = np.array([float(r[4 + nd]) for r in out_rows]) * 1e-6
                cl_ms = np.array([float(r[5 + nd]) for r in out_rows]) * 1e-6
                amax = np.asarray(alg._amax, dtype=float)
                err = np.abs(moves - np.array(py.moves)) / amax
                rows.append({
                    "solver": solver, "soft_slacks": soft_on, "scenario": scen,
                    "steps": int(len(out_rows)),
                    "step_ms": _stats(mpc_ms), "classical_ms": _stats(cl_ms),
                    "iterations": {"median": float(np.median(iters)),
                                   "max": int(iters.max())},
                    "solved": int(np.sum(status == 1)),
                    "first_move_max_diff_per_amax": float(np.nanmax(err)),
                    "same_iterations_as_python": bool(np.array_equal(iters, py.iterations)),
                    "python": {"score": float(compute_metrics(py.result)["score"]),
                               "step_ms": _stats(np.asarray(py.result.solve_ms[1:]))},
                    "parameters": source})
    # a scenario's rows side by side
    order = {scen: i for i, scen in enumerate(scenarios)}
    rows.sort(key=lambda r: order[r["scenario"]])
    return rows


def markdown(rows: list[dict], command: str, build: str) -> str:
    """The results table of :func:`run`'s rows."""
    lines = ["# Generated C MPC: step time and agreement with Python", "",
             f"Written by `{command}` (mpc_cueing {__version__}); the library built with "
             f"{build}.", "",
             machine_markdown(machine_description()), "",
             "Hexapod, default MPC (shipped parameters; `linearisation.yaw_step = 0`, as the "
             "generated controller has it), Reid & Nahon, 100 Hz, hold mode; one "
             "ordinary run per row, every step timed; the classical washout's generated step "
             "timed right after it on the same sample (the noise floor). First-move "
             "difference: largest over the run, in units of the acceleration limit, against "
             "the Python controller on the same backend and soft setting. Python: the same "
             "controller's score and step time (median / p99, ms) in the run the C replays.",
             "",
             "| solver | soft rows | scenario | steps | median ms | p99 | p99.9 | max "
             "| > 0.1 ms | > 1 ms | > 5 ms | classical median / max ms | iterations median / max "
             "| first move diff / a_max | same iterations | Python score | Python step ms |",
             "|:--|:--|:--|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|:--|--:|--:|"]
    for r in rows:
        s, c, py = r["step_ms"], r["classical_ms"], r["python"]
        lines.append(
            f"| {r['solver']} | {'on' if r['soft_slacks'] else 'off'} | {r['scenario']} | "
            f"{r['steps']} | {s['median']:.4f} | "
            f"{s['p99']:.4f} | {s['p99.9']:.4f} | {s['max']:.3f} | {s['over_0.1ms']} | "
            f"{s['over_1ms']} | {s['over_5ms']} | {c['median']:.5f} / {c['max']:.4f} | "
            f"{r['iterations']['median']:.0f} / {r['iterations']['max']} | "
            f"{r['first_move_max_diff_per_amax']:.1e} | "
            f"{'yes' if r['same_iterations_as_python'] else 'no'} | {py['score']:.4f} | "
            f"{py['step_ms']['median']:.3f} / {py['step_ms']['p99']:.3f} |")
    return "\n".join(lines) + "\n"


def _flags(value: str) -> list[bool]:
    """``off,on`` as booleans (the ``--soft`` argument)."""
    out = []
    for v in (x.strip() for x in value.split(",") if x.strip()):
        if v not in ("on", "off"):
            raise SystemExit(f"--soft: expected a comma list of 'on' and 'off', got {v!r}")
        out.append(v == "on")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (see the module docstring); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="city", help="comma list (default city)")
    ap.add_argument("--solvers", default="daqp,osqp", help="comma list of daqp, osqp")
    ap.add_argument("--soft", default="on", help="DAQP's solver.daqp.soft_slacks: comma "
                    "list of off, on (default on, the shipped setting)")
    ap.add_argument("--cflags", default=None,
                    help="CFLAGS of the library (default: the generated Makefile's)")
    ap.add_argument("--native", action="store_true",
                    help="build for this machine (make NATIVE=1: -march=native)")
    ap.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/c_export_speed",
                    help="output path without suffix (.md and .json are written)")
    args = ap.parse_args(argv)
    scen = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    bad = sorted(set(solvers) - {"daqp", "osqp"})
    if bad:
        raise SystemExit(f"--solvers: expected daqp and/or osqp, got {', '.join(bad)}")
    make_args = ["NATIVE=1"] if args.native else []
    rows = run(scen, solvers, args.cflags, _flags(args.soft), make_args)
    build = (f"`CFLAGS={args.cflags}`" if args.cflags else "its Makefile's flags") + (
        " and `NATIVE=1` (`-march=native`)" if args.native else " (portable)")
    command = "python benchmarks/c_export_speed.py " + " ".join(argv or sys.argv[1:])
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.with_suffix(".json").write_text(json.dumps(
        {"command": command.strip(), "machine": machine_description(), "build": build,
         "rows": rows}, indent=1) + "\n")
    text = markdown(rows, command.strip(), build)
    args.output.with_suffix(".md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
