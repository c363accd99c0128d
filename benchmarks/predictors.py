"""Predictor table: the MPC's score with each way of filling its preview, per platform.

Modes: ``hold``, ``decay`` (today's real-time predictors), ``vehicle`` (the vehicle model run
forward with the driver's inputs held, :mod:`mpc_cueing.prediction.vehicle`), ``lap`` (the lap
memory, :mod:`mpc_cueing.prediction.lap`; on the multi-lap scenario only), ``oracle`` (the
true future) and ``offline`` (the whole run optimised at once: the floor), with the tuned
classical washout as the baseline; each MPC row runs with the platform's shipped MPC table, as
the fidelity benchmark does. Above-threshold false cues (all channels, and roll and pitch
rate) beside each score. For each scenario the fraction of the hold -> oracle gap a mode closes,
``(hold - mode) / (hold - oracle)``; on ``laps`` also the score of the laps after the first
against the oracle's over the same samples. The cost of one vehicle-model prediction per
control step (median CPU time) is measured on the side. Figures: predicted against actual
reference (f_y) at a few instants of each scenario.

Run (writes ``benchmarks/results/predictors.md`` and ``.json`` and the figures)::

    PYTHONPATH=. python benchmarks/predictors.py --platforms hexapod --workers 2

``--max-duration S`` cuts every scenario to its first S seconds (the lap columns then need a
lap inside them). ``--output-dir`` writes elsewhere than ``benchmarks/results``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mpc_cueing.bench.cases import Case, Variant
from mpc_cueing.bench.runner import run_cases, simulate_case
from mpc_cueing.cueing import make_algorithm
from mpc_cueing.harness import Previewer
from mpc_cueing.metrics import score
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

SCENARIOS = ("lane-change", "slalom", "step-steer", "laps")
MODES = ("hold", "decay", "vehicle", "lap", "oracle", "offline", "classical")


def _trajectory(scenario: str, max_duration: float | None):
    tr = make_scenario(scenario)
    if max_duration:
        tr = tr.slice(0, int(round(max_duration / tr.dt)) + 1)
    return tr


def run_mode(job: tuple[str, str, str, float | None]) -> dict:
    """One row: ``(platform, scenario, mode, max_duration)`` run as the benchmark runs it."""
    pname, sc, mode, max_duration = job
    tr = _trajectory(sc, max_duration)
    variant = (Variant("classical") if mode == "classical" else
               Variant("mpc-offline") if mode == "offline" else Variant("mpc", mode))
    case = Case(pname, variant, sc, keep_trace=False)
    t0 = time.process_time()
    r, _ = simulate_case(case, trajectory=tr)
    m = r.metrics()
    ch = m["channels"]
    row = {"platform": pname, "scenario": sc, "mode": mode, "score": r.score,
           "violations": len(r.violations), "clamps": len(r.clamps),
           "false_cues": int(m["false_cues_total"]),
           "false_cues_omega_x": int(ch["omega_x"]["false_cues"]),
           "false_cues_omega_y": int(ch["omega_y"]["false_cues"]),
           "cpu_s": time.process_time() - t0}
    if tr.lap_distance is not None:
        mask = _after_first_lap(tr)
        if mask.any():
            thr = r.perception.perceived_thresholds
            row["score_after_first_lap"] = score(r.perceived_reference[mask],
                                                 r.perceived_simulated[mask], thr)
    return row
OUT = Path(__file__).resolve().parent / "results"


def _after_first_lap(tr) -> np.ndarray:
    ld = tr.lap_distance
    drops = np.flatnonzero(np.diff(ld) < -0.5 * float(np.max(ld))) + 1
    mask = np.zeros(tr.n, bool)
    if drops.size:
        mask[drops[0]:] = True
    return mask


def _gap(res: dict[str, float], m: str) -> str:
    """The fraction of the hold -> oracle gap mode ``m`` closes."""
    if m not in res or "hold" not in res or "oracle" not in res:
        return "-"
    return f"{(res['hold'] - res[m]) / (res['hold'] - res['oracle']):.2f}"


def prediction_cost(tr, n: int, steps: int = 300) -> float:
    """Median CPU time of one vehicle-model window, ms."""
    pv = Previewer("vehicle", tr, n)
    times = []
    for k in range(min(steps, tr.n)):
        s = tr.sample(k)
        t0 = time.process_time()
        pv.window(k, s)
        times.append(time.process_time() - t0)
    return float(np.median(times) * 1e3)


def figure(tr, n: int, name: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pv = Previewer("lap" if tr.lap_distance is not None else "vehicle", tr, n)
    picks = set(np.linspace(n, tr.n - n - 1, 4).astype(int))
    fig, axes = plt.subplots(len(picks), 1, figsize=(7, 2.2 * len(picks)), sharex=False)
    i = 0
    for k in range(tr.n - n):
        w = pv.window(k, tr.sample(k))
        if k in picks:
            ax = axes[i]
            t = tr.t[k:k + n]
            ax.plot(t, tr.reference[k:k + n, 1], "k", label="actual f_y")
            ax.plot(t, w[:, 1], "C1", label=f"predicted ({pv.effective})")
            ax.axhline(tr.reference[k, 1], color="C0", ls=":", label="hold")
            ax.set_ylabel("f_y, m/s^2")
            i += 1
    axes[0].legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("t, s")
    fig.suptitle(f"{name}: predicted against actual reference")
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)


def _cell(r: dict | None) -> str:
    if r is None:
        return "-"
    return (f"{r['score']:.3f} ({r['false_cues']} / {r['false_cues_omega_x']} / "
            f"{r['false_cues_omega_y']})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", default="hexapod")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--max-duration", type=float, default=None)
    ap.add_argument("--workers", type=int, default=1, help="local Dask workers (1: serial)")
    ap.add_argument("--output-dir", default=str(OUT))
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    perc = get_perception("reid-nahon")
    modes = args.modes.split(",")
    platforms = args.platforms.split(",")
    scenarios = args.scenarios.split(",")
    jobs = [(p, sc, m, args.max_duration) for p in platforms for sc in scenarios for m in modes
            if not (m == "lap" and _trajectory(sc, args.max_duration).lap_distance is None)]
    rows = run_cases(jobs, jobs=args.workers, desc="predictors", worker=run_mode,
                     cost=lambda j: _trajectory(j[1], j[3]).duration
                     * (8.0 if j[2] == "offline" else 1.0 if j[2] == "classical" else 4.0))
    found = {(r["platform"], r["scenario"], r["mode"]): r for r in rows}
    lines = ["# Predictors: MPC score (Reid & Nahon) per preview mode", "",
             "Command: `PYTHONPATH=. python benchmarks/predictors.py "
             + " ".join(argv if argv is not None else sys.argv[1:]) + "`", "",
             "Score (perceived error, thresholds; lower is better) and above-threshold false "
             "cues `all / roll rate / pitch rate` per preview mode. The MPC runs with the "
             "platform's shipped MPC table. *gap closed*: `(hold - mode) / (hold - oracle)`; "
             "*laps 2+*: the score over the laps after the first, lap memory over oracle.", ""]
    for pname in platforms:
        lines += [f"## {pname}", "", "| scenario | " + " | ".join(modes)
                  + " | vehicle gap closed | lap gap closed | laps 2+ lap / oracle |",
                  "|:--" + "|--:" * (len(modes) + 3) + "|"]
        for sc in scenarios:
            res = {m: found[(pname, sc, m)]["score"] for m in modes
                   if (pname, sc, m) in found}
            later = {m: found[(pname, sc, m)]["score_after_first_lap"] for m in modes
                     if "score_after_first_lap" in found.get((pname, sc, m), {})}
            ratio = (f"{later['lap'] / later['oracle']:.2f}"
                     if "lap" in later and "oracle" in later else "-")
            lines.append(f"| {sc} | " + " | ".join(_cell(found.get((pname, sc, m)))
                                                   for m in modes)
                         + f" | {_gap(res, 'vehicle')} | {_gap(res, 'lap')} | {ratio} |")
        bad = [r for r in rows if r["platform"] == pname and (r["violations"] or r["clamps"])]
        lines += ["", f"Violations / clamps: {len(bad)} runs with any"
                  + (": " + ", ".join(f"{r['scenario']} {r['mode']} {r['violations']} / "
                                      f"{r['clamps']}" for r in bad) if bad else "") + ".", ""]
    if not args.no_figures:
        n = make_algorithm("mpc", load_platform(platforms[0]), 0.01, perc).preview_samples
        for sc in scenarios:
            figure(_trajectory(sc, args.max_duration), n, sc, out / f"predictors_{sc}.png")
    n = make_algorithm("mpc", load_platform("hexapod"), 0.01, perc).preview_samples
    cost = prediction_cost(make_scenario("lane-change"), n)
    lines += [f"Vehicle-model window: median {cost:.2f} ms CPU per control step "
              f"({n} rows).", ""]
    (out / "predictors.md").write_text("\n".join(lines) + "\n")
    (out / "predictors.json").write_text(json.dumps({"rows": rows, "vehicle_window_ms": cost},
                                                    indent=2) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
