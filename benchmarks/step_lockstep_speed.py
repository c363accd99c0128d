"""CPU time of the MPC step of two versions of the code, step by step on the same inputs.

Two runs of ``benchmarks/step_speed.py`` minutes apart see different loads; this script puts
both versions in one process and times them in lockstep. The current tree's ``mpc`` (hexapod,
Reid & Nahon, 100 Hz, preview ``hold``) runs in the harness on a scenario and every input of
its ``step`` (sample, preview window, achieved state) is recorded; then a fresh controller of
each version is fed the same recorded inputs, step after step, alternating which of the two
goes first, each step timed in CPU time (``time.thread_time_ns``). The older version is
imported from a copy of its package renamed ``mpc_cueing_before`` (made in a temporary
folder from ``--before``, e.g. a ``git archive`` of the older commit). Prints the median, p99,
p99.9, max and count over 5 ms of both, the ratio of the medians, and the largest difference
of the two versions' first moves on the same inputs over the acceleration limit.

Usage::

    mkdir -p /tmp/before && git archive OLD_COMMIT mpc_cueing | tar -x -C /tmp/before
    python benchmarks/step_lockstep_speed.py --before /tmp/before [--steps 12001]
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

ALIAS = "mpc_cueing_before"


def _import_before(root: Path, tmp: Path) -> Any:
    """The package under ``root/mpc_cueing`` imported as :data:`ALIAS` (a renamed copy)."""
    src = root / "mpc_cueing"
    if not (src / "__init__.py").is_file():
        raise SystemExit(f"--before: {src} is not a package (expected mpc_cueing/__init__.py)")
    dst = tmp / ALIAS
    shutil.copytree(src, dst)
    pattern = re.compile(r"\bmpc_cueing\b")
    for path in dst.rglob("*.py"):
        text = path.read_text()
        if "mpc_cueing" in text:
            path.write_text(pattern.sub(ALIAS, text))
    sys.path.insert(0, str(tmp))
    return importlib.import_module(ALIAS)


def _stats(ns: np.ndarray) -> dict[str, float]:
    ms = ns / 1e6
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "p99.9": float(np.percentile(ms, 99.9)), "max": float(ms.max()),
            "over_5ms": int((ms > 5.0).sum())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="folder holding the older mpc_cueing")
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--steps", type=int, default=12001, help="samples from the start")
    ap.add_argument("--params", default="{}", help="MPC parameters as JSON")
    a = ap.parse_args(argv)
    params = json.loads(a.params)
    with tempfile.TemporaryDirectory() as tmp:
        _import_before(Path(a.before), Path(tmp))
        before_mpc = importlib.import_module(f"{ALIAS}.cueing.mpc")
        before_pl = importlib.import_module(f"{ALIAS}.platforms")
        before_per = importlib.import_module(f"{ALIAS}.perception")
        before_sig = importlib.import_module(f"{ALIAS}.signals")
        before_base = importlib.import_module(f"{ALIAS}.platforms.base")
        platform, perception = load_platform("hexapod"), get_perception("reid-nahon")
        traj = make_scenario(a.scenario, 0.01).slice(0, a.steps)
        rec: list[tuple[Any, Any, Any]] = []
        recorder = MPCCueing(platform, 0.01, perception, params)
        step = recorder.step

        def recording(sample, preview, state):
            rec.append((sample, None if preview is None else np.array(preview), state.copy()))
            return step(sample, preview, state)

        recorder.step = recording  # type: ignore[method-assign]
        simulate(recorder, platform, traj, perception, preview="hold")
        old = before_mpc.MPCCueing(before_pl.load_platform("hexapod"), 0.01,
                                   before_per.get_perception("reid-nahon"), params)
        new = MPCCueing(platform, 0.01, perception, params)

        def old_inputs(sample, state):
            return (before_sig.Sample(sample.k, sample.t, sample.f, sample.omega, sample.extras),
                    before_base.PlatformState(state.pose, state.velocity, state.acceleration,
                                              state.lengths))

        s0, _, st0 = rec[0]
        old.reset(*old_inputs(s0, st0))
        new.reset(s0, st0)
        clock = time.thread_time_ns
        t_old, t_new = np.zeros(len(rec)), np.zeros(len(rec))
        amax = platform.limits.acceleration
        worst = 0.0
        for k, (sample, preview, state) in enumerate(rec):
            so, sto = old_inputs(sample, state)
            for who in ((1, 0) if k % 2 else (0, 1)):
                c = clock()
                if who:
                    cmd_old = old.step(so, preview, sto)
                    t_old[k] = clock() - c
                else:
                    cmd_new = new.step(sample, preview, state)
                    t_new[k] = clock() - c
            worst = max(worst, float(np.max(np.abs(cmd_old.acceleration - cmd_new.acceleration)
                                            / amax)))
    out = {"scenario": a.scenario, "steps": len(rec), "params": params,
           "before_cpu_ms": _stats(t_old), "after_cpu_ms": _stats(t_new),
           "median_ratio": float(np.median(t_new) / np.median(t_old)),
           "first_move_difference": worst}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
