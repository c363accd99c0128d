"""``mpc-cueing bench``: the fidelity suite, the OMCT and the speed suite, and the sweep
engine's options that ``tune`` shares."""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..bench.fidelity import (
    FULL,
    QUICK,
    SMOKE,
    headline_table,
    run_fidelity,
    targets_table,
    write_fidelity,
)
from ..bench.omct import OmctConfig, write_omct
from ..bench.omct import run_omct as _run_omct
from ..bench.report import machine_description, machine_markdown, write_json, write_text
from ..bench.runner import load_results
from ..bench.speed import SpeedConfig, speed_targets, write_speed
from ..bench.speed import run_speed as _run_speed
from ..cueing.base import ConfigError
from ..harness import PREVIEW_MODES
from ..perception import get_perception
from ..signals import load_telemetry
from ..sweeps import Engine

__all__ = ["add_cli", "cmd_bench", "split_names", "suites_to_run", "add_engine_options",
           "engine_from_args"]


def add_engine_options(p: argparse.ArgumentParser, jobs_alias: bool = True) -> None:
    """Add the sweep engine's options to a parser (:mod:`mpc_cueing.sweeps`).

    ``--workers N`` and ``--scheduler ADDRESS``, and the deprecated, hidden ``--jobs N`` (an
    alias of ``--workers``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    jobs_alias : bool
        Add the ``--jobs`` alias too.
    """
    g = p.add_argument_group("engine (Dask; pip install \"mpc-cueing[distributed]\")")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run on a local Dask cluster of N worker processes (default 1: "
                        "serial, in this process)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a running Dask cluster: its scheduler's address "
                        "(tcp://host:8786) or scheduler file (.json)")
    if jobs_alias:
        g.add_argument("--jobs", type=int, default=None, help=argparse.SUPPRESS)


def engine_from_args(args: argparse.Namespace) -> Any:
    """The sweep engine the command-line options ask for (not started).

    ``--jobs N`` is read as ``--workers N`` with a deprecation warning on stderr;
    ``--workers -1`` is every core.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments with the options of :func:`add_engine_options` (missing ones are
        taken as not given).

    Returns
    -------
    Engine
        The :class:`~mpc_cueing.sweeps.Engine`, to be used in a ``with`` block.

    Raises
    ------
    ConfigError
        If ``--jobs`` and ``--workers`` disagree, the worker count is below 1 (other than
        -1), or a cluster is asked for without Dask's ``distributed``.
    """
    workers = getattr(args, "workers", None)
    jobs = getattr(args, "jobs", None)
    if jobs is not None:
        print("mpc-cueing: warning: --jobs is deprecated; use --workers", file=sys.stderr)
        if workers is not None and workers != jobs:
            raise ConfigError(f"--jobs {jobs} and --workers {workers} disagree; give --workers")
        workers = jobs
    if workers is None:
        workers = 1
    if workers == -1:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"--workers: expected a whole number >= 1 (or -1: every core), "
                          f"got {workers}")
    return Engine(workers=workers, scheduler=getattr(args, "scheduler", None))


def split_names(values: list[str] | None) -> list[str] | None:
    """The names of a repeatable option that also takes comma lists.

    ``["a,b", "c"]`` gives ``["a", "b", "c"]``; blanks are dropped.

    Parameters
    ----------
    values : list of str, optional
        The option's values as argparse collected them (``action="append"``).

    Returns
    -------
    list of str or None
        The names, in order; None when there are none.
    """
    if not values:
        return None
    out = []
    for v in values:
        out.extend(s.strip() for s in v.split(",") if s.strip())
    return out or None


