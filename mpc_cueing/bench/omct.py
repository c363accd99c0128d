"""The Objective Motion Cueing Test (OMCT) of Advani & Hosman (ICAO 9625, Vol. I, rev. 3/4),
run in the harness: the frequency response of the whole cueing chain (algorithm, safety layer,
actuators, head kinematics) per axis.

Procedure
---------
For each axis, a sinusoidal input of the vehicle's specific force (surge, sway, heave) or
angular rate (roll, pitch, yaw) at each of the 12 OMCT frequencies, ``0.1 * 10^(k/5)`` rad/s for
``k = 0..11`` (0.100 to 15.85 rad/s), is run through the algorithm on the platform; the
simulator's specific force or angular rate at the head (what the harness recomputes from the
achieved pose) is fitted, after a settling time, by least squares with a sinusoid of the input's
frequency plus a constant over an integer number of periods (:func:`fit_sinusoid`). Gain and
phase are those of the fitted output against the input. The surge run also gives the
cross-coupling surge -> pitch (pitch rate per unit surge specific force, the tilt coordination)
and the sway run sway -> roll.

The OMCT measures the motion the simulator produces, not what is perceived: the perception
model (``perception``) enters only through the algorithms that use one (the MPC's prediction
model, with the perception model's hold), so the discretisation of the vestibular models
moves these curves only through the MPC's choice of motion.

Amplitudes are not the ICAO tables' (not reproduced here): 1 m/s^2 of specific force and
0.1 rad/s of rate, constant over frequency; they are settings of :class:`OmctConfig`. A fit
residual above 10 % of the output amplitude is flagged: the response is not a sinusoid there
(a limit or the safety layer clipped it) and the "gain" is only a describing function.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import CHANNELS
from ..plotting import new_figure
from .fidelity import _available
from .figures import save_png
from .omct_case import (
    OMCT_AXES,
    OMCT_FREQUENCIES,
    RESPONSE_UNITS,
    OmctCase,
    _timing,
    fit_sinusoid,
    run_omct_case,
    sine_input,
)
from .report import fmt, machine_description, markdown_table, write_json, write_text
from .runner import OFFLINE, Variant, run_cases, uses_preview

__all__ = ["OMCT_FREQUENCIES", "OMCT_AXES", "fit_sinusoid", "sine_input", "OmctConfig",
           "OmctCase", "run_omct_case", "run_omct", "write_omct"]


@dataclass
class OmctConfig:
    """What the OMCT covers.

    Attributes
    ----------
    platforms, algorithms : list of str
        Platform presets or TOML files, and algorithm registry names.
    previews : list of str
        Preview modes for algorithms that use one (default ``hold``: real time).
    axes : list of str
        Subset of :data:`OMCT_AXES`.
    frequencies : list of float
        rad/s (default :data:`OMCT_FREQUENCIES`).
    amplitudes : dict
        Per axis, SI (m/s^2 or rad/s).
    perception : str
        Perception model given to the algorithms.
    dt : float
        Control step, s.
    settle_min, settle_periods, fit_min : float
        The run's timing (see :class:`OmctCase`): s, periods, s.
    """

    platforms: list[str]
    algorithms: list[str]
    previews: list[str] = field(default_factory=lambda: ["hold"])
    axes: list[str] = field(default_factory=lambda: list(OMCT_AXES))
    frequencies: list[float] = field(default_factory=lambda: OMCT_FREQUENCIES.tolist())
    amplitudes: dict[str, float] = field(
        default_factory=lambda: {a: v[1] for a, v in OMCT_AXES.items()})
    perception: str = "reid-nahon"
    dt: float = 0.01
    settle_min: float = 8.0
    settle_periods: float = 0.5
    fit_min: float = 3.0

    @classmethod
    def for_suite(cls, suite: Any, full: bool = False) -> OmctConfig:
        """The OMCT of a fidelity suite's platforms and algorithms.

        ``neutral`` is left out (it has no response), and so is the offline design (not a
        causal filter to excite); a suite that names no platform gets the reference hexapod
        only. The preview is the real-time ``hold`` if the suite has it, else the suite's
        first.

        Parameters
        ----------
        suite : FidelitySuite
            The fidelity suite (its platforms, algorithms, previews, perception and dt).
        full : bool
            Whether the suite is the full one. Unused: the OMCT's cover is the same either
            way; the argument matches :meth:`~mpc_cueing.bench.speed.SpeedConfig.for_suite`.

        Returns
        -------
        OmctConfig
            The configuration.
        """
        # the full suite's OMCT: the reference hexapod (its cost is ~30,000 steps per axis and
        # algorithm); name platforms to test others
        platforms = suite.platforms if suite.platforms is not None else ["hexapod"]
        platforms = [p for p in platforms if p in _available("platforms") or p.endswith(".toml")]
        algorithms = (suite.algorithms if suite.algorithms is not None
                      else _available("algorithms"))
        # neutral has no response; the offline design is not a causal filter to excite
        algorithms = [a for a in algorithms if a in _available("algorithms")
                      and a not in ("neutral", OFFLINE)]
        previews = ["hold"] if "hold" in suite.previews else list(suite.previews[:1])
        return cls(platforms=platforms, algorithms=algorithms, previews=previews,
                   perception=suite.perception, dt=suite.dt)

    def cases(self) -> list[OmctCase]:
        """Every (platform, variant, axis, frequency)."""
        variants: list[Variant] = []
        for a in self.algorithms:
            if uses_preview(a):
                variants.extend(Variant(a, p) for p in self.previews)
            else:
                variants.append(Variant(a))
        return [OmctCase(p, v, ax, float(w), self.amplitudes[ax], self.perception, self.dt,
                         self.settle_min, self.settle_periods, self.fit_min)
                for p in self.platforms for v in variants for ax in self.axes
                for w in self.frequencies]


def _omct_cost(case: OmctCase) -> float:
    n_settle, n_fit = _timing(case.omega, case.dt, case.settle_min, case.settle_periods,
                              case.fit_min)
    return (n_settle + n_fit) * (40.0 if case.variant.algorithm.startswith("mpc") else 1.0)


def run_omct(cfg: OmctConfig, jobs: int = 2, progress: bool | None = None) -> dict[str, Any]:
    """Run the OMCT on the sweep engine.

    Parameters
    ----------
    cfg : OmctConfig
        What to cover.
    jobs : int
        Worker processes when no engine is open (see
        :func:`~mpc_cueing.bench.runner.run_cases`).
    progress : bool, optional
        True a tqdm bar, False nothing, None a bar on a terminal and lines otherwise.

    Returns
    -------
    dict
        ``config``, ``results`` (one record per case), ``curves``, ``wall_s``, ``jobs`` and
        ``machine``. ``curves[platform][variant][response]`` holds the frequencies, gains,
        phases (deg, unwrapped over frequency) and residuals of each response.
    """
    cases = cfg.cases()
    t0 = time.perf_counter()
    results = run_cases(cases, jobs=jobs, progress=progress, desc="OMCT", worker=run_omct_case,
                        cost=_omct_cost)
    wall = time.perf_counter() - t0
    return {"config": cfg, "results": results, "curves": curves(results), "wall_s": wall,
            "jobs": jobs, "machine": machine_description()}


def curves(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Group OMCT records into Bode curves per platform, variant and response."""
    out: dict[str, Any] = {}
    for r in results:
        if r["status"] != "ok":
            continue
        for name, resp in r["responses"].items():
            c = (out.setdefault(r["platform"], {}).setdefault(r["variant"], {})
                 .setdefault(name, {"omega": [], "gain": [], "phase_deg": [], "residual": []}))
            c["omega"].append(r["omega"])
            c["gain"].append(resp["gain"])
            c["phase_deg"].append(resp["phase_deg"])
            c["residual"].append(resp["residual"])
    for plat in out.values():
        for var in plat.values():
            for c in var.values():
                order = np.argsort(c["omega"])
                for k in c:
                    c[k] = [c[k][i] for i in order]
                ph = np.radians(np.asarray(c["phase_deg"], float))
                c["phase_deg"] = np.degrees(np.unwrap(ph)).tolist()
    return out


