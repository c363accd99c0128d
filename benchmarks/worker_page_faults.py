"""One closed-loop run in a plain process and inside Dask workers: page faults and CPU time.

Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``
(``distributed.nanny.pre-spawn-environ``), which also switches glibc's sliding mmap threshold
off: every large array a run frees is unmapped, and the next one faults its pages in again.
:class:`mpc_cueing.sweeps.Engine` starts its local workers without it. This script runs the
same case, interleaved, in this process, in a one-thread worker with Dask's default
environment, and in a one-thread worker of the engine, and reports per run the minor page
faults, user and system CPU time of the thread that ran it, and the wall time. Page faults
do not depend on the machine's load; CPU times do a little, wall times a lot.

Run (writes ``benchmarks/results/worker_page_faults.md`` and ``.json``)::

    PYTHONPATH=. python benchmarks/worker_page_faults.py --repeats 5
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.cases import Case, Variant
from mpc_cueing.bench.report import machine_description, machine_markdown
from mpc_cueing.bench.runner import run_case
from mpc_cueing.sweeps import local_cluster

OUT = Path(__file__).resolve().parent / "results"
ROWS = ("plain process", "Dask worker, Dask's environment", "Dask worker, the engine's")


def timed(case: Case) -> dict[str, Any]:
    """Run ``case``; the calling thread's page faults and CPU times, and the wall time."""
    ru0 = resource.getrusage(resource.RUSAGE_THREAD)
    t0 = time.perf_counter()
    status = run_case(case).status
    ru1 = resource.getrusage(resource.RUSAGE_THREAD)
    return {"wall_s": time.perf_counter() - t0, "user_s": ru1.ru_utime - ru0.ru_utime,
            "sys_s": ru1.ru_stime - ru0.ru_stime, "minflt": ru1.ru_minflt - ru0.ru_minflt,
            "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"), "status": status}


def dask_default_client() -> tuple[Any, Any]:
    """A one-worker, one-thread LocalCluster with Dask's own worker environment."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return cluster, Client(cluster)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--scenario", default="lane-change")
    ap.add_argument("--preview", default="hold")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--output-dir", type=Path, default=OUT)
    args = ap.parse_args(argv)
    case = Case(args.platform, Variant("mpc", args.preview), args.scenario, keep_trace=False)
    runs: dict[str, list[dict[str, Any]]] = {r: [] for r in ROWS}
    # malloc read this process's variable when it started; a cluster made here changes
    # os.environ afterwards
    own_trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    timed(case)  # this process's caches, as the workers' first (discarded) run fills theirs
    from distributed import Client

    # the engine's cluster first: Dask's nanny leaves its pre-spawn variables in the
    # environment of the process that made it, and a later cluster's workers inherit them
    with local_cluster(1) as own, Client(own) as own_client:
        cluster, client = dask_default_client()
        try:
            for c in (client, own_client):
                c.submit(timed, case, pure=False).result()
            for rep in range(args.repeats):
                runs[ROWS[0]].append({**timed(case), "trim": own_trim})
                runs[ROWS[1]].append(client.submit(timed, case, pure=False).result())
                runs[ROWS[2]].append(own_client.submit(timed, case, pure=False).result())
                print(f"repeat {rep + 1}/{args.repeats}: " + ", ".join(
                    f"{r}: {runs[r][-1]['minflt']} faults" for r in ROWS), flush=True)
        finally:
            client.close()
            cluster.close()
    doc = {"case": {"platform": args.platform, "scenario": args.scenario,
                    "algorithm": "mpc", "preview": args.preview},
           "repeats": args.repeats, "machine": machine_description(), "runs": runs,
           "command": "python benchmarks/worker_page_faults.py --repeats "
                      f"{args.repeats}"}
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "worker_page_faults.json").write_text(json.dumps(doc, indent=1))
    (args.output_dir / "worker_page_faults.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0


def _cell(runs: list[dict[str, Any]], key: str, fmt: str) -> str:
    v = np.array([r[key] for r in runs], float)
    return f"{np.median(v):{fmt}} ({v.min():{fmt}}-{v.max():{fmt}})"


def markdown(doc: dict[str, Any]) -> str:
    """The table: median (min-max) of each quantity per row."""
    c = doc["case"]
    lines = ["# One run in a plain process and in Dask workers: page faults and CPU time", "",
             f"`{doc['command']}`: {c['algorithm']} ({c['preview']}) on {c['platform']} / "
             f"{c['scenario']}, {doc['repeats']} interleaved repetitions after one discarded "
             "run per process; the thread that ran the case.", "",
             "| process | MALLOC_TRIM_THRESHOLD_ | minor page faults | user s | system s "
             "| wall s |", "|:--|:--|--:|--:|--:|--:|"]
    for row, rs in doc["runs"].items():
        lines.append(f"| {row} | {rs[0]['trim'] or 'unset'} | {_cell(rs, 'minflt', '.0f')} | "
                     f"{_cell(rs, 'user_s', '.2f')} | {_cell(rs, 'sys_s', '.2f')} | "
                     f"{_cell(rs, 'wall_s', '.2f')} |")
    lines += ["", machine_markdown(doc["machine"]),
              f"- load average at the end: {os.getloadavg()[0]:.2f}", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
