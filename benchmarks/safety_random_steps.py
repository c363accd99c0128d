"""Random steps through the safety layer: zero limit violations, per platform.

Drives many independent copies of each shipped platform through large random commands (poses
up to twice the position limits, velocities up to five times and accelerations up to twenty
times their limits, held for a few steps, some pinned at a corner of the range; see
:func:`mpc_cueing.platforms.safety.random_steps`) and counts every limit the achieved motion
exceeds: DOF positions, velocities and accelerations, actuator lengths, speeds and
accelerations (:meth:`Platform.check`). Writes ``benchmarks/results/safety_random_steps.md``.

    python benchmarks/safety_random_steps.py            # 10^6 steps per platform
    python benchmarks/safety_random_steps.py --steps 10000 --seed 3
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mpc_cueing import __version__
from mpc_cueing.platforms import load_platform, platform_names
from mpc_cueing.platforms.safety import random_steps

RESULTS = Path(__file__).resolve().parent / "results" / "safety_random_steps.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="steps per platform")
    ap.add_argument("--walks", type=int, default=2000, help="independent copies per platform")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--platforms", nargs="*", default=None)
    ap.add_argument("--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    names = args.platforms or platform_names()
    per_walk = max(1, args.steps // args.walks)
    rows = []
    for i, name in enumerate(names):
        t0 = time.perf_counter()
        r = random_steps(load_platform(name), args.walks, per_walk, seed=args.seed + i)
        secs = time.perf_counter() - t0
        binding = ", ".join(f"{k} {v}" for k, v in sorted(r["binding"].items())) or "-"
        rows.append(f"| {name} | {r['steps']} | {r['clamped']} | {binding} | "
                    f"{r['violations']} | {r['worst']:.3g} |")
        print(rows[-1], f"({secs:.0f} s)", flush=True)
    text = "\n".join([
        "# Safety layer: random steps",
        "",
        f"mpc_cueing {__version__}; `python benchmarks/safety_random_steps.py --steps "
        f"{args.steps} --walks {args.walks} --seed {args.seed}`. Each platform: "
        f"{args.walks} independent walks of {per_walk} steps from neutral at rest, "
        "dt = 0.01 s, large random commands held for about five steps (see "
        "`mpc_cueing.platforms.safety.random_steps`). *clamped*: steps whose acceleration "
        "the limits changed; *binding*: what stopped the box-clipped request; *violations*: "
        "samples with any limit exceeded (DOF position, velocity, acceleration; actuator "
        "length, speed, acceleration), by `Platform.check`; *worst*: the largest "
        "|value| / limit among them.",
        "",
        "| platform | steps | clamped | binding | violations | worst |",
        "|---|---|---|---|---|---|",
        *rows, ""])
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
