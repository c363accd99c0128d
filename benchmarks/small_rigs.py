"""The small rigs (rail-yaw-2dof, rpz-3dof): the MPC in real time (``hold``) and with the
future known (``oracle``) against the tuned classical washout on the seven scenarios of the
fidelity suite, full length.

Usage::

    PYTHONPATH=. python benchmarks/small_rigs.py [--platforms rail-yaw-2dof,rpz-3dof | all]
        [--scenarios brake,...] [--previews hold,oracle] [--workers 2] [--max-duration S]
        [--variant TAG='{"linearisation": {"state_every": 10}}' ...] [--output-dir DIR]

Every MPC row runs with the platform's shipped tables (``mpc_cueing/tuned/``); a
``--variant`` adds MPC rows with those parameter overrides on top (for the comparisons of the
report: ``--variant relin='{"linearisation": {"state_every": 10}}'`` is the MPC relinearised
along its predicted motion on the rail-yaw rig; the default keeps it linearised at rest).
Per platform a second table sums the above-threshold false cues per rotation channel, the
perceived roll- and pitch-rate RMS errors, clamps and violations of every row. Writes
``small_rigs.md`` and ``small_rigs.json`` into
``--output-dir`` (default ``benchmarks/results``; ``-`` prints the table only).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from mpc_cueing.bench.runner import Case, Variant, run_cases

SCENARIOS = ("brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road")
PLATFORMS = ("rail-yaw-2dof", "rpz-3dof")
#: every platform with a tuned MPC table (``--platforms all``)
ALL_PLATFORMS = ("rpz-3dof", "rail-yaw-2dof", "vehicle-4post", "hexapod-scale", "hexapod")


def _variants(previews: list[str], extra: list[tuple[str, dict[str, Any]]]) -> list[Variant]:
    out = [Variant("classical")]
    for pv in previews:
        out.append(Variant("mpc", pv))
        for tag, params in extra:
            out.append(Variant("mpc", pv, tuple(params.items()), tag))
    return out


def _geomean(xs: list[float]) -> float:
    return math.exp(sum(math.log(x) for x in xs) / len(xs)) if xs else math.nan


def tables(records: list[dict[str, Any]]) -> str:
    """One markdown table per platform: per scenario, each row's score and its ratio to the
    classical; the geometric mean and the worst ratio per row."""
    lines = []
    for plat in dict.fromkeys(r["platform"] for r in records):
        rs = [r for r in records if r["platform"] == plat]
        labels = list(dict.fromkeys(r["label"] for r in rs if r["label"] != "classical"))
        scen = list(dict.fromkeys(r["scenario"] for r in rs))
        score = {(r["label"], r["scenario"]): r for r in rs}
        lines += [f"## {plat}", "",
                  "| scenario | classical | " + " | ".join(labels) + " |",
                  "|:--|--:|" + "--:|" * len(labels)]
        ratios: dict[str, list[float]] = {lb: [] for lb in labels}
        for s in scen:
            base = score.get(("classical", s))
            cells = [f"{base['score']:.4g}" if base else "—"]
            for lb in labels:
                r = score.get((lb, s))
                if r is None or base is None or r["status"] != "ok":
                    cells.append("—" if r is None else r["status"])
                    continue
                q = r["score"] / base["score"]
                ratios[lb].append(q)
                v = f", {r['violations']} viol." if r["violations"] else ""
                cells.append(f"{r['score']:.4g} ({q:.3f}x{v})")
            lines.append(f"| {s} | " + " | ".join(cells) + " |")
        lines.append("| **geometric mean [worst]** | 1.00x | " + " | ".join(
            f"**{_geomean(ratios[lb]):.3f}x** [{max(ratios[lb]):.3f}x]" if ratios[lb] else "—"
            for lb in labels) + " |")
        lines.append("")
        lines += _summary(rs, labels)
    return "\n".join(lines)


def _summary(rs: list[dict[str, Any]], labels: list[str]) -> list[str]:
    """Per row of one platform, summed over its scenarios: above-threshold false cues (all /
    omega_x / omega_y / omega_z), the perceived roll- and pitch-rate RMS errors (deg/s, mean
    over the scenarios), clamps and violations."""
    out = ["| row | false cues (all / ω_x / ω_y / ω_z) | ω_x / ω_y RMS (deg/s) | clamps | "
           "violations |", "|:--|--:|--:|--:|--:|"]
    for lb in ["classical", *labels]:
        ok = [r for r in rs if r["label"] == lb and r["status"] == "ok"]
        if not ok:
            continue
        fc = [sum(int(r["false_cues_channels"][c]) for r in ok)
              for c in ("omega_x", "omega_y", "omega_z")]
        wx, wy = (sum(r["omega_rms_deg_s"][c] for r in ok) / len(ok)
                  for c in ("omega_x", "omega_y"))
        out.append(f"| {lb} | {sum(int(r['false_cues']) for r in ok)} / {fc[0]} / {fc[1]} / "
                   f"{fc[2]} | {wx:.2f} / {wy:.2f} | {sum(int(r['clamps']) for r in ok)} | "
                   f"{sum(int(r['violations']) for r in ok)} |")
    return [*out, ""]


def step_times(scenario: str = "lane-change", rounds: int = 3,
               max_duration: float | None = None) -> dict[str, dict[str, float]]:
    """CPU time of the MPC's whole step (thread time, ms) on the rail-yaw rig in ``hold``,
    relinearised every 10 steps against linearised at rest: the two controllers run in
    alternation in this process, ``rounds`` times each, so that the machine's load falls on
    both alike."""
    import numpy as np

    from mpc_cueing.bench.runner import load_trajectory
    from mpc_cueing.cueing.mpc import MPCCueing
    from mpc_cueing.harness import simulate
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import load_platform

    plat = load_platform("rail-yaw-2dof")
    perc = get_perception("reid-nahon")
    traj = load_trajectory(scenario, 0.01, max_duration=max_duration)
    rows = {"relinearised (state_every 10)": 10, "at rest (state_every 0)": 0}
    cpu: dict[str, list[float]] = {k: [] for k in rows}
    for _ in range(rounds):
        for label, every in rows.items():
            alg = MPCCueing(plat, 0.01, perc, {"linearisation": {"state_every": every}})
            inner = alg.step

            def timed(*args: Any, _inner: Any = inner, _out: list[float] = cpu[label]) -> Any:
                c0 = time.thread_time()
                out = _inner(*args)
                _out.append((time.thread_time() - c0) * 1e3)
                return out

            alg.step = timed  # type: ignore[method-assign]
            simulate(alg, plat, traj, perc, preview="hold", progress=False)
    return {k: {"median_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99)),
                "max_ms": float(np.max(v)), "mean_ms": float(np.mean(v)), "steps": len(v)}
            for k, v in cpu.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platforms", default=",".join(PLATFORMS))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--previews", default="hold,oracle")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--max-duration", type=float, default=None)
    ap.add_argument("--variant", action="append", default=[],
                    help="TAG=JSON: MPC parameter overrides, an extra row per preview")
    ap.add_argument("--no-step-time", action="store_true",
                    help="skip the step-time comparison of the rail-yaw relinearisation")
    ap.add_argument("--output-dir", default=str(Path(__file__).resolve().parent / "results"))
    a = ap.parse_args(argv)
    extra = []
    for v in a.variant:
        tag, sep, text = v.partition("=")
        if not sep:
            ap.error(f"--variant {v!r}: expected TAG=JSON")
        try:
            params = json.loads(text)
        except json.JSONDecodeError as exc:
            ap.error(f"--variant {tag}: not JSON ({exc})")
        if not isinstance(params, dict):
            ap.error(f"--variant {tag}: expected a JSON object of MPC parameters")
        extra.append((tag, params))
    variants = _variants([p for p in a.previews.split(",") if p], extra)
    platforms = ALL_PLATFORMS if a.platforms == "all" else a.platforms.split(",")
    cases = [Case(plat, var, s, max_duration=a.max_duration, keep_trace=False)
             for plat in platforms for s in a.scenarios.split(",")
             for var in variants]
    t0 = time.perf_counter()
    results = run_cases(cases, jobs=a.workers, progress=False, desc="small rigs")
    wall = time.perf_counter() - t0
    steps = None if a.no_step_time else step_times(max_duration=a.max_duration)
    records = []
    for res in results:
        m = res.metrics or {}
        records.append({"platform": res.case.platform, "scenario": res.case.scenario,
                        "label": res.case.variant.label, "status": res.status,
                        "reason": res.reason, "score": m.get("score"),
                        "violations": m.get("violations"), "clamps": m.get("clamps"),
                        "false_cues": m.get("false_cues_total"),
                        "false_cues_channels": {c: v["false_cues"] for c, v in
                                                m.get("channels", {}).items()},
                        "omega_rms_deg_s": {c: math.degrees(v["rms_error"]) for c, v in
                                            m.get("channels", {}).items()
                                            if c.startswith("omega")},
                        "solve_ms": m.get("solve_ms"), "wall_s": res.wall_s})
    md = ("# Small rigs: MPC against the tuned classical\n\n"
          "Score (RMS perceived error in thresholds) and its ratio to the tuned classical on "
          "the same platform and scenario; full-length scenarios, Reid & Nahon, 100 Hz. "
          f"Command: `python benchmarks/small_rigs.py {' '.join(argv or sys.argv[1:])}`; "
          f"wall time {wall:.0f} s with {a.workers} worker(s).\n\n" + tables(records))
    if steps:
        md += ("\n## Step time of the rail-yaw relinearisation\n\nCPU (thread) time of the "
               "whole MPC step, ms, lane change in `hold`, the two controllers in "
               "alternation in one process:\n\n| controller | median | mean | p99 | max |"
               "\n|:--|--:|--:|--:|--:|\n" + "".join(
                   f"| {k} | {v['median_ms']:.3f} | {v['mean_ms']:.3f} | {v['p99_ms']:.3f} | "
                   f"{v['max_ms']:.2f} |\n" for k, v in steps.items()))
    print(md)
    for r in records:
        if r["status"] != "ok":
            print(f"{r['platform']} {r['scenario']} {r['label']}: {r['status']} {r['reason']}",
                  file=sys.stderr)
    if a.output_dir != "-":
        out = Path(a.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "small_rigs.md").write_text(md)
        (out / "small_rigs.json").write_text(json.dumps(
            {"wall_s": wall, "workers": a.workers, "records": records, "step_time": steps},
            indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
