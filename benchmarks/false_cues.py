"""Rotation against force: the MPC's two knobs on rotation, swept against the tuned classical.

Tilt coordination buys a sustained specific force with a platform rotation; the score weighs
both, so the MPC tilts further and faster than the classical washout's rate-limited tilt
channel. This script measures what each knob costs and buys, per platform, in one preview
mode (the real-time default ``vehicle`` unless ``--preview``):

- ``shipped``: the platform's shipped MPC table as it is (the benchmark's MPC; the rotation
  factor and the hinge weight it has, if among the sweep's, in brackets);
- ``rotation K``: the perceived-error weights of roll and pitch rate (``weights.perceived``
  and ``hold.perceived``, channels omega_x and omega_y) set to ``K`` times the table's weight
  of the same preview on f_x (1 in every shipped table), the rest of the table kept (its
  hinge too);
- ``hinge W``: the false-cue hinge ``false_cue.weight = W``
  (:mod:`mpc_cueing.cueing.mpc.false_cue`) over the shipped table (``hinge 0``: a table's
  hinge off);
- ``tilt W``: the hinge's tilt rows ``false_cue.tilt_weight = W`` over the shipped table: the
  perceived f_z dip of a held tilt, which the MPC's level linearisation does not see.

``--preview offline`` runs the offline design instead (``mpc-offline``: the whole run as one
QP, the future known) with the rotation factors over the MPC's default weights: what the
rotation knob can give when prediction is not the limit.

Each row: geometric-mean score ratio to the classical over the scenarios [worst scenario],
scenarios worse than the classical, above-threshold false cues (all channels, and per
channel), the perceived roll- and pitch-rate RMS errors (mean over the scenarios, deg/s),
violations and clamps. The figure puts every row at (its mean roll and pitch RMS errors over
the classical's, its score ratio): the classical sits at (1, 1), and a row meets issue 22's
rotation and score targets together only in the lower-left box.

Run (writes ``benchmarks/results/false_cues.md``, ``.json`` and ``false_cues.png``)::

    PYTHONPATH=. python benchmarks/false_cues.py --platforms hexapod,vehicle-4post \\
        --rotation 1,3,10,30 --hinge 0,30 --workers 2 --write

Without ``--write`` the table goes to stdout only; ``--output-dir`` writes elsewhere and
``--name`` under another name (``false_cues_tilt`` for the tilt rows' table)::

    PYTHONPATH=. python benchmarks/false_cues.py --platforms hexapod,ideal-6dof \\
        --rotation '' --hinge '' --tilt 30,100,300 --workers 2 --name false_cues_tilt --write
    PYTHONPATH=. python benchmarks/false_cues.py --platforms hexapod --preview offline \\
        --rotation 1,10,30 --hinge '' --workers 2 --name false_cues_offline --write
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mpc_cueing.bench.cases import OFFLINE, Case, Variant
from mpc_cueing.bench.report import markdown_table, write_json, write_text
from mpc_cueing.bench.runner import run_cases
from mpc_cueing.cueing.base import find_tuned, merge_parameters
from mpc_cueing.cueing.mpc.settings import MPCSettings
from mpc_cueing.platforms import load_platform

SCENARIOS = ("brake", "lane-change", "slalom", "step-steer", "city", "lap", "bumpy-road")
CHANNELS = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
RAD2DEG = 180.0 / math.pi
OUT = Path(__file__).resolve().parent / "results"
#: Score-ratio targets of issue 22 in real time (geometric mean over the seven scenarios).
TARGETS = {"hexapod": 0.5, "hexapod-scale": 0.8, "rpz-3dof": 0.8, "vehicle-4post": 0.8,
           "rail-yaw-2dof": 0.95}


def effective_parameters(platform: str) -> dict[str, Any]:
    """The MPC parameters the benchmark runs on ``platform``: its defaults under the
    platform's shipped table."""
    eff = MPCSettings().to_dict()
    tuned = find_tuned("mpc", load_platform(platform)).parameters
    return merge_parameters(eff, tuned) if tuned else eff


def effective_weights(platform: str) -> dict[str, list[float]]:
    """The perceived-error weights (``weights`` and ``hold``) the MPC runs with on
    ``platform``."""
    eff = effective_parameters(platform)
    return {g: [float(v) for v in eff[g]["perceived"]] for g in ("weights", "hold")}


def rotation_weights(platform: str, factor: float) -> dict[str, Any]:
    """MPC overrides that set the roll- and pitch-rate perceived weights of the platform's
    effective parameters to ``factor`` times their f_x weight, in the base and the
    held-preview weights alike."""
    out: dict[str, Any] = {}
    for group, w in effective_weights(platform).items():
        w[3] = w[4] = factor * w[0]
        out[group] = {"perceived": w}
    return out


