"""The MPC's generated C (OSQP codegen + CasADi codegen + the step), compiled with gcc,
reproduces the Python controller's first moves on a stored input."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import controller as mpc_controller
from mpc_cueing.export.mpc_verify import (
    build_and_run,
    moving_reference,
    record_python_run,
    tilting_reference,
)
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="gcc/make not installed")

PARAMS = {"horizon": 1.0, "n_blocks": 10, "first_block": 0.05,
          "constraints": {"actuators": False, "points": 6},
          # the generated controller keeps the neutral-yaw linearisation
          "linearisation": {"yaw_step": 0.0}}


@pytest.mark.parametrize("name,actuators,mode,max_iter,hinge", [
    ("rpz-3dof", False, "preview", None, 0.0), ("hexapod", True, "hold", None, 0.0),
    # solves stopped at the iteration cap: both reset OSQP after such a solve
    ("rpz-3dof", False, "preview", 6, 0.0),
    # the false-cue hinge, on a reference where it acts (the blend prediction's in hold)
    ("rpz-3dof", False, "preview", None, 30.0), ("hexapod", True, "hold", None, 30.0),
    # the hinge's tilt rows alone (false_cue.tilt_weight; a narrow band, so that they act)
    ("hexapod", False, "preview", None, {"weight": 0.0, "tilt_weight": 30.0,
                                         "threshold": 0.3})])
def test_generated_mpc_reproduces_the_first_moves(tmp_path, name, actuators, mode, max_iter,
                                                  hinge):
    """The same statuses, OSQP iterations and first moves (to 1e-8) as the Python controller
    on the OSQP backend in one stage at the tight tolerance (what the generated OSQP
    solves), also where solves stop at the iteration cap, and with the false-cue hinge
    (its rows on the perceived rates, or on the tilt)."""
    from mpc_cueing.export.mpc_codegen import MPC_TEST_PROGRAM, export_mpc_c

    plat = load_platform(name)
    per = get_perception("reid-nahon")
    params = {**PARAMS, "constraints": {**PARAMS["constraints"], "actuators": actuators},
              "false_cue": {"weight": hinge, "points": 6} if not isinstance(hinge, dict)
              else {**hinge, "points": 6}}
    osqp = {"finish": "none"} if max_iter is None else {"finish": "none", "max_iter": max_iter}
    params["solver"] = {"backend": "osqp", "max_time_ms": 0.0, "osqp": osqp}
    out = export_mpc_c(mpc_controller.MPCCueing(plat, 0.01, per, params), tmp_path / "gen",
                       score=0.5, scenarios=["x"], mode=mode)
    header = (out / "mc_mpc.h").read_text()
    assert f'#define MC_MPC_MODE "{mode}"' in header
    assert "MC_MPC_POLISH" not in header and not (out / "mc_mpc_polish_data.h").exists()
    assert (out / "mc_mpc_act_data.h").exists() == actuators
    assert (out / "osqp" / "mc_mpc_workspace.c").exists()
    assert (out / "mc_mpc_functions.c").exists()
    assert f"#define MC_MPC_FALSE_CUE {int(bool(hinge))}" in header

    n = 120
    ref = tilting_reference(n) if hinge else moving_reference(n)
    alg = mpc_controller.MPCCueing(plat, 0.01, per, params)
    py = record_python_run(alg, plat, ref, per, "oracle" if mode == "preview" else "hold")
    rows = build_and_run(out, MPC_TEST_PROGRAM,
                         [out, out / "osqp", out / "osqp/inc/public", out / "osqp/inc/private"],
                         ref, py.state, hold=mode == "hold")
    c_moves = np.array([[float(v) for v in r[4:]] for r in rows])
    assert c_moves.shape == (n, alg.model.nd)
    # the steps the Python controller solved with the exported QP (in preview mode, an
    # oracle window that has become constant at the end of the input switches it to its
    # hold QP, which this export does not hold)
    want = mode if (mode == "preview" or alg.qp_hold is not None) else "preview"
    k = next((i for i, t in enumerate(py.used) if t != want), n)
    assert k >= n - alg.H
    assert [int(r[1]) for r in rows[:k]] == py.iterations[:k]  # the same OSQP iterations
    if max_iter is not None:  # the cap was reached, and again after a reset
        capped = [i for i, it in enumerate(py.iterations[:k]) if it >= max_iter]
        assert len(capped) >= 2
    assert [int(r[2]) for r in rows[:k]] == py.stages[:k]
    assert [int(r[3]) for r in rows[:k]] == py.certified[:k]
    scale = max(1.0, float(np.max(np.abs(py.moves[:k]))))
    assert np.max(np.abs(c_moves[:k] - np.array(py.moves[:k]))) <= 1e-8 * scale
    if hinge:  # the hinge acted: a rate (or a tilt) beyond its band in some plan
        nu, n_fc = alg.qp.nu, alg.qp.n_fc
        assert max(float(np.max(x[nu:nu + n_fc])) for x in py.solutions[:k]) > 1e-3


def test_cli_exports_the_mpc_as_c(tmp_path, capsys):
    from mpc_cueing.cli import main

    cfg = tmp_path / "mpc.toml"
    cfg.write_text('horizon = 0.5\nn_blocks = 5\nfirst_block = 0.05\n'
                   '[constraints]\nactuators = false\n')
    out = tmp_path / "gen"
    assert main(["export", "--algorithm", "mpc", "--platform", "rpz-3dof", "--config",
                 str(cfg), "--format", "c", "--output", str(out)]) == 0
    # the default: the controller's backend, DAQP
    for f in ("mc_mpc.h", "mc_mpc.c", "Makefile", "mc_mpc_functions.c",
              "mc_mpc_daqp_data.h", "daqp/src/daqp.c"):
        assert (out / f).exists(), f
    assert "#define MC_MPC_H_SAMPLES 50" in (out / "mc_mpc.h").read_text()
    assert not (out / "osqp").exists()
    # the default: the slacks as DAQP's soft rows, as in Python
    assert "#define MC_DAQP_SOFT 1" in (out / "mc_mpc_daqp_data.h").read_text()
    assert f"build: make -C {out}" in capsys.readouterr().out
    # the config's solver.daqp.soft_slacks reaches the generated DAQP
    slacks = tmp_path / "slacks.toml"
    slacks.write_text(cfg.read_text() + "[solver.daqp]\nsoft_slacks = false\n")
    assert main(["export", "--algorithm", "mpc", "--platform", "rpz-3dof", "--config",
                 str(slacks), "--format", "c", "--output", str(out)]) == 0
    assert "#define MC_DAQP_SOFT 0" in (out / "mc_mpc_daqp_data.h").read_text()
    assert main(["export", "--algorithm", "mpc", "--platform", "rpz-3dof", "--config",
                 str(cfg), "--format", "c", "--output", str(out), "--solver", "osqp"]) == 0
    assert (out / "osqp/mc_mpc_workspace.c").exists() and not (out / "daqp").exists()
