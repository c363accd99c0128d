"""The ``mpc-cueing`` command.

A user's mistake (a bad file, an unknown name, a bad parameter) or a file system's refusal (a
full disk, a missing folder) gets one line on stderr and exit code 2, never a traceback; set
``MPC_CUEING_DEBUG=1`` to see the traceback anyway. Outputs never overwrite an input and are
all-or-nothing (:class:`Outputs`): a run that fails leaves none of its files behind.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ._version import __version__

EXIT_USER_ERROR = 2


class UserError(Exception):
    """A mistake in the command line or its files: reported in one line, exit code 2."""


# ---------------------------------------------------------------------- inputs
def _parse_columns(spec: str | None) -> dict[str, str] | None:
    if not spec:
        return None
    out = {}
    for part in spec.split(","):
        if "=" not in part:
            raise UserError(f"--columns: expected ours=theirs pairs separated by commas, got "
                            f"{part!r}")
        ours, theirs = (s.strip() for s in part.split("=", 1))
        out[ours] = theirs
    return out


def load_input(args: argparse.Namespace) -> Any:
    """The trajectory of ``--input`` (with its unit flags) or ``--scenario``, on the ``--dt``
    grid.

    Every ``--input`` goes through :func:`mpc_cueing.signals.load_telemetry`, whatever the
    flags: the same columns are kept, the same checks run, and what it had to do to the data
    (averaged timestamps, bridged gaps, resampling) is reported on stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (the flags :func:`_add_input_args` adds, and ``--dt``).

    Raises
    ------
    UserError
        For a bad flag value, naming the flag.
    """
    from .signals import DEFAULT_MAX_GAP, ColumnMap, load_telemetry

    dt = args.dt
    if not (dt > 0 and dt < float("inf")):
        raise UserError(f"--dt: expected a positive number of seconds, got {dt:g}")
    if getattr(args, "scenario", None):
        from .vehicle import make_scenario

        return make_scenario(args.scenario, dt=dt)
    if not (args.time_scale > 0 and args.time_scale < float("inf")):
        raise UserError(f"--time-scale: expected a positive factor, got {args.time_scale:g}")
    max_gap = getattr(args, "max_gap", DEFAULT_MAX_GAP)
    if max_gap is not None and not max_gap > 0:
        raise UserError(f"--max-gap: expected a positive number of seconds, got {max_gap:g}")
    path = Path(args.input)
    columns = _parse_columns(args.columns)
    mapping = None
    if (columns is not None or args.force_unit != "m/s^2" or args.rate_unit != "rad/s"
            or args.angle_unit != "rad" or args.time_scale != 1.0
            or args.force_is_acceleration):
        base = {c: c for c in ("t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")}
        mapping = ColumnMap(columns or base, force_unit=args.force_unit,
                            rate_unit=args.rate_unit, angle_unit=args.angle_unit,
                            time_scale=args.time_scale,
                            force_is_acceleration=args.force_is_acceleration)
    traj, report = load_telemetry(path, mapping, dt=dt, allow_large=args.allow_large,
                                  max_gap=max_gap,
                                  allow_implausible=getattr(args, "allow_implausible", False))
    if report.resampled:
        msg = (f"{path}: {report.n_in} rows resampled to {report.n_out} at dt = {dt:g} s "
               f"(source step {report.source_dt:.4g} s")
        if report.held_rows:
            msg += f", {report.held_rows} held rows dropped"
        print(msg + ")", file=sys.stderr)
    for w in report.warnings:
        print(f"mpc-cueing: warning: {path}: {w}", file=sys.stderr)
    return traj


def _add_input_args(p: argparse.ArgumentParser, required: bool = True) -> None:
    src = p.add_mutually_exclusive_group(required=required)
    src.add_argument("--input", metavar="FILE.csv", help="vehicle motion CSV (CONVENTIONS.md)")
    src.add_argument("--scenario", metavar="NAME", help="a built-in scenario (see `scenarios`)")
    p.add_argument("--dt", type=float, default=0.01, help="control step, s (default 0.01)")
    p.add_argument("--force-unit", choices=["m/s^2", "g"], default="m/s^2",
                   help="unit of f_* columns in --input")
    p.add_argument("--rate-unit", choices=["rad/s", "deg/s"], default="rad/s",
                   help="unit of omega_* columns in --input")
    p.add_argument("--angle-unit", choices=["rad", "deg"], default="rad",
                   help="unit of roll/pitch/yaw/beta columns in --input")
    p.add_argument("--time-scale", type=float, default=1.0,
                   help="multiply the input's time by this to get s (0.001 for ms)")
    p.add_argument("--force-is-acceleration", action="store_true",
                   help="the input gives acceleration without gravity: add +g to f_z")
    p.add_argument("--columns", metavar="OURS=THEIRS,...",
                   help="map foreign column names, e.g. t=time,f_x=ax,... ('-' flips a sign)")
    p.add_argument("--allow-large", action="store_true",
                   help="accept samples above 100 m/s^2 or 20 rad/s")
    p.add_argument("--allow-implausible", action="store_true",
                   help="run an input whose time step or gravity is not that of vehicle motion "
                        "in CONVENTIONS.md units (refused by default: f_z far from +g, a time "
                        "step outside 0.1 ms .. 0.5 s)")
    p.add_argument("--max-gap", type=float, default=1.0, metavar="S",
                   help="longest gap without samples bridged by interpolation, s (default 1)")


# ---------------------------------------------------------------------- outputs
def _same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    pa, pb = Path(a), Path(b)
    if pa.resolve() == pb.resolve():
        return True
    try:
        return pa.exists() and pb.exists() and os.path.samefile(pa, pb)
    except OSError:
        return False


def check_outputs(outputs: dict[str, Any], inputs: dict[str, Any] | None = None) -> None:
    """Refuse outputs that would overwrite an input (or each other), that are folders, or whose
    folder does not exist; before any work is done.

    Parameters
    ----------
    outputs, inputs : dict
        Flag name (``--output``) -> path or None (not given). Paths are compared resolved
        (symbolic links, ``..``, relative to the working directory) and as the same file
        (hard links).

    Raises
    ------
    UserError
        Naming both flags and the path.
    """
    given = [(k, v) for k, v in outputs.items() if v]
    for k, v in (inputs or {}).items():
        for name in ([v] if isinstance(v, (str, os.PathLike)) else (v or [])):
            for ko, vo in given:
                if _same_file(vo, name):
                    raise UserError(f"{ko} {vo} is the {k} file {name}: writing it would "
                                    "overwrite your input; choose another output file")
    for i, (k, v) in enumerate(given):
        for k2, v2 in given[:i]:
            if _same_file(v, v2):
                raise UserError(f"{k} and {k2} are the same file {v}; give each output its "
                                "own file")
        if Path(v).is_dir():
            raise UserError(f"{k} {v}: is a folder, expected a file name")
        parent = Path(v).parent
        if not parent.is_dir():
            raise UserError(f"{k} {v}: the folder {parent} does not exist")


class Outputs:
    """All-or-nothing outputs: every file is written to a temporary sibling, and the files are
    moved into place together only when all of them were written (a failing plot, or a full
    disk, leaves none of them behind, and the files that were there are untouched).

    Use ``with Outputs() as out: write(out.path(final)) ...``.
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path(self, final: str | os.PathLike[str]) -> Path:
        """The temporary path to write a final file to (renamed into place on success).

        Parameters
        ----------
        final : str or os.PathLike
            The file the command is asked to write; a device or a pipe is returned as it is.
        """
        import tempfile

        final = Path(final)
        if final.exists() and not final.is_file() and not final.is_dir():
            return final  # a device or a pipe: written in place (atomic_write knows)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part",
                                   dir=final.parent)
        os.close(fd)
        self._pending.append((Path(tmp), final))
        return Path(tmp)

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            try:
                for tmp, final in self._pending:
                    os.replace(tmp, final)
            finally:
                self._discard()
        else:
            if isinstance(exc, OSError) and exc.filename:
                # name the user's file, not the temporary one
                for tmp, final in self._pending:
                    if str(exc.filename) == str(tmp):
                        exc.filename = str(final)
            self._discard()

    def _discard(self) -> None:
        for tmp, final in self._pending:
            if tmp == final:
                continue
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass
        self._pending.clear()