def cases(platform: str, preview: str, rotation: list[float], hinge: list[float],
          scenarios: list[str], tilt: tuple[float, ...] = ()) -> tuple[list[str], list[Case]]:
    """The row labels and the cases (label-major, scenario-minor) of one platform. A
    rotation factor or a hinge weight the shipped table already has is not run twice: its
    label goes on the ``shipped`` row."""
    shipped = effective_weights(platform)
    same = [k for k in rotation
            if {g: {"perceived": w} for g, w in shipped.items()} == rotation_weights(platform, k)]
    table_hinge = np.broadcast_to(np.asarray(
        effective_parameters(platform)["false_cue"]["weight"], float), (3,))
    same_hinge = [w for w in hinge if np.all(table_hinge == w)]
    rows: list[tuple[str, Variant]] = [
        ("classical", Variant("classical")),
        ("shipped" + "".join(f" (rotation {k:g})" for k in same)
         + "".join(f" (hinge {w:g})" for w in same_hinge), Variant("mpc", preview))]
    for k in rotation:
        if k not in same:
            rows.append((f"rotation {k:g}", Variant("mpc", preview, tuple(
                rotation_weights(platform, k).items()), f"rotation {k:g}")))
    for w in hinge:
        if w not in same_hinge:
            rows.append((f"hinge {w:g}", Variant(
                "mpc", preview, (("false_cue", {"weight": w}),), f"hinge {w:g}")))
    for w in tilt:
        rows.append((f"tilt {w:g}", Variant(
            "mpc", preview, (("false_cue", {"tilt_weight": w}),), f"tilt {w:g}")))
    out = [Case(platform=platform, variant=v, scenario=s, keep_trace=False)
           for _, v in rows for s in scenarios]
    return [label for label, _ in rows], out


def offline_cases(platform: str, rotation: list[float], scenarios: list[str]
                  ) -> tuple[list[str], list[Case]]:
    """:func:`cases` for ``--preview offline``: the offline design (``mpc-offline``, the
    future known, the MPC's default weights: no table applies to it) with the roll- and
    pitch-rate weights at ``K`` times the f_x weight; the hinge has no offline form."""
    base = list(MPCSettings().weights.to_dict()["perceived"])
    rows: list[tuple[str, Variant]] = [("classical", Variant("classical")),
                                       ("offline" + (" (rotation 1)" if 1.0 in rotation
                                                     else ""), Variant(OFFLINE))]
    for k in rotation:
        if k != 1.0:
            w = base.copy()
            w[3] = w[4] = k * w[0]
            rows.append((f"rotation {k:g}", Variant(
                OFFLINE, None, (("weights", {"perceived": w}),), f"rotation {k:g}")))
    out = [Case(platform=platform, variant=v, scenario=s, keep_trace=False)
           for _, v in rows for s in scenarios]
    return [label for label, _ in rows], out


def summarise(label: str, per: dict[str, dict[str, Any]], base: dict[str, dict[str, Any]]
              ) -> dict[str, Any]:
    """One row of the table from the per-scenario metrics of a row and of the classical."""
    ratios = {s: per[s]["score"] / base[s]["score"] for s in per}
    fc = {c: sum(per[s]["channels"][c]["false_cues"] for s in per) for c in CHANNELS}
    return {"row": label,
            "ratio": float(np.exp(np.mean(np.log(list(ratios.values()))))),
            "worst": max(ratios.values()),
            "worst_scenario": max(ratios, key=ratios.get),
            "worse_than_classical": sorted(s for s, r in ratios.items() if r > 1.0),
            "ratios": ratios,
            "false_cues": sum(fc.values()), "false_cues_by_channel": fc,
            "roll_rms_deg_s": float(np.mean([per[s]["channels"]["omega_x"]["rms_error"]
                                             for s in per])) * RAD2DEG,
            "pitch_rms_deg_s": float(np.mean([per[s]["channels"]["omega_y"]["rms_error"]
                                              for s in per])) * RAD2DEG,
            "violations": sum(per[s]["violations"] for s in per),
            "clamps": sum(per[s]["clamps"] for s in per)}


def markdown(platform: str, preview: str, rows: list[dict[str, Any]]) -> str:
    """The table of one platform."""
    cl = rows[0]
    target = TARGETS.get(platform)
    goal = f"<= {target:.2f}x" if target else "none"
    cells = []
    for r in rows:
        fc = r["false_cues_by_channel"]
        by = (f"{r['false_cues']} ({fc['f_x']} {fc['f_y']} {fc['f_z']} / {fc['omega_x']} "
              f"{fc['omega_y']} {fc['omega_z']})")
        if r is cl:
            meets = "-"
        else:
            ok = [target is None or (r["ratio"] <= target and not r["worse_than_classical"]),
                  r["false_cues"] <= cl["false_cues"],
                  r["roll_rms_deg_s"] <= cl["roll_rms_deg_s"] + 1e-9
                  and r["pitch_rms_deg_s"] <= cl["pitch_rms_deg_s"] + 1e-9]
            meets = " / ".join("yes" if o else "no" for o in ok)
        cells.append([r["row"], f"{r['ratio']:.3f}x [{r['worst']:.3f}x]",
                      ", ".join(r["worse_than_classical"]) or "none", by,
                      f"{r['roll_rms_deg_s']:.2f} / {r['pitch_rms_deg_s']:.2f}", meets,
                      f"{r['violations']} / {r['clamps']}"])
    table = markdown_table(
        ["row", "ratio [worst]", "worse than classical",
         "false cues (f_x f_y f_z / roll pitch yaw)", "roll / pitch RMS deg/s",
         "meets score, false cues, rates", "violations / clamps"],
        cells, align="lrlrrlr")
    return f"## {platform} (`{preview}` preview; score target {goal})\n\n" + table


