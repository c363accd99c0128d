"""The achieved motion's consistency and the scores, old harness against new, on the hexapod.

For each algorithm (classical, the papers' controllers that run on the hexapod, the MPC with
the ``hold`` preview) and each scenario of the quick suite's kind (brake, lane-change, city,
slalom, bumpy-road; the brake and city windows of the quick suite), on the hexapod with Reid &
Nahon perception (each algorithm's own), this measures in each source tree:

* the inconsistency of the achieved motion for roll / pitch / yaw: the rms over the run of
  ``d(velocity)/dt - acceleration``, by central differences (``numpy.gradient``) and by the
  step's own backward difference ``(v_k - v_{k-1}) / dt - a_k`` (zero, to rounding, for one
  constant acceleration per step);
* the score the harness reports, and the score of the pose history: the same metrics with
  the simulated head motion recomputed from the poses alone (the head's world position by
  central differences), i.e. of the motion the platform performed.

The old tree runs in a subprocess with its own ``PYTHONPATH`` (``--old``: a source tree of the
previous harness, e.g. ``git archive 7444bcf | tar -x -C /tmp/old``). Writes
``benchmarks/results/motion_consistency.md`` and ``.json``.

    python benchmarks/motion_consistency.py --old /tmp/old
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "motion_consistency"
ALGORITHMS = ["classical", "bss-tilt-003", "rpz-washout-001", "human-centred-000", "mpc"]
SCENARIOS = ["brake", "lane-change", "city", "slalom", "bumpy-road"]
WINDOWS = {"brake": (60.0, 95.0), "city": (0.0, 45.0)}


def _pose_history_head(platform, poses: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Specific force and angular velocity at the head (N, 3 each) from the poses alone."""
    from mpc_cueing.constants import G
    from mpc_cueing.kinematics import rotation_matrix

    rot = rotation_matrix(poses[:, 3:])
    head = platform.origin_position(poses) + np.einsum("nij,j->ni", rot, platform.head_position)
    acc = np.gradient(np.gradient(head, dt, axis=0), dt, axis=0)
    f = np.einsum("nji,nj->ni", rot, acc + np.array([0.0, 0.0, G]))
    drot = np.gradient(rot, dt, axis=0)
    w = np.einsum("nji,njk->nik", rot, drot)
    omega = np.column_stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]])
    return f, omega


def worker(out: Path) -> None:
    """Run every case in the tree on ``sys.path`` and write the JSON rows."""
    import mpc_cueing
    from mpc_cueing.cueing.registry import make_algorithm
    from mpc_cueing.harness import simulate
    from mpc_cueing.metrics import compute_metrics
    from mpc_cueing.platforms import load_platform
    from mpc_cueing.signals import Trajectory
    from mpc_cueing.vehicle import make_scenario

    plat = load_platform("hexapod")
    rows = []
    for scen in SCENARIOS:
        traj = make_scenario(scen, dt=0.01)
        if scen in WINDOWS:
            lo, hi = WINDOWS[scen]
            traj = traj.slice(int(round(lo / 0.01)), int(round(hi / 0.01)))
        for name in ALGORITHMS:
            alg = make_algorithm(name, plat, 0.01)
            res = simulate(alg, plat, traj, preview="hold")
            dt = res.dt
            v, a = res.velocity, res.acceleration
            central = np.sqrt(np.mean((np.gradient(v, dt, axis=0) - a) ** 2, axis=0))
            back = np.diff(np.vstack([np.zeros((1, 6)), v]), axis=0) / dt - a
            backward = np.sqrt(np.mean(back ** 2, axis=0))
            f, omega = _pose_history_head(plat, res.pose, dt)
            sim = np.hstack([f, omega])
            sim_traj = Trajectory(res.t, f, omega, name="poses", allow_large=True)
            redo = dataclasses.replace(res, simulated=sim,
                                       perceived_simulated=res.perception.perceive(sim_traj),
                                       _metrics=None)
            rows.append({"scenario": scen, "algorithm": name, "score": res.score,
                         "score_of_poses": float(compute_metrics(redo)["score"]),
                         "rms_acc": np.sqrt(np.mean(a ** 2, axis=0))[3:].tolist(),
                         "central": central[3:].tolist(), "backward": backward[3:].tolist(),
                         "clamps": len(res.clamps), "violations": len(res.violations)})
            print(f"{mpc_cueing.__file__}: {scen} {name} {res.score:.4f}", file=sys.stderr,
                  flush=True)
    out.write_text(json.dumps(rows, indent=1))


def _run(tree: Path, out: Path) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, __file__, "--worker", str(out)], env=env, check=True,
                   cwd=str(tree))
    return json.loads(out.read_text())


def _fmt3(x: list[float]) -> str:
    return " / ".join(f"{v:.2g}" if abs(v) >= 1e-3 else ("0" if v < 1e-9 else f"{v:.0e}")
                      for v in x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", type=Path, help="source tree of the previous harness")
    ap.add_argument("--new", type=Path, default=HERE.parent, help="source tree (default: this)")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--from-json", type=Path, nargs=2, metavar=("OLD", "NEW"),
                    help="tabulate two workers' JSON files instead of running")
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return 0
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        old, new = (json.loads(p.read_text()) for p in args.from_json)
        for p, rows in zip(("old", "new"), (old, new), strict=True):
            RESULTS.with_name(f"motion_consistency_{p}.json").write_text(
                json.dumps(rows, indent=1))
    else:
        if args.old is None:
            ap.error("--old PATH is required (a source tree of the previous harness)")
        old = _run(args.old.resolve(), RESULTS.with_name("motion_consistency_old.json"))
        new = _run(args.new.resolve(), RESULTS.with_name("motion_consistency_new.json"))
    key = {(r["scenario"], r["algorithm"]): r for r in old}
    lines = ["# Achieved-motion consistency and scores, old harness vs new (hexapod)", "",
             "`python benchmarks/motion_consistency.py --old OLD_TREE`; preview `hold`, "
             "dt = 0.01 s, brake 60-95 s, city 0-45 s, the other scenarios whole. "
             "Inconsistency: rms of d(velocity)/dt - acceleration over the run for roll / "
             "pitch / yaw, rad/s^2, by central differences (np.gradient) and by the step's "
             "backward difference. *score of poses*: the same metrics with the head motion "
             "recomputed from the pose history alone.", "",
             "| scenario | algorithm | rms acc | old: central | old: backward | new: central "
             "| new: backward | old score | old score of poses | new score | "
             "new score of poses | new / old |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in new:
        o = key[(r["scenario"], r["algorithm"])]
        lines.append(
            f"| {r['scenario']} | {r['algorithm']} | {_fmt3(o['rms_acc'])} | "
            f"{_fmt3(o['central'])} | {_fmt3(o['backward'])} | {_fmt3(r['central'])} | "
            f"{_fmt3(r['backward'])} | {o['score']:.4f} | {o['score_of_poses']:.4f} | "
            f"{r['score']:.4f} | {r['score_of_poses']:.4f} | {r['score'] / o['score']:.3f} |")
    lines += ["", "Clamps and violations (new harness): " + ", ".join(
        f"{r['scenario']}/{r['algorithm']} {r['clamps']}/{r['violations']}" for r in new), ""]
    RESULTS.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
