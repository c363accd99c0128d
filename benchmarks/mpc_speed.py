"""MPC speed and accuracy benchmark (issue 7's targets).

For each scenario, on a platform and perception model (default: the full-size ``hexapod`` and
``reid-nahon``, 100 Hz, the MPC's default 3 s horizon):

* the classical washout (``make_algorithm``: the tuned parameters of mpc_cueing/tuned/ when
  there are some for the platform) as the baseline: score and step time;
* the MPC in ``hold`` and ``oracle`` preview modes with the default parameters, the same
  with the previous defaults (``PREVIOUS_DEFAULTS``: the before rows), with the PIQP rescue
  of the solves OSQP stops short on (``RESCUE``) and in ``hold`` with the
  controller's own decay predictor (``HOLD_PREDICTOR``; ``--runs`` selects the rows): score and
  the ratios to the classical,
  perceived specific-force RMS ratios, violations and clamps, fallbacks, solver statuses and
  iterations;
* per-step time (the harness's wall time of ``step``, and the CPU time of the step measured
  with ``time.thread_time``) of one plain run: median, p99, p99.9, max, the steps over 5 ms
  and 10 ms, and the ratio to the classical's step time (the noise floor, same process);
* first-move accuracy: every ``--check-every`` steps the same QP is solved by PIQP at a tight
  tolerance, and the error of the first acceleration is reported as a fraction of each
  DOF's acceleration limit (median, p99, max), over the solves the controller may apply
  (solved, or solved to the inaccurate tolerance: a capped solve falls back instead);
* the offline design (:func:`mpc_cueing.cueing.mpc.solve_offline`) replayed in the harness:
  the receding-horizon ``oracle`` score relative to it.

Writes ``mpc_speed.md`` and ``mpc_speed.json`` to ``--output-dir`` (default
``benchmarks/results``). Usage::

    python benchmarks/mpc_speed.py [--scenarios brake,lane-change,city] [--quick] [--runs ...]
    python benchmarks/mpc_speed.py --merge a/mpc_speed.json,b/mpc_speed.json

(two processes over disjoint scenario lists, then ``--merge``: the library in half the time on
a 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import os
import platform as pyplatform
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.first_move import FirstMoveCheck
from mpc_cueing.cueing.mpc import MPCCueing, solve_offline
from mpc_cueing.cueing.registry import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.vehicle import make_scenario

#: Hold mode with the controller's own predictor: the current deviation decaying over 0.5 s
#: (it needs only the current sample, like ``hold``).
HOLD_PREDICTOR = {"predictor": {"kind": "decay", "decay_time": 0.5}}
#: The earlier problem structure (a 2 s horizon of 12 blocks from 0.1 s, an OSQP cap of 160
#: iterations), with the current solver and hold weights: the "previous" rows.
PREVIOUS_DEFAULTS = {"horizon": 2.0, "n_blocks": 12, "first_block": 0.1,
                     "solver": {"osqp": {"max_iter": 160}}}
#: The PIQP rescue of the solves OSQP stops short on (``solver.rescue``): the rescue rows.
RESCUE = {"solver": {"backend": "osqp", "rescue": "piqp"}}
#: The OSQP backend (finished by DAQP from its active set): the osqp rows.
OSQP = {"solver": {"backend": "osqp"}}
#: label -> (preview mode, parameters, harness options)
RUNS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "hold": ("hold", {}, {}),
    "oracle": ("oracle", {}, {}),
    "hold-previous": ("hold", PREVIOUS_DEFAULTS, {}),
    "oracle-previous": ("oracle", PREVIOUS_DEFAULTS, {}),
    "hold-osqp": ("hold", OSQP, {}),
    "oracle-osqp": ("oracle", OSQP, {}),
    "hold-rescue": ("hold", RESCUE, {}),
    "oracle-rescue": ("oracle", RESCUE, {}),
    "hold-predictor": ("hold", HOLD_PREDICTOR, {}),
}
#: The rows whose first moves are checked against the exact solution.
CHECKED = ("hold", "oracle", "hold-osqp", "oracle-osqp", "hold-rescue", "oracle-rescue")


class _Timed:
    """Wraps an algorithm's ``step`` to record its CPU time (thread time), ms."""

    def __init__(self, alg: Any) -> None:
        self.alg = alg
        self.cpu_ms: list[float] = []
        self._step = alg.step

        def step(sample: Any, preview: Any, state: Any) -> Any:
            c0 = time.thread_time()
            out = self._step(sample, preview, state)
            self.cpu_ms.append((time.thread_time() - c0) * 1e3)
            return out

        alg.step = step