def omct_markdown(doc: dict[str, Any]) -> str:
    """Tables of gain and phase per platform and response (rows: algorithms, columns:
    frequencies)."""
    cfg: OmctConfig = doc["config"]
    res = doc["results"]
    n_ok = sum(r["status"] == "ok" for r in res)
    lines = ["# Objective Motion Cueing Test (OMCT)\n",
             f"{len(res)} runs ({n_ok} ok) in {doc['wall_s']:.1f} s wall time over "
             f"{doc['jobs']} process(es). Input amplitudes: "
             + ", ".join(f"{a} {cfg.amplitudes[a]:g} {'m/s²' if OMCT_AXES[a][0] < 3 else 'rad/s'}"
                         for a in cfg.axes)
             + f"; preview {', '.join(cfg.previews)} for algorithms that use one. Gain of the "
             "simulator's specific force or rate at the head against the input (cross-couplings "
             "in deg/s per m/s²), phase in degrees; `*` marks a fit residual above 10 % "
             "(clipped, not sinusoidal).\n"]
    freqs = [f"{w:.3g}" for w in cfg.frequencies]
    for p, plat in doc["curves"].items():
        lines.append(f"## {p}\n")
        responses: list[str] = []
        for var in plat.values():
            responses += [r for r in var if r not in responses]
        for name in responses:
            scale = math.degrees(1.0) if "->" in name else 1.0
            gains, phases = [], []
            for label, var in plat.items():
                c = var.get(name)
                if c is None:
                    continue
                by_w = dict(zip(c["omega"], zip(c["gain"], c["phase_deg"], c["residual"],
                                                 strict=True), strict=True))
                g_cells, p_cells = [], []
                for w in cfg.frequencies:
                    if w not in by_w:
                        g_cells.append("—")
                        p_cells.append("—")
                        continue
                    g, ph, resid = by_w[w]
                    mark = "*" if resid is not None and resid > 0.1 else ""
                    g_cells.append(fmt(g * scale, 2) + mark)
                    p_cells.append(f"{ph:.0f}")
                gains.append([label] + g_cells)
                phases.append([label] + p_cells)
            lines += [f"### {name}: gain\n", markdown_table(["algorithm \\ ω (rad/s)"] + freqs,
                                                             gains),
                      f"### {name}: phase (deg)\n",
                      markdown_table(["algorithm \\ ω (rad/s)"] + freqs, phases)]
    bad = [r for r in res if r["status"] != "ok"]
    if bad:
        seen = set()
        rows = []
        for r in bad:
            key = (r["platform"], r["variant"], r["status"], r["reason"][:120])
            if key not in seen:
                seen.add(key)
                rows.append(list(key))
        lines += ["## Runs not made\n",
                  markdown_table(["platform", "algorithm", "status", "reason"], rows)]
    return "\n".join(lines) + "\n"


