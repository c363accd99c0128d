"""The MPC's generated C on DAQP (the vendored DAQP sources + CasADi codegen + the step),
compiled with gcc, reproduces the Python controller on its DAQP backend: the same exit flags,
DAQP iterations and first moves, step for step."""

from __future__ import annotations

import re
import shutil
from importlib.metadata import version

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import controller as mpc_controller
from mpc_cueing.export.mpc_daqp_c import DAQP_SOURCES
from mpc_cueing.export.mpc_verify import (
    build_and_run,
    moving_reference,
    record_python_run,
    tilting_reference,
)
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

#: the DAQP version of the vendored C sources
VENDORED = re.search(r"daqp-([0-9.]+)\.tar\.gz", (DAQP_SOURCES / "SOURCE.md").read_text())[1]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="gcc/make not installed")

PARAMS = {"horizon": 1.0, "n_blocks": 10, "first_block": 0.05,
          "constraints": {"actuators": False, "points": 6},
          # the generated controller keeps the neutral-yaw linearisation
          "linearisation": {"yaw_step": 0.0},
          "solver": {"backend": "daqp", "max_time_ms": 0.0}}


@pytest.mark.parametrize("name,actuators,mode,soft,hinge", [
    ("rpz-3dof", False, "preview", False, 0.0), ("hexapod", True, "hold", False, 0.0),
    ("hexapod", True, "hold", True, 0.0),
    # the false-cue hinge: its slacks are DAQP variables beside the soft rows
    ("rpz-3dof", False, "preview", True, 30.0), ("hexapod", True, "hold", True, 30.0)])
def test_generated_daqp_mpc_reproduces_the_python_controller(tmp_path, name, actuators, mode,
                                                             soft, hinge):
    """Exit flags, iterations and first moves within 1e-9 of the acceleration limit; with
    ``solver.daqp.soft_slacks`` (the slack variables as DAQP's soft rows) too, and with the
    false-cue hinge (its rows' bounds from both perception states, in the blend prediction
    of ``hold`` too), where it acts."""
    from mpc_cueing.export.mpc_daqp_c import MPC_DAQP_TEST_PROGRAM, export_mpc_daqp_c

    plat = load_platform(name)
    per = get_perception("reid-nahon")
    params = {**PARAMS, "constraints": {**PARAMS["constraints"], "actuators": actuators},
              "solver": {**PARAMS["solver"], "daqp": {"soft_slacks": soft}},
              "false_cue": {"weight": hinge, "points": 6}}
    built = mpc_controller.MPCCueing(plat, 0.01, per, params)
    inner = built.solver(mode)
    inner = getattr(getattr(inner, "first", inner), "inner", inner)
    assert inner._soft == soft  # the QP has slacks, and the setting reaches the solver
    out = export_mpc_daqp_c(built, tmp_path / "gen", mode=mode)
    data = (out / "mc_mpc_daqp_data.h").read_text()
    assert f"#define MC_DAQP_SOFT {int(soft)}" in data
    nk = int(re.search(r"#define MC_DAQP_NX (\d+)", data)[1])
    assert (nk < built.qp.n) == soft  # DAQP without the slack variables
    assert f"#define MC_MPC_FALSE_CUE {int(hinge > 0)}" in (out / "mc_mpc.h").read_text()
    if soft:  # DAQP keeps the inputs and the hinge's slacks, the first variables
        assert nk == built.qp.nu + built.qp.n_fc
    header = (out / "mc_mpc.h").read_text()
    assert '#define MC_MPC_SOLVER "daqp"' in header and "OSQP" not in header
    assert not (out / "osqp").exists()
    assert (out / "daqp" / "src" / "daqp.c").exists() and (out / "daqp" / "LICENSE").exists()
    assert (out / "mc_mpc_act_data.h").exists() == actuators

    n = 120
    ref = tilting_reference(n) if hinge else moving_reference(n)
    alg = mpc_controller.MPCCueing(plat, 0.01, per, params)
    py = record_python_run(alg, plat, ref, per, "oracle" if mode == "preview" else "hold")
    rows = build_and_run(out, MPC_DAQP_TEST_PROGRAM, [out, out / "daqp" / "include"], ref,
                         py.state, hold=mode == "hold")
    c_moves = np.array([[float(v) for v in r[4:]] for r in rows])
    assert c_moves.shape == (n, alg.model.nd)
    want = mode if (mode == "preview" or alg.qp_hold is not None) else "preview"
    k = next((i for i, t in enumerate(py.used) if t != want), n)
    assert k >= n - alg.H
    assert all(int(r[0]) == 1 for r in rows[:k])  # DAQP's "optimal"
    if version("daqp") == VENDORED:  # the same solver code: the same path to the answer
        assert [int(r[1]) for r in rows[:k]] == py.iterations[:k]
    amax = np.asarray(alg.acceleration_limits, dtype=float)
    err = np.abs(c_moves[:k] - np.array(py.moves[:k])) / amax
    assert np.max(err) <= 1e-9
    # the plan moved the platform: the comparison is not one of zeros
    assert np.max(np.abs(np.array(py.moves[:k])) / amax) > 0.05
    if hinge:  # and the hinge acted: without it the moves are others
        off = mpc_controller.MPCCueing(plat, 0.01, per, {**params, "false_cue": {"weight": 0}})
        py0 = record_python_run(off, plat, ref, per, "oracle" if mode == "preview" else "hold")
        assert np.max(np.abs(np.array(py0.moves[:k]) - py.moves[:k]) / amax) > 1e-2
        nu, n_fc = alg.qp.nu, alg.qp.n_fc  # (a rate beyond its band in some plan)
        assert max(float(np.max(x[nu:nu + n_fc])) for x in py.solutions[:k]) > 1e-3


