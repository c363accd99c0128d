"""CPU cost of the MPC's admissibility check with the legs' test against the check without it,
interleaved in one process on the same moves.

Records every ``(move, state)`` that :meth:`MotionSafety.admissible` sees in a default run
(``--platform``, default hexapod; Reid & Nahon, 100 Hz, preview ``hold``; the first ``--steps``
samples of a scenario), then replays them through two checks alternately, ``--rounds`` times:
this tree's :class:`~mpc_cueing.cueing.mpc.safety.MotionSafety` and the one of git revision
``--base`` (loaded from ``git show``). Prints the CPU time per call of each (median over the
rounds), their difference, the run's median step CPU time and the difference as a share of it,
whether the two decide alike, and how many moves the legs' test's later tiers (the forward
difference, the Jacobian, the layer) had to decide.

Usage::

    python benchmarks/leg_check_cost.py --base c11243e --scenario city --steps 2000
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc import leg_acceleration as la
from mpc_cueing.cueing.mpc import safety as new_safety
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

ROOT = Path(__file__).resolve().parents[1]


def _old_module(rev: str) -> types.ModuleType:
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:mpc_cueing/cueing/mpc/safety.py"],
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType("mpc_cueing.cueing.mpc._safety_base")
    mod.__package__ = "mpc_cueing.cueing.mpc"
    exec(compile(src, "safety_base.py", "exec"), mod.__dict__)  # noqa: S102 - the repo's own code
    return mod


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="c11243e")
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=15)
    a = ap.parse_args(argv)
    platform, perception = load_platform(a.platform), get_perception("reid-nahon")
    traj = make_scenario(a.scenario, 0.01).slice(0, a.steps)
    alg = MPCCueing(platform, 0.01, perception)
    calls: list[tuple] = []
    inner = alg.safety.admissible

    def rec(cmd, state):
        calls.append((cmd, state))
        return inner(cmd, state)

    alg.safety.admissible = rec  # type: ignore[method-assign]
    cpu: list[int] = []
    step = alg.step

    def timed(*args):
        c = time.thread_time_ns()
        out = step(*args)
        cpu.append(time.thread_time_ns() - c)
        return out

    alg.step = timed  # type: ignore[method-assign]
    simulate(alg, platform, traj, perception, preview="hold")
    old = _old_module(a.base)
    dofs = alg.model.dofs
    w = alg.safety._omega_w / (2 * np.pi)
    checks = {"base": old.MotionSafety(platform, 0.01, dofs, w),
              "this": new_safety.MotionSafety(platform, 0.01, dofs, w)}
    # how far each move got in this tree's legs' test (tiers: the float bound, the legs'
    # speeds by a forward difference, the move's Jacobian, the layer)
    tiers = {"difference": 0, "jacobian": 0, "layer": 0}
    fine_at = la.LegMotionBound.surely_fine_at
    fine = la.LegMotionBound.surely_fine
    s = checks["this"]
    for cmd, state in calls:
        b = s._legs
        s._check(cmd, state)
        if b is None or s._chord is None or b.jacobian is not None:
            continue
        v1, al = cmd.velocity.tolist(), cmd.acceleration.tolist()
        T = b.stop_time(v1)
        if fine(b, al, v1, T, s._chord):
            continue
        tiers["difference"] += 1
        l1 = platform.inverse_kinematics(cmd.pose)
        ahead = float(np.abs(platform.inverse_kinematics(cmd.pose + b.EPS * cmd.velocity)
                             - l1).max())
        if fine(b, al, v1, T, s._chord, ahead):
            continue
        tiers["jacobian"] += 1
        if not fine_at(b, np.asarray(platform.jacobian(cmd.pose)), cmd.acceleration,
                       state.velocity, cmd.velocity):
            tiers["layer"] += 1
    agree = sum(checks["base"].admissible(c, st) == checks["this"].admissible(c, st)
                for c, st in calls)
    per: dict[str, list[float]] = {"base": [], "this": []}
    for _ in range(a.rounds):
        for name in ("base", "this") if _ % 2 == 0 else ("this", "base"):
            chk = checks[name].admissible
            c0 = time.thread_time_ns()
            for cmd, state in calls:
                chk(cmd, state)
            per[name].append((time.thread_time_ns() - c0) / len(calls) / 1e3)
    mb, mt = float(np.median(per["base"])), float(np.median(per["this"]))
    step_us = float(np.median(cpu)) / 1e3
    print(f"{a.scenario}, {len(calls)} moves, decisions agree on {agree}; legs' test reached "
          f"the forward difference on {tiers['difference']}, the Jacobian on "
          f"{tiers['jacobian']}, the layer on {tiers['layer']}")
    print(f"admissible CPU per call (median of {a.rounds} rounds): base {mb:.2f} us, "
          f"this {mt:.2f} us, difference {mt - mb:+.2f} us")
    print(f"median step CPU {step_us:.1f} us: the difference is {100 * (mt - mb) / step_us:+.2f} % "
          f"of it (rounds base {np.min(per['base']):.2f}..{np.max(per['base']):.2f}, "
          f"this {np.min(per['this']):.2f}..{np.max(per['this']):.2f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
