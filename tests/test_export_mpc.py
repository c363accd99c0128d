"""The MPC's generated C (OSQP codegen + CasADi codegen + the step), compiled with gcc,
reproduces the Python controller's first moves on a stored input."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import controller as mpc_controller
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.signals import Trajectory

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="gcc/make not installed")

PARAMS = {"horizon": 1.0, "n_blocks": 10, "first_block": 0.05,
          "constraints": {"actuators": False, "points": 6},
          # the generated controller keeps the neutral-yaw linearisation
          "linearisation": {"yaw_step": 0.0}}


def _reference(n: int) -> np.ndarray:
    t = np.arange(n) * 0.01
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref[20:, 0] = 2.0 * np.minimum((t[20:] - 0.2) / 0.5, 1.0)
    ref[50:, 1] = -1.0
    ref[:, 3] = 0.05 * np.sin(2.0 * t)
    ref[:, 5] = 0.1 * np.sin(0.7 * t)
    return ref


@pytest.mark.parametrize("name,actuators,mode", [
    ("rpz-3dof", False, "preview"), ("hexapod", True, "hold")])
def test_generated_mpc_reproduces_the_first_moves(tmp_path, name, actuators, mode):
    """The same statuses, OSQP iterations and first moves (to 1e-8) as the Python controller
    on the OSQP backend in one stage at the tight tolerance (what the generated OSQP
    solves)."""
    two_stage = False
    from mpc_cueing.export.mpc_codegen import MPC_TEST_PROGRAM, export_mpc_c

    plat = load_platform(name)
    per = get_perception("reid-nahon")
    params = {**PARAMS, "constraints": {**PARAMS["constraints"], "actuators": actuators}}
    params["solver"] = {"backend": "osqp", "max_time_ms": 0.0, "osqp": {"finish": "none"}}
    out = export_mpc_c(mpc_controller.MPCCueing(plat, 0.01, per, params), tmp_path / "gen",
                       score=0.5, scenarios=["x"], mode=mode)
    header = (out / "mc_mpc.h").read_text()
    assert f'#define MC_MPC_MODE "{mode}"' in header
    assert "MC_MPC_POLISH" not in header and not (out / "mc_mpc_polish_data.h").exists()
    assert (out / "mc_mpc_act_data.h").exists() == actuators
    assert (out / "osqp" / "mc_mpc_workspace.c").exists()
    assert (out / "mc_mpc_functions.c").exists()
    build = subprocess.run(["make", "-s", "-C", str(out), "-j2", "CFLAGS=-O1 -std=c99"],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    (out / "test.c").write_text(MPC_TEST_PROGRAM)
    inc = [f"-I{out}", f"-I{out / 'osqp'}", f"-I{out / 'osqp/inc/public'}",
           f"-I{out / 'osqp/inc/private'}"]
    exe = out / "t"
    cc = subprocess.run(["gcc", "-O2", "-std=c99", *inc, "-o", str(exe), str(out / "test.c"),
                         str(out / "libmc_mpc.a"), "-lm"], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr[-2000:]

    # the Python controller with the exported parameters in the harness, recording each
    # solve's first move
    n = 120
    ref = _reference(n)
    alg = mpc_controller.MPCCueing(plat, 0.01, per, params)
    moves, iters, xs, codes, used, certified, stages = [], [], [], [], [], [], []
    step = alg.step

    def recording(solver, tag):
        solve = solver.solve

        def recording_solve():
            res = solve()
            moves.append(alg.qp.accelerations(res.x)[0])
            iters.append(res.iterations)
            xs.append(res.x)
            used.append(tag)
            core = alg._cores.get(tag)  # (the two-stage solvers only)
            certified.append(int(core.finished) if core else 0)
            stages.append(core.stages if core else 1)
            return res

        solver.solve = recording_solve

    recording(alg._solver, "preview")
    if alg._solver_hold is not None:
        recording(alg._solver_hold, "hold")

    def recording_step(*args):
        cmd = step(*args)
        # what the controller kept for its next linearisation (its _x)
        codes.append(2 if alg._x is None else (0 if alg._x is xs[-1] else 1))
        return cmd

    alg.step = recording_step
    res = simulate(alg, plat, Trajectory.from_reference(np.arange(n) * 0.01, ref), per,
                   preview="oracle" if mode == "preview" else "hold")
    state = np.zeros((n, 19))
    state[:, 18] = codes
    state[1:, :6], state[1:, 6:12], state[1:, 12:18] = (res.pose[:-1], res.velocity[:-1],
                                                      res.acceleration[:-1])
    np.savetxt(out / "ref.txt", ref, fmt="%.17g")
    np.savetxt(out / "state.txt", state, fmt="%.17g")
    args = [str(exe), str(out / "ref.txt"), str(out / "state.txt"), str(n)]
    run = subprocess.run(args + (["hold"] if mode == "hold" else []), capture_output=True,
                         text=True, check=True)
    rows = [ln.split() for ln in run.stdout.splitlines()]
    c_moves = np.array([[float(v) for v in r[4:]] for r in rows])
    assert c_moves.shape == (n, alg.model.nd)
    # the steps the Python controller solved with the exported QP (in preview mode, an
    # oracle window that has become constant at the end of the input switches it to its
    # hold QP, which this export does not hold)
    want = mode if (mode == "preview" or alg._solver_hold is not None) else "preview"
    k = next((i for i, t in enumerate(used) if t != want), n)
    assert k >= n - alg.H
    assert [int(r[1]) for r in rows[:k]] == iters[:k]  # the same OSQP iterations
    assert [int(r[2]) for r in rows[:k]] == stages[:k]
    assert [int(r[3]) for r in rows[:k]] == certified[:k]
    if two_stage:
        assert sum(certified[:k]) >= 0.9 * k  # the polish ran, and certified
        assert all(int(r[0]) == 1 for r, c in zip(rows[:k], certified[:k], strict=True) if c)
    scale = max(1.0, float(np.max(np.abs(moves[:k]))))
    assert np.max(np.abs(c_moves[:k] - np.array(moves[:k]))) <= 1e-8 * scale


def test_cli_exports_the_mpc_as_c(tmp_path):
    from mpc_cueing.cli import main

    cfg = tmp_path / "mpc.toml"
    cfg.write_text('horizon = 0.5\nn_blocks = 5\nfirst_block = 0.05\n'
                   '[constraints]\nactuators = false\n')
    out = tmp_path / "gen"
    assert main(["export", "--algorithm", "mpc", "--platform", "rpz-3dof", "--config",
                 str(cfg), "--format", "c", "--output", str(out)]) == 0
    for f in ("mc_mpc.h", "mc_mpc.c", "Makefile", "mc_mpc_functions.c",
              "osqp/mc_mpc_workspace.c"):
        assert (out / f).exists(), f
    assert "#define MC_MPC_H_SAMPLES 50" in (out / "mc_mpc.h").read_text()
