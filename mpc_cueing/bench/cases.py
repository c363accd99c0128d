"""The benchmark's cases and results as plain data: an algorithm as a table row
(:class:`Variant`), one run to do (:class:`Case`: only names and numbers, so that it can be sent
to a worker process) and what came back (:class:`CaseResult`), with the JSON file of results
(:func:`load_results`). :mod:`mpc_cueing.bench.runner` runs them.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The signals kept per run for the figures are decimated to at most this many samples.
MAX_TRACE_POINTS = 2500
#: The offline whole-trajectory MPC design (:func:`mpc_cueing.cueing.mpc.solve_offline`): not a
#: registered algorithm (it needs the whole trajectory), run as a row of its own.
OFFLINE = "mpc-offline"


@dataclass(frozen=True)
class Variant:
    """An algorithm as a row of the tables: its registry name and, for algorithms that use a
    preview of the reference, the preview mode.

    Attributes
    ----------
    algorithm : str
        Name in :func:`mpc_cueing.cueing.algorithm_names`.
    preview : str or None
        ``oracle``, ``hold`` or ``decay`` (see :func:`mpc_cueing.harness.make_preview`); None for
        algorithms that take no preview.
    parameters : tuple of (str, object) pairs
        Parameter overrides (nested dicts flattened to dotted keys are not used: the value may
        itself be a dict); empty for the algorithm's defaults.
    tag : str
        Extra label for a variant with overrides (e.g. ``H=200``).
    """

    algorithm: str
    preview: str | None = None
    parameters: tuple[tuple[str, Any], ...] = ()
    tag: str = ""

    @property
    def label(self) -> str:
        """The row label: ``classical``, ``mpc (hold)``, ``mpc (hold, H=200)``."""
        extra = [s for s in (self.preview, self.tag) if s]
        return f"{self.algorithm} ({', '.join(extra)})" if extra else self.algorithm

    def parameter_dict(self) -> dict[str, Any] | None:
        """The overrides as a dict (None when there are none)."""
        return dict(self.parameters) if self.parameters else None


@dataclass(frozen=True)
class Case:
    """One closed-loop run to make.

    Attributes
    ----------
    platform : str
        Preset name or TOML path (:func:`mpc_cueing.platforms.load_platform`).
    variant : Variant
        The algorithm as a row of the tables (name, preview mode, overrides).
    scenario : str
        Scenario name (:func:`mpc_cueing.vehicle.make_scenario`) or, with ``input_path``, the
        label of the user's file.
    perception : str
        Perception model name (:func:`mpc_cueing.perception.get_perception`).
    dt : float
        Control step, s.
    input_path : str or None
        A trajectory CSV to use instead of a scenario.
    max_duration : float or None
        Keep only the first ``max_duration`` seconds of the input (after ``window``).
    window : (float, float) or None
        Keep only the samples with ``start <= t <= stop`` (s; time is not shifted).
    keep_trace : bool
        Return the decimated signals for the figures.
    tuned : bool
        Run an algorithm of :data:`TUNED_BY_BENCH` with its shipped tuned table for the
        platform, when there is one (:func:`tuned_overrides`); the variant's own parameters
        override it.
    """

    platform: str
    variant: Variant
    scenario: str
    perception: str = "reid-nahon"
    dt: float = 0.01
    input_path: str | None = None
    max_duration: float | None = None
    window: tuple[float, float] | None = None
    keep_trace: bool = True
    tuned: bool = True

    @property
    def key(self) -> tuple[str, str, str]:
        """(platform, row label, scenario)."""
        return (self.platform, self.variant.label, self.scenario)


@dataclass
class CaseResult:
    """What a worker hands back for one :class:`Case`.

    Attributes
    ----------
    case : Case
        The run this is the result of.
    status : str
        ``ok``, ``n/a`` (the algorithm does not apply: the reason says why) or ``error``.
    reason : str
        Why a case is ``n/a`` or ``error``; empty when ``ok``.
    metrics : dict or None
        :meth:`mpc_cueing.harness.SimulationResult.metrics` of the run.
    trace : dict of ndarray or None
        Decimated ``t``, ``perceived_reference``, ``perceived_simulated``, ``pose`` (N, 6).
    wall_s : float
        Wall time of the case in the worker (building included), s.
    build_s : float
        Of which building the algorithm, s.
    extra : dict
        More facts of the run: ``tuned`` (the shipped tuned table used, by file name);
        ``missing`` and ``attempts`` for a case that failed on every attempt on the engine.
    """

    case: Case
    status: str
    reason: str = ""
    metrics: dict[str, Any] | None = None
    trace: dict[str, np.ndarray] | None = None
    wall_s: float = 0.0
    build_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON-ready record (no trace)."""
        c = asdict(self.case)
        c["variant"] = self.case.variant.label
        c["algorithm"] = self.case.variant.algorithm
        c["preview"] = self.case.variant.preview
        return {"case": c, "status": self.status, "reason": self.reason,
                "metrics": self.metrics, "wall_s": self.wall_s, "build_s": self.build_s,
                **({"extra": self.extra} if self.extra else {})}


