"""CPU time of the MPC's step in one plain run, for comparing two versions of the code.

Runs the default ``mpc`` (hexapod, Reid & Nahon, 100 Hz, preview ``hold``) in the harness on
the first ``--steps`` samples of a scenario and prints one JSON line: the median, p99,
p99.9, max and count over 5 ms of each step's CPU time (``time.thread_time_ns`` around
``MPCCueing.step``: less disturbed by other processes than wall time), the harness's wall
time of the step, the QP's (update, solve and answer check) wall time, the CPU time of the
harness's safety layer (``Platform.project``, which the MPC's own check also calls when it
rejects a move: those calls are inside the step's time too) and the run's score.
Compare two trees by alternating runs::

    for i in 1 2 3; do
        PYTHONPATH=/path/to/before python benchmarks/step_speed.py
        PYTHONPATH=/path/to/after python benchmarks/step_speed.py
    done
    python benchmarks/step_speed.py --params '{"solver": {"daqp": {"soft_slacks": true}}}'
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario


def _cpu_timed(fn, sink: list[int]):
    """``fn`` wrapped so that each call's thread CPU time (ns) is appended to ``sink``."""
    def timed(*args):
        c = time.thread_time_ns()
        out = fn(*args)
        sink.append(time.thread_time_ns() - c)
        return out
    return timed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--steps", type=int, default=2000, help="samples from the start")
    ap.add_argument("--params", default="{}", help="MPC parameters as JSON")
    a = ap.parse_args(argv)
    platform, perception = load_platform("hexapod"), get_perception("reid-nahon")
    traj = make_scenario(a.scenario, 0.01).slice(0, a.steps)
    alg = MPCCueing(platform, 0.01, perception, json.loads(a.params))
    cpu: list[int] = []
    alg.step = _cpu_timed(alg.step, cpu)  # type: ignore[method-assign]
    # the harness's safety layer on the same run (its CPU time per call)
    proj: list[int] = []
    project = platform.project
    platform.project = _cpu_timed(project, proj)  # type: ignore[method-assign]
    r = simulate(alg, platform, traj, perception, preview="hold")
    platform.project = project  # type: ignore[method-assign]
    ms = np.array(cpu) / 1e6
    pj = np.array(proj) / 1e6
    print(json.dumps({"steps": int(ms.size), "cpu_ms_median": float(np.median(ms)),
                      "cpu_ms_p99": float(np.percentile(ms, 99)),
                      "cpu_ms_p999": float(np.percentile(ms, 99.9)),
                      "cpu_ms_max": float(ms.max()),
                      "cpu_steps_over_5ms": int((ms > 5.0).sum()),
                      "wall_ms_median": float(np.median(r.solve_ms)),
                      "qp_ms_median": float(np.median(alg._log.solve_ms)),
                      "project_cpu_ms_median": float(np.median(pj)),
                      "project_cpu_ms_mean": float(pj.mean()),
                      "score": r.score}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
