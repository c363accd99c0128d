"""Regenerate the shipped tuned tables ``mpc_cueing/tuned/<platform>-<algorithm>.json``.

The command (:mod:`mpc_cueing.cli.ship`)::

    python -m mpc_cueing.cli.ship [--algorithm classical|mpc] [--platforms hexapod,rpz-3dof]
                                  [--maxiter 25] [--popsize 20] [--seed 0]
                                  [--workers N | --scheduler ADDRESS]

:func:`ship_tables` runs :func:`mpc_cueing.tuning.tune_algorithm` for the algorithm (default
the classical washout; ``--algorithm mpc`` tunes the MPC in real time, ``hold``: its
held-preview weights, decay times and false-cue hinge,
:data:`~mpc_cueing.tuning.space.HOLD_SPACES`) on each platform over
:data:`~mpc_cueing.tuning.TRAINING_SCENARIOS` (full length unless windows ``name[A:Bs]`` are
given, dt = 0.01 s, Reid & Nahon perception, all channel weights 1, zero violations and zero
clamps), and writes the export document with the tuning record (seed, budget, wall time, start
and default scores) into the package's ``tuned`` folder; an MPC table keeps only the searched
keys and those of the table it replaces (:func:`with_table_keys`). ``--starts FILE.json`` adds
designed parameter sets to every initial population; ``--search KEY,...`` searches only some
keys, the rest staying at the start's values. The same command with the same seed gives the
same files, whatever the
engine (serial, ``--workers N`` local Dask processes, or a cluster at ``--scheduler``).

The classical washout reads its table itself (:func:`~mpc_cueing.cueing.classical.
classical_defaults`), and so does the MPC (merged over its defaults, found by the platform's
fingerprint); the benchmark records the table it ran with
(:func:`mpc_cueing.bench.runner.tuned_overrides`). One MPC evaluation is four closed-loop MPC
runs, so a search in the MPC's whole held-preview space is a job for a cluster; on a small
budget ``--search`` a few keys, ``--popsize`` a small designed population, ``--maxiter 0`` and
``--local N --local-xtol 0.08`` a coarse Powell refinement from its best member.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..cueing.base import find_tuned
from ..perception import get_perception
from ..platforms import load_platform
from ..tuned import platform_fingerprint
from ..tuned.document import load_document, write_document
from . import ACTIVE_THRESHOLD, START_OFFSETS, Evaluator, load_scenarios, tune_algorithm
from .space import parameter_space

__all__ = ["SHIP_PLATFORMS", "tuned_folder", "rescore", "ship_tables", "searched_only",
           "with_table_keys"]

#: Platforms the classical washout is tuned for (every shipped preset it applies to; the
#: ideal 6-DOF platform has no limits to tune against).
SHIP_PLATFORMS: tuple[str, ...] = ("hexapod", "hexapod-scale", "rpz-3dof", "rail-yaw-2dof",
                                   "vehicle-4post")


def tuned_folder() -> Path:
    """The package's ``tuned`` folder (in the source tree of an editable install)."""
    return Path(__file__).resolve().parent.parent / "tuned"


def rescore(folder: Path, algorithm: str = "classical") -> list[str]:
    """Re-score the shipped tables of an algorithm with the current code, in place.

    Every table is run through the harness again and its ``score``, ``scores`` and
    feasibility record (the parameters are kept) and the preset's fingerprint
    (:func:`~mpc_cueing.cueing.base.platform_fingerprint`: the table applies to platforms of
    that geometry and limits) are rewritten, so that ``--config`` round trips stay exact
    after a change of the algorithm or the platforms.

    Parameters
    ----------
    folder : Path
        Folder of the tables (``<platform>-<algorithm>.json``).
    algorithm : str
        Registry name of the algorithm whose tables are re-scored.

    Returns
    -------
    list of str
        One summary line per table (old and new score, feasibility).
    """
    lines = []
    for path in sorted(folder.glob(f"*-{algorithm}.json")):
        doc = load_document(path)
        plat = load_platform(doc["platform"])
        trajs, labels = load_scenarios(doc["scenarios"], float(doc["dt"]))
        ev = Evaluator(algorithm, plat, trajs, get_perception(doc["perception"]), fast=False)
        e = ev.evaluate(doc["parameters"], full=True)
        old = doc["score"]
        # the table stays valid for the preset as it is now: rescoring it is the check
        doc["platform_fingerprint"] = platform_fingerprint(plat)
        doc["score"], doc["scores"] = e.score, e.scores
        t = doc.setdefault("tuning", {})
        t.update(feasible=e.feasible, violations=e.violations, clamps=e.clamps,
                 peak_use=e.peak_use,
                 active_limits=sorted(k for k, v in e.peak_use.items()
                                      if v >= ACTIVE_THRESHOLD))
        write_document(doc, path)
        lines.append(f"{path.name}: score {old:.4f} -> {e.score:.4f}, feasible {e.feasible}")
    return lines


def searched_only(doc: dict[str, Any]) -> dict[str, Any]:
    """A tuned document whose ``parameters`` keep only what its tuning searched.

    The shipped MPC tables hold only the searched keys (a list element's key keeps its whole
    list), because the MPC merges its table over its own defaults: a complete table would
    freeze the horizon and the solver settings at the values of the day it was tuned.

    Parameters
    ----------
    doc : dict
        A tuned-gains document with ``parameters`` and the ``tuning.searched`` record.

    Returns
    -------
    dict
        A copy with the reduced ``parameters`` (the document itself when it records no
        searched keys).
    """
    searched = (doc.get("tuning") or {}).get("searched") or {}
    if not searched:
        return doc
    out: dict[str, Any] = {}
    for key in searched:
        path = key.split("[", 1)[0].split(".")
        src: Any = doc["parameters"]
        dst = out
        for part in path[:-1]:
            src = src[part]
            dst = dst.setdefault(part, {})
        dst[path[-1]] = copy.deepcopy(src[path[-1]])
    return {**doc, "parameters": out}


