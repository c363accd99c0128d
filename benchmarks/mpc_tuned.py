"""The MPC with its shipped tuned table against the MPC without one and the tuned classical
washout, in real time (``--preview hold``), on every platform: the held-out scenarios (the
fidelity suite's scenarios outside :data:`mpc_cueing.tuning.TRAINING_SCENARIOS`) and the
training set, full length.

Usage::

    PYTHONPATH=. python benchmarks/mpc_tuned.py [--platforms hexapod,...] [--sets heldout,training]
        [--candidates DIR] [--oracle] [--rows A,B] [--workers 2] [--max-duration S]
        [--cache DIR] [--write [--merge]]

Rows per platform: ``classical`` (its shipped table), ``mpc default`` (the MPC's built-in
settings, no table), ``mpc shipped`` (the table ``mpc_cueing/tuned/<platform>-mpc.json`` the
MPC applies by default, when there is one) and, with ``--candidates DIR``, ``mpc candidate``
(the parameters of ``DIR/<platform>-mpc.json`` over the MPC's defaults: a table before it is
shipped, which the shipping rule compares with the row it would replace). ``--oracle`` adds the
shipped (or default) MPC with the future known, for reference. Columns: score (perceived
thresholds), ratio to the classical (geometric mean over the scenarios, worst in brackets), the
scenarios where the row is worse than the classical, above-threshold false cues (all channels,
roll rate, pitch rate, yaw rate), perceived roll- and pitch-rate RMS errors, violations and
clamps.

A run is one closed-loop harness run; ``--cache DIR`` keeps each run's metrics under a hash
of the platform, the scenario, the preview and the algorithm's complete parameters, so that a
candidate shipped later is not run again. ``--write`` writes ``benchmarks/results/
mpc_tuned.md`` and ``.json``; without it the tables go to stdout only. ``--merge`` keeps the
written results of the platforms this run does not make (rerun the platforms whose tables
changed and rewrite the whole report).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

from mpc_cueing.bench.runner import load_trajectory
from mpc_cueing.cueing.base import merge_parameters
from mpc_cueing.cueing.mpc.controller import MPCCueing
from mpc_cueing.cueing.mpc.settings import MPCSettings
from mpc_cueing.cueing.registry import make_algorithm
from mpc_cueing.harness import simulate
from mpc_cueing.metrics import compute_metrics
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.sweeps import Engine
from mpc_cueing.tuned import find_tuned
from mpc_cueing.tuned.document import load_document
from mpc_cueing.tuning import TRAINING_SCENARIOS

SUITE = ("brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road")
SETS = {"heldout": tuple(s for s in SUITE if s not in TRAINING_SCENARIOS),
        "training": tuple(TRAINING_SCENARIOS)}
PLATFORMS = ("hexapod", "hexapod-scale", "rpz-3dof", "vehicle-4post", "rail-yaw-2dof")
RAD2DEG = 180.0 / math.pi
DT = 0.01


def _algorithm(platform: Any, row: str, params: dict[str, Any] | None) -> Any:
    perc = get_perception("reid-nahon")
    if row == "classical":
        return make_algorithm("classical", platform, DT, perc)
    if row in ("mpc shipped", "mpc oracle"):
        return make_algorithm("mpc", platform, DT, perc)
    if row == "mpc default":
        return MPCCueing(platform, DT, perc, settings=MPCSettings())
    # a candidate: its table over the MPC's built-in defaults, no shipped table under it
    table = merge_parameters(MPCCueing.default_parameters(), params or {})
    return MPCCueing(platform, DT, perc, settings=MPCSettings.from_dict(table))


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """One run of a row on a platform and scenario, and its metrics (cached when asked)."""
    plat = load_platform(case["platform"])
    alg = _algorithm(plat, case["row"], case.get("params"))
    preview = "oracle" if case["row"] == "mpc oracle" else "hold"
    key = hashlib.sha256(json.dumps(
        [case["platform"], case["scenario"], preview, case.get("max_duration"), alg.name,
         alg.parameters], sort_keys=True, default=str).encode()).hexdigest()[:20]
    cache = Path(case["cache"]) / f"{key}.json" if case.get("cache") else None
    if cache is not None and cache.is_file():
        return {**json.loads(cache.read_text()), **_label(case)}
    traj = load_trajectory(case["scenario"], DT, max_duration=case.get("max_duration"))
    perc = get_perception("reid-nahon")
    m = compute_metrics(simulate(alg, plat, traj, perc, preview=preview, progress=False))
    ch = m["channels"]
    out = {"score": m["score"], "false_cues": m["false_cues_total"],
           "false_cues_channel": {c: ch[c]["false_cues"] for c in ch},
           "roll_rms_deg_s": ch["omega_x"]["rms_error"] * RAD2DEG,
           "pitch_rms_deg_s": ch["omega_y"]["rms_error"] * RAD2DEG,
           "violations": m["violations"], "clamps": m["clamps"], "key": key}
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(json.dumps(out))
    return {**out, **_label(case)}


def _label(case: dict[str, Any]) -> dict[str, Any]:
    return {k: case[k] for k in ("platform", "scenario", "row", "set")}


def _geomean(xs: list[float]) -> float:
    return math.exp(sum(math.log(x) for x in xs) / len(xs)) if xs else math.nan


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per platform, set and row: the aggregated columns of the tables."""
    out: dict[str, Any] = {}
    for r in records:
        out.setdefault(r["platform"], {}).setdefault(r["set"], {}).setdefault(r["row"], [])
        out[r["platform"]][r["set"]][r["row"]].append(r)
    summary: dict[str, Any] = {}
    for plat, sets in out.items():
        for st, rows in sets.items():
            base = {r["scenario"]: r["score"] for r in rows.get("classical", [])}
            for row, rs in rows.items():
                ratios = {r["scenario"]: r["score"] / base[r["scenario"]] for r in rs
                          if r["scenario"] in base}
                fc: dict[str, int] = {}
                for r in rs:
                    for c, n in r["false_cues_channel"].items():
                        fc[c] = fc.get(c, 0) + n
                summary.setdefault(plat, {}).setdefault(st, {})[row] = {
                    "scenarios": [r["scenario"] for r in rs],
                    "score": sum(r["score"] for r in rs) / len(rs),
                    "scores": {r["scenario"]: r["score"] for r in rs},
                    "ratio": _geomean(list(ratios.values())),
                    "ratios": ratios,
                    "worst": max(ratios.values()) if ratios else math.nan,
                    "worse_than_classical": sorted(s for s, v in ratios.items() if v > 1.0),
                    "false_cues": sum(r["false_cues"] for r in rs),
                    "false_cues_channel": fc,
                    "roll_rms_deg_s": sum(r["roll_rms_deg_s"] for r in rs) / len(rs),
                    "pitch_rms_deg_s": sum(r["pitch_rms_deg_s"] for r in rs) / len(rs),
                    "violations": sum(r["violations"] for r in rs),
                    "clamps": sum(r["clamps"] for r in rs)}
    return summary


