"""The fidelity suite's markdown: the per-platform tables, the headline and targets tables and
the shipped-tuning table, from the summaries of :func:`mpc_cueing.bench.fidelity.summarize`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..constants import CHANNELS, POSE_NAMES
from ..tuned import tuned_path
from .fidelity_summary import RAD2DEG, _geomean, _mean
from .report import (
    fmt,
    fmt_ratio,
    machine_markdown,
    markdown_table,
)
from .runner import OFFLINE

if TYPE_CHECKING:  # annotations only: the suite's module imports this one
    from .fidelity import FidelitySuite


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
    """The markdown of one platform: summary, per-channel and per-scenario tables.

    Parameters
    ----------
    platform : str
        The platform's name (preset or TOML file).
    plat : dict
        Its summary: ``summarize(...)[platform]``.
    """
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
    (rows that do not apply to a platform are in that platform's table, with the reason).

    Parameters
    ----------
    summary : dict
        The summaries by platform, :func:`~mpc_cueing.bench.fidelity_summary.summarize`'s.
    """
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
    missing.

    Parameters
    ----------
    platform : str
        The platform's name (preset or TOML file).
    plat : dict
        Its summary: ``summarize(...)[platform]``.
    """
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


def fidelity_markdown(doc: dict[str, Any]) -> str:
    """The whole fidelity report (every platform) as markdown.

    Parameters
    ----------
    doc : dict
        The suite's document: ``suite``, ``results``, ``summary``, wall time and machine, as
        :func:`~mpc_cueing.bench.fidelity.run_fidelity` returns it.
    """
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