def test_daqp_export_refuses_what_it_does_not_generate(tmp_path):
    from mpc_cueing.export.mpc_daqp_c import export_mpc_daqp_c

    plat = load_platform("rpz-3dof")
    alg = mpc_controller.MPCCueing(plat, 0.01, get_perception("reid-nahon"), PARAMS)
    with pytest.raises(ValueError, match="mode must be"):
        export_mpc_daqp_c(alg, tmp_path / "x", mode="oracle")
    dec = mpc_controller.MPCCueing(plat, 0.01, get_perception("reid-nahon"),
                                   {**PARAMS, "predictor": {"kind": "decay"}})
    with pytest.raises(ValueError, match="'preview' predictor"):
        export_mpc_daqp_c(dec, tmp_path / "y")


def _c_array(text: str, name: str) -> np.ndarray:
    body = re.search(rf"{name}\[[A-Z_]+\] = \{{([^}}]*)\}}", text)[1]
    return np.array([float(v) for v in body.replace("\n", " ").split(",") if v.strip()])


def test_soft_rows_of_the_export_are_the_qps_slacks(tmp_path):
    """With soft_slacks the generated problem is the QP without its soft rows' slack
    variables: each row with one is a soft row of weight 1 / (its slack's Hessian entry),
    checked against the controller's own QP (not the solver's reduction), and A keeps the
    other variables' entries. rpz-3dof's table has the false-cue hinge, whose slacks (linear
    cost, three rows each) stay DAQP variables, between the inputs and the soft slacks."""
    from mpc_cueing.export.mpc_daqp_c import export_mpc_daqp_c

    plat = load_platform("rpz-3dof")
    params = {**PARAMS, "solver": {**PARAMS["solver"], "daqp": {"soft_slacks": True}},
              "constraints": {**PARAMS["constraints"], "soft_penalty": 3e5,
                              "terminal_penalty": 7e6}}
    alg = mpc_controller.MPCCueing(plat, 0.01, get_perception("reid-nahon"), params)
    qp = alg.qp
    out = export_mpc_daqp_c(alg, tmp_path / "gen", mode="preview")
    data = (out / "mc_mpc_daqp_data.h").read_text()
    nk = int(re.search(r"#define MC_DAQP_NX (\d+)", data)[1])
    assert qp.n_fc > 0
    assert nk == qp.nu + qp.n_fc  # DAQP keeps the inputs and the hinge's slacks, only them
    bits = _c_array(data, "MC_DAQP_SOFT_BITS").astype(int)
    rho = _c_array(data, "MC_DAQP_RHO")
    A = np.asarray(qp.A, dtype=float)
    first = qp.nu + qp.n_fc  # the soft rows' slacks
    rows_with_slack = np.flatnonzero(np.any(A[:, first:] != 0, axis=1))
    assert np.array_equal(np.flatnonzero(bits), rows_with_slack)
    assert set(bits[rows_with_slack]) == {8}  # DAQP's soft bit
    # each slack's weight from the QP's own Hessian: the soft and the heavier terminal rows
    P = np.asarray(qp.P, dtype=float)
    for r in rows_with_slack:
        col = first + int(np.flatnonzero(A[r, first:])[0])
        assert rho[r] == pytest.approx(1.0 / P[col, col], rel=1e-15)
    assert set(np.round(1.0 / rho[rows_with_slack])) <= {2 * 3e5, 2 * 7e6}
    assert 2 * 7e6 in set(np.round(1.0 / rho[rows_with_slack]))