def markdown(summary: dict[str, Any], tables: dict[str, str],
             records: dict[str, dict[str, Any]]) -> str:
    """The tables, one per platform and set, with each shipped table's tuning record."""
    lines = ["# Tuned MPC weights per platform, real time (hold)", "",
             "Ratios are to the tuned `classical` on the same platform and scenario (geometric "
             "mean over the set's scenarios; worst in brackets). False cues: above-threshold "
             "events (all channels / roll rate / pitch rate / yaw rate), summed over the set. "
             "Roll / pitch rate: perceived RMS error, deg/s, mean over the set.", ""]
    for plat, sets in summary.items():
        lines += [f"## {plat}", "", f"MPC table: {tables.get(plat) or 'none'}", ""]
        rec = records.get(plat)
        if rec:
            lines += [f"Its tuning (training windows {', '.join(rec['scenarios'])}, hold): "
                      f"score {rec['score']:.4f} against {rec['start_score']:.4f} for the "
                      f"table or defaults it started from, {rec['nfev']} evaluations, "
                      f"{rec['violations']} violations, {rec['clamps']} clamps.", ""]
        for st, rows in sets.items():
            scen = ", ".join(next(iter(rows.values()))["scenarios"])
            lines += [f"### {st} ({scen})", "",
                      "| row | score | ratio | worse than classical on | false cues (all / "
                      "ω_x / ω_y / ω_z) | roll / pitch rate RMS | violations | clamps |",
                      "|:--|--:|--:|:--|--:|--:|--:|--:|"]
            for row, s in rows.items():
                fc = s["false_cues_channel"]
                lines.append(
                    f"| {row} | {s['score']:.3f} | {s['ratio']:.3f}x [{s['worst']:.3f}x] | "
                    f"{', '.join(s['worse_than_classical']) or '—'} | {s['false_cues']} / "
                    f"{fc.get('omega_x', 0)} / {fc.get('omega_y', 0)} / {fc.get('omega_z', 0)}"
                    f" | {s['roll_rms_deg_s']:.2f} / {s['pitch_rms_deg_s']:.2f} | "
                    f"{s['violations']} | {s['clamps']} |")
            lines.append("")
    return "\n".join(lines) + "\n"


