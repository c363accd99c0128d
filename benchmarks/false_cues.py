"""The MPC's false-cue hinge (``false_cue.weight``) against the tuned classical washout, in real
time (``--preview hold``): score ratio, above-threshold false cues (all channels, roll and pitch
rate), perceived roll- and pitch-rate RMS errors, and the QP's step time with and without the
hinge.

Usage::

    PYTHONPATH=. python benchmarks/false_cues.py [--platform hexapod] [--weights 0,10,30]
        [--scenarios brake,lane-change,...] [--max-duration S] [--write]

``--write`` writes ``benchmarks/results/false_cues.md`` and ``.json`` (the lead's run); without
it the tables go to stdout only. Step times are per-step QP wall times (median and p99 over
the run) on whatever else the machine is doing: compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.runner import load_trajectory
from mpc_cueing.cueing.registry import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.metrics import compute_metrics
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

SCENARIOS = ("brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road")
RAD2DEG = 180.0 / math.pi


def run(platform: str, scenario: str, weight: float | None, max_duration: float | None
        ) -> dict[str, Any]:
    """One run: the tuned classical (``weight`` None) or the MPC with that hinge weight."""
    plat = load_platform(platform)
    perc = get_perception("reid-nahon")
    traj = load_trajectory(scenario, 0.01, max_duration=max_duration)
    if weight is None:
        alg = make_algorithm("classical", plat, traj.dt, perc)
    else:
        alg = make_algorithm("mpc", plat, traj.dt, perc, {"false_cue": {"weight": weight}})
    m = compute_metrics(simulate(alg, plat, traj, perc, preview="hold"))
    ch = m["channels"]
    d = m.get("diagnostics") or {}
    return {"score": m["score"], "false_cues": m["false_cues_total"],
            "false_cues_roll": ch["omega_x"]["false_cues"],
            "false_cues_pitch": ch["omega_y"]["false_cues"],
            "roll_rms_deg_s": ch["omega_x"]["rms_error"] * RAD2DEG,
            "pitch_rms_deg_s": ch["omega_y"]["rms_error"] * RAD2DEG,
            "violations": m["violations"], "clamps": m["clamps"],
            "qp_ms_median": d.get("qp_ms", {}).get("median"),
            "qp_ms_p99": d.get("qp_ms", {}).get("p99"), "fallbacks": d.get("fallbacks", 0)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--weights", default="0,10,30")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--max-duration", type=float, default=None)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    weights = [float(w) for w in a.weights.split(",")]
    rows: dict[str, dict[str, Any]] = {}
    for sc in a.scenarios.split(","):
        rows.setdefault("classical", {})[sc] = run(a.platform, sc, None, a.max_duration)
        for w in weights:
            rows.setdefault(f"mpc hold, false_cue.weight = {w:g}", {})[sc] = run(
                a.platform, sc, w, a.max_duration)
        print(f"{sc} done", file=sys.stderr, flush=True)
    base = rows["classical"]
    lines = [f"# False-cue hinge on {a.platform} (hold, Reid & Nahon)\n",
             "| row | ratio (geo. mean) [worst] | false cues all / roll / pitch | roll / pitch "
             "RMS (deg/s) | violations / clamps | QP ms median / p99 (max over scenarios) |",
             "|:--|--:|--:|--:|--:|--:|"]
    for label, per in rows.items():
        ratios = [per[s]["score"] / base[s]["score"] for s in per]
        geo = float(np.exp(np.mean(np.log(ratios))))
        tot = {k: sum(per[s][k] for s in per) for k in ("false_cues", "false_cues_roll",
                                                          "false_cues_pitch", "violations",
                                                          "clamps")}
        rr = np.mean([per[s]["roll_rms_deg_s"] for s in per])
        pr = np.mean([per[s]["pitch_rms_deg_s"] for s in per])
        med = [per[s]["qp_ms_median"] for s in per if per[s]["qp_ms_median"] is not None]
        p99 = [per[s]["qp_ms_p99"] for s in per if per[s]["qp_ms_p99"] is not None]
        ms = f"{max(med):.2f} / {max(p99):.2f}" if med else "—"
        lines.append(f"| {label} | {geo:.3f}x [{max(ratios):.3f}x] | {tot['false_cues']} / "
                     f"{tot['false_cues_roll']} / {tot['false_cues_pitch']} | {rr:.2f} / "
                     f"{pr:.2f} | {tot['violations']} / {tot['clamps']} | {ms} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.write:
        out = Path(__file__).parent / "results"
        out.mkdir(exist_ok=True)
        (out / "false_cues.md").write_text(text)
        (out / "false_cues.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
