"""The ``mpc-cueing`` command.

A user's mistake (a bad file, an unknown name, a bad parameter) gets one line on stderr and exit
code 2, never a traceback; set ``MPC_CUEING_DEBUG=1`` to see the traceback anyway.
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
    """The trajectory of ``--input`` (with unit flags) or ``--scenario``, on the ``--dt`` grid."""
    from .signals import ColumnMap, Trajectory, load_telemetry

    dt = args.dt
    if getattr(args, "scenario", None):
        from .vehicle import make_scenario

        return make_scenario(args.scenario, dt=dt)
    path = Path(args.input)
    columns = _parse_columns(args.columns)
    plain = (columns is None and args.force_unit == "m/s^2" and args.rate_unit == "rad/s"
             and not args.force_is_acceleration)
    if plain:
        traj = Trajectory.from_csv(path, allow_large=args.allow_large)
        if traj.is_uniform() and abs(traj.dt - dt) <= 1e-9 * dt:
            return traj
    base = {c: c for c in ("t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")}
    mapping = ColumnMap(columns or base, force_unit=args.force_unit, rate_unit=args.rate_unit,
                        angle_unit=args.angle_unit, time_scale=args.time_scale,
                        force_is_acceleration=args.force_is_acceleration)
    traj, report = load_telemetry(path, mapping, dt=dt, allow_large=args.allow_large)
    msg = (f"{path}: {report.n_in} rows resampled to {report.n_out} at dt = {dt} s "
           f"(source step {report.source_dt:.4g} s")
    if report.duplicate_times or report.held_rows:
        msg += f", {report.duplicate_times} duplicate times, {report.held_rows} held rows"
    if report.gaps:
        msg += f", {len(report.gaps)} gaps bridged"
    print(msg + ")", file=sys.stderr)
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


# ---------------------------------------------------------------------- commands
def cmd_simulate(args: argparse.Namespace) -> int:
    from .cueing import make_algorithm
    from .harness import result_summary, simulate
    from .perception import get_perception
    from .platforms import load_platform

    traj = load_input(args)
    platform = load_platform(args.platform)
    perception = get_perception(args.perception)
    alg = make_algorithm(args.algorithm, platform, traj.dt, perception, config=args.config)
    if args.solver is not None:
        if "solver" not in alg.parameters or "backend" not in alg.parameters["solver"]:
            raise UserError(f"--solver: the {args.algorithm} algorithm has no QP solver "
                            f"(it is an option of --algorithm mpc)")
        params = alg.parameters
        params["solver"]["backend"] = args.solver
        alg = make_algorithm(args.algorithm, platform, traj.dt, perception, parameters=params)
    for out in (args.output, args.metrics, args.plot):
        if out and not Path(out).parent.exists():
            raise UserError(f"{out}: the folder {Path(out).parent} does not exist")
    result = simulate(alg, platform, traj, perception, preview=args.preview,
                      actuator=args.actuator, progress=None if not args.quiet else False)
    result.to_csv(args.output)
    if args.metrics:
        result.write_metrics(args.metrics)
    if args.plot:
        result.plot(args.plot)
    print(result_summary(result))
    return 0


def cmd_list(args: argparse.Namespace) -> int:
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


def cmd_scenarios(args: argparse.Namespace) -> int:
    _print_scenarios()
    from . import vehicle

    extra = getattr(vehicle, "TEST_SIGNAL_HELP", None)
    if extra:
        print(extra)
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    from .vehicle import make_scenario

    traj = make_scenario(args.name, dt=args.dt)
    traj.to_csv(args.output)
    print(f"{args.output}: {traj.n} samples, {traj.duration:.2f} s")
    return 0


def cmd_platform_show(args: argparse.Namespace) -> int:
    from .platforms import preset_toml

    sys.stdout.write(preset_toml(args.name))
    return 0


def build_parser() -> argparse.ArgumentParser:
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
    s.add_argument("--preview", choices=["oracle", "hold", "decay"], default="hold",
                   help="how the future reference is predicted (default hold: real time)")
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
    """Commands defined beside the code they drive: bench, tune, export."""
    from . import bench, export, tuning

    for mod in (bench, tuning, export):
        mod.add_cli(sub)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mpc-cueing`` console script."""
    from ._threads import pin_blas_threads
    from .cueing.base import ConfigError
    from .platforms.base import PlatformError
    from .signals import TrajectoryError

    parser = build_parser()
    args = parser.parse_args(argv)
    pin_blas_threads()  # one BLAS thread: the real-time path's (see mpc_cueing._threads)
    try:
        return int(args.func(args) or 0)
    except (UserError, TrajectoryError, ConfigError, PlatformError, ValueError,
            FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        if os.environ.get("MPC_CUEING_DEBUG"):
            raise
        print(f"mpc-cueing: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("mpc-cueing: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
