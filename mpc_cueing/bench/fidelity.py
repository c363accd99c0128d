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

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..cueing import algorithm_names
from ..platforms import platform_names
from ..sweeps import current_engine
from ..vehicle import scenario_names
from .fidelity_summary import F_CH as F_CH
from .fidelity_summary import RAD2DEG as RAD2DEG
from .fidelity_summary import W_CH as W_CH
from .fidelity_summary import rotation_rms, specific_force_rms, summarize
from .fidelity_tables import TRANSIENT_SCENARIOS as TRANSIENT_SCENARIOS
from .fidelity_tables import fidelity_markdown, platform_tables
from .fidelity_tables import headline_table as headline_table
from .fidelity_tables import targets_table as targets_table
from .fidelity_tables import tuned_table as tuned_table
from .figures import fidelity_figures
from .report import (
    machine_description,
    write_json,
    write_text,
)
from .runner import OFFLINE, Case, CaseResult, Variant, run_cases, uses_preview
from .speed import _load

__all__ = ["FidelitySuite", "QUICK", "FULL", "SMOKE", "plan", "summarize", "run_fidelity",
           "write_fidelity", "specific_force_rms", "rotation_rms"]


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
    previews: list[str] = field(default_factory=lambda: ["hold", "decay", "vehicle", "oracle"])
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
                      # hold: the current sample only; vehicle: the real-time default on
                      # inputs with the driver's inputs (the scenarios have them)
                      previews=["hold", "vehicle", "oracle"],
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


# ---------------------------------------------------------------------- the run
def run_fidelity(suite: FidelitySuite, jobs: int = 1, progress: bool | None = None,
                 engine: Any = None, keep: Sequence[CaseResult] = ()) -> dict[str, Any]:
    """Plan and run a suite; returns the document :func:`write_fidelity` writes.

    Runs on ``engine`` (:class:`mpc_cueing.sweeps.Engine`), else on the enclosing one, else
    as :func:`~mpc_cueing.bench.runner.run_cases` does with ``jobs``. ``keep``: results of an
    earlier run (:func:`~mpc_cueing.bench.runner.load_results`) reported with this run's for
    the cases (platform, row, scenario) this run does not make, in the earlier run's order
    (this run's results in place of those they redo, its new cases last); they carry no
    traces, so the figures are of this run's platforms only.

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
    # in the earlier run's order, this run's results in place of the ones they redo (a
    # rerun of one row leaves the report's rows and scenarios where they were), new cases last
    fresh = {r.case.key: r for r in results}
    ordered, n_kept = [], 0
    for r in keep:
        if r.case.key in fresh:
            ordered.append(fresh.pop(r.case.key))
        else:
            ordered.append(replace(r, extra={**r.extra, "kept": True}))
            n_kept += 1
    results = ordered + list(fresh.values())
    wall = time.perf_counter() - t0
    eng = engine or current_engine()
    where = (eng.description if eng is not None
             else f"{jobs} process(es)" if jobs > 1 else "serial (this process)")
    return {"suite": suite, "skipped": skipped, "results": results,
            "summary": summarize(results, suite.baseline), "wall_s": wall,
            "jobs": eng.n_workers if eng is not None else jobs, "engine": where,
            "machine": machine_description(), "load": [load_start, _load()],
            "kept": n_kept}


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
