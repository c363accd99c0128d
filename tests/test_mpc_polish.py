"""The two-stage OSQP solve and its certified polish: a certified answer is the exact solution,
a wrong active set is never certified, and an uncertified answer says how far it got."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.cueing.mpc.qp import OSQP_DEFAULTS, OSQPSolver, PIQPSolver, make_solver
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-13,
         "eps_duality_gap_rel": 1e-13, "max_iter": 400}


def _random_qp(seed: int, n_u: int = 12, n_s: int = 4, m: int = 10):
    rng = np.random.default_rng(seed)
    n = n_u + n_s
    Q, _ = np.linalg.qr(rng.standard_normal((n_u, n_u)))
    P = np.zeros((n, n))
    P[:n_u, :n_u] = (Q * np.geomspace(1.0, 1e-4, n_u)) @ Q.T
    P[n_u:, n_u:] = np.diag(rng.uniform(1, 10, n_s))
    # hard input boxes, rows that read the inputs causally, soft rows with a slack each
    rows = np.tril(rng.standard_normal((m, n_u)), k=rng.integers(0, n_u))
    soft = np.zeros((m, n_s))
    soft[np.arange(n_s), np.arange(n_s)] = 1.0
    A = np.vstack([np.hstack([np.eye(n_u), np.zeros((n_u, n_s))]), np.hstack([rows, soft])])
    lo = np.concatenate([-np.ones(n_u), -rng.uniform(0.05, 0.5, m)])
    hi = np.concatenate([np.ones(n_u), rng.uniform(0.05, 0.5, m)])
    lo[-1] = hi[-1] = 0.1  # an equality row
    q = rng.standard_normal(n) * 3
    return P, q, A, lo, hi


def _exact(P, q, A, lo, hi) -> np.ndarray:
    ref = PIQPSolver(TIGHT)
    ref.setup(P, q, A, lo, hi)
    r = ref.solve()
    assert r.status == "solved"
    return r.x


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.sampled_from([10, 30, 200]))
def test_a_certified_solve_is_the_exact_solution(seed, max_iter):
    P, q, A, lo, hi = _random_qp(seed)
    s = make_solver("osqp", {"max_iter": max_iter}, whiten=12)
    s.setup(P, q, A, lo, hi)
    r = s.solve()
    inner = s.inner
    assert isinstance(inner, OSQPSolver) and inner.two_stage
    if inner.polished:
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, _exact(P, q, A, lo, hi), atol=1e-6)
    else:
        # not certified: OSQP's own answer, labelled by the tight tolerance
        assert r.status in ("solved", "solved_inaccurate", "max_iter")
        assert inner.stages >= 2 or r.status != "solved"


def test_the_polish_certifies_nearly_every_solve_of_a_sequence():
    P, q, A, lo, hi = _random_qp(11)
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    rng = np.random.default_rng(5)
    certified, worst = 0, 0.0
    for _ in range(40):
        q2 = q + rng.standard_normal(q.size)
        s.update(q=q2)
        r = s.solve()
        certified += s.inner.polished
        worst = max(worst, float(np.max(np.abs(r.x - _exact(P, q2, A, lo, hi)))))
    assert certified >= 36
    assert worst < 1e-3  # the uncertified ones are OSQP's at 1e-4


def _exact_pair(seed: int):
    P, q, A, lo, hi = _random_qp(seed)
    ref = PIQPSolver(TIGHT)
    ref.setup(P, q, A, lo, hi)
    r = ref.solve()
    assert r.status == "solved"
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    return s, r.x, ref.y, A @ r.x, lo, hi


def test_a_spurious_active_row_is_corrected():
    s, x, y, z, lo, hi = _exact_pair(3)
    v = s.to_white(x)
    assert s.polish(v, y) is not None  # the right active set is certified
    inactive = np.flatnonzero((z > lo + 1e-3) & (z < hi - 1e-3))
    y_bad = y.copy()
    y_bad[inactive[0]] = 10.0  # taken in at its upper bound
    saved = s.POLISH_STEPS
    try:
        s.POLISH_STEPS = 0
        assert s.polish(v, y_bad) is None  # its multiplier has the wrong sign
    finally:
        s.POLISH_STEPS = saved
    vp = s.polish(v, y_bad)
    assert vp is not None
    np.testing.assert_allclose(s.from_white(vp), x, atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 40), st.integers(0, 2 ** 31 - 1), st.floats(0.0, 3.0))
def test_the_polish_certifies_the_solution_or_nothing(seed, noise_seed, noise):
    s, x, y, z, lo, hi = _exact_pair(seed)
    rng = np.random.default_rng(noise_seed)
    # any guess: the primal point and the multipliers both perturbed
    v = s.to_white(x + noise * 0.1 * rng.standard_normal(x.size))
    y_guess = y + noise * rng.standard_normal(y.size)
    vp = s.polish(v, y_guess)
    if vp is not None:
        np.testing.assert_allclose(s.from_white(vp), x, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.booleans())
def test_the_dual_active_set_steps_find_the_solution_from_no_guess(seed, all_active):
    """Goldfarb-Idnani from the unconstrained minimiser (no row in the set), or from every
    inequality row in it at its upper bound: with enough steps, the exact solution."""
    P, q, A, lo, hi = _random_qp(seed)
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    x = _exact(P, q, A, lo, hi)
    y = np.full(A.shape[0], 1e3 if all_active else 0.0)
    saved = s.POLISH_STEPS
    try:
        s.POLISH_STEPS = 200
        vp = s.polish(np.zeros(P.shape[0]), y)
    finally:
        s.POLISH_STEPS = saved
    assert vp is not None
    np.testing.assert_allclose(s.from_white(vp), x, atol=1e-6)


def test_one_stage_without_a_certificate():
    P, q, A, lo, hi = _random_qp(2)
    plain = make_solver("osqp", {}, whiten=0)  # no whitening: no polisher
    plain.setup(P, q, A, lo, hi)
    assert isinstance(plain, OSQPSolver) and not plain.two_stage
    off = make_solver("osqp", {"coarse_eps": 0.0, "max_iter": 400}, whiten=12)
    off.setup(P, q, A, lo, hi)
    assert not off.inner.two_stage
    r = off.solve()
    assert r.status == "solved" and not off.inner.polished


def test_export_settings_are_the_tight_ones_and_come_back():
    P, q, A, lo, hi = _random_qp(4)
    s = make_solver("osqp", {}, whiten=12)
    s.setup(P, q, A, lo, hi)
    inner = s.inner
    saved = inner.tight_settings()
    assert inner._solver.settings.eps_abs == pytest.approx(1e-4)
    inner.restore_settings(saved)
    assert inner._solver.settings.eps_abs == pytest.approx(OSQP_DEFAULTS["coarse_eps"])


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), "loose"])
def test_bad_coarse_eps_is_named(bad):
    plat = load_platform("hexapod")
    with pytest.raises(ConfigError, match="coarse_eps"):
        MPCCueing(plat, 0.01, get_perception("reid-nahon"),
                  {"solver": {"osqp": {"coarse_eps": bad}}})
