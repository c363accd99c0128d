"""``mpc-cueing export``: an algorithm's parameters as the tuned-gains document (JSON, TOML)
or as C for a real-time target (:func:`mpc_cueing.export.export_algorithm`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..export import FORMATS, export_algorithm
from ._io import check_outputs

__all__ = ["add_cli", "cmd_export"]


def cmd_export(args: argparse.Namespace) -> int:
    """Run ``mpc-cueing export``: write an algorithm's parameters (:func:`export_algorithm`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of ``export`` (see :func:`add_cli`).

    Returns
    -------
    int
        The exit status, 0.
    """
    out = Path(args.output)
    is_dir_output = args.format == "c" and args.algorithm == "mpc"
    check_outputs({} if is_dir_output else {"--output": out},
                  {"--config": args.config,
                   "--platform": args.platform if Path(args.platform).is_file() else None})
    if is_dir_output and not out.parent.is_dir():
        raise ValueError(f"--output {out}: the folder {out.parent} does not exist")
    fmt = args.format
    scen = ([s.strip() for s in args.scenarios.split(",") if s.strip()]
            if args.scenarios else None)
    path = export_algorithm(args.algorithm, args.platform, out, fmt=fmt, config=args.config,
                            dt=args.dt, perception=args.perception, scenarios=scen,
                            prefix=args.prefix, quiet=False,
                            allow_other_platform=args.allow_other_platform,
                            solver=args.solver)
    print(f"wrote {path}")
    if is_dir_output:
        print(f"build: make -C {path} (portable; NATIVE=1 for this machine's instruction set)")
    return 0


def add_cli(sub: Any) -> None:
    """Add the ``export`` subcommand to the ``mpc-cueing`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.
    """
    p = sub.add_parser("export", help="write tuned parameters as JSON, TOML or C",
                       description=(
                           "Write an algorithm's parameters for a platform: the tuned-gains "
                           "document (json/toml, loadable with --config) or C for a real-time "
                           "target (a header of second-order sections, limits, step responses "
                           "and the step function; for the MPC a directory of generated C). "
                           "Without --config: the shipped tuned parameters of the platform."))
    p.add_argument("--algorithm", default="classical", help="algorithm name")
    p.add_argument("--platform", default="hexapod", help="preset name or FILE.toml")
    p.add_argument("--config", metavar="tuned.json",
                   help="parameters: an export (json/toml) or a TOML parameter table")
    p.add_argument("--format", choices=FORMATS, default="json", help="output format")
    p.add_argument("--output", required=True, metavar="FILE",
                   help="file to write (a directory for --algorithm mpc --format c)")
    p.add_argument("--dt", type=float, help="export sample time, s (default: the config's)")
    p.add_argument("--perception", default="reid-nahon", help="perception model of the score")
    p.add_argument("--scenarios", metavar="A,B,...",
                   help="scenarios to score on when the source carries no valid score")
    p.add_argument("--prefix", default="MC_", help="C identifier prefix (default MC_)")
    p.add_argument("--allow-other-platform", action="store_true",
                   help="accept a --config tuned for another platform")
    p.add_argument("--solver", choices=["daqp", "osqp"], default=None,
                   help="QP solver of the MPC's generated C (default: the controller's "
                        "backend, DAQP)")
    p.set_defaults(func=cmd_export)