def add_cli(sub: Any) -> None:
    """Add the ``bench`` subcommand to the ``mpc-cueing`` command line.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The main parser's subparsers (what ``ArgumentParser.add_subparsers`` returns).
    """
    p = sub.add_parser(
        "bench", help="benchmarks: MPC vs classical washout and the papers' controllers",
        description=(
            "Fidelity (perceived error, ratio to the classical washout, workspace), the "
            "Objective Motion Cueing Test (--omct) and MPC speed (--speed). With no suite "
            "option: the quick fidelity suite (a few minutes). Results: markdown tables, JSON "
            "and PNG figures in --output-dir."))
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true",
                      help="representative subset (default): hexapod + rpz-3dof; brake, "
                           "lane-change, city (shortened); neutral, classical, "
                           "mpc hold/vehicle/oracle, mpc-offline")
    size.add_argument("--full", action="store_true",
                      help="every algorithm x scenario x platform; with no suite option also "
                           "the OMCT and the speed suite at full size")
    size.add_argument("--smoke", action="store_true",
                      help="the quick suite's rows on 3 s of each scenario (tests)")
    p.add_argument("--platform", "--platforms", action="append", metavar="NAME[,NAME]",
                   dest="platforms", help="platform preset(s) or FILE.toml (repeatable)")
    p.add_argument("--algorithm", "--algorithms", action="append", metavar="NAME[,NAME]",
                   dest="algorithms", help="algorithm(s) (repeatable or comma list)")
    p.add_argument("--scenario", "--scenarios", action="append", metavar="NAME[,NAME]",
                   dest="scenarios", help="scenario(s) (repeatable or comma list)")
    p.add_argument("--input", metavar="FILE.csv",
                   help="your telemetry (mpc_cueing/CONVENTIONS.md trajectory CSV) instead of "
                        "scenarios")
    p.add_argument("--allow-implausible", action="store_true",
                   help="run an --input whose time step or gravity is not that of vehicle "
                        "motion in mpc_cueing/CONVENTIONS.md units (refused by default)")
    p.add_argument("--max-gap", type=float, default=1.0, metavar="S",
                   help="longest gap in --input bridged by interpolation, s (default 1)")
    p.add_argument("--preview", action="append", metavar="MODE[,MODE]",
                   help="preview modes for algorithms that use one: oracle, hold, decay, "
                        "vehicle, lap (repeatable; default: quick hold,vehicle,oracle; full "
                        "hold,decay,vehicle,oracle)")
    p.add_argument("--perception", default="reid-nahon", help="perception model "
                   "(default reid-nahon)")
    p.add_argument("--baseline", default="classical",
                   help="row the ratios are taken against (default classical)")
    p.add_argument("--dt", type=float, default=0.01, help="control step, s (default 0.01)")
    p.add_argument("--max-duration", type=float, metavar="S",
                   help="use only the first S seconds of every input")
    p.add_argument("--output-dir", default="bench-results", metavar="DIR",
                   help="where tables, JSON and figures go (default bench-results/)")
    p.add_argument("--omct", action="store_true", help="also run the OMCT frequency test")
    p.add_argument("--speed", action="store_true", help="also run the MPC speed suite")
    p.add_argument("--no-fidelity", action="store_true",
                   help="skip the fidelity suite (with --omct and/or --speed)")
    p.add_argument("--no-omct", action="store_true", help="with --full: skip the OMCT")
    p.add_argument("--no-speed", action="store_true", help="with --full: skip the speed suite")
    p.add_argument("--no-figures", action="store_true", help="tables and JSON only")
    p.add_argument("--merge", metavar="FIDELITY.json",
                   help="keep an earlier run's results for the cases (platform, row, "
                        "scenario) this run does not make, and report them together: rerun "
                        "one platform or row and rewrite the whole report")
    p.add_argument("--dpi", type=int, default=72, help="PNG resolution (default 72)")
    add_engine_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_bench)