def _merged(path: Path, records: list[dict[str, Any]], tables: dict[str, Any],
            tuning: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any],
                                             dict[str, Any]]:
    """The written results of ``path`` for the platforms not in ``tables``, with this run's."""
    if not path.is_file():
        raise SystemExit(f"mpc_tuned: --merge: {path} does not exist (run without --merge)")
    old = json.loads(path.read_text())
    kept = [r for r in old["runs"] if isinstance(r, dict) and r["platform"] not in tables]
    order = [p for p in PLATFORMS if p in tables or p in old["tables"]]
    both = {**old["tables"], **tables}
    tun = {**{k: v for k, v in old["tuning"].items() if k not in tables}, **tuning}
    merged = sorted(kept + records, key=lambda r: order.index(r["platform"]))
    return merged, {p: both[p] for p in order}, tun


def main(argv: list[str] | None = None) -> int:
    """Run the rows and print (or write) the tables.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``); see the module docstring.

    Returns
    -------
    int
        The exit status, 0.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", default=",".join(PLATFORMS))
    ap.add_argument("--sets", default="heldout,training")
    ap.add_argument("--candidates", metavar="DIR")
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--max-duration", type=float)
    ap.add_argument("--cache", metavar="DIR")
    ap.add_argument("--rows", metavar="A,B", help="run only these rows (e.g. 'classical,mpc "
                    "candidate'); default all")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--merge", action="store_true",
                    help="with --write: keep the written results of the platforms not run "
                    "(rerun the platforms whose tables changed)")
    a = ap.parse_args(argv)
    cases, tables, tuning = [], {}, {}
    for plat in a.platforms.split(","):
        found = find_tuned("mpc", load_platform(plat))
        tables[plat] = getattr(found.path, "name", None)
        tun = (found.document or {}).get("tuning") or {}
        if "start_score" in tun:
            tuning[plat] = {"scenarios": found.document["scenarios"],
                             "score": found.document["score"], **{
                                 k: tun.get(k) for k in ("start_score", "default_score", "nfev",
                                                         "violations", "clamps")}}
        rows: list[tuple[str, Any]] = [("classical", None), ("mpc default", None)]
        if found.document is not None:
            rows.append(("mpc shipped", None))
        cand = Path(a.candidates) / f"{plat}-mpc.json" if a.candidates else None
        if cand is not None and cand.is_file():
            rows.append(("mpc candidate", load_document(cand)["parameters"]))
        if a.oracle:
            rows.append(("mpc oracle", None))
        if a.rows:
            keep = {r.strip() for r in a.rows.split(",")}
            rows = [r for r in rows if r[0] in keep]
        for st in a.sets.split(","):
            for sc in SETS[st]:
                for row, params in rows:
                    cases.append({"platform": plat, "scenario": sc, "row": row, "set": st,
                                  "params": params, "max_duration": a.max_duration,
                                  "cache": a.cache})
    # the longest runs first, so that the workers finish together
    order = sorted(range(len(cases)), key=lambda i: -load_trajectory(
        cases[i]["scenario"], DT, max_duration=a.max_duration).n)
    with Engine(workers=a.workers) as engine:
        records = engine.map(run_case, cases, desc="mpc_tuned", order=order)
    records = [r for r in records if isinstance(r, dict)]
    out = Path(__file__).resolve().parent / "results"
    if a.merge:
        records, tables, tuning = _merged(out / "mpc_tuned.json", records, tables, tuning)
    summary = summarise(records)
    text = markdown(summary, tables, tuning)
    print(text)
    if a.write:
        (out / "mpc_tuned.md").write_text(text)
        (out / "mpc_tuned.json").write_text(json.dumps(
            {"tables": tables, "tuning": tuning, "sets": {k: list(v) for k, v in SETS.items()},
             "max_duration": a.max_duration, "summary": summary, "runs": records},
            indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
