"""Latency and deadline misses of ``mpc-cueing run`` on loopback, and the park time after a
telemetry cut.

A scenario is replayed as live CSV telemetry from a separate process (looped, its time running
on, for as long as ``--duration``) into the runtime, which sends set-points to a UDP socket on
127.0.0.1. Per algorithm it reports the latency from a telemetry packet's arrival to the
set-point computed from it leaving (median, p99, max), the deadline misses (a set-point later
than its tick plus one step), the overruns (steps past their budget) and the solve time. Then
the telemetry is cut in the middle of a slalom and the time from the last packet to the rig
at rest at neutral is measured, with the limits checked on every set-point.

Usage::

    python benchmarks/runtime_latency.py                      # 60 s per algorithm
    python benchmarks/runtime_latency.py --duration 600       # the 10-minute replay
    python benchmarks/runtime_latency.py --algorithms classical --duration 20

Writes ``benchmarks/results/runtime_latency.md`` (``--output``). The latency includes the
jitter buffer (``--buffer-ms``, default that of ``run``): the playhead reads the sample that
arrived one buffer earlier.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import os
import platform as host
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mpc_cueing import __version__  # noqa: E402
from mpc_cueing.cueing import make_algorithm  # noqa: E402
from mpc_cueing.perception import get_perception  # noqa: E402
from mpc_cueing.platforms import load_platform  # noqa: E402
from mpc_cueing.runtime.loop import PARKED, Runtime, RuntimeOptions  # noqa: E402
from mpc_cueing.runtime.record import Recorder  # noqa: E402
from mpc_cueing.runtime.replay import replay  # noqa: E402
from mpc_cueing.runtime.telemetry import TelemetryParser  # noqa: E402
from mpc_cueing.runtime.transport import UdpReceiver, UdpSender  # noqa: E402
from mpc_cueing.signals import Trajectory  # noqa: E402
from mpc_cueing.vehicle import make_scenario  # noqa: E402

DT = 0.01
POSE = ("x", "y", "z", "roll", "pitch", "yaw")


def looped(name: str, duration: float) -> Trajectory:
    """The scenario repeated, its time running on, to at least ``duration`` s."""
    base = make_scenario(name, dt=DT)
    reps = int(np.ceil(duration / base.duration)) + 1
    n = base.n
    ref = np.vstack([base.reference] * reps)
    t = np.arange(n * reps) * DT
    return Trajectory.from_reference(t, ref, name=f"{name} x{reps}")


def _feeder(name: str, duration: float, port: int, start_delay: float) -> None:
    time.sleep(start_delay)
    replay(looped(name, duration), "127.0.0.1", port, "csv", cut_at=duration)


def _record(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, np.ndarray] = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        try:
            out[key] = np.array([float(v) for v in vals])
        except ValueError:
            out[key] = np.array(vals, dtype=object)
    return out


def _session(algorithm: str, platform_name: str, record: Path, buffer_ms: float,
             duration: float | None = None) -> tuple[Runtime, UdpReceiver, threading.Thread]:
    plat = load_platform(platform_name)
    alg = make_algorithm(algorithm, plat, DT, get_perception("reid-nahon"))
    rx = UdpReceiver("127.0.0.1", 0)
    sink = UdpReceiver("127.0.0.1", 0)
    rt = Runtime(alg, plat, rx, TelemetryParser("csv"), UdpSender("127.0.0.1", sink.port),
                 "pose-binary", Recorder(record, plat.n_actuators), None,
                 RuntimeOptions(buffer_s=buffer_ms / 1e3, duration_s=duration,
                                status_interval_s=None))
    drain_stop = threading.Event()

    def drain() -> None:  # the rig's side: read set-points so the socket never fills
        while not drain_stop.is_set():
            sink.read_all(limit=10000)
            time.sleep(0.005)

    th = threading.Thread(target=drain, daemon=True)
    th.start()
    rt._drain_stop = drain_stop  # type: ignore[attr-defined]
    return rt, sink, th


def latency_run(algorithm: str, platform_name: str, scenario: str, duration: float,
                buffer_ms: float, workdir: Path) -> dict[str, Any]:
    """One replay of ``duration`` s through ``run``; its latency and misses."""
    record = workdir / f"runtime_{algorithm}.csv"
    rt, sink, th = _session(algorithm, platform_name, record, buffer_ms,
                            duration=duration + 2.0)
    proc = mp.get_context("fork").Process(target=_feeder,
                                          args=(scenario, duration, rt.receiver.port, 0.5))
    proc.start()
    summary = rt.run()
    proc.join()
    rt._drain_stop.set()  # type: ignore[attr-defined]
    th.join()
    sink.close()
    rt.receiver.close()
    rec = _record(record)
    engaged = (rec["state"] == "running") | (rec["state"] == "engaging")
    lat = rec["latency_ms"][engaged]
    solve = rec["solve_ms"][engaged]
    late = rec["late_ms"] + rec["cycle_ms"]
    pose = np.column_stack([rec[f"sp_{n}"] for n in POSE])
    vel = np.column_stack([rec[f"sp_d{n}"] for n in POSE])
    acc = np.column_stack([rec[f"sp_dd{n}"] for n in POSE])
    violations = load_platform(platform_name).check(pose, vel, acc)
    return {
        "algorithm": algorithm, "engaged_s": float(engaged.sum() * DT),
        "cycles": summary["cycles"], "misses": summary["misses"],
        "overruns": summary["overruns"], "rejected": sum(summary["rejected"].values()),
        "latency": (np.median(lat), np.percentile(lat, 99), lat.max()),
        "solve": (np.median(solve), np.percentile(solve, 99), solve.max()),
        "send_after_tick": (np.median(late), np.percentile(late, 99), late.max()),
        "held": summary["held"], "slips": summary["slips"], "violations": len(violations),
        "violation_kinds": sorted({f"{v.target} {v.quantity} (up to "
                                   f"{max(abs(w.value) / w.limit for w in violations if (w.target, w.quantity) == (v.target, v.quantity)):.2f} x the limit)"  # noqa: E501
                                   for v in violations}),
        "overrun_share": summary["overruns"] / max(1, summary["cycles"]),
    }


def park_run(algorithm: str, platform_name: str, buffer_ms: float, workdir: Path,
             cut_after: float = 2.0) -> dict[str, Any]:
    """Cut the telemetry ``cut_after`` s into the slalom's manoeuvre; time to parked."""
    record = workdir / f"runtime_park_{algorithm}.csv"
    rt, sink, th = _session(algorithm, platform_name, record, buffer_ms)
    loop = threading.Thread(target=rt.run)
    loop.start()
    traj = make_scenario("slalom", dt=DT).slice(200, 800)
    replay(traj, "127.0.0.1", rt.receiver.port, "csv", cut_at=float(traj.t[0]) + cut_after)
    cut = time.monotonic()
    while not (rt.state_name == PARKED and rt.count.parks >= 1):
        time.sleep(0.001)
    parked = time.monotonic() - cut
    rt.request("stop")
    loop.join()
    rt._drain_stop.set()  # type: ignore[attr-defined]
    th.join()
    sink.close()
    rt.receiver.close()
    rec = _record(record)
    i_park = int(np.flatnonzero(np.char.find(rec["events"].astype(str), "park:") >= 0)[0])
    pose = np.column_stack([rec[f"sp_{n}"] for n in POSE])
    vel = np.column_stack([rec[f"sp_d{n}"] for n in POSE])
    acc = np.column_stack([rec[f"sp_dd{n}"] for n in POSE])
    plat = load_platform(platform_name)
    return {"algorithm": algorithm, "to_parked_s": parked,
            "park_path_s": rt.count.park_times_s[0],
            "pose_at_cut": pose[i_park], "speed_at_cut": vel[i_park],
            "violations": len(plat.check(pose, vel, acc))}


