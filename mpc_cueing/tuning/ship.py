"""Regenerate the shipped tuned tables ``mpc_cueing/tuned/<platform>-<algorithm>.json``.

    python -m mpc_cueing.tuning.ship [--algorithm classical|mpc] [--platforms hexapod,rpz-3dof]
                                     [--maxiter 25] [--popsize 20] [--seed 0]
                                     [--workers N | --scheduler ADDRESS]

Runs :func:`mpc_cueing.tuning.tune_algorithm` for the algorithm (default the classical washout;
``--algorithm mpc`` tunes the MPC's cost weights, :data:`~mpc_cueing.tuning.PARAMETER_SPACES`)
on each platform over
:data:`~mpc_cueing.tuning.TRAINING_SCENARIOS` (full length, dt = 0.01 s, Reid & Nahon
perception, all channel weights 1, zero violations and zero clamps), and writes the export
document with the tuning record (seed, budget, wall time, start and default scores) into the
package's ``tuned`` folder. The same command with the same seed gives the same files, whatever
the engine (serial, ``--workers N`` local Dask processes, or a cluster at ``--scheduler``).

The classical washout reads its table itself (:func:`~mpc_cueing.cueing.classical.
classical_defaults`); the benchmark merges an MPC table's searched weights over the MPC's
defaults (:func:`mpc_cueing.bench.runner.tuned_overrides`). One MPC evaluation is a few
closed-loop MPC runs of about a minute each: a useful MPC tuning is hours of CPU, a job for a
cluster.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from . import TRAINING_SCENARIOS, tune_algorithm

#: Platforms the classical washout is tuned for (every shipped preset it applies to; the
#: ideal 6-DOF platform has no limits to tune against).
SHIP_PLATFORMS: tuple[str, ...] = ("hexapod", "hexapod-scale", "rpz-3dof", "rail-yaw-2dof",
                                   "vehicle-4post")


def tuned_folder() -> Path:
    """The package's ``tuned`` folder (in the source tree of an editable install)."""
    return Path(__file__).resolve().parent.parent / "tuned"


def rescore(folder: Path, algorithm: str = "classical") -> list[str]:
    """Re-score the shipped tables of an algorithm with the current code, in place.

    Every table is run through the harness again and its ``score``, ``scores`` and
    feasibility record (the parameters are kept) and the preset's fingerprint
    (:func:`~mpc_cueing.cueing.base.platform_fingerprint`: the table applies to platforms of
    that geometry and limits) are rewritten, so that ``--config`` round trips stay exact
    after a change of the algorithm or the platforms.

    Parameters
    ----------
    folder : Path
        Folder of the tables (``<platform>-<algorithm>.json``).
    algorithm : str
        Registry name of the algorithm whose tables are re-scored.

    Returns
    -------
    list of str
        One summary line per table (old and new score, feasibility).
    """
    from ..cueing.base import platform_fingerprint
    from ..export import load_document, write_document
    from ..perception import get_perception
    from ..platforms import load_platform
    from . import ACTIVE_THRESHOLD, Evaluator, load_scenarios

    lines = []
    for path in sorted(folder.glob(f"*-{algorithm}.json")):
        doc = load_document(path)
        plat = load_platform(doc["platform"])
        trajs, labels = load_scenarios(doc["scenarios"], float(doc["dt"]))
        ev = Evaluator(algorithm, plat, trajs, get_perception(doc["perception"]), fast=False)
        e = ev.evaluate(doc["parameters"], full=True)
        old = doc["score"]
        # the table stays valid for the preset as it is now: rescoring it is the check
        doc["platform_fingerprint"] = platform_fingerprint(plat)
        doc["score"], doc["scores"] = e.score, e.scores
        t = doc.setdefault("tuning", {})
        t.update(feasible=e.feasible, violations=e.violations, clamps=e.clamps,
                 peak_use=e.peak_use,
                 active_limits=sorted(k for k, v in e.peak_use.items()
                                      if v >= ACTIVE_THRESHOLD))
        write_document(doc, path)
        lines.append(f"{path.name}: score {old:.4f} -> {e.score:.4f}, feasible {e.feasible}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m mpc_cueing.tuning.ship``: tune and write one table per platform.

    A platform with no feasible parameters gets no table (said on stderr).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``); see the module docstring.

    Returns
    -------
    int
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m mpc_cueing.tuning.ship")
    p.add_argument("--algorithm", default="classical")
    p.add_argument("--platforms", default=",".join(SHIP_PLATFORMS))
    p.add_argument("--scenarios", default=",".join(TRAINING_SCENARIOS))
    p.add_argument("--maxiter", type=int, default=25)
    p.add_argument("--popsize", type=int, default=20)
    p.add_argument("--workers", type=int, default=1,
                   help="local Dask worker processes (default 1: serial)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask cluster's scheduler")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float)
    p.add_argument("--local", type=int, default=0, help="Powell refinement evaluations")
    p.add_argument("--out", default=str(tuned_folder()))
    p.add_argument("--warm", metavar="FOLDER",
                   help="add the tables in FOLDER (a previous run) to the initial population")
    p.add_argument("--rescore", action="store_true",
                   help="only re-score the existing tables with the current code")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.rescore:
        for line in rescore(out, args.algorithm):
            print(line)
        return 0
    from ..sweeps import Engine

    with Engine(workers=args.workers, scheduler=args.scheduler) as engine:
        return _ship(args, out, engine if engine.distributed else None)


def _ship(args: argparse.Namespace, out: Path, engine: object) -> int:
    """Tune and write each platform's table (see :func:`main`)."""
    from ..export import write_document

    for name in [s.strip() for s in args.platforms.split(",") if s.strip()]:
        warm, warm_doc = [], None
        if args.warm:
            from ..export import load_document

            wp = Path(args.warm) / f"{name}-{args.algorithm}.json"
            if wp.is_file():
                warm_doc = load_document(wp)
                warm.append(warm_doc["parameters"])
        res = tune_algorithm(args.algorithm, name, args.scenarios.split(","),
                             duration=args.duration, seed=args.seed, maxiter=args.maxiter,
                             popsize=args.popsize, progress=False, engine=engine,
                             extra_starts=warm, local_maxfev=args.local)
        print(res.summary(), flush=True)
        if not res.feasible:
            print(f"{name}: no feasible parameters; not written", file=sys.stderr)
            continue
        doc = res.to_document()
        if warm_doc is not None:
            prev = warm_doc.get("tuning", {})
            doc["tuning"]["warm_start"] = {
                "note": "an earlier run of this command, in the initial population",
                "score": warm_doc["score"], "nfev": prev.get("nfev"),
                "wall_time_s": prev.get("wall_time_s"),
                "itself_warm_started": prev.get("warm_start") is not None}
        path = write_document(doc, out / f"{name}-{args.algorithm}.json")
        print(f"wrote {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