def failed_result(failure: Any) -> Any:
    """The record of a case that failed on every attempt on the engine.

    Parameters
    ----------
    failure : TaskFailure
        The engine's record (:class:`mpc_cueing.sweeps.TaskFailure`) of the case.

    Returns
    -------
    CaseResult or dict
        For a :class:`Case`, a :class:`CaseResult` of status ``error``, the reason naming
        the case's platform, row, scenario and parameters, and ``extra["missing"]``; for
        another job, its own ``failed(reason)`` record if it has one, else a plain
        ``{"status": "error", "reason": ...}``.
    """
    case = failure.item
    if isinstance(case, Case):
        params = case.variant.parameter_dict()
        reason = (f"{failure.reason} (failed {failure.attempts} times on the engine; "
                  f"{case.platform} / {case.variant.label} / {case.scenario}"
                  + (f", parameters {params}" if params else "") + ")")
        return CaseResult(case, "error", reason,
                          extra={"missing": True, "attempts": failure.attempts})
    reason = f"{failure.reason} (failed {failure.attempts} times on the engine; {case!r})"
    failed = getattr(case, "failed", None)
    return failed(reason) if callable(failed) else {"status": "error", "reason": reason}


def _variant_from_label(algorithm: str, preview: str | None, label: str) -> Variant:
    """The :class:`Variant` of a row label (``mpc (hold, H=200)``: the tag after the preview);
    its parameter overrides are not in a label and stay empty."""
    inner = label[len(algorithm) + 2:-1] if label != algorithm else ""
    parts = [s for s in inner.split(", ") if s] if inner else []
    if preview and parts and parts[0] == preview:
        parts = parts[1:]
    return Variant(algorithm, preview, (), ", ".join(parts))


def load_results(path: str | Path) -> list[CaseResult]:
    """The runs of an earlier ``fidelity.json`` (:func:`~.fidelity.write_fidelity`), as
    :class:`CaseResult` records without traces.

    Parameters
    ----------
    path : str or Path
        A ``fidelity.json`` written by ``mpc-cueing bench``.

    Returns
    -------
    list of CaseResult
        One per run, keyed as the run was (:attr:`Case.key`); the variants' parameter
        overrides are not restored (only their labels are in the file).

    Raises
    ------
    ValueError
        If the file is not such a document (it names the file and what is missing).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: not a readable fidelity.json ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("runs"), list):
        raise ValueError(f"{p}: not a fidelity.json of mpc-cueing bench (no 'runs' list)")
    out = []
    for i, r in enumerate(doc["runs"]):
        try:
            c = dict(r["case"])
            variant = _variant_from_label(c.pop("algorithm"), c.pop("preview"),
                                          c.pop("variant"))
            c.pop("variant", None)
            if c.get("window") is not None:
                c["window"] = tuple(c["window"])
            case = Case(variant=variant, **{k: c[k] for k in (
                "platform", "scenario", "perception", "dt", "input_path", "max_duration",
                "window", "keep_trace", "tuned") if k in c})
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{p}: run {i} is not a bench record ({exc})") from None
        out.append(CaseResult(case, r["status"], r.get("reason", ""), r.get("metrics"), None,
                              float(r.get("wall_s", 0.0)), float(r.get("build_s", 0.0)),
                              dict(r.get("extra", {}))))
    return out


def ok_results(results: Iterable[CaseResult]) -> list[CaseResult]:
    """The results with status ``ok``.

    Parameters
    ----------
    results : iterable of CaseResult
        The results of a suite.
    """
    return [r for r in results if r.status == "ok"]
