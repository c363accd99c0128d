"""Behaviour identity check of the MPC controller across a refactoring.

Runs :class:`~mpc_cueing.cueing.mpc.MPCCueing` over short windows of three scenarios on the
``hexapod`` and ``rpz-3dof`` platforms (Reid & Nahon perception, 100 Hz), in the ``oracle``
and ``hold`` preview modes, on the DAQP and the OSQP backend, plus ``vehicle-4post`` with its
shipped MPC table, and saves every step's commanded acceleration, the run's score and the
controller's counters (fallbacks, statuses, ...) to an ``.npz`` file. With ``--compare FILE``
it loads a saved run and prints, per run and overall, the largest difference of the
commanded accelerations in units of each DOF's acceleration limit, and of the scores.

The solve time budget is switched off (``solver.max_time_ms = 0``) in every run: a budget
makes the result depend on the machine's load, and this check is about the arithmetic.

Usage::

    python benchmarks/mpc_identity.py --save before.npz
    python benchmarks/mpc_identity.py --compare before.npz [--save after.npz]
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

DT = 0.01
#: scenario -> (first sample, number of samples) of its window
WINDOWS = {"brake": (100, 350), "lane-change": (150, 350), "slalom": (200, 350)}
#: backend label -> parameters over the defaults
BACKENDS = {"daqp": {}, "osqp": {"solver": {"backend": "osqp"}}}
MODES = ("oracle", "hold")
#: counters of ``diagnostics()`` that must match too
COUNTERS = ("solves", "hold_solves", "hold_predictions", "fallback_shifted_plan",
            "fallback_washout", "projected_moves", "yaw_relinearisations", "certified",
            "second_stages", "solver_failures", "solver_exceptions", "rejected_answers",
            "time_limit_hits")


def _runs() -> list[tuple[str, str, str, str, dict[str, Any]]]:
    """(label, platform, scenario, preview mode, parameters) of every run."""
    out = []
    for plat in ("hexapod", "rpz-3dof"):
        for sc in WINDOWS:
            for be, params in BACKENDS.items():
                for mode in MODES:
                    out.append((f"{plat}/{sc}/{be}/{mode}", plat, sc, mode, params))
    for mode in MODES:
        out.append((f"vehicle-4post/bumpy-road/daqp/{mode}", "vehicle-4post", "bumpy-road",
                    mode, {}))
    return out


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def run_all(verbose: bool = True) -> dict[str, np.ndarray]:
    """Run every case; returns the arrays to save (``<label>:acc``, ``<label>:score``, ...)."""
    perc = get_perception("reid-nahon")
    data: dict[str, np.ndarray] = {}
    for label, plat_name, sc, mode, params in _runs():
        plat = load_platform(plat_name)
        traj = make_scenario(sc, DT)
        lo, n = WINDOWS.get(sc, (100, 350))
        traj = traj.slice(lo, min(traj.n, lo + n))
        alg = MPCCueing(plat, DT, perc, _merge(params, {"solver": {"max_time_ms": 0.0}}))
        accs: list[np.ndarray] = []
        inner = alg.step

        def step(sample: Any, preview: Any, state: Any, inner: Any = inner,
                 accs: list[np.ndarray] = accs) -> Any:
            cmd = inner(sample, preview, state)
            accs.append(np.array(cmd.acceleration, float))
            return cmd

        alg.step = step  # type: ignore[method-assign]
        res = simulate(alg, plat, traj, perc, preview=mode, progress=False)
        d = alg.diagnostics()
        data[f"{label}:acc"] = np.array(accs)
        data[f"{label}:amax"] = np.array(plat.limits.acceleration, float)
        data[f"{label}:score"] = np.array(res.score)
        data[f"{label}:counters"] = np.array([d[c] for c in COUNTERS], float)
        if verbose:
            print(f"{label}: score {res.score:.6g}, "
                  + ", ".join(f"{c} {d[c]}" for c in COUNTERS if d[c]), flush=True)
    return data


def compare(new: dict[str, np.ndarray], old_path: str) -> float:
    """Print the differences against the saved run ``old_path``; returns the largest
    commanded-acceleration difference in units of the acceleration limit."""
    old = np.load(old_path)
    worst = 0.0
    worst_score = 0.0
    labels = sorted({k.split(":")[0] for k in new})
    for label in labels:
        a, b = new[f"{label}:acc"], old[f"{label}:acc"]
        if a.shape != b.shape:
            print(f"{label}: shape {a.shape} != {b.shape}")
            worst = float("inf")
            continue
        amax = new[f"{label}:amax"]
        scale = np.where(np.isfinite(amax) & (amax > 0), amax, 1.0)
        da = float(np.max(np.abs(a - b) / scale, initial=0.0))
        ds = abs(float(new[f"{label}:score"]) - float(old[f"{label}:score"]))
        dc = np.flatnonzero(new[f"{label}:counters"] != old[f"{label}:counters"])
        worst, worst_score = max(worst, da), max(worst_score, ds)
        extra = (" counters differ: " + ", ".join(COUNTERS[i] for i in dc)) if dc.size else ""
        print(f"{label}: max |da|/a_max {da:.3g}, |dscore| {ds:.3g}{extra}")
    print(f"largest difference: {worst:.3g} of a_max; score {worst_score:.3g}")
    return worst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", help="write this run to this .npz file")
    ap.add_argument("--compare", help="compare this run with a saved .npz file")
    args = ap.parse_args(argv)
    data = run_all()
    if args.save:
        np.savez(args.save, **data)
    if args.compare:
        return 0 if compare(data, args.compare) <= 1e-9 else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
