"""The fidelity suite: every algorithm x scenario x platform where the algorithm applies, in the
harness, with the metrics' perceived errors, their ratio to the classical washout, workspace and
timing; tables (markdown), JSON and figures.

Aggregation over scenarios (per platform and row)
-------------------------------------------------
- ``score``: the mean of the per-scenario scores (:mod:`mpc_cueing.metrics`);
- ``ratio``: the geometric mean over scenarios of ``score / score of the baseline`` on the same
  platform and scenario (the baseline is the classical washout unless ``--baseline`` says
  otherwise), and ``ratio_worst`` its maximum; ``f_ratio`` the same for the perceived
  specific-force RMS error (the root-sum-square of the three f channels);
- per channel: the mean RMS error, correlation and lag, the total false cues;
- workspace: the peak over scenarios and DOFs of the pose use (fraction of the limit) and of the
  actuator stroke use; ``violations`` and ``clamps`` are totals;
- step time: the median of the runs' medians, the maximum of their p99 and maxima; real-time
  factor: the minimum over the runs (simulated time / wall time of the whole run).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import CHANNELS, POSE_NAMES
from ..cueing import algorithm_names
from ..platforms import platform_names
from ..sweeps import current_engine
from ..tuned import tuned_path
from ..vehicle import scenario_names
from .figures import fidelity_figures
from .report import (
    fmt,
    fmt_ratio,
    machine_description,
    machine_markdown,
    markdown_table,
    write_json,
    write_text,
)
from .runner import OFFLINE, Case, CaseResult, Variant, run_cases, uses_preview
from .speed import _load

__all__ = ["FidelitySuite", "QUICK", "FULL", "SMOKE", "plan", "summarize", "run_fidelity",
           "write_fidelity", "specific_force_rms", "rotation_rms"]

F_CH = CHANNELS[:3]
W_CH = CHANNELS[3:]
RAD2DEG = 180.0 / math.pi
#: Algorithms in the registry that are not cueing algorithms to compare.
EXCLUDED_ALGORITHMS = ("replay",)


@dataclass
class FidelitySuite:
    """What a fidelity run covers.

    Attributes
    ----------
    name : str
        ``quick``, ``full``, ``smoke`` or ``custom``.
    platforms, algorithms, scenarios : list of str
        Names (``None`` in a preset: everything registered).
    previews : list of str
        Preview modes to run for each algorithm that uses a preview.
    perception : str
    dt : float
    max_duration : float, optional
        Cap on each input's duration, s (smoke tests).
    windows : dict
        Per scenario, the ``(start, stop)`` time window kept, s (the quick suite's shortened
        scenarios).
    input_path : str, optional
        The user's telemetry CSV: replaces the scenarios.
    baseline : str
        Row label the ratios are taken against.
    """

    name: str = "custom"
    platforms: list[str] | None = None
    algorithms: list[str] | None = None
    scenarios: list[str] | None = None
    previews: list[str] = field(default_factory=lambda: ["hold", "decay", "oracle"])
    perception: str = "reid-nahon"
    dt: float = 0.01
    max_duration: float | None = None
    windows: dict[str, tuple[float, float]] = field(default_factory=dict)
    input_path: str | None = None
    baseline: str = "classical"


#: The representative subset `--quick` runs (a few minutes).
QUICK = FidelitySuite(name="quick", platforms=["hexapod", "rpz-3dof"],
                      algorithms=["neutral", "classical", "mpc", OFFLINE],
                      scenarios=["brake", "lane-change", "city"],
                      previews=["hold", "oracle"],
                      # brake: from the end of the run-up (quiet) through the stop; city: the
                      # first 45 s (from standstill)
                      windows={"brake": (60.0, 95.0), "city": (0.0, 45.0)})
#: Everything registered.
FULL = FidelitySuite(name="full")
#: The quick suite's rows on 3 s of each scenario: for tests.
SMOKE = FidelitySuite(name="smoke", platforms=["hexapod", "rpz-3dof"],
                      algorithms=["neutral", "classical", "mpc", OFFLINE],
                      scenarios=["brake", "lane-change", "city"],
                      previews=["hold", "oracle"], max_duration=3.0)


def _available(kind: str) -> list[str]:
    if kind == "platforms":
        return list(platform_names())
    if kind == "algorithms":
        names = [a for a in algorithm_names() if a not in EXCLUDED_ALGORITHMS]
        if "mpc" in names and OFFLINE not in names:
            names.insert(names.index("mpc") + 1, OFFLINE)
        return names
    return list(scenario_names())


def plan(suite: FidelitySuite) -> tuple[list[Case], list[dict[str, str]]]:
    """The cases of a suite, and what was asked for but is not available (with why).

    A platform given as a ``.toml`` path is accepted as it is; names not registered (an
    algorithm or platform not landed yet, an unknown scenario) are skipped and listed.

    Parameters
    ----------
    suite : FidelitySuite
        The suite.

    Returns
    -------
    cases : list of Case
        One per platform, row and scenario.
    skipped : list of dict
        What was skipped and why (``kind``, ``name``, ``reason``).
    """
    skipped: list[dict[str, str]] = []

    def pick(kind: str, wanted: list[str] | None) -> list[str]:
        have = _available(kind)
        if wanted is None:
            return have
        out = []
        for w in wanted:
            if w in have or (kind == "platforms" and w.endswith(".toml")):
                out.append(w)
            else:
                skipped.append({"kind": kind[:-1], "name": w,
                                "reason": f"not registered (known: {', '.join(have) or 'none'})"})
        return out

    platforms = pick("platforms", suite.platforms)
    algorithms = pick("algorithms", suite.algorithms)
    if suite.input_path is not None:
        scenarios = [Path(suite.input_path).stem]
    else:
        scenarios = pick("scenarios", suite.scenarios)
    variants: list[Variant] = []
    for a in algorithms:
        if uses_preview(a):
            variants.extend(Variant(a, p) for p in suite.previews)
        else:
            variants.append(Variant(a))
    cases = []
    for p in platforms:
        for s in scenarios:
            window = suite.windows.get(s)
            for v in variants:
                cases.append(Case(platform=p, variant=v, scenario=s,
                                  perception=suite.perception, dt=suite.dt,
                                  input_path=suite.input_path,
                                  max_duration=suite.max_duration,
                                  window=tuple(window) if window else None))
    return cases, skipped


# ---------------------------------------------------------------------- aggregation
def specific_force_rms(metrics: dict[str, Any]) -> float:
    """Root-sum-square of the perceived RMS errors of f_x, f_y, f_z, m/s^2.

    Parameters
    ----------
    metrics : dict
        A run's metrics (:func:`mpc_cueing.metrics.compute_metrics`).

    Returns
    -------
    float
        The root-sum-square, m/s^2.
    """
    return float(math.sqrt(sum(metrics["channels"][c]["rms_error"] ** 2 for c in F_CH)))


def rotation_rms(metrics: dict[str, Any]) -> float:
    """Root-sum-square of the perceived RMS errors of the three rates, rad/s.

    Parameters
    ----------
    metrics : dict
        A run's metrics (:func:`mpc_cueing.metrics.compute_metrics`).

    Returns
    -------
    float
        The root-sum-square, rad/s.
    """
    return float(math.sqrt(sum(metrics["channels"][c]["rms_error"] ** 2 for c in W_CH)))


def _geomean(xs: Sequence[float]) -> float | None:
    xs = [x for x in xs if x is not None and math.isfinite(x) and x > 0]
    return float(math.exp(np.mean(np.log(xs)))) if xs else None


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


def _mean(xs: Sequence[float | None]) -> float | None:
    v = [x for x in xs if x is not None]
    return float(np.mean(v)) if v else None


def summarize(results: Sequence[CaseResult], baseline: str = "classical") -> dict[str, Any]:
    """Per platform: the scenarios, the rows, each row's per-scenario numbers and summary.

    Parameters
    ----------
    results : sequence of CaseResult
        The runs.
    baseline : str
        Label of the row the ratios are taken against (on the same platform and scenario).

    Returns
    -------
    dict
        ``{platform: {"scenarios": [...], "baseline": label or None, "rows": {label: {
        "algorithm", "preview", "status", "reasons", "per_scenario": {scenario: {...}},
        "summary": {...}}}}}``
    """
    out: dict[str, Any] = {}
    for r in results:
        c = r.case
        plat = out.setdefault(c.platform, {"scenarios": [], "rows": {}, "baseline": None})
        if c.scenario not in plat["scenarios"]:
            plat["scenarios"].append(c.scenario)
        row = plat["rows"].setdefault(c.variant.label, {
            "algorithm": c.variant.algorithm, "preview": c.variant.preview,
            "per_scenario": {}, "reasons": {}})
        if r.status != "ok":
            row["reasons"][c.scenario] = f"{r.status}: {r.reason}"
            continue
        m = r.metrics
        assert m is not None
        row["per_scenario"][c.scenario] = {
            "score": m["score"], "f_rms": specific_force_rms(m), "omega_rms": rotation_rms(m),
            "channels": m["channels"], "workspace_use": m["workspace_use"],
            "actuator_use": m["actuator_use"], "violations": m["violations"],
            "clamps": m["clamps"], "solve_ms": m["solve_ms"],
            "real_time_factor": m["real_time_factor"], "wall_s": r.wall_s,
            "diagnostics": m.get("diagnostics", {})}
    for plat in out.values():
        base = plat["rows"].get(baseline)
        if base is not None and base["per_scenario"]:
            plat["baseline"] = baseline
        for row in plat["rows"].values():
            ps = row["per_scenario"]
            row["status"] = ("ok" if ps and not row["reasons"] else
                             "partial" if ps else
                             "n/a" if all(v.startswith("n/a") for v in row["reasons"].values())
                             else "error")
            for s, d in ps.items():
                b = base["per_scenario"].get(s) if base is not None else None
                d["ratio"] = _ratio(d["score"], b["score"]) if b else None
                d["f_ratio"] = _ratio(d["f_rms"], b["f_rms"]) if b else None
                d["omega_ratio"] = _ratio(d["omega_rms"], b["omega_rms"]) if b else None
                d["channel_ratio"] = ({ch: _ratio(d["channels"][ch]["rms_error"],
                                                  b["channels"][ch]["rms_error"])
                                       for ch in CHANNELS} if b else None)
            row["summary"] = _row_summary(ps, base["per_scenario"] if base else None)
    return out


def _row_summary(ps: dict[str, Any], base: dict[str, Any] | None) -> dict[str, Any]:
    if not ps:
        return {}
    runs = list(ps.values())
    common = [s for s in ps if base and s in base]
    ratios = [ps[s]["ratio"] for s in common]
    f_ratios = [ps[s]["f_ratio"] for s in common]
    ws = [max(r["workspace_use"].values(), default=0.0) for r in runs]
    act = [max(r["actuator_use"], default=0.0) for r in runs]
    channels = {}
    for ch in CHANNELS:
        channels[ch] = {
            "rms_error": _mean([r["channels"][ch]["rms_error"] for r in runs]),
            "correlation": _mean([r["channels"][ch]["correlation"] for r in runs]),
            "lag_s": _mean([r["channels"][ch]["lag_s"] for r in runs]),
            "false_cues": int(sum(r["channels"][ch]["false_cues"] for r in runs)),
        }
    dof_use = {}
    for r in runs:
        for k, v in r["workspace_use"].items():
            dof_use[k] = max(dof_use.get(k, 0.0), v)
    return {
        "scenarios": len(runs),
        "score": _mean([r["score"] for r in runs]),
        "ratio": _geomean(ratios),
        "ratio_worst": max((x for x in ratios if x is not None), default=None),
        "ratio_of_mean_scores": (_ratio(float(np.mean([ps[s]["score"] for s in common])),
                                        float(np.mean([base[s]["score"] for s in common])))
                                 if common and base else None),
        "f_ratio": _geomean(f_ratios),
        "f_ratio_worst": max((x for x in f_ratios if x is not None), default=None),
        "channels": channels,
        "workspace_peak": max(ws),
        "workspace_by_dof": dof_use,
        "actuator_peak": max(act),
        "violations": int(sum(r["violations"] for r in runs)),
        "clamps": int(sum(r["clamps"] for r in runs)),
        "solve_ms_median": float(np.median([r["solve_ms"]["median"] for r in runs])),
        "solve_ms_p99": float(max(r["solve_ms"]["p99"] for r in runs)),
        "solve_ms_max": float(max(r["solve_ms"]["max"] for r in runs)),
        "real_time_factor_min": float(min(r["real_time_factor"] for r in runs)),
    }


# ---------------------------------------------------------------------- tables
def _status_cell(row: dict[str, Any]) -> str:
    reasons = list(row["reasons"].values())
    if not reasons:
        return ""
    first = reasons[0]
    return first if len(first) < 90 else first[:87] + "..."


def _false_cue_cell(channels: dict[str, Any] | None) -> str:
    """Above-threshold false cues (:func:`mpc_cueing.metrics.false_cue_events`): all six
    channels, then the roll and pitch rates (the cues tilt coordination gives away)."""
    if not channels:
        return "—"
    total = sum(int(ch["false_cues"]) for ch in channels.values())
    return f"{total} / {channels['omega_x']['false_cues']} / {channels['omega_y']['false_cues']}"


def _roll_pitch_rms_cell(channels: dict[str, Any] | None) -> str:
    """Perceived roll- and pitch-rate RMS errors, deg/s."""
    if not channels:
        return "—"
    return " / ".join(fmt(None if channels[c]["rms_error"] is None
                          else channels[c]["rms_error"] * RAD2DEG) for c in ("omega_x", "omega_y"))


def tuned_table(algorithm: str, platform: str) -> str | None:
    """The package-data file of the shipped tuned table ``algorithm`` runs with on ``platform``
    (:func:`mpc_cueing.tuned.tuned_path`: matched by geometry and limits), if any.

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm.
    platform : str
        The platform's preset name or TOML file.

    Returns
    -------
    str or None
        ``mpc_cueing/tuned/<file>``, or None when no shipped table applies.
    """
    path = tuned_path(algorithm, platform)
    return None if path is None else f"mpc_cueing/tuned/{path.name}"


def platform_tables(platform: str, plat: dict[str, Any]) -> str:
    """The markdown of one platform: summary, per-channel and per-scenario tables."""
    scen = plat["scenarios"]
    base = plat["baseline"]
    rows = plat["rows"]
    lines = [f"## {platform}\n",
             f"Scenarios: {', '.join(scen)}. Ratios are to `{base}` on the same platform and "
             f"scenario (geometric mean over scenarios; worst in brackets)."
             if base else f"Scenarios: {', '.join(scen)}. No baseline row: ratios undefined."]
    if base:
        table = tuned_table(plat["rows"][base]["algorithm"], platform)
        lines.append(f"`{base}` runs with the tuned parameters of `{table}`." if table else
                     f"`{base}` runs with its default (untuned) parameters: no tuned table is "
                     f"shipped for this platform.")
    lines.append("")
    head = ["algorithm", "score (thr)", "ratio", "f RMS ratio", "f RMS (m/s²)",
            "ω RMS (deg/s)", "ω_x / ω_y RMS (deg/s)", "false cues (all / ω_x / ω_y)",
            "workspace", "actuator", "violations", "clamps",
            "step ms median / p99 / max", "real-time x"]
    body = []
    for label, row in rows.items():
        s = row.get("summary") or {}
        if not s:
            body.append([label] + ["—"] * (len(head) - 2) + [_status_cell(row) or "—"])
            continue
        ps = row["per_scenario"]
        f_rms = _mean([d["f_rms"] for d in ps.values()])
        w_rms = _mean([d["omega_rms"] for d in ps.values()])
        fc = _false_cue_cell(s["channels"])
        ratio = fmt_ratio(s["ratio"])
        if s["ratio_worst"] is not None and len(ps) > 1:
            ratio += f" [{fmt_ratio(s['ratio_worst'])}]"
        f_ratio = fmt_ratio(s["f_ratio"])
        if s["f_ratio_worst"] is not None and len(ps) > 1:
            f_ratio += f" [{fmt_ratio(s['f_ratio_worst'])}]"
        label_cell = label + (" (partial)" if row["reasons"] else "")
        body.append([label_cell, fmt(s["score"]), ratio, f_ratio, fmt(f_rms),
                     fmt(None if w_rms is None else w_rms * RAD2DEG),
                     _roll_pitch_rms_cell(s["channels"]), fc,
                     f"{100 * s['workspace_peak']:.0f} %", f"{100 * s['actuator_peak']:.0f} %",
                     s["violations"], s["clamps"],
                     f"{fmt(s['solve_ms_median'])} / {fmt(s['solve_ms_p99'])} / "
                     f"{fmt(s['solve_ms_max'])}", fmt(s["real_time_factor_min"])])
    lines.append(markdown_table(head, body))
    # per channel
    units = ["m/s²"] * 3 + ["deg/s"] * 3
    scale = [1.0] * 3 + [RAD2DEG] * 3
    for key, title, conv in (("rms_error", "Perceived RMS error (mean over scenarios)", True),
                             ("correlation", "Correlation of perceived signals (mean)", False),
                             ("lag_s", "Lag of the simulator behind the vehicle, s (mean)",
                              False),
                             ("false_cues", "False cues (total over scenarios)", False)):
        hdr = ["algorithm"] + [f"{c} ({u})" if conv else c
                               for c, u in zip(CHANNELS, units, strict=True)]
        body = []
        for label, row in rows.items():
            s = row.get("summary") or {}
            if not s:
                continue
            cells = []
            for j, ch in enumerate(CHANNELS):
                v = s["channels"][ch][key]
                if key in ("correlation", "lag_s"):
                    cells.append("—" if v is None else f"{v:.2f}")
                else:
                    cells.append(fmt(v * scale[j] if (conv and v is not None) else v))
            body.append([label] + cells)
        lines += [f"### {title}\n", markdown_table(hdr, body)]
    # workspace per DOF
    dofs = [d for d in POSE_NAMES
            if any(d in (r.get("summary") or {}).get("workspace_by_dof", {})
                   for r in rows.values())]
    if dofs:
        body = []
        for label, row in rows.items():
            s = row.get("summary") or {}
            if not s:
                continue
            body.append([label] + [f"{100 * s['workspace_by_dof'].get(d, 0.0):.0f} %"
                                   for d in dofs])
        lines += ["### Peak workspace use per DOF (fraction of the limit)\n",
                  markdown_table(["algorithm"] + dofs, body)]
    # per scenario
    for sc in scen:
        body = []
        for label, row in rows.items():
            d = row["per_scenario"].get(sc)
            if d is None:
                why = row["reasons"].get(sc, "not run")
                body.append([label, "—", "—", "—", "—", "—", "—", "—", "—", why[:90]])
                continue
            diag = d.get("diagnostics") or {}
            note = "; ".join(f"{diag[k]} {what} of {diag.get('steps', '?')} steps"
                             for k, what in (("fallbacks", "fallbacks"),
                                             ("projected_moves", "moves made safe"))
                             if isinstance(diag.get(k), int) and diag[k])
            body.append([label, fmt(d["score"]), fmt_ratio(d["ratio"]), fmt_ratio(d["f_ratio"]),
                         fmt_ratio(d["omega_ratio"]), _roll_pitch_rms_cell(d.get("channels")),
                         _false_cue_cell(d.get("channels")),
                         f"{100 * max(d['workspace_use'].values(), default=0.0):.0f} %",
                         d["violations"], note])
        lines += [f"### {sc}\n",
                  markdown_table(["algorithm", "score", "ratio", "f RMS ratio", "ω RMS ratio",
                                  "ω_x / ω_y RMS (deg/s)", "false cues (all / ω_x / ω_y)",
                                  "workspace", "violations", "note"], body)]
    return "\n".join(lines) + "\n"


def headline_table(summary: dict[str, Any]) -> str:
    """One table over all platforms: score, ratios, violations and step time per row that ran
    (rows that do not apply to a platform are in that platform's table, with the reason)."""
    head = ["platform", "algorithm", "score (thr)", "ratio to classical", "f RMS ratio",
            "ω_x / ω_y RMS (deg/s)", "false cues (all / ω_x / ω_y)", "violations",
            "step ms median / max"]
    body = []
    for p, plat in summary.items():
        for label, row in plat["rows"].items():
            s = row.get("summary") or {}
            if not s:
                continue  # not applicable here: the platform's own table says why
            body.append([p, label, fmt(s["score"]), fmt_ratio(s["ratio"]),
                         fmt_ratio(s["f_ratio"]), _roll_pitch_rms_cell(s["channels"]),
                         _false_cue_cell(s["channels"]), s["violations"],
                         f"{fmt(s['solve_ms_median'])} / {fmt(s['solve_ms_max'])}"])
    return markdown_table(head, body)


#: The transient-rich scenarios (of the MPC's specific-force target).
TRANSIENT_SCENARIOS = ("brake", "lane-change", "city")


def targets_table(platform: str, plat: dict[str, Any]) -> str | None:
    """The MPC's targets, measured on this platform: ``hold`` score ratio <= 0.8 and
    specific-force ratio <= 0.6 on the transient-rich scenarios, ``oracle`` score ratio <= 0.55,
    ``oracle`` within 15 % of ``mpc-offline``, zero violations. None when the rows are
    missing."""
    rows, base = plat["rows"], plat["baseline"]
    hold, oracle, off = (rows.get("mpc (hold)"), rows.get("mpc (oracle)"), rows.get(OFFLINE))
    if base is None or not (hold or oracle):
        return None
    body = []

    def add(what: str, value: float | None, limit: float, fmt_v: Any = fmt_ratio) -> None:
        ok = "—" if value is None else ("yes" if value <= limit else "no")
        body.append([what, fmt_v(value), fmt_v(limit), ok])

    for label, row, limit in (("mpc (hold)", hold, 0.8), ("mpc (oracle)", oracle, 0.55)):
        if row and row.get("summary"):
            add(f"{label}: score ratio to {base} (geometric mean)", row["summary"]["ratio"],
                limit)
            add(f"{label}: ratio of the mean scores", row["summary"]["ratio_of_mean_scores"],
                limit)
    if hold and hold.get("summary"):
        tr = [d["f_ratio"] for sc, d in hold["per_scenario"].items()
              if sc in TRANSIENT_SCENARIOS and d.get("f_ratio") is not None]
        if tr:
            add("mpc (hold): worst f RMS ratio on brake / lane-change / city", max(tr), 0.6)
    if oracle and off and oracle.get("summary") and off.get("summary"):
        common = [sc for sc in oracle["per_scenario"] if sc in off["per_scenario"]]
        if common:
            r = _geomean([oracle["per_scenario"][sc]["score"] / off["per_scenario"][sc]["score"]
                          for sc in common if off["per_scenario"][sc]["score"] > 0])
            add("mpc (oracle) score / mpc-offline score", r, 1.15)
    for label, row in (("mpc (hold)", hold), ("mpc (oracle)", oracle)):
        if row and row.get("summary"):
            add(f"{label}: limit violations", row["summary"]["violations"], 0,
                fmt_v=lambda v: "—" if v is None else str(int(v)))
    if not body:
        return None
    return (f"### MPC targets (issue 7) on {platform}\n\n"
            + markdown_table(["target", "measured", "limit", "met"], body))


# ---------------------------------------------------------------------- the run
def run_fidelity(suite: FidelitySuite, jobs: int = 1, progress: bool | None = None,
                 engine: Any = None, keep: Sequence[CaseResult] = ()) -> dict[str, Any]:
    """Plan and run a suite; returns the document :func:`write_fidelity` writes.

    Runs on ``engine`` (:class:`mpc_cueing.sweeps.Engine`), else on the enclosing one, else
    as :func:`~mpc_cueing.bench.runner.run_cases` does with ``jobs``. ``keep``: results of an
    earlier run (:func:`~mpc_cueing.bench.runner.load_results`) reported with this run's for
    the cases (platform, row, scenario) this run does not make; they carry no traces, so the
    figures are of this run's platforms only.

    Parameters
    ----------
    suite : FidelitySuite
        What to run: platforms, rows, scenarios, perception, time step.
    jobs : int
        Worker processes when there is no engine.
    progress : bool, optional
        Show a progress bar (None: only on a terminal).
    engine : Engine, optional
        Where the cases run.
    keep : sequence of CaseResult
        Results of an earlier run to report with this run's (see above).

    Returns
    -------
    dict
        ``suite`` (its settings), ``skipped``, ``results`` (list of :class:`CaseResult`),
        ``summary`` (:func:`summarize`), ``wall_s``, ``machine``.
    """
    cases, skipped = plan(suite)
    t0 = time.perf_counter()
    load_start = _load()
    results = run_cases(cases, jobs=jobs, progress=progress, desc=f"fidelity ({suite.name})",
                        engine=engine)
    made = {r.case.key for r in results}
    kept = [replace(r, extra={**r.extra, "kept": True}) for r in keep if r.case.key not in made]
    results = list(results) + kept
    wall = time.perf_counter() - t0
    eng = engine or current_engine()
    where = (eng.description if eng is not None
             else f"{jobs} process(es)" if jobs > 1 else "serial (this process)")
    return {"suite": suite, "skipped": skipped, "results": results,
            "summary": summarize(results, suite.baseline), "wall_s": wall,
            "jobs": eng.n_workers if eng is not None else jobs, "engine": where,
            "machine": machine_description(), "load": [load_start, _load()],
            "kept": len(kept)}


def fidelity_markdown(doc: dict[str, Any]) -> str:
    """The whole fidelity report (every platform) as markdown."""
    suite: FidelitySuite = doc["suite"]
    res = doc["results"]
    n_ok = sum(r.status == "ok" for r in res)
    n_na = sum(r.status == "n/a" for r in res)
    n_err = sum(r.status == "error" for r in res)
    kept = (f" {doc['kept']} of them kept from an earlier run (`--merge`): their wall time "
            "is not in this one's." if doc.get("kept") else "")
    lines = [f"# Fidelity benchmark ({suite.name})\n",
             f"Perception model `{suite.perception}`, dt = {suite.dt} s. {len(res)} runs "
             f"({n_ok} ok, {n_na} not applicable, {n_err} errors) in {doc['wall_s']:.1f} s "
             f"wall time, {doc.get('engine', str(doc['jobs']) + ' process(es)')}"
             + (f" (load average {doc['load'][0]} at the start, {doc['load'][1]} at the end)."
                if doc.get("load") and None not in doc["load"] else ".") + kept,
             "score: RMS over the six channels of the perceived error in perceived thresholds "
             "(lower is better; `neutral`, a motionless platform, is the floor to beat). "
             "Ratios below 1 beat the baseline.\n",
             machine_markdown(doc["machine"])]
    if suite.windows and suite.input_path is None:
        lines.append("Scenarios shortened to the time windows: "
                     + ", ".join(f"{k} {a:g}-{b:g} s" for k, (a, b) in suite.windows.items())
                     + " (each starting at the quietest sample of its first 5 s).\n")
    if suite.max_duration:
        lines.append(f"Every input cut to its first {suite.max_duration:g} s.\n")
    if doc["skipped"]:
        lines.append("Not run: " + "; ".join(f"{s['kind']} `{s['name']}` ({s['reason']})"
                                            for s in doc["skipped"]) + ".\n")
    lines += ["## Headline\n", headline_table(doc["summary"])]
    for p, plat in doc["summary"].items():
        t = targets_table(p, plat)
        if t:
            lines.append(t)
    for p, plat in doc["summary"].items():
        lines.append(platform_tables(p, plat))
    spent: dict[str, list[float]] = {}
    for r in res:
        if r.status == "ok":
            spent.setdefault(r.case.variant.label, []).append(r.wall_s)
    if spent:
        lines += ["## Where the time went\n",
                  "Wall time of the runs in the worker processes (building included), summed "
                  "per row over platforms and scenarios.\n",
                  markdown_table(["algorithm", "runs", "total s", "slowest run s"],
                                 [[k, len(v), f"{sum(v):.0f}", f"{max(v):.1f}"]
                                  for k, v in sorted(spent.items(), key=lambda kv: -sum(kv[1]))])]
    bad = [r for r in res if r.status != "ok"]
    missing = [r for r in bad if r.extra.get("missing")]
    if missing:
        lines.append(f"**{len(missing)} run(s) missing**: they failed on every attempt on the "
                     "engine (an exception or a lost worker; see their reasons under \"Runs "
                     "not made\"); the rows and means above are without them.\n")
    if bad:
        lines.append("## Runs not made\n")
        lines.append(markdown_table(
            ["platform", "algorithm", "scenario", "status", "reason"],
            [[r.case.platform, r.case.variant.label, r.case.scenario, r.status,
              r.reason[:300]] for r in bad]))
    return "\n".join(lines)


def _lean_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary without what the runs' metrics already hold (per-channel details, raw
    diagnostics): the JSON stays small."""
    out: dict[str, Any] = {}
    for p, plat in summary.items():
        rows = {}
        for label, row in plat["rows"].items():
            ps = {sc: {k: v for k, v in d.items() if k not in ("channels", "diagnostics")}
                  for sc, d in row["per_scenario"].items()}
            rows[label] = {**row, "per_scenario": ps}
        out[p] = {**plat, "rows": rows}
    return out


def write_fidelity(doc: dict[str, Any], out_dir: str | Path, figures: bool = True,
                   dpi: int = 72, jobs: int = 1) -> list[Path]:
    """Write ``fidelity.md``, ``fidelity_<platform>.md``, ``fidelity.json`` and the figures.

    Parameters
    ----------
    doc : dict
        What :func:`run_fidelity` returned.
    out_dir : str or Path
        The folder (created); ``figures/`` goes inside it.
    figures : bool
        Also draw the PNG figures.
    dpi : int
        Resolution of the figures.
    jobs : int
        Processes that draw the figures.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [write_text(out / "fidelity.md", fidelity_markdown(doc))]
    for p, plat in doc["summary"].items():
        safe = Path(p).stem
        written.append(write_text(out / f"fidelity_{safe}.md", platform_tables(p, plat)))
    js = {"suite": asdict(doc["suite"]), "wall_s": doc["wall_s"], "jobs": doc["jobs"],
          "engine": doc.get("engine"),
          "missing": [{"platform": r.case.platform, "algorithm": r.case.variant.label,
                       "scenario": r.case.scenario, "reason": r.reason}
                      for r in doc["results"] if r.extra.get("missing")],
          "load": doc.get("load"),
          "machine": doc["machine"], "skipped": doc["skipped"],
          "summary": _lean_summary(doc["summary"]),
          "runs": [r.to_json() for r in doc["results"]]}
    written.append(write_json(out / "fidelity.json", js, compact=True))
    if figures:
        written += fidelity_figures(doc, out / "figures", dpi=dpi, jobs=jobs)
    return written
