"""Solver faults in closed loop: a non-finite answer, a wild finite one, a backend that
raises, a backend poisoned by its own iterate, and the time budget. Each is injected through
a real backend (a subclass registered in place of the real one), never a stand-in solver:
every failure must end in the fallback, be counted, and leave the next steps clean."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.harness import simulate
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.qp import BACKENDS, DAQPSolver, OSQPSolver
from mpc_cueing.signals import Trajectory

DT = 0.01
#: no time budget: a busy machine must not change what these tests count
NO_BUDGET = {"max_time_ms": 0.0}


def _busy(n: int = 300) -> Trajectory:
    t = np.arange(n) * DT
    amp = np.array([2.0, 1.5, 0.3, 0.05, 0.05, 0.1])
    freq = np.array([0.3, 0.4, 0.5, 0.3, 0.4, 0.2])
    ref = amp * np.sin(2 * np.pi * freq * t[:, None])
    return Trajectory(t, ref[:, :3] + np.array([0.0, 0.0, 9.81]), ref[:, 3:], name="busy")


def _faulty(base, fault):
    """A subclass of the real backend ``base`` whose ``solve`` passes its real answer
    through ``fault(self, k, result)`` (``k``: the solve's index from 1)."""

    class Faulty(base):
        def setup(self, *args, **kwargs):
            self.k = 0
            super().setup(*args, **kwargs)

        def solve(self):
            self.k += 1
            return fault(self, self.k, super().solve())

    return Faulty


def _run(monkeypatch, backend, fault, n=300, **solver):
    plat, per = load_platform("hexapod"), get_perception("reid-nahon")
    if fault is not None:
        monkeypatch.setitem(BACKENDS, backend, (_faulty(BACKENDS[backend][0], fault), backend))
    alg = MPCCueing(plat, DT, per, {"solver": {"backend": backend, **NO_BUDGET, **solver}})
    res = simulate(alg, plat, _busy(n), per, preview="oracle")
    return alg, res


@pytest.fixture(scope="module")
def clean():
    plat, per = load_platform("hexapod"), get_perception("reid-nahon")
    out = {}
    for backend in ("daqp", "osqp"):
        alg = MPCCueing(plat, DT, per, {"solver": {"backend": backend, **NO_BUDGET}})
        out[backend] = simulate(alg, plat, _busy(), per, preview="oracle")
    return out


def _inf_at(ks):
    def fault(solver, k, r):
        if k in ks and r.x is not None:
            r.x[0] = np.inf
        return r
    return fault


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_a_non_finite_answer_falls_back_once_and_the_run_recovers(monkeypatch, clean, backend):
    alg, res = _run(monkeypatch, backend, _inf_at({150}))
    d = res.diagnostics
    assert d["rejected_answers"] == 1 and d["solver_failures"] == 1
    assert d["fallbacks"] == 1
    assert res.violations == []
    # one step on the shifted plan, then the same controller again
    assert res.metrics()["score"] == pytest.approx(clean[backend].metrics()["score"], rel=0.01)
    assert d["status"]["solved"] == d["solves"] - 1


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_a_non_finite_answer_every_seventh_solve(monkeypatch, backend):
    alg, res = _run(monkeypatch, backend, _inf_at(set(range(7, 400, 7))))
    d = res.diagnostics
    assert d["rejected_answers"] == len(range(7, d["solves"] + 1, 7))
    assert d["solver_failures"] == d["rejected_answers"]
    assert res.violations == []


def test_a_wild_finite_answer_is_rejected(monkeypatch, clean):
    def wild(solver, k, r):
        if k % 11 == 0 and r.x is not None:
            r.x *= 40.0  # the plan far outside its rows
        return r
    alg, res = _run(monkeypatch, "daqp", wild)
    d = res.diagnostics
    assert d["rejected_answers"] == len(range(11, d["solves"] + 1, 11))
    assert res.violations == [] and res.clamps == []
    assert res.metrics()["score"] < 1.1 * clean["daqp"].metrics()["score"]


def test_a_backend_that_raises_does_not_end_the_run(monkeypatch, clean):
    def boom(solver, k, r):
        if k in (100, 101, 200):
            raise RuntimeError("solver crashed")
        return r
    alg, res = _run(monkeypatch, "daqp", boom)
    d = res.diagnostics
    assert d["solver_exceptions"] == 3 and d["solver_failures"] == 3
    assert "solver crashed" in alg.last_exception
    assert res.violations == []
    assert res.metrics()["score"] == pytest.approx(clean["daqp"].metrics()["score"], rel=0.02)


def test_a_backend_poisoned_by_its_own_iterate_is_reset(monkeypatch, clean):
    """OSQP warm started from a non-finite point (what keeping a non-finite answer did):
    its next solves fail for real until it is reset; the controller resets it after the
    first, and the run goes on as a clean one."""

    class Poisoned(OSQPSolver):
        def setup(self, *args, **kwargs):
            self.k = 0
            super().setup(*args, **kwargs)

        def solve(self):
            self.k += 1
            if self.k == 150:
                n = self.constraint_pattern.shape[1]
                self.native.warm_start(x=np.full(n, np.inf),
                                       y=np.full(self.constraint_pattern.shape[0], np.inf))
            return super().solve()

    monkeypatch.setitem(BACKENDS, "osqp", (Poisoned, "osqp"))
    plat, per = load_platform("hexapod"), get_perception("reid-nahon")
    alg = MPCCueing(plat, DT, per, {"solver": {"backend": "osqp", **NO_BUDGET,
                                               "osqp": {"finish": "none", "max_iter": 200}}})
    res = simulate(alg, plat, _busy(), per, preview="oracle")
    d = res.diagnostics
    assert 1 <= d["solver_failures"] <= 2
    assert d["fallbacks"] == d["solver_failures"]
    assert res.violations == []


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_the_time_budget_is_enforced_inside_the_solve(backend):
    """The budget reaches the backend's own limit, and a solve that runs out is counted and
    falls back (a budget no solve can meet: every solve runs out)."""
    plat, per = load_platform("hexapod"), get_perception("reid-nahon")
    alg = MPCCueing(plat, DT, per, {"solver": {"backend": backend, "max_time_ms": 2.5}})
    inner = alg.solver().inner
    assert inner._st.time_limit == pytest.approx(2.5e-3)
    if backend == "daqp":
        assert inner._model.settings["time_limit"] == pytest.approx(2.5e-3)
    else:
        assert inner.native.settings.time_limit == pytest.approx(2.5e-3)
    # a budget no OSQP solve can meet (OSQP checks it every iteration; in one stage, since
    # the finish's loose first stage may count an iterate it stops on as converged)
    alg = MPCCueing(plat, DT, per, {"solver": {"backend": "osqp", "max_time_ms": 1e-6,
                                               "osqp": {"finish": "none"}}})
    res = simulate(alg, plat, _busy(50), per, preview="oracle")
    d = res.diagnostics
    assert d["time_limit_hits"] >= 45 and d["status"]["time_limit"] == d["time_limit_hits"]
    assert res.violations == []


def test_the_default_budget_is_on():
    alg = MPCCueing(load_platform("rpz-3dof"), DT, None, {})
    assert alg.parameters["solver"]["max_time_ms"] > 0
    assert isinstance(alg.solver().inner, DAQPSolver)
    assert alg.solver().inner.backend_settings.time_limit == pytest.approx(
        alg.parameters["solver"]["max_time_ms"] * 1e-3)
