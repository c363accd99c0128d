"""``python -m mpc_cueing.cli.ship``: regenerate the shipped tuned tables
(:func:`mpc_cueing.tuning.ship.ship_tables`), or re-score them (``--rescore``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from ..sweeps import Engine
from ..tuning import TRAINING_SCENARIOS
from ..tuning.ship import SHIP_PLATFORMS, rescore, ship_tables, tuned_folder

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Tune and write one table per platform, or re-score the tables.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``); see :mod:`mpc_cueing.tuning.ship`.

    Returns
    -------
    int
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m mpc_cueing.cli.ship")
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
    p.add_argument("--local-xtol", type=float, default=1e-3,
                   help="Powell line-search tolerance on the search axes (log axes: decades)")
    p.add_argument("--search", metavar="KEY,KEY,...",
                   help="search only these keys of the space (dotted, or prefixes ending in "
                        "'.'), in this order; the rest stay at the start's values")
    p.add_argument("--out", default=str(tuned_folder()))
    p.add_argument("--warm", metavar="FOLDER",
                   help="add the tables in FOLDER (a previous run) to the initial population")
    p.add_argument("--starts", metavar="FILE.json",
                   help="a JSON list of partial parameter tables added to every platform's "
                        "initial population (designed candidates)")
    p.add_argument("--start-offsets", metavar="F,F,...",
                   help="fractions where the feasibility-only runs start (empty: none; "
                        "default the tuner's)")
    p.add_argument("--bounds", metavar="KEY=LOW:HIGH,...",
                   help="narrower ranges of searched keys, SI (e.g. 'hold.perceived[4]=1:10')")
    p.add_argument("--rescore", action="store_true",
                   help="only re-score the existing tables with the current code")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.rescore:
        for line in rescore(out, args.algorithm):
            print(line)
        return 0
    names = [s.strip() for s in args.platforms.split(",") if s.strip()]
    starts = []
    if args.starts:
        starts = json.loads(Path(args.starts).read_text())
        if not isinstance(starts, list) or not all(isinstance(s, dict) for s in starts):
            raise SystemExit(f"--starts {args.starts}: expected a JSON list of parameter "
                             "tables")
    offsets = None
    if args.start_offsets is not None:
        offsets = [float(f) for f in args.start_offsets.split(",") if f.strip()]
    ranges = {}
    for item in (args.bounds or "").split(","):
        if not item.strip():
            continue
        key, _, rng = item.partition("=")
        lo, _, hi = rng.partition(":")
        try:
            ranges[key.strip()] = (float(lo), float(hi))
        except ValueError:
            raise SystemExit(f"--bounds {item!r}: expected KEY=LOW:HIGH (numbers, SI)") from None
    with Engine(workers=args.workers, scheduler=args.scheduler) as engine:
        ship_tables(args.algorithm, names, args.scenarios.split(","), out,
                    maxiter=args.maxiter, popsize=args.popsize, seed=args.seed,
                    duration=args.duration, local_maxfev=args.local,
                    warm=Path(args.warm) if args.warm else None,
                    engine=engine if engine.distributed else None, starts=starts,
                    start_offsets=offsets, local_xtol=args.local_xtol,
                    search=[k.strip() for k in args.search.split(",") if k.strip()]
                    if args.search else None, ranges=ranges or None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