def _stats(x: Any) -> dict[str, float]:
    """Per-step times (ms) of one plain run: median, p99, p99.9, max and the counts of steps
    over 5 ms and 10 ms."""
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "p99.9": float("nan"),
                "max": float("nan"), "over_5ms": 0, "over_10ms": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "p99.9": float(np.percentile(a, 99.9)), "max": float(a.max()),
            "over_5ms": int(np.count_nonzero(a > 5.0)),
            "over_10ms": int(np.count_nonzero(a > 10.0))}


def run(scenarios: list[str], platform_name: str, perception_name: str, check_every: int,
        offline_interval: float, quick: bool,
        labels: list[str] | None = None) -> dict[str, Any]:
    plat = load_platform(platform_name)
    perc = get_perception(perception_name)
    dt = 0.01
    machine = {"cpus": os.cpu_count(), "python": pyplatform.python_version(),
               "load_average_start": os.getloadavg()}
    out: dict[str, Any] = {"platform": platform_name, "perception": perception_name, "dt": dt,
                           "machine": machine, "scenarios": {}}
    for sc in scenarios:
        traj = make_scenario(sc, dt)
        if quick:
            traj = traj.slice(0, min(traj.n, 1500))
        row: dict[str, Any] = {"samples": traj.n}
        cl_alg = make_algorithm("classical", plat, dt, perc)
        tc = _Timed(cl_alg)
        cl = simulate(cl_alg, plat, traj, perc)
        mc = cl.metrics()
        row["classical"] = {"score": mc["score"], "violations": mc["violations"],
                            "step_ms": _stats(cl.solve_ms), "step_cpu_ms": _stats(tc.cpu_ms),
                            "f_rms": [mc["channels"][c]["rms_error"]
                                      for c in ("f_x", "f_y", "f_z")]}
        cl_med = max(mc["solve_ms"]["median"], 1e-6)
        for label in labels or list(RUNS):
            mode, params, options = RUNS[label]
            alg = MPCCueing(plat, dt, perc, params)
            check = FirstMoveCheck(alg, check_every) if label in CHECKED else None
            tm = _Timed(alg)
            res = simulate(alg, plat, traj, perc, preview=mode, **options)
            m = res.metrics()
            d = m["diagnostics"]
            if check is not None:
                # the step times without the reference solves (one solve per step)
                wall = np.asarray(res.solve_ms, float) - np.asarray(check.wall_ms, float)
                m["solve_ms"] = _stats(wall)
                tm.cpu_ms = list(np.asarray(tm.cpu_ms, float) - np.asarray(check.cpu_ms, float))
            else:
                m["solve_ms"] = _stats(res.solve_ms)
            f_rms = [m["channels"][c]["rms_error"] for c in ("f_x", "f_y", "f_z")]
            f_ratio = float(np.sqrt(np.sum(np.square(f_rms)))
                            / max(np.sqrt(np.sum(np.square(row["classical"]["f_rms"]))), 1e-12))
            entry = {"score": m["score"], "ratio_to_classical": m["score"] / mc["score"],
                     "specific_force_rms_ratio": f_ratio, "violations": m["violations"],
                     "clamps": m["clamps"], "step_ms": m["solve_ms"],
                     "step_cpu_ms": _stats(tm.cpu_ms),
                     "step_ms_over_classical": {k: m["solve_ms"][k] / cl_med
                                                for k in ("median", "p99", "max")},
                     "fallbacks": d["fallbacks"], "status": d["status"],
                     "rescues": d.get("rescues", 0),
                     "certified": d.get("certified", 0),
                     "second_stages": d.get("second_stages", 0),
                     "solves": d.get("solves", 0),
                     "hold_solves": d.get("hold_solves", 0),
                     "iterations": d["iterations"], "qp_cpu_ms": d["qp_cpu_ms"],
                     "n_variables": d["n_variables"], "n_constraints": d["n_constraints"],
                     "parameters": params}
            if check is not None:
                entry["first_move_error_over_amax"] = _stats(check.errors)
                entry["first_move_checked"] = len(check.errors)
                entry["first_move_reference_failures"] = check.ref_fail
            row[label] = entry
            print(f"{sc} {label}: score {m['score']:.3f} ({entry['ratio_to_classical']:.3f} x "
                  f"classical {mc['score']:.3f}), f ratio {f_ratio:.2f}, viol {m['violations']}, "
                  f"clamps {m['clamps']}, step wall {m['solve_ms']['median']:.2f}/"
                  f"{m['solve_ms']['p99']:.2f}/{m['solve_ms']['max']:.2f} ms, cpu "
                  f"{entry['step_cpu_ms']['median']:.2f}/{entry['step_cpu_ms']['p99']:.2f}/"
                  f"{entry['step_cpu_ms']['max']:.2f} ms, it {d['iterations']['median']:.0f}/"
                  f"{d['iterations']['p99']:.0f}/{d['iterations']['max']:.0f}, fb "
                  f"{d['fallbacks']}", flush=True)
        t0 = time.perf_counter()
        plan = solve_offline(plat, perc, traj, interval=offline_interval)
        off = simulate(plan, plat, traj, perc)
        mo = off.metrics()
        row["offline"] = {"score": mo["score"], "ratio_to_classical": mo["score"] / mc["score"],
                          "violations": mo["violations"], "clamps": mo["clamps"],
                          "solve_s": time.perf_counter() - t0, "info": plan.info,
                          "interval_s": offline_interval}
        if "oracle" in row:
            row["oracle_over_offline"] = row["oracle"]["score"] / mo["score"]
        else:
            row["oracle_over_offline"] = float("nan")
        print(f"{sc} offline: score {mo['score']:.3f}; oracle / offline "
              f"{row['oracle_over_offline']:.3f}", flush=True)
        out["scenarios"][sc] = row
    out["machine"]["load_average_end"] = os.getloadavg()
    return out