def _pick(full: Mapping[str, Any], template: Mapping[str, Any]) -> dict[str, Any]:
    """``full``'s values of the keys ``template`` has (nested tables recursed into)."""
    out: dict[str, Any] = {}
    for k, v in template.items():
        if k not in full:
            continue
        if isinstance(v, Mapping) and isinstance(full[k], Mapping):
            out[k] = _pick(full[k], v)
        else:
            out[k] = copy.deepcopy(full[k])
    return out


def _union(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of both nested tables, ``b``'s values where both have one."""
    out = copy.deepcopy(dict(a))
    for k, v in b.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _union(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def with_table_keys(doc: dict[str, Any], table: Mapping[str, Any] | None) -> dict[str, Any]:
    """A tuned MPC document reduced to its searched keys and those of the table it replaces.

    The search started from the shipped table (the MPC merges it over its defaults), so a
    key that table sets and the search did not move is part of what was tuned: dropping it
    would ship the defaults' value, which the search never ran.

    Parameters
    ----------
    doc : dict
        A tuned-gains document with the complete ``parameters`` and ``tuning.searched``.
    table : mapping, optional
        The parameters of the table the search started from (None: none).

    Returns
    -------
    dict
        A copy whose ``parameters`` are the searched keys' values over the table's keys'.
    """
    reduced = searched_only(doc)
    if not table:
        return reduced
    kept = _union(_pick(doc["parameters"], table), reduced["parameters"])
    return {**reduced, "parameters": kept}


def ship_tables(algorithm: str, platforms: Sequence[str], scenarios: Sequence[str],
                out: Path, *, maxiter: int = 25, popsize: int = 20, seed: int = 0,
                duration: float | None = None, local_maxfev: int = 0,
                warm: Path | None = None, engine: Any = None,
                starts: Sequence[Mapping[str, Any]] = (),
                start_offsets: Sequence[float] | None = None,
                search: Sequence[str] | None = None,
                local_xtol: float = 1e-3,
                ranges: Mapping[str, tuple[float, float]] | None = None) -> list[Path]:
    """Tune an algorithm on each platform and write one table per platform.

    A platform with no feasible parameters gets no table (said on stderr).

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm (``classical`` or ``mpc``).
    platforms : sequence of str
        Preset names; each table is ``<out>/<platform>-<algorithm>.json``.
    scenarios : sequence of str
        The training scenarios.
    out : Path
        The folder the tables are written to.
    maxiter, popsize, seed, duration, local_maxfev
        See :func:`mpc_cueing.tuning.tune_algorithm`.
    warm : Path, optional
        A folder of earlier tables of the same names, added to the initial population.
    engine : Engine, optional
        A distributed :class:`~mpc_cueing.sweeps.Engine`; None: serial, in this process.
    starts : sequence of dict
        Designed parameter sets (partial tables over the algorithm's defaults, SI) added to
        every platform's initial population after the warm table.
    start_offsets : sequence of float, optional
        Where the feasibility-only runs start (:func:`~mpc_cueing.tuning.offset_slices`);
        None: :data:`~mpc_cueing.tuning.START_OFFSETS`, empty: none.
    search : sequence of str, optional
        Search only these keys of the algorithm's space (dotted keys or prefixes ending in
        ``.``, in this order; those a platform's DOFs have no use for are left out there),
        the rest fixed at the start's values: a small budget spent on the parameters that
        matter. None: the whole space.
    local_xtol : float
        The Powell refinement's line-search tolerance (:func:`~mpc_cueing.tuning.tune`).
    ranges : mapping of str to (float, float), optional
        Narrower ranges of some searched keys (dotted key -> ``(low, high)``, SI; e.g. no
        rotation weight below the default's 1, so that the search cannot buy the training
        set's forces with rotation that a rough road turns into false cues).

    Returns
    -------
    list of Path
        The tables written.
    """
    written = []
    for name in platforms:
        first, warm_doc = [], None
        if warm is not None:
            wp = Path(warm) / f"{name}-{algorithm}.json"
            if wp.is_file():
                warm_doc = load_document(wp)
                first.append(warm_doc["parameters"])
        space = None
        if search or ranges:
            space = parameter_space(algorithm, None, preview="hold")
            if search:
                space = space.only(search)
            space = space.narrowed(ranges or {}).restrict(load_platform(name).dofs)
        res = tune_algorithm(algorithm, name, list(scenarios), duration=duration, seed=seed,
                             maxiter=maxiter, popsize=popsize, progress=None, engine=engine,
                             extra_starts=[*first, *(dict(s) for s in starts)],
                             local_maxfev=local_maxfev, local_xtol=local_xtol, space=space,
                             start_offsets=(START_OFFSETS if start_offsets is None
                                            else tuple(start_offsets)))
        print(res.summary(), flush=True)
        if not res.feasible:
            print(f"{name}: no feasible parameters; not written", file=sys.stderr)
            continue
        doc = res.to_document()
        if algorithm == "mpc":
            doc = with_table_keys(doc, find_tuned("mpc", load_platform(name)).parameters)
        if warm_doc is not None:
            prev = warm_doc.get("tuning", {})
            doc["tuning"]["warm_start"] = {
                "note": "an earlier run of this command, in the initial population",
                "score": warm_doc["score"], "nfev": prev.get("nfev"),
                "wall_time_s": prev.get("wall_time_s"),
                "itself_warm_started": prev.get("warm_start") is not None}
        path = write_document(doc, out / f"{name}-{algorithm}.json")
        print(f"wrote {path}", flush=True)
        written.append(path)
    return written