def figure(tables: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Score ratio against the rotation errors over the classical's, one panel per platform."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(tables)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    for ax, (platform, rows) in zip(axes[0], tables.items(), strict=True):
        cl = rows[0]
        for r in rows[1:]:
            x = 0.5 * (r["roll_rms_deg_s"] / cl["roll_rms_deg_s"]
                       + r["pitch_rms_deg_s"] / cl["pitch_rms_deg_s"])
            kind = r["row"].split()[0]
            marker, color = {"rotation": ("o", "C0"), "hinge": ("s", "C1")}.get(kind, ("D", "C3"))
            ax.plot(x, r["ratio"], marker, color=color)
            ax.annotate(r["row"].replace("rotation ", ""), (x, r["ratio"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        ax.plot(1.0, 1.0, "k*", label="classical")
        target = TARGETS.get(platform)
        if target:
            ax.axhline(target, color="0.6", ls="--", lw=0.8)
        ax.axvline(1.0, color="0.6", ls=":", lw=0.8)
        ax.set_title(platform, fontsize=9)
        ax.set_xlabel("roll/pitch-rate RMS error over the classical's")
        ax.set_ylabel("score ratio to the classical")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platforms", default="hexapod")
    ap.add_argument("--preview", default="vehicle")
    ap.add_argument("--rotation", default="1,3,10,30",
                    help="roll- and pitch-rate weights over the f_x weight ('' = none)")
    ap.add_argument("--hinge", default="30", help="false_cue.weight values ('' = none)")
    ap.add_argument("--tilt", default="", help="false_cue.tilt_weight values ('' = none)")
    ap.add_argument("--name", default="false_cues", help="the written files' stem")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--output-dir", type=Path, default=OUT)
    a = ap.parse_args(argv)
    rotation = [float(v) for v in a.rotation.split(",") if v]
    hinge = [float(v) for v in a.hinge.split(",") if v]
    tilt = tuple(float(v) for v in a.tilt.split(",") if v)
    scenarios = a.scenarios.split(",")
    labels: dict[str, list[str]] = {}
    all_cases: list[Case] = []
    if a.preview == "offline" and (hinge or tilt):
        ap.error("--preview offline: the offline design has no hinge (give --hinge '' and no "
                 "--tilt)")
    for p in a.platforms.split(","):
        labels[p], cs = (offline_cases(p, rotation, scenarios) if a.preview == "offline"
                         else cases(p, a.preview, rotation, hinge, scenarios, tilt))
        all_cases += cs
    results = run_cases(all_cases, jobs=a.workers, desc="false cues")
    tables: dict[str, list[dict[str, Any]]] = {}
    it = iter(results)
    for p, names in labels.items():
        per_row = {}
        for label in names:
            per = {}
            for s in scenarios:
                r = next(it)
                if r.status != "ok":
                    print(f"{p} {label} {s}: {r.status} {r.reason}", file=sys.stderr)
                    return 1
                per[s] = r.metrics
            per_row[label] = per
        base = per_row["classical"]
        tables[p] = [summarise(label, per, base) for label, per in per_row.items()]
    text = "# Rotation against force: the MPC's rotation weights and false-cue hinge\n\n" + (
        f"`python benchmarks/false_cues.py --platforms {a.platforms} --preview {a.preview} "
        f"--rotation '{a.rotation}' --hinge '{a.hinge}'"
        + (f" --tilt '{a.tilt}'" if tilt else "") + f"`; scenarios: {', '.join(scenarios)}. "
        "Rates are the perceived roll- and pitch-rate RMS errors, mean over the scenarios; "
        "*meets*: the score target with no scenario worse than the classical / false cues no "
        "more than the classical's / both rate errors no higher than the classical's.\n\n"
        ) + "\n".join(markdown(p, a.preview, rows) for p, rows in tables.items())
    print(text)
    if a.write:
        a.output_dir.mkdir(parents=True, exist_ok=True)
        write_text(a.output_dir / f"{a.name}.md", text)
        write_json(a.output_dir / f"{a.name}.json",
                   {"preview": a.preview, "scenarios": scenarios, "tables": tables})
        figure(tables, a.output_dir / f"{a.name}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