# ---------------------------------------------------------------------- commands
def cmd_simulate(args: argparse.Namespace) -> int:
    """``mpc-cueing simulate``: run an algorithm on a platform, write the output CSV and,
    if asked, the metrics and the figure (all or none).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``simulate``.

    Returns
    -------
    int
        The exit status, 0.
    """
    from .cueing import make_algorithm
    from .harness import result_summary, simulate
    from .perception import get_perception
    from .platforms import load_platform

    check_outputs({"--output": args.output, "--metrics": args.metrics, "--plot": args.plot},
                  {"--input": args.input, "--config": args.config,
                   "--platform": args.platform if Path(args.platform).is_file() else None})
    traj = load_input(args)
    platform = load_platform(args.platform)
    perception = get_perception(args.perception)
    alg = make_algorithm(args.algorithm, platform, traj.dt, perception, config=args.config,
                         allow_other_platform=args.allow_other_platform)
    if args.solver is not None:
        if "solver" not in alg.parameters or "backend" not in alg.parameters["solver"]:
            raise UserError(f"--solver: the {args.algorithm} algorithm has no QP solver "
                            f"(it is an option of --algorithm mpc)")
        params = alg.parameters
        params["solver"]["backend"] = args.solver
        alg = make_algorithm(args.algorithm, platform, traj.dt, perception, parameters=params)
    result = simulate(alg, platform, traj, perception, preview=args.preview,
                      actuator=args.actuator, progress=None if not args.quiet else False)
    with Outputs() as out:
        result.to_csv(out.path(args.output))
        if args.metrics:
            result.write_metrics(out.path(args.metrics))
        if args.plot:
            result.plot(out.path(args.plot))
    print(result_summary(result))
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    """``mpc-cueing list``: the algorithms, platforms, scenarios and perception models.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (no flags).

    Returns
    -------
    int
        The exit status, 0.
    """
    from .cueing import algorithm_class, algorithm_names
    from .perception import perception_names
    from .platforms import load_platform, platform_names

    print("algorithms:")
    for n in algorithm_names():
        print(f"  {n:22s} {algorithm_class(n).description}")
    print("platforms:")
    for n in platform_names():
        print(f"  {n:22s} {load_platform(n).describe()}")
    print("scenarios:")
    _print_scenarios()
    print("perception models:")
    for n in perception_names():
        print(f"  {n}")
    return 0


