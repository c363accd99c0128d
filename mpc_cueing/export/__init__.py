"""Export of tuned parameters: JSON/TOML documents (loadable with ``--config``) and C for
real-time targets.

Public API
----------
:func:`export_document`, :func:`write_document`, :func:`load_document`
    The tuned-gains document of ``mpc_cueing/CONVENTIONS.md`` (:mod:`mpc_cueing.tuned.document`).
:func:`header_text`, :func:`write_header`
    The C header of a filter algorithm: second-order sections per channel at the export's
    sample time, limits, trim, reference step responses, and the classical step function
    (:mod:`mpc_cueing.export.c_header`).
:func:`export_algorithm`
    What ``mpc-cueing export`` does: resolve the parameters (a ``--config`` file, else the
    shipped tuned ones, else the defaults) and write the chosen format.
:func:`resolve_parameters`
    That resolution alone.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..cueing import algorithm_names, make_algorithm
from ..cueing.base import (
    ConfigError,
    check_config_platform,
    find_tuned,
    platform_fingerprint,
    read_config,
)
from ..perception import get_perception
from ..platforms import load_platform
from ..tuned.document import (
    FORMAT,
    FORMAT_VERSION,
    dumps,
    export_document,
    load_document,
    plain,
    write_document,
)
from ..tuning import TRAINING_SCENARIOS, Evaluator, load_scenarios
from .c_header import c_test_program, filters_of, header_text, write_header
from .mpc_codegen import export_mpc_c
from .mpc_daqp_c import export_mpc_daqp_c

__all__ = ["export_document", "write_document", "load_document", "dumps", "plain", "FORMAT",
           "FORMAT_VERSION", "header_text", "write_header", "filters_of", "c_test_program",
           "export_algorithm", "resolve_parameters", "FORMATS", "has_filters",
           "c_exportable"]

#: Formats of :func:`export_algorithm`.
FORMATS = ("json", "toml", "c")


def resolve_parameters(algorithm: str, platform: Any,
                       config: str | os.PathLike[str] | None = None, *,
                       allow_other_platform: bool = False
                       ) -> tuple[dict[str, Any] | None, dict[str, Any] | None, str]:
    """The parameters to export: ``(parameters, source document or None, where from)``.

    From ``config`` (an export document, whose algorithm must match and, unless
    ``allow_other_platform``, whose platform must be ``platform``; or a plain TOML parameter
    table), else the shipped tuned table whose platform has ``platform``'s geometry and limits
    (:func:`mpc_cueing.tuned.find_tuned`), else None (the algorithm's defaults).

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm.
    platform : Platform or str
        The platform, or a preset name or platform file.
    config : str or os.PathLike, optional
        An export document (JSON or TOML) or a plain TOML parameter table.
    allow_other_platform : bool
        Accept a ``config`` exported for another platform.
    """
    plat = load_platform(platform) if isinstance(platform, str) else platform
    if config is not None:
        path = Path(config)
        try:
            doc = load_document(path)
        except ValueError:
            return read_config(path), None, str(path)
        if doc["algorithm"] != algorithm:
            raise ConfigError(f"{path}: tuned for algorithm {doc['algorithm']!r}, not "
                              f"{algorithm!r}")
        if not allow_other_platform:
            check_config_platform(doc, plat, str(path))
        return dict(doc["parameters"]), doc, str(path)
    found = find_tuned(algorithm, plat)
    if found.reason:
        print(f"mpc-cueing: warning: {found.reason}", file=sys.stderr)
    if found.document is not None:
        return dict(found.document["parameters"]), found.document, f"shipped {found.path}"
    return None, None, "defaults"


def has_filters(alg: Any) -> bool:
    """Whether :func:`filters_of` can write an algorithm as C (it is made of linear filters).

    Parameters
    ----------
    alg : CueingAlgorithm
        A built algorithm.
    """
    return (hasattr(alg, "bank") and hasattr(alg.bank, "filters")) or hasattr(
        alg, "channel_filters")


def c_exportable(platform: Any) -> list[str]:
    """The registered algorithms that ``--format c`` exports on a platform.

    Parameters
    ----------
    platform : Platform
        The platform (an algorithm that cannot be built for it is not listed).
    """
    out = []
    for name in algorithm_names():
        if name == "mpc":
            out.append(name)
            continue
        try:
            if has_filters(make_algorithm(name, platform)):
                out.append(name)
        except Exception:  # noqa: BLE001, S112 - not for this platform: not listed
            continue
    return out


def export_algorithm(algorithm: str, platform: str | Any, output: str | os.PathLike[str], *,
                     fmt: str = "json", config: str | os.PathLike[str] | None = None,
                     dt: float | None = None, perception: str = "reid-nahon",
                     scenarios: Sequence[str] | None = None, prefix: str = "MC_",
                     quiet: bool = True, allow_other_platform: bool = False,
                     solver: str | None = None) -> Path:
    """Export an algorithm's parameters for a platform.

    Parameters
    ----------
    algorithm : str
    platform : str or Platform
        Preset name, TOML file or object.
    output : path
        The file to write (a directory for the MPC's C export).
    fmt : {"json", "toml", "c"}
    config : path, optional
        Parameters (an export document or TOML table); default the shipped tuned ones.
    dt : float, optional
        Export sample time, s (default: the document's, else 0.01). The parameters are
        continuous-time SI values: a C header at another ``dt`` is their exact ZOH
        discretisation there.
    perception : str
        Perception model of the score (default the document's when it has one).
    scenarios : sequence of str, optional
        Scenarios to score on when the source has no score valid for this platform, dt and
        perception (default the tuning training set; for ``c`` no scoring unless given: the
        score is only a comment there).
    prefix : str
        C identifier prefix.
    quiet : bool
        Print where the parameters came from and their score on stderr when False.
    allow_other_platform : bool
        Accept a ``config`` tuned for another platform.
    solver : {"daqp", "osqp"}, optional
        The QP solver of the MPC's generated C (:mod:`.mpc_daqp_c`, :mod:`.mpc_codegen`);
        default the controller's backend (``solver.backend``), DAQP unless it is OSQP.

    Returns
    -------
    Path
        What was written.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    plat = load_platform(platform) if isinstance(platform, str) else platform
    params, doc, source = resolve_parameters(algorithm, plat, config,
                                             allow_other_platform=allow_other_platform)
    if doc is not None and dt is None:
        dt = float(doc["dt"])
    dt = 0.01 if dt is None else float(dt)
    if doc is not None and "perception" in doc and perception == "reid-nahon":
        perception = str(doc["perception"])
    model = get_perception(perception)
    alg = make_algorithm(algorithm, plat, dt, model, params)
    if fmt == "c" and algorithm != "mpc" and not has_filters(alg):
        raise ConfigError(f"--format c: algorithm {algorithm!r} has no linear filter blocks to "
                          "write as C; C exports exist for "
                          f"{', '.join(c_exportable(plat))} on {plat.name!r} "
                          "(json or toml export any algorithm's parameters)")
    full = alg.parameters
    fp = platform_fingerprint(plat)
    same = doc is not None and (doc["platform_fingerprint"] == fp
                                if "platform_fingerprint" in doc
                                else doc.get("platform") == plat.name)
    valid = (doc is not None and same
             and abs(float(doc.get("dt", -1)) - dt) <= 1e-12 * dt
             and doc.get("perception") == model.name
             and doc.get("parameters") == full and not scenarios)
    if valid:
        assert doc is not None
        score, scen, scores = float(doc["score"]), list(doc["scenarios"]), doc.get("scores")
    elif fmt == "c" and not scenarios:
        # the score is only a comment in C: not worth minutes of closed-loop runs
        score, scen, scores = None, [], None
    else:
        names = list(scenarios) if scenarios else (
            list(doc["scenarios"]) if doc is not None and doc.get("scenarios")
            else list(TRAINING_SCENARIOS))
        trajs, scen = load_scenarios(names, dt)
        ev = Evaluator(algorithm, plat, trajs, model, fast=False)
        e = ev.evaluate(full, full=True)
        score, scores = e.score, e.scores
    if not quiet:
        sc = "not evaluated" if score is None else f"{score:.4f} over {', '.join(scen)}"
        print(f"{algorithm} on {plat.name}: parameters from {source}; score {sc}",
              file=sys.stderr)
    out = Path(output)
    if fmt in ("json", "toml"):
        tuning = doc.get("tuning") if doc is not None else None
        d = export_document(algorithm, full, platform=plat.name, perception=model.name, dt=dt,
                            scenarios=scen, score=score, scores=scores, tuning=tuning,
                            extra={"source": source, "platform_fingerprint": fp})
        return write_document(d, out, fmt)
    if algorithm == "mpc":
        backend = solver or ("osqp" if getattr(alg, "backend", "daqp") == "osqp" else "daqp")
        if backend not in ("daqp", "osqp"):
            raise ValueError(f"--solver: the MPC's C is generated for 'daqp' or 'osqp', got "
                             f"{backend!r}")
        export = export_mpc_daqp_c if backend == "daqp" else export_mpc_c
        return export(alg, out, score=score, scenarios=scen)
    return write_header(out, alg, platform=plat, score=score, scenarios=scen,
                        perception=model.name, prefix=prefix)
