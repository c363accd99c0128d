"""The speed suite's report (:mod:`mpc_cueing.bench.speed`): the targets of issue 21 checked on a
run's document (:func:`speed_targets`), the markdown (:func:`speed_markdown`), the figure and
the files (:func:`write_speed`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cueing import algorithm_class
from ..plotting import new_figure
from .figures import save_png
from .report import fmt, markdown_table, write_json, write_text
from .speed_yardsticks import YARDSTICK_PARAMETERS

if TYPE_CHECKING:
    from .speed import SpeedConfig

__all__ = ["speed_targets", "speed_markdown", "write_speed"]


def _mpc_defaults() -> dict[str, Any]:
    try:
        return dict(algorithm_class("mpc").default_parameters())
    except Exception:  # noqa: BLE001 - not registered: the suite says so elsewhere
        return {}


def speed_targets(doc: dict[str, Any]) -> str | None:
    """The real-time targets on the reference platform at the default horizon, measured in
    plain single runs (what a user's run sees, the machine's spikes included; the
    classical's times in the same run are the noise floor): default backend median <= 0.5
    ms, p99.9 <= 2 ms, no step over 5 ms; OSQP median <= 1 ms, no step over 5 ms; the first
    applied input within 1e-6 of its limit of a tight solution.

    Parameters
    ----------
    doc : dict
        What :func:`~mpc_cueing.bench.speed.run_speed` returned.

    Returns
    -------
    str or None
        The targets' markdown table, or None without a run at the default horizon.
    """
    cfg: SpeedConfig = doc["config"]
    h0 = float(_mpc_defaults().get("horizon", 2.0))
    run = next((r for r in doc["horizon"] if r.get("status") == "ok"
                and abs(r.get("horizon_s", -1) - h0) < 1e-9), None)
    if run is None:
        return None
    body = []
    runs = [run] + [r for r in doc.get("backends", []) if r.get("status") == "ok"]
    for r in runs:
        b = r.get("backend", "?")
        med_lim = 0.5 if b == "daqp" else 1.0
        for clock in ("step_ms", "step_cpu_ms"):
            st = r.get(clock) or {}
            what = "wall" if clock == "step_ms" else "CPU"
            checks = [(f"{b}: step median (ms, {what})", st.get("median"), med_lim),
                      (f"{b}: steps over 5 ms ({what})", st.get("over_5ms"), 0)]
            if b == "daqp":
                checks.insert(1, (f"{b}: step p99.9 (ms, {what})", st.get("p99.9"), 2.0))
            for what_, v, lim in checks:
                if v is not None:
                    body.append([what_, fmt(v), fmt(lim), "yes" if v <= lim else "no"])
    c = (run.get("classical") or {}).get("step_ms") or {}
    if c:
        body.append(["classical (noise floor): step median / p99.9 / max (ms, wall)",
                     f"{fmt(c['median'])} / {fmt(c['p99.9'])} / {fmt(c['max'])}", "", ""])
    y = doc.get("yardsticks") or {}
    fe = ((y.get("routes") or {}).get("osqp (in-run)") or {}).get("first_move_error") or {}
    if fe.get("max") is not None:
        body.append(["first move vs tight PIQP, worst (fraction of the acceleration limit)",
                     f"{fe['max']:.3g}", "1e-6", "yes" if fe["max"] <= 1e-6 else "no"])
    return (f"## MPC real-time targets on {cfg.platform}, horizon {h0:g} s (plain single "
            f"runs)\n\n" + markdown_table(["target", "measured", "limit", "met"], body))


def speed_markdown(doc: dict[str, Any]) -> str:
    """The speed report: sweeps and the yardstick ratio table.

    Parameters
    ----------
    doc : dict
        What :func:`~mpc_cueing.bench.speed.run_speed` returned.

    Returns
    -------
    str
        The markdown of ``speed.md``.
    """
    cfg: SpeedConfig = doc["config"]
    lines = ["# MPC speed\n",
             f"`mpc` with preview `hold` on `{cfg.scenario}` (first {cfg.max_duration:g} s), "
             f"perception `{cfg.perception}`, dt = {cfg.dt} s; one run at a time in one process. "
             f"Step = the harness's wall time of the algorithm's step (update + solve), and its "
             f"CPU time (`time.thread_time`: what the step costs without preemption by other "
             f"processes); QP = the solver call alone. Load average at the start "
             f"{doc.get('load_start', '?')}, at the end {doc.get('load_end', '?')}. Wall time "
             f"{doc['wall_s']:.1f} s.\n"]
    if doc["skipped"]:
        lines.append("Skipped: " + "; ".join(doc["skipped"]) + ".\n")

    def sweep(rows: list[dict[str, Any]], first: str, key: Callable[[dict[str, Any]], Any]
              ) -> str:
        head = [first, "backend", "QP vars x rows", "step ms median", "p99", "p99.9", "max",
                "steps > 5 / > 10 ms", "step CPU ms median / p99 / p99.9 / max",
                "QP ms median", "QP ms max", "iter median / max", "fallbacks", "real-time x",
                "score"]
        body = []
        for r in rows:
            if r.get("status") != "ok":
                body.append([key(r)] + ["—"] * 13 + [r.get("reason", "")[:60]])
                continue
            it, qp = r.get("iterations") or {}, r.get("qp_ms") or {}
            c, w = r.get("step_cpu_ms") or {}, r["step_ms"]
            body.append([key(r), r.get("backend", "?"),
                         f"{r['n_variables']} x {r['n_constraints']}",
                         fmt(w["median"]), fmt(w["p99"]), fmt(w.get("p99.9")), fmt(w["max"]),
                         f"{w.get('over_5ms', '?')} / {w.get('over_10ms', '?')}",
                         f"{fmt(c.get('median'))} / {fmt(c.get('p99'))} / "
                         f"{fmt(c.get('p99.9'))} / {fmt(c.get('max'))}",
                         fmt(qp.get("median")), fmt(qp.get("max")),
                         f"{fmt(it.get('median'))} / {fmt(it.get('max'))}", r["fallbacks"],
                         fmt(r["real_time_factor"]), fmt(r["score"])])
        return markdown_table(head, body)

    if doc["horizon"]:
        lines += [f"## Step time against horizon ({cfg.platform}; the number of move blocks "
                  f"scales with the horizon at the default density)\n",
                  sweep(doc["horizon"], "horizon (s)",
                        lambda r: f"{r.get('horizon_s', '?'):g} "
                                  f"({(r.get('parameters') or {}).get('n_blocks', '?')} blocks)")]
    if doc.get("backends"):
        lines += ["## The other real-time backend on the default problem (same run)\n",
                  sweep(doc["backends"], "horizon (s)", lambda r: f"{r.get('horizon_s', '?'):g}")]
        c = next((r.get("classical") for r in doc["horizon"] if r.get("classical")), None)
        if c:
            w, cp = c["step_ms"], c["step_cpu_ms"]
            lines.append("Classical washout on the same input, same run (the noise floor): "
                         f"step wall median / p99 / p99.9 / max {fmt(w['median'])} / "
                         f"{fmt(w['p99'])} / {fmt(w['p99.9'])} / {fmt(w['max'])} ms, "
                         f"{w['over_5ms']} / {w['over_10ms']} steps over 5 / 10 ms; CPU "
                         f"{fmt(cp['median'])} / {fmt(cp['p99'])} / {fmt(cp['p99.9'])} / "
                         f"{fmt(cp['max'])} ms.\n")
    if doc["dofs"]:
        lines += ["## Step time against DOF count (default horizon)\n",
                  sweep(doc["dofs"], "platform (DOFs)",
                        lambda r: f"{r.get('platform', '?')} ({r.get('dofs', '?')})")]
    t = speed_targets(doc)
    if t:
        lines.append(t)
    y = doc.get("yardsticks")
    if y:
        if y.get("status") == "error":
            lines.append(f"Yardsticks: {y['reason']}\n")
        else:
            lines += [f"## The same QPs by other routes ({y.get('platform')}, {y['n_qps']} "
                      f"consecutive QPs of {y['n_variables']} variables x {y['n_constraints']} "
                      f"rows, from a run with `{json.dumps(YARDSTICK_PARAMETERS)}`: one P over "
                      "the window)\n",
                      "Time per QP as a ratio to the in-run OSQP solve of the same QP "
                      f"(baseline median {fmt(y['baseline_ms']['median'])} ms, max "
                      f"{fmt(y['baseline_ms']['max'])} ms, measured in this run); first-move "
                      "error: max over DOFs of the first block's acceleration minus that of a "
                      "tight PIQP solution, over the DOF's acceleration limit.\n"]
            head = ["route", "ms median", "ms max", "ratio median", "ratio worst",
                    "CPU ratio median / worst", "first-move err median", "first-move err max",
                    "note"]
            body = []
            for name, r in y["routes"].items():
                if r["status"] != "ok":
                    body.append([name, "—", "—", "—", "—", "—", "—", "—",
                                 f"{r['status']}: {r.get('reason', '')}"[:100]])
                    continue
                cr = r.get("cpu_ratio") or {}
                cpu_cell = (f"{cr['median']:.2f}x / {cr['worst']:.2f}x" if cr else "—")
                fe = r["first_move_error"]
                note = f"{r['failures']} failed" if r.get("failures") else ""
                if r.get("n_qps", y["n_qps"]) < y["n_qps"]:
                    note = (note + "; " if note else "") + f"first {r['n_qps']} QPs (time budget)"
                body.append([name, fmt(r["ms"]["median"]), fmt(r["ms"]["max"]),
                             f"{r['ratio']['median']:.2f}x", f"{r['ratio']['worst']:.2f}x",
                             cpu_cell,
                             "—" if fe["median"] is None else f"{100 * fe['median']:.3g} %",
                             "—" if fe["max"] is None else f"{100 * fe['max']:.3g} %", note])
            lines.append(markdown_table(head, body))
    return "\n".join(lines) + "\n"


def _speed_figure(doc: dict[str, Any], path: Path, dpi: int) -> Path | None:
    rows = [r for r in doc["horizon"] if r.get("status") == "ok"]
    drows = [r for r in doc["dofs"] if r.get("status") == "ok"]
    y = doc.get("yardsticks") or {}
    routes = {k: v for k, v in (y.get("routes") or {}).items() if v.get("status") == "ok"}
    if not rows and not drows:
        return None
    fig = new_figure((13, 3.8))
    ax1, ax2, ax3 = fig.subplots(1, 3)
    if rows:
        h = [r["horizon_s"] for r in rows]
        for key, style in (("median", "o-"), ("p99", "s--"), ("max", "^:")):
            ax1.plot(h, [r["step_ms"][key] for r in rows], style, label=f"step {key}")
        ax1.set_xlabel("horizon (s)")
        ax1.set_ylabel("ms")
        ax1.set_yscale("log")
        ax1.legend(fontsize=7)
        ax1.set_title("step time vs horizon", fontsize=9)
    if drows:
        x = np.arange(len(drows))
        ax2.bar(x - 0.2, [r["step_ms"]["median"] for r in drows], 0.4, label="median")
        ax2.bar(x + 0.2, [r["step_ms"]["max"] for r in drows], 0.4, label="max")
        ax2.set_xticks(x, [f"{r['platform']}\n({r['dofs']} DOF)" for r in drows], fontsize=7)
        ax2.set_yscale("log")
        ax2.set_ylabel("ms")
        ax2.legend(fontsize=7)
        ax2.set_title("step time vs platform", fontsize=9)
    if routes:
        names = list(routes)
        x = np.arange(len(names))
        ax3.bar(x - 0.2, [routes[n]["ratio"]["median"] for n in names], 0.4, label="median")
        ax3.bar(x + 0.2, [routes[n]["ratio"]["worst"] for n in names], 0.4, label="worst")
        ax3.axhline(1.0, color="k", lw=0.8)
        ax3.set_xticks(x, names, fontsize=6, rotation=30, ha="right")
        ax3.set_yscale("log")
        ax3.set_ylabel("time / in-run OSQP")
        ax3.legend(fontsize=7)
        ax3.set_title("same QPs, other routes", fontsize=9)
    fig.suptitle("MPC speed", fontsize=10)
    return save_png(fig, path, dpi)


def write_speed(doc: dict[str, Any], out_dir: str | Path, figures: bool = True,
                dpi: int = 72) -> list[Path]:
    """Write ``speed.md``, ``speed.json`` and ``figures/speed.png``.

    Parameters
    ----------
    doc : dict
        What :func:`run_speed` returned.
    out_dir : str or Path
        Folder to write into (created if needed).
    figures : bool
        Draw the figure (needs matplotlib; none when there is nothing to draw).
    dpi : int
        Resolution of the figure.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    js = {k: v for k, v in doc.items() if k != "config"}
    js["config"] = asdict(doc["config"])
    written = [write_text(out / "speed.md", speed_markdown(doc)),
               write_json(out / "speed.json", js)]
    if figures:
        f = _speed_figure(doc, out / "figures" / "speed.png", dpi)
        if f is not None:
            written.append(f)
    return written
