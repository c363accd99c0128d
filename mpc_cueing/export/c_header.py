"""C header export of a filter-based cueing algorithm: second-order sections, limits, trim,
reference step responses, and (for the classical washout) the complete step function.

What the header holds (all ``static const``, C99, no allocation, no libm beyond ``asin``)
-----------------------------------------------------------------------------------------
* ``<P>DT`` and, per linear block output, its discrete transfer function at that sample time
  as a cascade of second-order sections in the :mod:`scipy.signal` ``sos`` layout
  ``{b0, b1, b2, 1, a1, a2}`` (``<P>X_WASHOUT_POSITION_SOS``), its section count, the
  Direct-Form-II-transposed state of a unit constant input (``..._ZI``: the trim state is
  ``u0 * ZI``; all zero for a block with an integrator, which starts from rest), and the first
  ``<P>STEP_N`` samples of its unit step response from rest (``..._STEP``) so that the target
  can verify its filters (``<P>verify_step_responses``).
* The platform limits: per DOF position ``[min, max]``, velocity and acceleration; the
  actuators' stroke, speed and acceleration when the platform has actuators.
* The algorithm's parameters (as ``#define``s) and, for ``classical``, ``<p>classical_reset``
  and ``<p>classical_step``: the same structure as :class:`~mpc_cueing.cueing.classical.
  ClassicalWashout` (filters, ``asin`` tilt coordination with angle and rate limits, the sum
  mapped onto the platform's DOFs), so the target runs the tuned algorithm itself.

Filter arithmetic: each section is one DF-II-transposed update, exactly what
:func:`scipy.signal.sosfilt` computes::

    y = b0 x + z0;   z0 = b1 x - a1 y + z1;   z1 = b2 x - a2 y

The Python algorithm runs the same transfer functions as state-space blocks; the two agree to
rounding error (``tests/test_export.py`` compiles a C program with gcc and bounds the
difference).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from .._version import __version__
from ..constants import POSE_NAMES, G
from ..signals import atomic_write
from .c_test import c_test_program

__all__ = ["ExportedFilter", "filters_of", "header_text", "write_header", "STEP_SAMPLES",
           "c_test_program", "c_identifier"]


#: Samples of each filter's reference step response stored in the header.
STEP_SAMPLES = 200


def c_identifier(text: str) -> str:
    """An upper-case C identifier fragment from a label (``x washout`` -> ``X_WASHOUT``).

    Parameters
    ----------
    text : str
        The label; runs of other characters than letters and digits become ``_``, and a
        leading digit gets the prefix ``F_``.
    """
    s = re.sub(r"[^0-9A-Za-z]+", "_", text).strip("_").upper()
    return s if s and not s[0].isdigit() else f"F_{s}"


@dataclass
class ExportedFilter:
    """One block output as exported.

    Attributes
    ----------
    name : str
        C name fragment (``X_WASHOUT_POSITION``).
    label, output : str
        The block's label and output name.
    sos : ndarray, shape (n, 6)
    zi : ndarray, shape (n, 2)
        DF-II-transposed state of a unit constant input (zeros: no trim).
    step : ndarray, shape (STEP_SAMPLES,)
        Unit step response from rest.
    block_index : int
        Which block (input) it belongs to.
    """

    name: str
    label: str
    output: str
    sos: np.ndarray
    zi: np.ndarray
    step: np.ndarray
    block_index: int


def _sos_of(block: Any, j: int) -> np.ndarray:
    b, a = block.tf(j)
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if not np.any(b != 0.0):
        return np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    # trim leading zeros of b that tf2sos would otherwise turn into spurious sections
    return np.atleast_2d(signal.tf2sos(b, a))


def filters_of(alg: Any, n_step: int = STEP_SAMPLES) -> list[ExportedFilter]:
    """Every output of every linear block of a filter algorithm (one with
    ``channel_filters()`` returning labelled :class:`StateSpaceFilter` blocks, or a
    ``bank.filters`` list), as SOS cascades at the algorithm's ``dt``.

    Parameters
    ----------
    alg : CueingAlgorithm
        A built filter algorithm.
    n_step : int
        Length of each exported unit step response, samples.

    Raises
    ------
    TypeError
        If the algorithm has no linear filter blocks.
    """
    if hasattr(alg, "bank") and hasattr(alg.bank, "filters"):
        blocks = list(alg.bank.filters)
    elif hasattr(alg, "channel_filters"):
        blocks = list(alg.channel_filters().values())
    else:
        raise TypeError(f"algorithm {getattr(alg, 'name', alg)!r} has no linear filter blocks "
                        "to export")
    out = []
    for i, block in enumerate(blocks):
        trim = bool(np.any(block.steady_state(1.0) != 0.0))
        for j, output in enumerate(block.outputs):
            sos = _sos_of(block, j)
            zi = signal.sosfilt_zi(sos) if trim else np.zeros((sos.shape[0], 2))
            step = signal.sosfilt(sos, np.ones(n_step))
            out.append(ExportedFilter(c_identifier(f"{block.label} {output}"), block.label,
                                      output, sos, np.asarray(zi, float), step, i))
    return out


def _f(x: float) -> str:
    """A C double literal that round-trips exactly."""
    x = float(x)
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "(-HUGE_VAL)"
    r = repr(x)
    return r if ("." in r or "e" in r or "n" in r) else r + ".0"


def _array(values: Sequence[float] | np.ndarray, per_line: int = 4) -> str:
    vals = [_f(v) for v in np.asarray(values, dtype=float).reshape(-1)]
    lines = [", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"


def _rows(rows: np.ndarray) -> str:
    return "{\n    " + ",\n    ".join("{" + ", ".join(_f(v) for v in r) + "}" for r in rows) + "\n}"


def _flat_params(params: Mapping[str, Any], prefix: str = "") -> list[tuple[str, float]]:
    out = []
    for k, v in params.items():
        key = f"{prefix}_{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            out.extend(_flat_params(v, key))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append((c_identifier(key), float(v)))
    return out


def header_text(alg: Any, *, platform: Any = None, score: float | None = None,
                scenarios: Sequence[str] = (), perception: str = "", prefix: str = "MC_",
                guard: str | None = None, n_step: int = STEP_SAMPLES) -> str:
    """The C header of a filter algorithm (see the module docstring).

    Parameters
    ----------
    alg : CueingAlgorithm
        Built at the export's sample time (its ``dt``), with the parameters to export.
    platform : Platform, optional
        Default ``alg.platform``.
    score, scenarios, perception
        Recorded in the header comment.
    prefix : str
        Prefix of every macro and array (``MC_``); functions use its lower case.
    guard : str, optional
        The include-guard macro; None for ``<PREFIX><ALGORITHM>_<PLATFORM>_H``.
    n_step : int
        Length of each exported unit step response, samples.
    """
    platform = platform if platform is not None else alg.platform
    P = prefix
    p = prefix.lower()
    filt = filters_of(alg, n_step)
    guard = guard or f"{P}{c_identifier(alg.name)}_{c_identifier(platform.name)}_H"
    maxsec = max(f.sos.shape[0] for f in filt)
    L: list[str] = []
    w = L.append
    w("/*")
    w(f" * {alg.name} cueing for platform {platform.name!r}, generated by mpc_cueing "
      f"{__version__}.")
    w(f" * Sample time {alg.dt!r} s; perception model {perception or '-'}; "
      f"score {score if score is not None else '-'} over {', '.join(scenarios) or '-'}.")
    w(" * Units SI (m, rad, s). Frames and signs of mpc_cueing/CONVENTIONS.md (x forward, y left,")
    w(" * z up;")
    w(" * pose = (x, y, z, roll, pitch, yaw) relative to neutral).")
    w(" * Filters: second-order sections {b0, b1, b2, 1, a1, a2}, Direct Form II transposed")
    w(" * (scipy.signal.sosfilt). Trim: state = u0 * ZI (all-zero ZI: start from rest).")
    w(" * Do not edit: regenerate with `mpc-cueing export --format c`.")
    w(" */")
    w(f"#ifndef {guard}")
    w(f"#define {guard}")
    w("")
    w("#include <math.h>")
    w("")
    w(f"#define {P}DT {_f(alg.dt)}")
    w(f"#define {P}G {_f(G)}")
    w(f"#define {P}N_FILTERS {len(filt)}")
    w(f"#define {P}MAX_SECTIONS {maxsec}")
    w(f"#define {P}STEP_N {n_step}")
    w("")
    w("/* ---- parameters (SI) */")
    for name, v in _flat_params(alg.parameters):
        w(f"#define {P}PARAM_{name} {_f(v)}")
    w("")
    w("/* ---- platform limits, pose order x, y, z, roll, pitch, yaw (0 = DOF absent) */")
    lim = platform.limits
    w(f"static const int {P}DOF_PRESENT[6] = {{"
      + ", ".join("1" if n in platform.dofs else "0" for n in POSE_NAMES) + "};")
    w(f"static const double {P}POS_MIN[6] = {_array(lim.position[:, 0], 6)};")
    w(f"static const double {P}POS_MAX[6] = {_array(lim.position[:, 1], 6)};")
    w(f"static const double {P}VEL_MAX[6] = {_array(lim.velocity, 6)};")
    w(f"static const double {P}ACC_MAX[6] = {_array(lim.acceleration, 6)};")
    act = platform.actuator_limits
    w(f"#define {P}N_ACTUATORS {0 if act is None else act.n}")
    if act is not None:
        w(f"static const double {P}ACT_MIN_LENGTH[{act.n}] = {_array(act.min_length, 6)};")
        w(f"static const double {P}ACT_MAX_LENGTH[{act.n}] = {_array(act.max_length, 6)};")
        w(f"static const double {P}ACT_MAX_VELOCITY[{act.n}] = {_array(act.max_velocity, 6)};")
        w(f"static const double {P}ACT_MAX_ACCELERATION[{act.n}] = "
          f"{_array(act.max_acceleration, 6)};")
    w("")
    w("/* ---- filters: one SOS cascade per block output */")
    for i, f in enumerate(filt):
        n = f.sos.shape[0]
        w(f"/* {f.label}: {f.output} (block {f.block_index}) */")
        w(f"#define {P}{f.name} {i}")
        w(f"#define {P}{f.name}_N {n}")
        w(f"static const double {P}{f.name}_SOS[{n}][6] = {_rows(f.sos)};")
        w(f"static const double {P}{f.name}_ZI[{n}][2] = {_rows(f.zi)};")
        w(f"static const double {P}{f.name}_STEP[{n_step}] = {_array(f.step)};")
    w("")
    w(f"static const double (*const {p}filter_sos[{len(filt)}])[6] = {{"
      + ", ".join(f"{P}{f.name}_SOS" for f in filt) + "};")
    w(f"static const double (*const {p}filter_zi[{len(filt)}])[2] = {{"
      + ", ".join(f"{P}{f.name}_ZI" for f in filt) + "};")
    w(f"static const double *const {p}filter_step[{len(filt)}] = {{"
      + ", ".join(f"{P}{f.name}_STEP" for f in filt) + "};")
    w(f"static const int {p}filter_sections[{len(filt)}] = {{"
      + ", ".join(str(f.sos.shape[0]) for f in filt) + "};")
    w(f"static const int {p}filter_block[{len(filt)}] = {{"
      + ", ".join(str(f.block_index) for f in filt) + "};")
    w("")
    w("/* One DF-II-transposed pass through a cascade; z[n][2] is updated. */")
    w(f"static inline double {p}sos_step(const double sos[][6], double z[][2], int n, "
      "double x)")
    w("{")
    w("    for (int i = 0; i < n; ++i) {")
    w("        const double *s = sos[i];")
    w("        double y = s[0] * x + z[i][0];")
    w("        z[i][0] = s[1] * x - s[4] * y + z[i][1];")
    w("        z[i][1] = s[2] * x - s[5] * y;")
    w("        x = y;")
    w("    }")
    w("    return x;")
    w("}")
    w("")
    w("/* Trim a cascade for the constant input u0 (zero ZI: rest). */")
    w(f"static inline void {p}sos_reset(const double zi[][2], double z[][2], int n, double u0)")
    w("{")
    w("    for (int i = 0; i < n; ++i) {")
    w("        z[i][0] = zi[i][0] * u0;")
    w("        z[i][1] = zi[i][1] * u0;")
    w("    }")
    w("}")
    w("")
    w(f"/* Number of filters whose unit step response differs from {P}..._STEP by more than")
    w(" * tol (absolute, relative to max(1, |reference|)); 0 when the target computes them "
      "right. */")
    w(f"static inline int {p}verify_step_responses(double tol)")
    w("{")
    w("    int bad = 0;")
    w(f"    for (int f = 0; f < {P}N_FILTERS; ++f) {{")
    w(f"        double z[{P}MAX_SECTIONS][2] = {{{{0.0}}}};")
    w(f"        for (int k = 0; k < {P}STEP_N; ++k) {{")
    w(f"            double y = {p}sos_step({p}filter_sos[f], z, {p}filter_sections[f], 1.0);")
    w(f"            double r = {p}filter_step[f][k];")
    w("            if (fabs(y - r) > tol * fmax(1.0, fabs(r))) { ++bad; break; }")
    w("        }")
    w("    }")
    w("    return bad;")
    w("}")
    if alg.name == "classical":
        L.extend(_classical_step(alg, filt, P, p))
    w("")
    w(f"#endif /* {guard} */")
    return "\n".join(L) + "\n"


def _classical_step(alg: Any, filt: list[ExportedFilter], P: str, p: str) -> list[str]:
    """C of ClassicalWashout.reset/step over the exported filters."""
    idx = {(f.label, f.output): i for i, f in enumerate(filt)}

    def fi(label: str, output: str) -> int:
        return idx[(label, output)]

    lim_p, lim_r = alg.tilt_pitch, alg.tilt_roll
    mask = alg.dof_mask
    L: list[str] = []
    w = L.append
    w("")
    w("/* ---- the classical washout (mpc_cueing.cueing.classical.ClassicalWashout) */")
    w(f"#define {P}TILT_SCALE {_f(alg.tilt_scale)}")
    w(f"#define {P}TILT_MAX_SIN {_f(alg.tilt_max_sin)}")
    w(f"#define {P}TILT_VMAX {_f(lim_p.vmax)}  /* tilt rate limit, rad/s (HUGE_VAL: none) */")
    w(f"#define {P}TILT_AMAX {_f(lim_p.amax)}  /* tilt angle limit, rad */")
    w(f"#define {P}TILT_FOLLOW {_f(lim_p.follow)}  /* tilt follow time, s */")
    w(f"#define {P}TILT_ACC_ROLL {_f(lim_r.acc)}  /* tilt acceleration limits, rad/s^2 */")
    w(f"#define {P}TILT_ACC_PITCH {_f(lim_p.acc)}")
    w(f"static const double {P}DOF_MASK[6] = {_array(mask, 6)};")
    w("")
    w("typedef struct {")
    w(f"    double z[{P}N_FILTERS][{P}MAX_SECTIONS][2];")
    w("    double pitch, roll;            /* limited tilt angles, rad */")
    w("    double pitch_rate, roll_rate;  /* their last rates, rad/s */")
    w("    double pitch_target, roll_target;  /* their last targets, rad */")
    w("    int targets_set;               /* whether the targets are set (not at reset) */")
    w("    double bias[8];                /* trim inputs of the high-pass channels */")
    w(f"}} {p}classical_t;")
    w("")
    w("/* Raw block inputs: x, y, z (f_z - g), tilt x, tilt y, roll, pitch, yaw rates. */")
    w(f"static inline void {p}classical_raw_inputs(const double f[3], const double w[3], "
      "double u[8])")
    w("{")
    w(f"    u[0] = f[0]; u[1] = f[1]; u[2] = f[2] - {P}G;")
    w(f"    u[3] = {P}TILT_SCALE * f[0]; u[4] = {P}TILT_SCALE * f[1];")
    w("    u[5] = w[0]; u[6] = w[1]; u[7] = w[2];")
    w("}")
    w("")
    w("/* Block inputs of a step: the raw inputs minus the trim bias. */")
    w(f"static inline void {p}classical_inputs(const {p}classical_t *s, const double f[3], "
      "const double w[3], double u[8])")
    w("{")
    w(f"    {p}classical_raw_inputs(f, w, u);")
    w("    for (int i = 0; i < 8; ++i) u[i] -= s->bias[i];")
    w("}")
    w("")
    w("static inline double " + p + "clampd(double v, double lo, double hi)")
    w("{ return v < lo ? lo : (v > hi ? hi : v); }")
    w("")
    w("/* Start in trim on the first sample f0, w0 (specific force with gravity, body rates),")
    w(" * with the platform at attitude roll0, pitch0. */")
    w(f"static inline void {p}classical_reset({p}classical_t *s, const double f0[3], "
      "const double w0[3], double roll0, double pitch0)")
    w("{")
    w("    double u[8];")
    w(f"    {p}classical_raw_inputs(f0, w0, u);")
    w("    /* high-pass channels start at rest on their first input; tilt in trim */")
    w("    for (int i = 0; i < 8; ++i) s->bias[i] = (i == 3 || i == 4) ? 0.0 : u[i];")
    w("    for (int i = 0; i < 8; ++i) u[i] -= s->bias[i];")
    w(f"    for (int f = 0; f < {P}N_FILTERS; ++f)")
    w(f"        {p}sos_reset({p}filter_zi[f], s->z[f], {p}filter_sections[f], "
      f"u[{p}filter_block[f]]);")
    w(f"    s->pitch = {p}clampd(pitch0, -{P}TILT_AMAX, {P}TILT_AMAX);")
    w(f"    s->roll = {p}clampd(roll0, -{P}TILT_AMAX, {P}TILT_AMAX);")
    w("    s->pitch_rate = 0.0; s->roll_rate = 0.0;")
    w("    s->pitch_target = 0.0; s->roll_target = 0.0; s->targets_set = 0;")
    w("}")
    w("")
    w("/* One tilt axis (TiltLimiter.step): the target's rate plus the error over the follow")
    w(" * time, within the rate limit, no faster than it can stop on the target with")
    w(" * acceleration acc, within acc * dt of the previous rate; the angle advances by the")
    w(" * mean rate (one constant acceleration per step), within the angle limit. */")
    w(f"static inline void {p}tilt_step(double *angle, double *rate, double *last, "
      "int *started, double target, double acc, double *r_out, double *a_out)")
    w("{")
    w(f"    target = {p}clampd(target, -{P}TILT_AMAX, {P}TILT_AMAX);")
    w(f"    double ff = *started ? (target - *last) / {P}DT : 0.0;")
    w("    *last = target; *started = 1;")
    w("    double e = target - *angle;")
    w(f"    double v = {p}clampd(ff + e / {P}TILT_FOLLOW, -{P}TILT_VMAX, {P}TILT_VMAX);")
    w("    if (isfinite(acc)) {")
    w("        double brake = sqrt(2.0 * acc * fabs(e));")
    w("        if (v * e > 0 && fabs(v) > brake) v = copysign(brake, v);")
    w(f"        double a = acc * {P}DT;")
    w(f"        v = {p}clampd(v, *rate - a, *rate + a);")
    w("    }")
    w(f"    double nw = *angle + 0.5 * (*rate + v) * {P}DT;")
    w(f"    double ac = (v - *rate) / {P}DT;")
    w(f"    if (fabs(nw) > {P}TILT_AMAX) {{")
    w(f"        nw = copysign({P}TILT_AMAX, nw);")
    w(f"        v = 2.0 * (nw - *angle) / {P}DT - *rate;")
    w(f"        ac = (v - *rate) / {P}DT;")
    w("    }")
    w("    *a_out = ac;")
    w("    *r_out = v; *rate = v; *angle = nw;")
    w("}")
    w("")
    w("/* One control step: pose, velocity, acceleration (6 each) from f (with gravity), w. */")
    w(f"static inline void {p}classical_step({p}classical_t *s, const double f[3], "
      "const double w[3], double pose[6], double vel[6], double acc[6])")
    w("{")
    w(f"    double u[8], y[{P}N_FILTERS];")
    w(f"    {p}classical_inputs(s, f, w, u);")
    w(f"    for (int k = 0; k < {P}N_FILTERS; ++k)")
    w(f"        y[k] = {p}sos_step({p}filter_sos[k], s->z[k], {p}filter_sections[k], "
      f"u[{p}filter_block[k]]);")
    w(f"    double sx = {p}clampd(y[{fi('tilt low-pass x', 'value')}] / {P}G, "
      f"-{P}TILT_MAX_SIN, {P}TILT_MAX_SIN);")
    w(f"    double sy = {p}clampd(y[{fi('tilt low-pass y', 'value')}] / {P}G, "
      f"-{P}TILT_MAX_SIN, {P}TILT_MAX_SIN);")
    w("    double th_r, th_a, ph_r, ph_a;")
    w("    int set = s->targets_set;")
    w(f"    {p}tilt_step(&s->pitch, &s->pitch_rate, &s->pitch_target, &set, -asin(sx), "
      f"{P}TILT_ACC_PITCH, &th_r, &th_a);")
    w("    set = s->targets_set;")
    w(f"    {p}tilt_step(&s->roll, &s->roll_rate, &s->roll_target, &set, asin(sy), "
      f"{P}TILT_ACC_ROLL, &ph_r, &ph_a);")
    w("    s->targets_set = 1;")
    outs = (("pose", ("position", "angle"), ("s->roll", "s->pitch")),
            ("vel", ("velocity", "rate"), ("ph_r", "th_r")),
            ("acc", ("acceleration", "acceleration"), ("ph_a", "th_a")))
    for arr, (tout, rout), (roll_t, pitch_t) in outs:
        exprs = [f"y[{fi('x washout', tout)}]", f"y[{fi('y washout', tout)}]",
                 f"y[{fi('z washout', tout)}]",
                 f"{roll_t} + y[{fi('roll washout', rout)}]",
                 f"{pitch_t} + y[{fi('pitch washout', rout)}]",
                 f"y[{fi('yaw washout', rout)}]"]
        for j, e in enumerate(exprs):
            w(f"    {arr}[{j}] = ({e}) * {P}DOF_MASK[{j}];")
    w("}")
    return L


def write_header(path: str | os.PathLike[str], alg: Any, **kw: Any) -> Path:
    """Write :func:`header_text` to a file atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The header file; its folder must exist.
    alg : CueingAlgorithm
        As for :func:`header_text`.
    **kw
        The keyword arguments of :func:`header_text`.
    """
    text = header_text(alg, **kw)
    return atomic_write(path, lambda fh: fh.write(text))
