"""Safety-layer clamps of the real-time MPC where its legs' accelerations bind.

Runs the MPC (the bench's case runner, :func:`mpc_cueing.bench.runner.run_case`, with the
tuned tables as the bench uses them) in the ``vehicle`` and ``decay`` preview modes on
``hexapod-scale`` and ``rpz-3dof`` over the scenarios that clamped in the committed full suite
(full length by default), one case at a time on one core, and prints per case the clamps,
violations, projected moves (the MPC applying the layer's own move, not a clamp), washouts and
the score, next to the committed suite's numbers (``benchmarks/results/fidelity.json``) when
it has the case.

Usage::

    python benchmarks/leg_clamps.py                      # print only
    python benchmarks/leg_clamps.py --write              # and results/leg_clamps.md/.json
    python benchmarks/leg_clamps.py --platforms rpz-3dof --previews decay --max-duration 30
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from mpc_cueing.bench.cases import Case, Variant
from mpc_cueing.bench.runner import run_case

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
PLATFORMS = ("hexapod-scale", "rpz-3dof")
PREVIEWS = ("vehicle", "decay")
SCENARIOS = ("brake", "lane-change", "slalom", "city", "lap", "bumpy-road")


def _committed() -> dict[tuple[str, str, str], dict[str, Any]]:
    """(platform, preview, scenario) -> metrics of the committed full suite's MPC runs."""
    path = RESULTS / "fidelity.json"
    if not path.exists():
        return {}
    out = {}
    for r in json.loads(path.read_text()).get("runs", []):
        c, m = r.get("case", {}), r.get("metrics")
        if c.get("algorithm") == "mpc" and m and c.get("max_duration") is None \
                and c.get("window") is None:
            out[(c["platform"], c.get("preview"), c["scenario"])] = m
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", nargs="+", default=list(PLATFORMS))
    ap.add_argument("--previews", nargs="+", default=list(PREVIEWS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--max-duration", type=float, default=None,
                    help="keep only the first seconds of each scenario (default: full length)")
    ap.add_argument("--write", action="store_true",
                    help="write results/leg_clamps.md and .json")
    a = ap.parse_args(argv)
    before = _committed() if a.max_duration is None else {}
    rows: list[dict[str, Any]] = []
    head = (f"{'platform':14s} {'preview':8s} {'scenario':12s} {'clamps':>13s} "
            f"{'viol':>5s} {'projected':>9s} {'washout':>7s} {'score':>17s}")
    print(head)
    for plat in a.platforms:
        for prev in a.previews:
            for sc in a.scenarios:
                t0 = time.process_time()
                res = run_case(Case(plat, Variant("mpc", prev), sc,
                                    max_duration=a.max_duration, keep_trace=False))
                cpu = time.process_time() - t0
                if res.status != "ok":
                    print(f"{plat:14s} {prev:8s} {sc:12s} {res.status}: {res.reason}")
                    continue
                m = res.metrics
                d = m.get("diagnostics") or {}
                b = before.get((plat, prev, sc))
                row = {"platform": plat, "preview": prev, "scenario": sc,
                       "duration_s": m["duration_s"], "clamps": m["clamps"],
                       "violations": m["violations"],
                       "projected_moves": d.get("projected_moves"),
                       "fallback_washout": d.get("fallback_washout"), "score": m["score"],
                       "cpu_s": cpu,
                       "before": None if b is None else {
                           "clamps": b["clamps"], "violations": b["violations"],
                           "projected_moves": (b.get("diagnostics") or {}).get(
                               "projected_moves"),
                           "score": b["score"]}}
                rows.append(row)
                bc = "-" if b is None else str(b["clamps"])
                bs = "-" if b is None else f"{b['score']:.4f}"
                print(f"{plat:14s} {prev:8s} {sc:12s} {bc:>6s} -> {m['clamps']:<4d} "
                      f"{m['violations']:5d} {row['projected_moves']!s:>9s} "
                      f"{row['fallback_washout']!s:>7s} {bs:>7s} -> {m['score']:.4f}",
                      flush=True)
    tot = sum(r["clamps"] for r in rows)
    viol = sum(r["violations"] for r in rows)
    print(f"total: {tot} clamps, {viol} violations over {len(rows)} runs")
    if a.write:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "leg_clamps.json").write_text(json.dumps(
            {"max_duration": a.max_duration, "runs": rows}, indent=1))
        lines = ["# MPC clamps where the legs' accelerations bind", "",
                 "`python benchmarks/leg_clamps.py --write` (tuned tables, full length "
                 "unless `max_duration` says otherwise; before: the committed full suite).", "",
                 "| platform | preview | scenario | clamps before | clamps | violations | "
                 "projected moves | washouts | score before | score |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            b = r["before"] or {}
            sb = f"{b['score']:.4f}" if b else "-"
            lines.append(f"| {r['platform']} | {r['preview']} | {r['scenario']} | "
                         f"{b.get('clamps', '-')} | {r['clamps']} | {r['violations']} | "
                         f"{r['projected_moves']} | {r['fallback_washout']} | {sb} | "
                         f"{r['score']:.4f} |")
        (RESULTS / "leg_clamps.md").write_text("\n".join(lines) + "\n")
    return 0 if tot == 0 and viol == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
