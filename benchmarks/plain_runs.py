"""The MPC's step as a user sees it: plain single ``mpc-cueing simulate`` runs, every step timed.

One ordinary run per row, nothing repeated and nothing taken as a minimum: the per-step
``solve_ms`` column of the run's output CSV (the algorithm's whole ``step``, wall time). Rows:
the tuned classical washout (the machine's noise floor, timed in the same session), the MPC on
its default backend (DAQP with soft rows), DAQP with the slacks as variables, and OSQP finished
by DAQP; hexapod, Reid & Nahon, 100 Hz, ``--preview hold``. Inputs: built-in scenarios and a
phone-like log made from the city scenario (10 Hz, timestamps jittered by up to 30 % of the
period, two dropouts, noise, force in g and rates in deg/s, read back through the CLI's
telemetry reader and resampled to 100 Hz), which is what users bring.

Run on a quiet machine (writes ``benchmarks/results/plain_runs.md`` and ``.json``)::

    python benchmarks/plain_runs.py --scenarios city,phone
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.report import machine_description, machine_markdown
from mpc_cueing.vehicle import make_scenario

OUT = Path(__file__).resolve().parent / "results"
G = 9.80665
ROWS: dict[str, tuple[str, list[str]]] = {
    "classical": ("classical", []),
    "mpc, DAQP (default: soft rows)": ("mpc", []),
    "mpc, DAQP, slacks as variables": ("mpc", ["--config", "SLACKS"]),
    "mpc, OSQP finished by DAQP": ("mpc", ["--solver", "osqp"]),
}
PHONE_COLUMNS = "t=time_ms,f_x=ax,f_y=ay,f_z=az,omega_x=gx,omega_y=gy,omega_z=gz"


def phone_log(path: Path, seed: int = 0, rate: float = 10.0) -> Path:
    """Write the phone-like log of the city scenario (see the module docstring)."""
    rng = np.random.default_rng(seed)
    tr = make_scenario("city")
    step = 1.0 / rate
    t = np.cumsum(np.full(int(tr.duration * rate), step)
                  + rng.uniform(-0.3, 0.3, int(tr.duration * rate)) * step)
    t = t[t < tr.t[-1]]
    keep = ~(((t > 30.0) & (t < 30.5)) | ((t > 75.0) & (t < 75.8)))
    t = t[keep]
    f = np.column_stack([np.interp(t, tr.t, tr.f[:, i]) for i in range(3)])
    w = np.column_stack([np.interp(t, tr.t, tr.omega[:, i]) for i in range(3)])
    f = (f + rng.normal(0.0, 0.05, f.shape)) / G
    w = np.rad2deg(w + rng.normal(0.0, 0.005, w.shape))
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["time_ms", "ax", "ay", "az", "gx", "gy", "gz"])
        for k in range(t.size):
            wr.writerow([f"{(t[k] + 1234.5) * 1000.0:.0f}", *(f"{v:.6f}" for v in f[k]),
                         *(f"{v:.5f}" for v in w[k])])
    return path


def run(alg: str, extra: list[str], source: list[str], out: Path) -> dict[str, Any]:
    """One plain ``simulate`` run; the step-time statistics of its ``solve_ms`` column."""
    cmd = [sys.executable, "-m", "mpc_cueing.cli", "simulate", *source, "--platform",
           "hexapod", "--algorithm", alg, "--preview", "hold", "--output", str(out), *extra]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed: {done.stderr.strip()[-500:]}")
    wall = time.perf_counter() - t0
    with open(out) as fh:
        ms = np.array([float(r["solve_ms"]) for r in csv.DictReader(fh)])
    return {"steps": int(ms.size), "median": float(np.median(ms)),
            "p99": float(np.percentile(ms, 99)), "p99.9": float(np.percentile(ms, 99.9)),
            "max": float(ms.max()), "over_5ms": int((ms > 5).sum()),
            "over_10ms": int((ms > 10).sum()), "run_s": wall,
            "summary": done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="city,phone",
                    help="comma list of built-in scenarios and/or 'phone'")
    ap.add_argument("--output-dir", type=Path, default=OUT)
    args = ap.parse_args(argv)
    doc: dict[str, Any] = {"machine": machine_description(), "rows": {},
                           "command": f"python benchmarks/plain_runs.py --scenarios "
                                      f"{args.scenarios}"}
    with tempfile.TemporaryDirectory() as tmp:
        slacks = Path(tmp) / "slacks.toml"
        slacks.write_text("[solver.daqp]\nsoft_slacks = false\n")
        for sc in args.scenarios.split(","):
            if sc == "phone":
                log = phone_log(Path(tmp) / "phone.csv")
                source = ["--input", str(log), "--columns", PHONE_COLUMNS, "--time-scale",
                          "0.001", "--force-unit", "g", "--rate-unit", "deg/s"]
            else:
                source = ["--scenario", sc]
            for label, (alg, extra) in ROWS.items():
                extra = [str(slacks) if e == "SLACKS" else e for e in extra]
                r = run(alg, extra, source, Path(tmp) / "run.csv")
                doc["rows"][f"{sc} | {label}"] = r
                print(f"{sc} | {label}: median {r['median']:.3f} ms, p99.9 "
                      f"{r['p99.9']:.2f}, max {r['max']:.2f}, {r['over_5ms']} > 5 ms",
                      flush=True)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "plain_runs.json").write_text(json.dumps(doc, indent=1) + "\n")
    (args.output_dir / "plain_runs.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0


def markdown(doc: dict[str, Any]) -> str:
    """The table of every row."""
    lines = ["# The step in plain single runs", "", f"`{doc['command']}`: one ordinary "
             "`mpc-cueing simulate` run per row (hexapod, `--preview hold`), the per-step "
             "`solve_ms` (wall time of the algorithm's step), ms. *phone*: the city "
             "scenario as a 10 Hz phone log (jittered, two dropouts, noisy, g and deg/s) "
             "read through the CLI's telemetry reader.", "",
             "| input | algorithm | steps | median | p99 | p99.9 | max | > 5 ms | > 10 ms |",
             "|:--|:--|--:|--:|--:|--:|--:|--:|--:|"]
    for key, r in doc["rows"].items():
        sc, label = key.split(" | ", 1)
        lines.append(f"| {sc} | {label} | {r['steps']} | {r['median']:.3f} | "
                     f"{r['p99']:.2f} | {r['p99.9']:.2f} | {r['max']:.2f} | "
                     f"{r['over_5ms']} | {r['over_10ms']} |")
    lines += ["", machine_markdown(doc["machine"])]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