def write(out: dict[str, Any], directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "mpc_speed.json").write_text(json.dumps(out, indent=2, default=str) + "\n")
    lines = [f"# MPC speed and accuracy: {out['platform']}, {out['perception']}, "
             f"dt {out['dt']} s", "",
             f"Machine: {out['machine']['cpus']} CPUs, load average at start "
             f"{out['machine']['load_average_start'][0]:.1f}, at end "
             f"{out['machine']['load_average_end'][0]:.1f} (wall times include preemption "
             "by other processes; the CPU column is `time.thread_time`).", "",
             "Rows: `hold` and `oracle` with the default parameters (a preview that is the "
             "current sample held is solved with the `hold` weights: the perceived error "
             "discounted over the horizon per channel); `*-previous` with the previous defaults "
             f"`{json.dumps(PREVIOUS_DEFAULTS)}` (the last stop's 2 s horizon of 12 blocks from "
             f"0.1 s and cap of 160 iterations, with this stop's polish and hold weights); "
             f"`*-rescue` with "
             f"`{json.dumps(RESCUE)}`; "
             f"`hold-predictor` with "
             f"`{json.dumps(HOLD_PREDICTOR)}`. The classical washout is the tuned one "
             "(`make_algorithm('classical', ...)` loads mpc_cueing/tuned/), measured in the "
             "same run.", "",
             "| scenario | mode | score | x classical | f RMS x classical | viol | clamps | "
             "fallbacks | step wall ms med/p99/max | step CPU ms med/p99/max | "
             "wall med x classical | iterations med/p99/max | first move err / a_max "
             "med/p99/max | certified / second stage / solves |", "|" + "---|" * 14]
    for sc, row in out["scenarios"].items():
        c = row["classical"]
        lines.append(f"| {sc} | classical | {c['score']:.3f} | 1 | 1 | {c['violations']} | | | "
                     f"{c['step_ms']['median']:.3f}/{c['step_ms']['p99']:.3f}/"
                     f"{c['step_ms']['max']:.3f} | {c['step_cpu_ms']['median']:.3f}/"
                     f"{c['step_cpu_ms']['p99']:.3f}/{c['step_cpu_ms']['max']:.3f} | 1 | | | |")
        for label in RUNS:
            if label not in row:
                continue
            e = row[label]
            fm = e.get("first_move_error_over_amax")
            fm_s = (f"{fm['median']:.4f}/{fm['p99']:.4f}/{fm['max']:.4f}" if fm else "")
            lines.append(
                f"| {sc} | {label} | {e['score']:.3f} | {e['ratio_to_classical']:.3f} | "
                f"{e['specific_force_rms_ratio']:.3f} | {e['violations']} | {e['clamps']} | "
                f"{e['fallbacks']} | {e['step_ms']['median']:.2f}/{e['step_ms']['p99']:.2f}/"
                f"{e['step_ms']['max']:.2f} | {e['step_cpu_ms']['median']:.2f}/"
                f"{e['step_cpu_ms']['p99']:.2f}/{e['step_cpu_ms']['max']:.2f} | "
                f"{e['step_ms_over_classical']['median']:.0f} | "
                f"{e['iterations']['median']:.0f}/{e['iterations']['p99']:.0f}/"
                f"{e['iterations']['max']:.0f} | {fm_s} | {e.get('certified', 0)} / "
                f"{e.get('second_stages', 0)} / {e.get('solves', 0)} |")
        o = row["offline"]
        lines.append(f"| {sc} | offline | {o['score']:.3f} | {o['ratio_to_classical']:.3f} | | "
                     f"{o['violations']} | {o['clamps']} | | (solve {o['solve_s']:.1f} s) | | | | "
                     f"oracle/offline {row['oracle_over_offline']:.3f} | |")
    lines += ["", "## Against the targets", "",
              "Ratios to the tuned classical; targets: hold score <= 0.8, hold f RMS <= 0.6 on "
              "brake, lane-change, city, oracle score <= 0.55, oracle / offline <= 1.15; step "
              "median <= 0.5 ms, no step over 5 ms. Every run is a plain single run (the "
              "machine's spikes included, as a user sees them); the classical's times in the "
              "same run are the noise floor.", "",
              "| scenario | hold | hold f RMS | oracle | oracle/offline | hold-previous | "
              "oracle-previous | hold CPU ms med/max | oracle CPU ms med/max | "
              "steps > 5 / > 10 ms, wall (hold, oracle) | "
              "previous CPU ms med/max (hold, oracle) | "
              "first move err / a_max max (hold, oracle) | with the rescue | "
              "rescue CPU ms max (hold, oracle) |",
              "|" + "---|" * 14]

    def g(row: dict[str, Any], label: str, key: str) -> str:
        return f"{row[label][key]:.3f}" if label in row else ""

    def cpu(row: dict[str, Any], label: str) -> str:
        if label not in row:
            return ""
        c = row[label]["step_cpu_ms"]
        return f"{c['median']:.2f}/{c['max']:.2f}"

    def min_max(row: dict[str, Any]) -> str:
        vals = []
        for label in ("hold", "oracle"):
            c = row.get(label, {}).get("step_ms")
            vals.append(f"{c.get('over_5ms', '-')}/{c.get('over_10ms', '-')}" if c else "-")
        return ", ".join(vals)

    def cpu_max(row: dict[str, Any], labels: tuple[str, str]) -> str:
        return ", ".join(f"{row[x]['step_cpu_ms']['max']:.2f}" if x in row else "-"
                         for x in labels)

    def cpu_med_max(row: dict[str, Any], labels: tuple[str, str]) -> str:
        return ", ".join(cpu(row, x) or "-" for x in labels)

    def fm_max(row: dict[str, Any], labels: tuple[str, str] = ("hold", "oracle")) -> str:
        vals = []
        for label in labels:
            fm = row.get(label, {}).get("first_move_error_over_amax")
            vals.append(f"{fm['max']:.4f}" if fm else "-")
        return ", ".join(vals)

    for sc, row in out["scenarios"].items():
        lines.append(f"| {sc} | {g(row, 'hold', 'ratio_to_classical')} | "
                     f"{g(row, 'hold', 'specific_force_rms_ratio')} | "
                     f"{g(row, 'oracle', 'ratio_to_classical')} | "
                     f"{row['oracle_over_offline']:.3f} | "
                     f"{g(row, 'hold-previous', 'ratio_to_classical')} | "
                     f"{g(row, 'oracle-previous', 'ratio_to_classical')} | "
                     f"{cpu(row, 'hold')} | {cpu(row, 'oracle')} | {min_max(row)} | "
                     f"{cpu_med_max(row, ('hold-previous', 'oracle-previous'))} | {fm_max(row)} | "
                     f"{fm_max(row, ('hold-rescue', 'oracle-rescue'))} | "
                     f"{cpu_max(row, ('hold-rescue', 'oracle-rescue'))} |")
    (directory / "mpc_speed.md").write_text("\n".join(lines) + "\n")


