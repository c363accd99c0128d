"""How the perception model's hold moves the benchmark's scores.

Runs the quick suite's scenarios (brake, lane-change, city, with the quick suite's windows) on
the hexapod with the classical washout and the MPC (preview ``hold``), Reid & Nahon
perception, 100 Hz (``--dt``), for pairs ``MPC:HARNESS`` of hold orders: the MPC's prediction
model is built with the first, the harness perceives both the vehicle and the simulator with
the second (0 zero-order hold, the former discretisation; 1 first-order; 3 cubic, the default). The
classical washout does not use the perception model, so only the harness's hold matters to it.

Usage::

    python benchmarks/perception_hold.py                     # pairs 0:0 0:3 1:1 3:3
    python benchmarks/perception_hold.py --pairs 0:0 3:3 --json out.json
    python benchmarks/perception_hold.py --pairs none:none   # a tree without ``hold``

Prints one row per (scenario, algorithm, pair): the score (RMS perceived error in perceived
thresholds, :func:`mpc_cueing.metrics.score`) and its ratio to the ``0:0`` run when there is
one.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

SCENARIOS = {"brake": (60.0, 95.0), "lane-change": None, "city": (0.0, 45.0)}
ALGORITHMS = ("classical", "mpc")


def _perception(hold: str) -> Any:
    from mpc_cueing.perception import get_perception

    if hold == "none":
        return get_perception("reid-nahon")
    return get_perception("reid-nahon", hold=int(hold))


def run(pairs: list[tuple[str, str]], platform_name: str = "hexapod",
        dt: float = 0.01) -> list[dict[str, Any]]:
    """One record per (scenario, algorithm, pair): score, per-channel RMS errors in
    thresholds, perceived thresholds, wall time."""
    from mpc_cueing.bench.runner import load_trajectory
    from mpc_cueing.cueing import make_algorithm
    from mpc_cueing.harness import simulate
    from mpc_cueing.platforms import load_platform

    out = []
    for scenario, window in SCENARIOS.items():
        traj = load_trajectory(scenario, dt, None, None, window)
        for alg_name in ALGORITHMS:
            done: dict[str, dict[str, Any]] = {}
            for mpc_hold, harness_hold in pairs:
                if alg_name == "classical" and harness_hold in done:
                    continue  # the classical washout has no prediction model
                platform = load_platform(platform_name)
                harness_p = _perception(harness_hold)
                model_p = _perception(mpc_hold)
                t0 = time.perf_counter()
                # the MPC's first block (0.01 s by default) must be a whole number of steps
                params = {"first_block": dt} if alg_name == "mpc" and dt > 0.01 else {}
                alg = make_algorithm(alg_name, platform, dt, model_p, parameters=params)
                res = simulate(alg, platform, traj, harness_p, preview="hold", progress=False)
                m = res.metrics()
                rec = {"scenario": scenario, "algorithm": alg_name,
                       "pair": f"{mpc_hold}:{harness_hold}" if alg_name == "mpc"
                       else f"-:{harness_hold}",
                       "score": m["score"],
                       "rms_error_thresholds": {c: v["rms_error_thresholds"]
                                                for c, v in m["channels"].items()},
                       "perceived_thresholds": [float(x) for x in
                                                harness_p.perceived_thresholds],
                       "clamps": m["clamps"], "wall_s": time.perf_counter() - t0}
                done[harness_hold] = rec
                out.append(rec)
                print(f"{scenario:12s} {alg_name:10s} {rec['pair']:10s} "
                      f"score {rec['score']:.4f}  ({rec['wall_s']:.0f} s)", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", nargs="+", default=["0:0", "0:3", "1:1", "3:3"],
                    help="MPC_HOLD:HARNESS_HOLD pairs (0, 1, 2, 3 or none)")
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--dt", type=float, default=0.01, help="control step, s")
    ap.add_argument("--json", help="write the records to this file")
    args = ap.parse_args(argv)
    pairs = [tuple(p.split(":")) for p in args.pairs]
    recs = run(pairs, args.platform, args.dt)  # type: ignore[arg-type]
    base = {(r["scenario"], r["algorithm"]): r["score"] for r in recs
            if r["pair"] in ("0:0", "-:0")}
    print("\n| scenario | algorithm | MPC:harness hold | score | / ZOH |")
    print("|---|---|---|---|---|")
    for r in recs:
        b = base.get((r["scenario"], r["algorithm"]))
        ratio = f"{r['score'] / b:.4f}" if b else "—"
        print(f"| {r['scenario']} | {r['algorithm']} | {r['pair']} | {r['score']:.4f} | "
              f"{ratio} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(recs, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
