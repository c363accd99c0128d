"""The score floor of a platform: the offline design with its regularisation off.

The benchmark's score is the RMS perceived error in perceived thresholds over the six
channels, ``sqrt(mean_c (rms_c / thr_c)^2)``; the MPC's perceived-error cost with its default
weights (one per threshold on every channel) is the same quadratic summed over the samples.
:func:`mpc_cueing.cueing.mpc.solve_offline` minimises that cost over the whole run, the
future known, inside the workspace, actuator and speed limits; with its regularisation
(position, velocity, effort, jerk and terminal weights) set to almost nothing and no
constraint margin it minimises the score itself over every motion of the linearised model
that stays inside the limits. No controller, real-time or not, scores below that design by
more than the model's linearisation error, so a score target below it cannot be met on the
platform.

Rows per scenario: the tuned classical (the ratio's reference), the offline design as the
benchmark runs it (``mpc-offline``, the MPC's default regularisation) and the floor design
(regularisation 1e-6, jerk 1e-8, constraint margin 0), each as a ratio to the classical;
and their geometric means over the scenarios.

Run (writes ``benchmarks/results/score_floor.md`` and ``.json``)::

    PYTHONPATH=. python benchmarks/score_floor.py --platforms rail-yaw-2dof --write

``--interval 0.01`` designs at the control step instead of the benchmark's 0.02 s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.cases import Case, Variant
from mpc_cueing.bench.report import markdown_table, write_json, write_text
from mpc_cueing.bench.runner import load_trajectory, run_case
from mpc_cueing.cueing.mpc import solve_offline
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

SCENARIOS = ("brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road")
OUT = Path(__file__).resolve().parent / "results"
#: The MPC's regularisation almost off and the whole workspace: the offline design then
#: minimises the score.
NO_REGULARISATION: dict[str, Any] = {"weights": {
    "position": 1e-6, "velocity": 1e-6, "acceleration": 1e-6, "jerk": 1e-8,
    "terminal_position": 1e-6, "terminal_velocity": 1e-6}, "constraints": {"margin": 0.0}}


def floor_score(platform_name: str, scenario: str, interval: float) -> tuple[float, int]:
    """The floor design's score on one scenario and its violations.

    Parameters
    ----------
    platform_name : str
        A preset or a platform file.
    scenario : str
        A built-in scenario.
    interval : float
        The design's input interval, s.

    Returns
    -------
    (float, int)
        Score (perceived thresholds) and the run's violations.
    """
    platform = load_platform(platform_name)
    perception = get_perception("reid-nahon")
    traj = load_trajectory(scenario, 0.01, None, None, None)
    # no tuned table applies to the offline design (the benchmark runs it on its defaults)
    plan = solve_offline(platform, perception, traj, NO_REGULARISATION, interval=interval)
    res = simulate(plan, platform, traj, perception, progress=False)
    return float(res.metrics()["score"]), len(res.violations)


def platform_rows(platform_name: str, scenarios: list[str], interval: float
                  ) -> dict[str, Any]:
    """The three scores per scenario and their ratios to the classical."""
    per: dict[str, dict[str, float]] = {}
    for s in scenarios:
        t0 = time.perf_counter()
        got = {}
        for label, variant in (("classical", Variant("classical")),
                               ("mpc-offline", Variant("mpc-offline"))):
            r = run_case(Case(platform=platform_name, variant=variant, scenario=s))
            if r.status != "ok":
                raise RuntimeError(f"{platform_name} {label} {s}: {r.status} {r.reason}")
            got[label] = float(r.metrics["score"])
        got["floor"], viol = floor_score(platform_name, s, interval)
        got["floor_violations"] = viol
        per[s] = got
        print(f"{platform_name} {s}: classical {got['classical']:.4f}, mpc-offline "
              f"{got['mpc-offline'] / got['classical']:.4f}x, floor "
              f"{got['floor'] / got['classical']:.4f}x ({time.perf_counter() - t0:.0f} s)",
              file=sys.stderr, flush=True)

    def gmean(key: str) -> float:
        return float(np.exp(np.mean([np.log(per[s][key] / per[s]["classical"])
                                     for s in scenarios])))

    return {"per_scenario": per, "mpc_offline_ratio": gmean("mpc-offline"),
            "floor_ratio": gmean("floor"),
            "violations": int(sum(per[s]["floor_violations"] for s in scenarios))}


def markdown(doc: dict[str, Any], command: str) -> str:
    """The written table."""
    out = ["# Score floor: the offline design with its regularisation off\n",
           f"`{command}`. `mpc-offline`: the benchmark's design (0.02 s intervals, the MPC's "
           "regularisation); `floor`: the design with its regularisation and constraint margin "
           f"off, intervals of {doc['interval']} s. Ratios to the tuned classical on the same "
           "scenario; the last row is the geometric mean.\n"]
    for p, rows in doc["platforms"].items():
        per = rows["per_scenario"]
        table = [[s, f"{per[s]['classical']:.4f}",
                  f"{per[s]['mpc-offline'] / per[s]['classical']:.4f}x",
                  f"{per[s]['floor'] / per[s]['classical']:.4f}x"] for s in per]
        table.append(["geometric mean", "", f"{rows['mpc_offline_ratio']:.4f}x",
                      f"{rows['floor_ratio']:.4f}x"])
        out.append(f"## {p} (floor violations: {rows['violations']})\n")
        out.append(markdown_table(["scenario", "classical score", "mpc-offline", "floor"],
                                  table))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", default="rail-yaw-2dof")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--interval", type=float, default=0.02)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--output-dir", type=Path, default=OUT)
    a = ap.parse_args(argv)
    scenarios = a.scenarios.split(",")
    doc = {"interval": a.interval, "scenarios": scenarios,
           "platforms": {p: platform_rows(p, scenarios, a.interval)
                         for p in a.platforms.split(",")}}
    command = "python benchmarks/score_floor.py " + " ".join(argv or sys.argv[1:])
    text = markdown(doc, command.strip())
    print(text)
    if a.write:
        a.output_dir.mkdir(parents=True, exist_ok=True)
        write_text(a.output_dir / "score_floor.md", text)
        write_json(a.output_dir / "score_floor.json", doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