def merge(paths: list[Path]) -> dict[str, Any]:
    """One result from several runs over different scenarios (same platform and model), e.g.
    two processes run side by side on a 2-core machine."""
    parts = [json.loads(p.read_text()) for p in paths]
    out = dict(parts[0])
    out["scenarios"] = {}
    starts = [pt["machine"]["load_average_start"] for pt in parts]
    ends = [pt["machine"]["load_average_end"] for pt in parts]
    out["machine"] = {**parts[0]["machine"], "load_average_start": max(starts),
                      "load_average_end": max(ends), "merged_from": [str(p) for p in paths]}
    for pt in parts:
        out["scenarios"].update(pt["scenarios"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="brake,lane-change,city")
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--perception", default="reid-nahon")
    ap.add_argument("--check-every", type=int, default=10)
    ap.add_argument("--offline-interval", type=float, default=0.02)
    ap.add_argument("--quick", action="store_true", help="first 15 s of each scenario")
    ap.add_argument("--runs", default=",".join(RUNS),
                    help=f"MPC rows to run, of {', '.join(RUNS)}")
    ap.add_argument("--output-dir", default=str(Path(__file__).parent / "results"))
    ap.add_argument("--merge", default="",
                    help="comma-separated mpc_speed.json files to merge into --output-dir "
                         "(no runs; --scenarios orders the rows)")
    a = ap.parse_args()
    if a.merge:
        out = merge([Path(p) for p in a.merge.split(",")])
        order = [sc for sc in a.scenarios.split(",") if sc in out["scenarios"]]
        order += [sc for sc in out["scenarios"] if sc not in order]
        out["scenarios"] = {sc: out["scenarios"][sc] for sc in order}
        write(out, Path(a.output_dir))
        return
    out = run(a.scenarios.split(","), a.platform, a.perception, a.check_every,
              a.offline_interval, a.quick, a.runs.split(","))
    write(out, Path(a.output_dir))


if __name__ == "__main__":
    main()