def _suite(args: argparse.Namespace) -> Any:
    base = FULL if args.full else SMOKE if args.smoke else QUICK
    suite = replace(base, perception=args.perception, dt=args.dt, baseline=args.baseline)
    for attr in ("platforms", "algorithms", "scenarios"):
        names = split_names(getattr(args, attr))
        if names is not None:
            suite = replace(suite, **{attr: names})
    previews = split_names(args.preview)
    if previews is not None:
        bad = [m for m in previews if m not in PREVIEW_MODES]
        if bad:
            raise ConfigError(f"--preview: unknown mode(s) {', '.join(bad)}; expected "
                              f"{', '.join(PREVIEW_MODES)}")
        suite = replace(suite, previews=previews)
    if args.input:
        suite = replace(suite, input_path=str(_clean_input(args)), scenarios=None, windows={})
    if args.max_duration is not None:
        if not args.max_duration > 0:
            raise ValueError("--max-duration must be positive")
        suite = replace(suite, max_duration=args.max_duration)
    return suite


def _clean_input(args: argparse.Namespace) -> Path:
    """``--input`` read by the one reader (:func:`mpc_cueing.signals.load_telemetry`: its checks,
    its resampling) and written on the ``--dt`` grid as ``<output-dir>/input/<name>.csv``, the
    file the runs read: the input as the benchmark saw it."""
    path = Path(args.input)
    if not path.is_file():
        raise FileNotFoundError(f"--input: {path}: no such file")
    traj, report = load_telemetry(path, dt=args.dt, max_gap=getattr(args, "max_gap", 1.0),
                                  allow_implausible=getattr(args, "allow_implausible", False))
    for w in report.warnings:
        print(f"mpc-cueing: warning: {path}: {w}", file=sys.stderr)
    folder = Path(args.output_dir) / "input"
    folder.mkdir(parents=True, exist_ok=True)
    clean = folder / f"{path.stem}.csv"
    if clean.resolve() == path.resolve():
        raise ValueError(f"--input {path} is inside --output-dir's input folder: writing the "
                         "resampled copy would overwrite it; choose another --output-dir")
    return traj.to_csv(clean)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run ``mpc-cueing bench``: the suites the options select, and write their results.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of ``bench`` (see :func:`add_cli`).

    Returns
    -------
    int
        The exit status, 0.

    Raises
    ------
    ValueError
        If the perception model is unknown or ``--dt`` is not a positive number.
    ConfigError
        If the engine options are bad (see :func:`engine_from_args`).
    """
    get_perception(args.perception)  # fail early on a bad name
    engine = engine_from_args(args)
    if not (args.dt > 0 and math.isfinite(args.dt)):
        raise ValueError(f"--dt: expected a positive number of seconds, got {args.dt:g}")
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    suite = _suite(args)
    with engine:
        return _bench(args, suite, out, engine)


def suites_to_run(args: argparse.Namespace) -> tuple[bool, bool]:
    """Whether ``bench`` runs the OMCT and the speed suite besides the fidelity suite.

    Parameters
    ----------
    args : argparse.Namespace
        Its ``full``, ``omct``, ``speed``, ``no_fidelity``, ``no_omct`` and ``no_speed``.

    Returns
    -------
    (bool, bool)
        (OMCT, speed): each when asked for by name, or with ``--full`` and none of the
        three named unless skipped with ``--no-omct`` / ``--no-speed``.
    """
    explicit = args.omct or args.speed or args.no_fidelity
    run_omct = args.omct or (args.full and not explicit and not args.no_omct)
    run_speed = args.speed or (args.full and not explicit and not args.no_speed)
    return bool(run_omct), bool(run_speed)


def _bench(args: argparse.Namespace, suite: Any, out: Path, engine: Any) -> int:
    """The suites of ``cmd_bench``, run on ``engine``."""
    progress = False if args.quiet else None
    t_all = time.perf_counter()
    jobs = engine.n_workers
    written: list[Path] = []
    index: list[str] = []
    run_omct, run_speed = suites_to_run(args)
    if not args.no_fidelity:
        print(f"fidelity suite '{suite.name}' ...", file=sys.stderr)
        keep = []
        if args.merge:
            keep = load_results(args.merge)
        doc = run_fidelity(suite, progress=progress, engine=engine, keep=keep)
        written += write_fidelity(doc, out, figures=not args.no_figures, dpi=args.dpi,
                                  jobs=jobs)
        print(headline_table(doc["summary"]))
        bad = [r for r in doc["results"] if r.status == "error"]
        for r in bad:
            print(f"error: {r.case.platform} / {r.case.variant.label} / {r.case.scenario}: "
                  f"{r.reason}", file=sys.stderr)
        missing = [r for r in bad if r.extra.get("missing")]
        if missing:
            print(f"fidelity: {len(missing)} run(s) missing (failed twice on the engine); "
                  "their rows say so in fidelity.md and fidelity.json", file=sys.stderr)
        print(f"fidelity: {len(doc['results'])} runs in {doc['wall_s']:.1f} s wall time",
              file=sys.stderr)
        index += [f"## Fidelity ({suite.name}): {len(doc['results'])} runs, "
                  f"{doc['wall_s']:.0f} s wall time, {engine.description}\n",
                  "Score: RMS perceived error in perceived thresholds (lower is better); "
                  "ratios to `classical` on the same platform and scenario (geometric mean "
                  "over the scenarios). Details: [fidelity.md](fidelity.md).\n",
                  headline_table(doc["summary"])]
        index += [t for p, plat in doc["summary"].items()
                  if (t := targets_table(p, plat))]
        figs = sorted(f.name for f in written if f.suffix == ".png")
        if figs:
            index.append("Figures: " + ", ".join(f"[{n}](figures/{n})" for n in figs) + "\n")
    if run_omct:
        cfg = OmctConfig.for_suite(suite, full=args.full)
        print("OMCT ...", file=sys.stderr)
        odoc = _run_omct(cfg, jobs=jobs, progress=progress)
        written += write_omct(odoc, out, figures=not args.no_figures, dpi=args.dpi)
        print(f"OMCT: {len(odoc['results'])} runs in {odoc['wall_s']:.1f} s wall time",
              file=sys.stderr)
        index.append(f"## OMCT: {len(odoc['results'])} runs, {odoc['wall_s']:.0f} s wall "
                     f"time\n\nGain and phase per axis and algorithm: [omct.md](omct.md); "
                     + ", ".join(f"[Bode plot {p}](figures/omct_{Path(p).stem}.png)"
                                 for p in odoc["curves"]) + ".\n")
    if run_speed:
        scfg = SpeedConfig.for_suite(suite, full=args.full)
        print("speed suite ...", file=sys.stderr)
        sdoc = _run_speed(scfg, progress=progress)
        written += write_speed(sdoc, out, figures=not args.no_figures, dpi=args.dpi)
        print(f"speed: {sdoc['wall_s']:.1f} s wall time", file=sys.stderr)
        index.append(f"## Speed: {sdoc['wall_s']:.0f} s wall time\n\nStep times against "
                     "horizon and DOF count, the same QPs by other solvers as ratios to the "
                     "in-run OSQP: [speed.md](speed.md).\n")
        t = speed_targets(sdoc)
        if t:
            index.append(t)
    machine = machine_description()
    written.append(write_json(out / "machine.json", machine))
    total = time.perf_counter() - t_all
    command = getattr(args, "command_line", None) or shlex.join(
        [Path(sys.argv[0]).name, *sys.argv[1:]])
    head = ["# Benchmark results\n",
            f"Written by `{command}` in {total:.0f} s wall time.\n",
            machine_markdown(machine)]
    written.append(write_text(out / "index.md", "\n".join(head + index) + "\n"))
    size = sum(p.stat().st_size for p in written if p.exists())
    print(f"wrote {len(written)} files ({size / 1e6:.2f} MB) to {out}/ in {total:.1f} s",
          file=sys.stderr)
    return 0
