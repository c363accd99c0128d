"""The fidelity suite's aggregation: the runs of each platform and row summarised over the
scenarios (see :mod:`mpc_cueing.bench.fidelity` for what each aggregate is).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..constants import CHANNELS
from .runner import CaseResult

F_CH = CHANNELS[:3]


W_CH = CHANNELS[3:]


RAD2DEG = 180.0 / math.pi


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