def _bode_figure(platform: str, plat: dict[str, Any], path: Path, dpi: int) -> Path:
    names = [n for ax in OMCT_AXES.values() for n, _ in ax[2]
             if any(n in var for var in plat.values())]
    ncol = 4
    nrow = 2 * math.ceil(len(names) / ncol)
    fig = new_figure((3.2 * ncol, 2.2 * nrow))
    fig.set_layout_engine("tight")
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for i, name in enumerate(names):
        r, c = 2 * (i // ncol), i % ncol
        ag, ap = axes[r, c], axes[r + 1, c]
        scale = math.degrees(1.0) if "->" in name else 1.0
        for label, var in plat.items():
            cv = var.get(name)
            if cv is None:
                continue
            ag.loglog(cv["omega"], np.maximum(np.asarray(cv["gain"]) * scale, 1e-4), "o-",
                      ms=3, lw=1, label=label)
            ap.semilogx(cv["omega"], cv["phase_deg"], "o-", ms=3, lw=1, label=label)
        if "->" not in name:
            ag.axhline(1.0, color="k", lw=0.6)
            ap.axhline(0.0, color="k", lw=0.6)
        ag.set_title(name + (" (deg/s per m/s²)" if "->" in name else ""), fontsize=9)
        ap.set_xlabel("ω (rad/s)", fontsize=8)
        ag.set_ylabel("gain", fontsize=8)
        ap.set_ylabel("phase (deg)", fontsize=8)
        for a in (ag, ap):
            a.tick_params(labelsize=7)
            a.grid(True, which="both", lw=0.3)
        if i == 0:
            ag.legend(fontsize=6)
    for j in range(len(names), (nrow // 2) * ncol):
        axes[2 * (j // ncol), j % ncol].set_visible(False)
        axes[2 * (j // ncol) + 1, j % ncol].set_visible(False)
    fig.suptitle(f"OMCT on {platform}: simulator response at the head / input", fontsize=10)
    return save_png(fig, path, dpi)


def write_omct(doc: dict[str, Any], out_dir: str | Path, figures: bool = True,
               dpi: int = 72) -> list[Path]:
    """Write ``omct.md``, ``omct.json`` and one Bode figure per platform.

    Parameters
    ----------
    doc : dict
        What :func:`run_omct` returned.
    out_dir : str or Path
        Folder to write into (created if needed); figures go to its ``figures`` folder.
    figures : bool
        Draw the Bode figures (needs matplotlib).
    dpi : int
        Resolution of the figures.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [write_text(out / "omct.md", omct_markdown(doc)),
               write_json(out / "omct.json", {
                   "config": asdict(doc["config"]), "wall_s": doc["wall_s"],
                   "jobs": doc["jobs"], "machine": doc["machine"], "curves": doc["curves"],
                   "runs": doc["results"], "units": RESPONSE_UNITS,
                   "channels": list(CHANNELS)}, compact=True)]
    if figures:
        for p, plat in doc["curves"].items():
            written.append(_bode_figure(p, plat, out / "figures" / f"omct_{Path(p).stem}.png",
                                        dpi))
    return written
