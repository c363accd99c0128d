"""Predictor table: the MPC's score with each way of filling its preview, per platform.

Modes: ``hold``, ``decay`` (today's real-time predictors), ``vehicle`` (the vehicle model run
forward with the driver's inputs held, :mod:`mpc_cueing.prediction.vehicle`), ``lap`` (the lap
memory, :mod:`mpc_cueing.prediction.lap`; on the multi-lap scenario only) and ``oracle`` (the
true future). For each scenario the fraction of the hold -> oracle gap a mode closes,
``(hold - mode) / (hold - oracle)``; on ``laps`` also the score of the laps after the first
against the oracle's over the same samples. The cost of one vehicle-model prediction per
control step (median CPU time) is measured on the side. Figures: predicted against actual
reference (f_y) at a few instants of each scenario.

Run (writes ``benchmarks/results/predictors.md`` and ``.json`` and the figures)::

    PYTHONPATH=. python benchmarks/predictors.py --platforms hexapod

``--max-duration S`` cuts every scenario to its first S seconds (the lap columns then need a
lap inside them). ``--output-dir`` writes elsewhere than ``benchmarks/results``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mpc_cueing.cueing import make_algorithm
from mpc_cueing.harness import Previewer, simulate
from mpc_cueing.metrics import score
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

SCENARIOS = ("lane-change", "slalom", "step-steer", "laps")
MODES = ("hold", "decay", "vehicle", "lap", "oracle")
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", default="hexapod")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--max-duration", type=float, default=None)
    ap.add_argument("--output-dir", default=str(OUT))
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    perc = get_perception("reid-nahon")
    rows: list[dict] = []
    lines = ["# Predictors: MPC score (Reid & Nahon) per preview mode", "",
             "Command: `PYTHONPATH=. python benchmarks/predictors.py "
             f"--platforms {args.platforms}`", ""]
    for pname in args.platforms.split(","):
        plat = load_platform(pname)
        lines += [f"## {pname}", "", "| scenario | " + " | ".join(args.modes.split(","))
                  + " | vehicle gap closed | lap gap closed | laps 2+ lap / oracle |",
                  "|---" * (len(args.modes.split(",")) + 4) + "|"]
        for sc in args.scenarios.split(","):
            tr = make_scenario(sc)
            if args.max_duration:
                tr = tr.slice(0, int(round(args.max_duration / tr.dt)) + 1)
            res: dict[str, float] = {}
            later: dict[str, float] = {}
            for mode in args.modes.split(","):
                if mode == "lap" and tr.lap_distance is None:
                    continue
                alg = make_algorithm("mpc", plat, tr.dt, perc)
                r = simulate(alg, plat, tr, perc, preview=mode, progress=False)
                res[mode] = r.score
                row = {"platform": pname, "scenario": sc, "mode": mode, "score": r.score,
                       "violations": len(r.violations), "clamps": len(r.clamps)}
                if tr.lap_distance is not None:
                    mask = _after_first_lap(tr)
                    if mask.any():
                        thr = r.perception.perceived_thresholds
                        later[mode] = score(r.perceived_reference[mask],
                                            r.perceived_simulated[mask], thr)
                        row["score_after_first_lap"] = later[mode]
                rows.append(row)
                print(row, flush=True)

            ratio = (f"{later['lap'] / later['oracle']:.2f}"
                     if "lap" in later and "oracle" in later else "-")
            lines.append(f"| {sc} | " + " | ".join(
                f"{res[m]:.3f}" if m in res else "-" for m in args.modes.split(","))
                + f" | {_gap(res, 'vehicle')} | {_gap(res, 'lap')} | {ratio} |")
            if not args.no_figures:
                figure(tr, alg.preview_samples, sc, out / f"predictors_{sc}.png")
        lines.append("")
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