def _print_scenarios() -> None:
    from .vehicle import SCENARIOS

    for n, spec in SCENARIOS.items():
        print(f"  {n:22s} {spec.duration:6.1f} s  {spec.description}")
    from . import vehicle

    for n, spec in getattr(vehicle, "EXTRA_SCENARIOS", {}).items():
        print(f"  {n:22s} {spec.duration:6.1f} s  {spec.description}")


def cmd_scenarios(args: argparse.Namespace) -> int:
    """``mpc-cueing scenarios``: the scenarios and the test-signal grammar.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (no flags).

    Returns
    -------
    int
        The exit status, 0.
    """
    _print_scenarios()
    from . import vehicle

    extra = getattr(vehicle, "TEST_SIGNAL_HELP", None)
    if extra:
        print(extra)
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    """``mpc-cueing scenario NAME --output FILE.csv``: write a scenario's trajectory CSV.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``name``, ``dt``, ``output``).

    Returns
    -------
    int
        The exit status, 0.
    """
    from .vehicle import make_scenario

    check_outputs({"--output": args.output})
    traj = make_scenario(args.name, dt=args.dt)
    traj.to_csv(args.output)
    print(f"{args.output}: {traj.n} samples, {traj.duration:.2f} s")
    return 0


def cmd_platform_show(args: argparse.Namespace) -> int:
    """``mpc-cueing platform show NAME``: print a preset's platform file (TOML) to stdout.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``name``).

    Returns
    -------
    int
        The exit status, 0.
    """
    from .platforms import preset_toml

    sys.stdout.write(preset_toml(args.name))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``mpc-cueing`` argument parser with every subcommand."""
    p = argparse.ArgumentParser(prog="mpc-cueing", description=(
        "Motion cueing for motion simulators: MPC (CasADi + OSQP) against classical washout "
        "and the literature's controllers, in perceived terms."))
    p.add_argument("--version", action="version", version=f"mpc-cueing {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="run one algorithm on one platform and input")
    _add_input_args(s)
    s.add_argument("--platform", default="hexapod", help="preset name or FILE.toml")
    s.add_argument("--algorithm", default="classical", help="see `mpc-cueing list`")
    s.add_argument("--config", metavar="FILE.toml", help="algorithm parameters (TOML or export)")
    s.add_argument("--allow-other-platform", action="store_true",
                   help="accept a --config tuned for another platform")
    s.add_argument("--preview", choices=["auto", "oracle", "hold", "decay", "vehicle", "lap"],
                   default="auto",
                   help="how the future reference is predicted (default auto: the best real-time "
                        "mode the input allows: lap on a circuit (a lap_distance column), "
                        "vehicle with the driver-input columns steer, throttle, brake, v_x, "
                        "beta, else hold; oracle: the true future, not real time)")
    s.add_argument("--solver", choices=["daqp", "osqp", "piqp"], default=None,
                   help="the MPC's QP backend (default: the configuration's, daqp)")
    s.add_argument("--perception", default="reid-nahon", help="perception model")
    s.add_argument("--actuator", default="ideal", help="actuator model of the platform")
    s.add_argument("--output", required=True, metavar="out.csv")
    s.add_argument("--metrics", metavar="m.json")
    s.add_argument("--plot", metavar="out.png")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("list", help="algorithms, platforms, scenarios, perception models")
    s.set_defaults(func=cmd_list)

    s = sub.add_parser("scenarios", help="the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("scenario", help="write a built-in scenario as a trajectory CSV")
    s.add_argument("name")
    s.add_argument("--output", required=True, metavar="FILE.csv")
    s.add_argument("--dt", type=float, default=0.01)
    s.set_defaults(func=cmd_scenario)

    s = sub.add_parser("platform", help="platform presets")
    psub = s.add_subparsers(dest="platform_command", required=True)
    ps = psub.add_parser("show", help="print a preset as TOML (copy, edit, load with "
                         "--platform FILE.toml)")
    ps.add_argument("name")
    ps.set_defaults(func=cmd_platform_show)
    _add_extra_commands(sub)
    return p


def _add_extra_commands(sub: Any) -> None:
    """Commands defined beside the code they drive: bench, tune, export, run, replay, papers,
    identify."""
    from . import bench, export, tuning
    from .platforms import railyaw_identify
    from .reproduce import cli as reproduce_cli
    from .runtime import cli as runtime_cli

    for mod in (bench, tuning, export, runtime_cli, reproduce_cli, railyaw_identify):
        mod.add_cli(sub)


def _os_error_message(exc: OSError) -> str:
    import errno

    where = exc.filename if exc.filename else None
    what = exc.strerror or str(exc)
    msg = f"{where}: {what}" if where else what
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        msg += " (the disk is full: free some space, or write elsewhere; nothing was written)"
    return msg


def _show_warning(message: Any, category: Any, filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    print(f"mpc-cueing: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mpc-cueing`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; None for ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 on success, non-zero with a one-line message on stderr otherwise.
    """
    import warnings

    from ._threads import pin_blas_threads
    from .cueing.base import ConfigError
    from .platforms.base import PlatformError
    from .signals import TrajectoryError

    parser = build_parser()
    args = parser.parse_args(argv)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    pin_blas_threads()  # one BLAS thread: the real-time path's (see mpc_cueing._threads)
    try:
        return int(args.func(args) or 0)
    except (UserError, TrajectoryError, ConfigError, PlatformError, ValueError) as exc:
        if os.environ.get("MPC_CUEING_DEBUG"):
            raise
        print(f"mpc-cueing: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:
        # a missing file, a full disk, a folder where a file belongs: the user's to fix
        if os.environ.get("MPC_CUEING_DEBUG"):
            raise
        print(f"mpc-cueing: error: {_os_error_message(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("mpc-cueing: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
