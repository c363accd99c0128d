"""Check a generated MPC controller against the Python one it was generated from.

:func:`record_python_run` runs the Python controller in the harness and records every solve
(the first move, the iterations) and the achieved states it was fed; :func:`build_and_run`
builds the generated directory with ``make`` and ``gcc`` and replays those states through the
generated step with a C program (:data:`~.mpc_codegen.MPC_TEST_PROGRAM` or
:data:`~.mpc_daqp_c.MPC_DAQP_TEST_PROGRAM`, or the caller's own), so the two controllers solve
the same QPs and their answers can be compared step for step.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..harness import simulate
from ..signals import Trajectory

__all__ = ["PythonRun", "record_python_run", "build_program", "run_program", "build_and_run",
           "moving_reference", "tilting_reference"]


def moving_reference(n: int, dt: float = 0.01) -> np.ndarray:
    """A short 6-channel reference (f with gravity, omega; m/s^2, rad/s) that moves every
    channel: a ramp of f_x, a step of f_y, slow roll and yaw rates.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Sample time, s.

    Returns
    -------
    ndarray, shape (n, 6)
    """
    t = np.arange(n) * dt
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref[20:, 0] = 2.0 * np.minimum((t[20:] - 0.2) / 0.5, 1.0)
    ref[50:, 1] = -1.0
    ref[:, 3] = 0.05 * np.sin(2.0 * t)
    ref[:, 5] = 0.1 * np.sin(0.7 * t)
    return ref


def tilting_reference(n: int, dt: float = 0.01) -> np.ndarray:
    """:func:`moving_reference` with sustained forces (f_x 3 m/s^2 from 0.1 s, f_y -2.5
    m/s^2 from 0.4 s) that tilt coordination follows fast enough for its rotation to go
    beyond the canals' thresholds: a reference on which the false-cue hinge acts.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Sample time, s.

    Returns
    -------
    ndarray, shape (n, 6)
    """
    ref = moving_reference(n, dt)
    t = np.arange(n) * dt
    ref[t >= 0.1, 0] = 3.0
    ref[t >= 0.4, 1] = -2.5
    return ref


@dataclass
class PythonRun:
    """A recorded run of the Python controller.

    Attributes
    ----------
    moves : list of ndarray
        Per solve, the first move (DOF accelerations, m/s^2 and rad/s^2; NaN when the solve
        returned nothing).
    iterations : list of int
        Per solve, the backend's iterations.
    used : list of str
        Per solve, which QP solved it (``preview`` or ``hold``).
    certified, stages : list of int
        Per solve, the two-stage solver's certificate and stage count (0 and 1 otherwise).
    state : ndarray, shape (n, 19)
        Per step, the pose, velocity and acceleration (x..yaw) the harness fed it, then what
        the controller kept of that step's solution (0 applied, 1 kept the previous plan,
        2 washed out): the input of the test programs.
    result : SimulationResult or None
        The harness's run itself (its metrics and per-step times).
    solutions : list of ndarray or None
        Per solve, the QP's solution (None when the solve returned nothing).
    """

    moves: list[np.ndarray]
    iterations: list[int]
    used: list[str]
    certified: list[int]
    stages: list[int]
    state: np.ndarray  # (n, 19): pose, velocity, acceleration fed at step k, then the code
    result: Any = None
    solutions: list[Any] = field(default_factory=list)


def record_python_run(alg: Any, plat: Any, ref: np.ndarray, per: Any, preview: str,
                      dt: float = 0.01) -> PythonRun:
    """Run the MPC ``alg`` in the harness on ``ref``, recording every solve.

    Parameters
    ----------
    alg : MPCCueing
        A freshly built controller (its solvers' ``solve`` and its ``step`` are wrapped).
    plat : Platform
        The platform it runs on.
    ref : ndarray, shape (n, 6)
        The reference (f with gravity, omega), sampled at ``dt``.
    per : PerceptionModel
        The perception model of the run.
    preview : {"oracle", "hold", "decay"}
        The harness's preview mode.
    dt : float
        Sample time, s.

    Returns
    -------
    PythonRun
    """
    moves, iters, xs, codes, used, certified, stages = [], [], [], [], [], [], []

    def recording(solver, tag):
        solve = solver.solve

        def recording_solve():
            res = solve()
            moves.append(alg.qp.accelerations(res.x)[0] if res.x is not None
                         else np.full(alg.model.nd, np.nan))
            iters.append(res.iterations)
            xs.append(res.x)
            used.append(tag)
            core = alg.two_stage_core(tag)
            certified.append(int(core.finished) if core else 0)
            stages.append(core.stages if core else 1)
            return res

        solver.solve = recording_solve

    recording(alg.solver("preview"), "preview")
    if alg.qp_hold is not None:
        recording(alg.solver("hold"), "hold")
    step = alg.step

    def recording_step(*args):
        cmd = step(*args)
        kept = alg.last_solution
        codes.append(2 if kept is None else (0 if kept is xs[-1] else 1))
        return cmd

    alg.step = recording_step
    n = ref.shape[0]
    res = simulate(alg, plat, Trajectory.from_reference(np.arange(n) * dt, ref), per,
                   preview=preview)
    state = np.zeros((n, 19))
    state[:, 18] = codes
    state[1:, :6], state[1:, 6:12], state[1:, 12:18] = (res.pose[:-1], res.velocity[:-1],
                                                      res.acceleration[:-1])
    return PythonRun(moves, iters, used, certified, stages, state, res, xs)


def build_program(out: Path, program: str, includes: list[Path],
                  cflags: str | None = "-O1 -std=c99", sources: list[Path] | None = None,
                  make_args: list[str] | None = None) -> Path:
    """Build a generated directory (``make``) and a test program against its library.

    Parameters
    ----------
    out : Path
        The generated directory (its ``Makefile`` builds ``libmc_mpc.a``).
    program : str
        C source of the test program (``usage: PROG REF.txt STATE.txt N [hold]``).
    includes : list of Path
        Include directories of the program.
    cflags : str or None
        Compiler flags of the library and the program (``CFLAGS`` of its ``Makefile``);
        None: the ``Makefile``'s own, and ``-O2 -std=c99`` for the program.
    sources : list of Path, optional
        More C files to compile into the program.
    make_args : list of str, optional
        More arguments of ``make`` (``NATIVE=1``, ``MATH_FLAGS=``).

    Returns
    -------
    Path
        The program (``out / "t"``).

    Raises
    ------
    RuntimeError
        If the build fails (with the compiler's message).
    """
    subprocess.run(["make", "-s", "-C", str(out), "clean"], capture_output=True, text=True)
    build = subprocess.run(["make", "-s", "-C", str(out), "-j2",
                            *([f"CFLAGS={cflags}"] if cflags is not None else []),
                            *(make_args or [])], capture_output=True, text=True)
    if build.returncode != 0:
        raise RuntimeError(f"make in {out} failed: {build.stderr[-2000:]}")
    (out / "test.c").write_text(program)
    exe = out / "t"
    cc = subprocess.run(["gcc", *(cflags or "-O2 -std=c99").split(),
                         *(f"-I{p}" for p in includes), "-o", str(exe), str(out / "test.c"),
                         *(str(p) for p in sources or []),
                         str(out / "libmc_mpc.a"), "-lm"], capture_output=True, text=True)
    if cc.returncode != 0:
        raise RuntimeError(f"gcc of the test program failed: {cc.stderr[-2000:]}")
    return exe


def run_program(exe: Path, ref: np.ndarray, state: np.ndarray, hold: bool) -> list[list[str]]:
    """Run a test program of :func:`build_program` on a recorded run.

    Parameters
    ----------
    exe : Path
        The program; its inputs are written next to it.
    ref : ndarray, shape (n, 6)
        The reference of the recorded run.
    state : ndarray, shape (n, 19)
        :attr:`PythonRun.state`.
    hold : bool
        Pass no preview (the held sample) instead of the oracle window.

    Returns
    -------
    list of list of str
        The program's output rows split into fields (the test programs: status,
        iterations, stages, certified, then the first move).

    Raises
    ------
    RuntimeError
        If the program fails (with its message).
    """
    out = exe.parent
    np.savetxt(out / "ref.txt", ref, fmt="%.17g")
    np.savetxt(out / "state.txt", state, fmt="%.17g")
    args = [str(exe), str(out / "ref.txt"), str(out / "state.txt"), str(ref.shape[0])]
    run = subprocess.run(args + (["hold"] if hold else []), capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"the test program failed ({run.returncode}): {run.stderr[-2000:]}")
    return [ln.split() for ln in run.stdout.splitlines()]


def build_and_run(out: Path, program: str, includes: list[Path], ref: np.ndarray,
                  state: np.ndarray, hold: bool, cflags: str | None = "-O1 -std=c99",
                  sources: list[Path] | None = None,
                  make_args: list[str] | None = None) -> list[list[str]]:
    """Build a generated directory and a test program against it; run it on a recorded run
    (:func:`build_program`, then :func:`run_program`).

    Parameters
    ----------
    out : Path
        The generated directory (its ``Makefile`` builds ``libmc_mpc.a``).
    program : str
        C source of the test program (``usage: PROG REF.txt STATE.txt N [hold]``).
    includes : list of Path
        Include directories of the program.
    ref : ndarray, shape (n, 6)
        The reference of the recorded run.
    state : ndarray, shape (n, 19)
        :attr:`PythonRun.state`.
    hold : bool
        Pass no preview (the held sample) instead of the oracle window.
    cflags : str or None
        Compiler flags of the library and the program (see :func:`build_program`).
    sources : list of Path, optional
        More C files to compile into the program.
    make_args : list of str, optional
        More arguments of ``make``.

    Returns
    -------
    list of list of str
        The program's output rows split into fields.

    Raises
    ------
    RuntimeError
        If the build or the program fails (with the compiler's or the program's message).
    """
    exe = build_program(out, program, includes, cflags, sources, make_args)
    return run_program(exe, ref, state, hold)