def _fmt3(v: tuple[float, float, float]) -> str:
    return " | ".join(f"{x:.2f}" for x in v)


def write_markdown(path: Path, runs: list[dict[str, Any]], parks: list[dict[str, Any]],
                   args: argparse.Namespace, load: tuple[float, float, float]) -> None:
    lines = [
        "# Runtime latency (`mpc-cueing run` on loopback)",
        "",
        f"`python benchmarks/runtime_latency.py --duration {args.duration:g} --scenario "
        f"{args.scenario} --platform {args.platform}`; mpc_cueing {__version__}, Python "
        f"{host.python_version()}, {host.machine()}, {os.cpu_count()} CPUs; load average "
        f"at the start {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1 / 5 / 15 min).",
        "",
        "Telemetry: the scenario looped as CSV datagrams at 100 Hz from a separate process; "
        "set-points: `pose-binary` to a UDP socket on 127.0.0.1. Latency: from a telemetry "
        "packet's arrival to the set-point computed from it leaving, jitter buffer "
        f"{args.buffer_ms:g} ms included. A deadline miss is a set-point that left more than "
        "one step after its tick; an overrun, a step past its budget (70 % of the step), "
        "replaced by the previous plan's next move where the platform can still brake from "
        "it, else by a brake. Violations: limits exceeded by the set-points (position, "
        "velocity, acceleration, actuator length and speed).",
        "",
        "| algorithm | engaged, s | latency median, ms | p99 | max | misses | overruns | "
        "solve median, ms | p99 | max | sent after tick median, ms | p99 | max | held | "
        "violations |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(f"| {r['algorithm']} | {r['engaged_s']:.1f} | {_fmt3(r['latency'])} | "
                     f"{r['misses']} | {r['overruns']} | {_fmt3(r['solve'])} | "
                     f"{_fmt3(r['send_after_tick'])} | {r['held']} | {r['violations']} |")
    for r in runs:
        if r["violations"]:
            lines += ["", f"{r['algorithm']}: {r['overrun_share']:.0%} of the cycles overran; "
                      f"the limits exceeded: {', '.join(r['violation_kinds'])}."]
    lines += [
        "",
        "## Park after a telemetry cut",
        "",
        "The slalom replayed, cut 2 s into the manoeuvre; watchdog 100 ms; the park path at "
        "half the velocity and acceleration limits, through the safety projection.",
        "",
        "| algorithm | last packet to parked, s | park path, s | max pose at the cut "
        "(m, rad) | max pose speed at the cut | violations |",
        "|---|---|---|---|---|---|",
    ]
    for p in parks:
        lines.append(f"| {p['algorithm']} | {p['to_parked_s']:.3f} | {p['park_path_s']:.3f} | "
                     f"{np.abs(p['pose_at_cut']).max():.4f} | "
                     f"{np.abs(p['speed_at_cut']).max():.4f} | {p['violations']} |")
    if load[0] > 1.0:
        lines += ["", f"The machine was shared (load average {load[0]:.1f} on "
                  f"{os.cpu_count()} CPUs): these timings are from a loaded machine."]
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0,
                    help="seconds of replay per algorithm (600: the 10-minute run)")
    ap.add_argument("--algorithms", default="classical,mpc")
    ap.add_argument("--scenario", default="city")
    ap.add_argument("--platform", default="hexapod")
    ap.add_argument("--buffer-ms", type=float, default=10.0)
    ap.add_argument("--output", type=Path,
                    default=ROOT / "benchmarks" / "results" / "runtime_latency.md")
    ap.add_argument("--workdir", type=Path, default=None,
                    help="where the session records go (default: a temporary folder)")
    args = ap.parse_args(argv)
    import tempfile

    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        runs, parks = [], []
        for name in args.algorithms.split(","):
            r = latency_run(name, args.platform, args.scenario, args.duration, args.buffer_ms,
                            work)
            print(f"{name}: latency median/p99/max {_fmt3(r['latency'])} ms, misses "
                  f"{r['misses']}, overruns {r['overruns']}", file=sys.stderr)
            runs.append(r)
            p = park_run(name, args.platform, args.buffer_ms, work)
            print(f"{name}: parked {p['to_parked_s']:.3f} s after the cut", file=sys.stderr)
            parks.append(p)
        write_markdown(args.output, runs, parks, args, load)
    print(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
