"""CPU time of the harness's safety layer (``Platform.project``) of two versions of the code,
call by call on the same inputs, and whether their results are the same.

The current tree's harness runs the ``mpc`` (preview ``hold``) and the tuned ``classical`` on
``city`` and the ``mpc`` (``oracle``) on ``slalom``, and a walk of large random commands (pose
twice the limits, velocity five times, acceleration twenty times, a quarter pose-only) goes
through the layer one state at a time; every ``project`` call's command and state is recorded.
Then each recorded call is made on both versions' platforms, alternating which goes first,
each timed in CPU time (``time.thread_time_ns``). The older version is imported from a
renamed copy of its package (:func:`step_lockstep_speed._import_before`). Prints, per platform,
the calls, the largest difference of the two results' pose, velocity and acceleration, the
calls whose clamp lists differ, and the median, mean, p99, p99.9 and max of both versions.

Usage::

    mkdir -p /tmp/before && git archive OLD_COMMIT mpc_cueing | tar -x -C /tmp/before
    python benchmarks/pyspeed2.py --before /tmp/before [--steps 1500] [--platform hexapod]
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.cueing import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.types import PlatformCommand, PlatformState
from mpc_cueing.vehicle import make_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from step_lockstep_speed import ALIAS, _import_before, _stats  # noqa: E402

#: (algorithm, scenario, preview) of the recorded harness runs
RUNS = (("mpc", "city", "hold"), ("classical", "city", "oracle"), ("mpc", "slalom", "oracle"))


def _same_clamps(a: list[Any], b: list[Any]) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if (x.target, x.quantity) != (y.target, y.quantity):
            return False
        for f in ("requested", "applied", "limit"):
            u, v = getattr(x, f), getattr(y, f)
            if not (u == v or (math.isnan(u) and math.isnan(v))
                    or abs(u - v) <= 1e-12 * (1.0 + abs(u))):
                return False
    return True


def record(platform: Any, steps: int, seed: int = 1) -> list[tuple[Any, Any, float]]:
    """Every ``project`` call (command, state, dt) of the runs and of the random walk."""
    calls: list[tuple[Any, Any, float]] = []
    inner = platform.project

    def rec(cmd: Any, state: Any, dt: float) -> Any:
        calls.append((cmd, state.copy(), dt))
        return inner(cmd, state, dt)

    platform.project = rec
    perc = get_perception("reid-nahon")
    try:
        for alg, sc, preview in RUNS:
            traj = make_scenario(sc, 0.01).slice(0, steps)
            simulate(make_algorithm(alg, platform, 0.01, perc), platform, traj, perc,
                     preview=preview, progress=False)
        rng = np.random.default_rng(seed)
        lim, mask = platform.limits, platform.dof_mask
        span = np.where(np.isfinite(lim.position).all(axis=1),
                        np.max(np.abs(lim.position), axis=1), 1.0) * mask
        vspan = np.where(np.isfinite(lim.velocity), lim.velocity, 1.0) * mask
        aspan = np.where(np.isfinite(lim.acceleration), lim.acceleration, 5.0) * mask
        state = platform.neutral_state()
        cmd = PlatformCommand(np.zeros(6), np.zeros(6), np.zeros(6))
        for _ in range(steps):
            if rng.random() < 0.2:
                kind = rng.random()
                cmd = PlatformCommand(rng.uniform(-2, 2, 6) * span,
                                      None if kind < 0.25 else rng.uniform(-5, 5, 6) * vspan,
                                      None if kind < 0.4 else rng.uniform(-20, 20, 6) * aspan)
            safe, _ = rec(cmd, state, 0.01)
            state = PlatformState(safe.pose, safe.velocity, safe.acceleration,
                                  platform.inverse_kinematics(safe.pose))
    finally:
        platform.project = inner
    return calls


def compare(new: Any, old: Any, calls: list[tuple[Any, Any, float]]) -> dict[str, Any]:
    """Both versions on every call, alternating the order: CPU times and differences."""
    clock = time.thread_time_ns
    t_new, t_old = np.zeros(len(calls)), np.zeros(len(calls))
    worst, differ = 0.0, 0
    for k, (cmd, state, dt) in enumerate(calls):
        for who in ((1, 0) if k % 2 else (0, 1)):
            c = clock()
            if who:
                r_old = old.project(cmd, state, dt)
                t_old[k] = clock() - c
            else:
                r_new = new.project(cmd, state, dt)
                t_new[k] = clock() - c
        for a, b in ((r_new[0].pose, r_old[0].pose), (r_new[0].velocity, r_old[0].velocity),
                     (r_new[0].acceleration, r_old[0].acceleration)):
            worst = max(worst, float(np.max(np.abs(np.asarray(a) - np.asarray(b)))))
        differ += not _same_clamps(r_new[1], r_old[1])
    return {"calls": len(calls), "largest_difference": worst, "clamp_lists_differing": differ,
            "before_cpu_ms": _stats(t_old)
            | {"mean": float(t_old.mean() / 1e6)},
            "after_cpu_ms": _stats(t_new) | {"mean": float(t_new.mean() / 1e6)},
            "median_ratio": float(np.median(t_old) / np.median(t_new)),
            "mean_ratio": float(t_old.mean() / t_new.mean())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="folder holding the older mpc_cueing")
    ap.add_argument("--steps", type=int, default=1500, help="samples of each run and walk")
    ap.add_argument("--platform", action="append", help="platform preset (repeatable; "
                    "default hexapod)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        _import_before(Path(a.before), Path(tmp))
        before_pl = importlib.import_module(f"{ALIAS}.platforms")
        for name in a.platform or ["hexapod"]:
            new = load_platform(name)
            calls = record(new, a.steps)
            out = {"platform": name} | compare(new, before_pl.load_platform(name), calls)
            print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
