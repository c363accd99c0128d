"""How the benchmark sweep scales on this machine: serial, one and two local Dask workers.

Runs a fidelity suite (``quick`` and/or ``full``) once per engine and reports the wall time,
the speed-up and the parallel efficiency against the serial run, and checks that every engine
gives the same results (every case's status and every metric that is not a timing). The
overhead per task is measured apart, on a function that does nothing: the time a task costs
on the engine beyond its own work (scheduling, serialisation, the round trip to the worker).

"One worker" is a :class:`distributed.LocalCluster` of one worker process reached through its
scheduler address (``Engine(workers=1)`` is the serial engine by design): it shows what Dask
itself costs when there is nothing to gain from parallelism.

Run (a quiet machine; the load average is recorded at the start and end of every run)::

    python benchmarks/sweep_scaling.py --suites quick            # about 10 minutes here
    python benchmarks/sweep_scaling.py --suites quick,full       # about 2.5 hours here

Results: ``benchmarks/results/sweep_scaling.md`` and ``.json`` (``--output-dir``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from mpc_cueing.bench.fidelity import FULL, QUICK, SMOKE, run_fidelity
from mpc_cueing.bench.report import machine_description, machine_markdown
from mpc_cueing.sweeps import Engine, local_cluster

SUITES = {"smoke": SMOKE, "quick": QUICK, "full": FULL}
ENGINES = ("serial", "1", "2")
#: Metric keys that are timings (they differ from run to run by nature).
TIMING_KEYS = ("_ms", "wall", "time_s", "build_s", "solve", "real_time")


def _noop(x: int) -> int:
    return x


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


class _Cluster:
    """The engine for ``serial``, ``1`` (a one-worker LocalCluster by address) or ``N``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.cluster: Any = None

    def __enter__(self) -> Engine:
        if self.name == "serial":
            return Engine(workers=1, announce=False).__enter__()
        n = int(self.name)
        if n == 1:
            self.cluster = local_cluster(1)
            self.engine = Engine(scheduler=self.cluster.scheduler_address, announce=False)
        else:
            self.engine = Engine(workers=n, announce=False)
        return self.engine.__enter__()

    def __exit__(self, *exc: Any) -> None:
        if self.name != "serial":
            self.engine.__exit__(*exc)
        if self.cluster is not None:
            self.cluster.close()


def _leaves(obj: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out.update(_leaves(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = obj
    return out


def _fingerprint(results: list[Any]) -> dict[str, Any]:
    """Every case's status and non-timing metrics, by case key."""
    fp: dict[str, Any] = {}
    for r in results:
        key = "/".join(str(k) for k in r.case.key)
        fp[f"{key}:status"] = r.status
        for path, v in _leaves(r.metrics or {}).items():
            if not any(t in path.lower() for t in TIMING_KEYS):
                fp[f"{key}:{path}"] = v
    return fp


def _largest_difference(a: dict[str, Any], b: dict[str, Any]) -> tuple[float, str, list[str]]:
    """Largest absolute difference of the numbers, its key, and the keys that differ
    otherwise."""
    worst, where, other = 0.0, "", []
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k), b.get(k)
        if isinstance(x, (int, float)) and isinstance(y, (int, float)) \
                and not isinstance(x, bool):
            if math.isnan(x) and math.isnan(y):
                continue
            if abs(float(x) - float(y)) > worst:
                worst, where = abs(float(x) - float(y)), k
        elif x != y:
            other.append(k)
    return worst, where, other


def overhead(name: str, tasks: int) -> dict[str, Any]:
    """Per-task cost of the engine on a function that does nothing."""
    t0 = time.perf_counter()
    with _Cluster(name) as eng:
        started = time.perf_counter()
        eng.map(_noop, list(range(tasks)), progress=False)
        done = time.perf_counter()
    return {"engine": name, "tasks": tasks, "startup_s": started - t0,
            "per_task_ms": 1e3 * (done - started) / tasks}


def run_suite(suite_name: str, engines: list[str],
              platforms: list[str] | None = None,
              on_run: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run one suite on every engine (on ``platforms`` only, when given: the suite's cases
    of those platforms); times, speed-ups and the identity check.

    ``on_run`` is called with the suite's entry so far after every engine, so that a run of
    hours keeps what it has measured if a later engine fails.
    """
    suite = replace(SUITES[suite_name])
    if platforms:
        suite = replace(suite, platforms=list(platforms))
        suite_name = f"{suite_name} ({', '.join(platforms)})"
    runs: list[dict[str, Any]] = []
    base_fp = None
    entry = {"suite": suite_name, "runs": runs}
    for name in engines:
        load0 = _load()
        t0 = time.perf_counter()
        with _Cluster(name) as eng:
            doc = run_fidelity(suite, engine=eng, progress=sys.stderr.isatty())
        wall = time.perf_counter() - t0
        results = doc["results"]
        fp = _fingerprint(results)
        diff, where, other = ((0.0, "", []) if base_fp is None
                              else _largest_difference(base_fp, fp))
        base_fp = base_fp or fp
        runs.append({"engine": name, "wall_s": wall, "sweep_s": doc["wall_s"],
                     "cases": len(results),
                     "case_s_sum": sum(r.wall_s for r in results),
                     "errors": sum(r.status == "error" for r in results),
                     "load": [load0, _load()], "max_difference": diff, "max_difference_at": where,
                     "other_differences": other[:20], "n_other": len(other),
                     "numbers_compared": sum(isinstance(v, (int, float)) for v in fp.values())})
        print(f"{suite_name} {name}: {wall:.1f} s wall, {len(results)} cases, "
              f"largest difference to serial {diff:.3g} ({where}), {len(other)} other",
              file=sys.stderr)
        _speedups(runs)
        if on_run is not None:
            on_run(entry)
    return entry


def _speedups(runs: list[dict[str, Any]]) -> None:
    serial = runs[0]["wall_s"]
    for r in runs:
        n = 1 if r["engine"] == "serial" else int(r["engine"])
        r["speedup"] = serial / r["wall_s"]
        r["efficiency"] = serial / (n * r["wall_s"])


def markdown(doc: dict[str, Any]) -> str:
    lines = ["# Sweep scaling: the fidelity suite serial and on local Dask clusters", "",
             f"`{doc['command']}`, {doc['date']}.", "",
             machine_markdown(doc["machine"]),
             "Wall time of `run_fidelity` on each engine, including the cluster's start and "
             "shutdown. Speed-up and efficiency are against the serial run of the same suite "
             "(efficiency = serial / (workers x wall)). *1 worker* is a one-process "
             "LocalCluster reached by its address: Dask's own cost with nothing to gain. "
             "Identity: every case's status and every non-timing metric compared with the "
             "serial run.", ""]
    for s in doc["suites"]:
        lines += [f"## {s['suite']} suite", "",
                  "| engine | wall s | speed-up | efficiency | cases | sum of case times s | "
                  "load start / end | largest difference to serial | other differences |",
                  "|:--|--:|--:|--:|--:|--:|--:|--:|--:|"]
        for r in s["runs"]:
            lines.append(f"| {r['engine']} | {r['wall_s']:.1f} | {r['speedup']:.2f} | "
                         f"{r['efficiency']:.2f} | {r['cases']} | {r['case_s_sum']:.1f} | "
                         f"{r['load'][0]} / {r['load'][1]} | {r['max_difference']:.3g} | "
                         f"{r['n_other']} |")
        lines.append("")
    lines += ["## Overhead per task", "",
              "A function that returns its argument, mapped over the engine.", "",
              "| engine | tasks | cluster start s | per task ms |", "|:--|--:|--:|--:|"]
    for o in doc["overhead"]:
        lines.append(f"| {o['engine']} | {o['tasks']} | {o['startup_s']:.2f} | "
                     f"{o['per_task_ms']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suites", default="quick", help="comma list of quick, full")
    ap.add_argument("--engines", default=",".join(ENGINES),
                    help="comma list of serial, 1, 2 (serial first: the reference)")
    ap.add_argument("--overhead-tasks", type=int, default=500)
    ap.add_argument("--platforms", default="",
                    help="comma list: only these platforms' cases of each suite (default all)")
    ap.add_argument("--output-dir", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    if not engines or engines[0] != "serial":
        ap.error("--engines must start with serial (the reference)")
    suites = [s.strip() for s in args.suites.split(",") if s.strip()]
    bad = [s for s in suites if s not in SUITES]
    if bad:
        ap.error(f"--suites: unknown {bad}; expected some of {sorted(SUITES)}")
    doc: dict[str, Any] = {
        "command": "python benchmarks/sweep_scaling.py " + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": machine_description(),
        "overhead": [overhead(e, args.overhead_tasks) for e in engines],
        "suites": []}
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)

    def write(entry: dict[str, Any]) -> None:
        if not any(e is entry for e in doc["suites"]):
            doc["suites"].append(entry)
        (out / "sweep_scaling.json").write_text(json.dumps(doc, indent=1, default=str))
        (out / "sweep_scaling.md").write_text(markdown(doc))

    platforms = [p for p in args.platforms.split(",") if p]
    for s in suites:
        run_suite(s, engines, platforms, on_run=write)
    print(markdown(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
