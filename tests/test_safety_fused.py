"""The safety layer's fast paths give the numbers and the decisions of the plain ones.

The viability check (:mod:`mpc_cueing.platforms.safety`) runs on a platform with a fused
kinematics pass (the hexapod's ``lengths_with_jacobians``) in one call and, for one state, with
early answers; the braking samples of one state skip the batch's masks. Each is checked here
against the path it replaces, through the platform's own separate kinematics calls: the same
lengths and Jacobians to the bit, the same braking samples to the bit, the same failure code
for every sequence of random batches near and beyond every limit.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.cueing.mpc import MPCCueing
from mpc_cueing.perception import get_perception
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms import safety as S
from mpc_cueing.platforms.braking import braking_limits, braking_path, braking_samples

HEXAPODS = ("hexapod", "hexapod-scale")


@pytest.fixture(scope="module")
def platforms():
    return {name: load_platform(name) for name in HEXAPODS + ("rpz-3dof", "ideal-6dof")}


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(HEXAPODS))
def test_fused_kinematics_are_the_separate_calls_to_the_bit(platforms, seed, name):
    plat = platforms[name]
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    first = int(rng.integers(0, n))
    count = int(rng.integers(0, n - first + 1))
    poses = rng.normal(0.0, float(rng.choice([0.01, 0.1, 0.5])), (n, 6))
    lengths, jac = plat.lengths_with_jacobians(poses, first, count)
    assert np.array_equal(lengths, plat.inverse_kinematics(poses))
    assert jac.shape == (count, 6, 6)
    if count:
        assert np.array_equal(jac, plat.jacobian(poses[first:first + count]))


class _Separate:
    """A platform seen without its fused pass: the viability check's plain path."""

    def __init__(self, platform):
        self._p = platform

    def __getattr__(self, name):
        if name == "lengths_with_jacobians":
            raise AttributeError(name)
        return getattr(self._p, name)


def _sequences(plat, rng, B):
    """B states and requests near the limits: positions within and beyond the strokes,
    speeds and accelerations up to twice the limits."""
    lim = plat.limits
    span = np.where(np.isfinite(lim.position).all(axis=1), np.abs(lim.position).max(axis=1), 1.0)
    p0 = rng.uniform(-1.02, 1.02, (B, 6)) * span * rng.uniform(0.0, 1.0, (B, 1)) ** 0.3
    v0 = rng.uniform(-1, 1, (B, 6)) * lim.velocity * rng.uniform(0.0, 1.5, (B, 1))
    a = rng.uniform(-2, 2, (B, 6)) * lim.acceleration
    return p0, v0, a


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(HEXAPODS),
       B=st.sampled_from([1, 1, 2, 7]))
def test_fused_viability_gives_the_plain_decision(platforms, seed, name, B):
    plat = platforms[name]
    rng = np.random.default_rng(seed)
    p0, v0, a = _sequences(plat, rng, B)
    fast = S._viable(plat, p0, v0, a, 0.01)
    plain = S._viable(_Separate(plat), p0, v0, a, 0.01)
    assert np.array_equal(fast, plain)


def test_fused_viability_meets_every_failure(platforms):
    # the comparison above over a batch large enough to reach every failure code
    plat = platforms["hexapod"]
    rng = np.random.default_rng(0)
    p0, v0, a = _sequences(plat, rng, 400)
    fast = S._viable(plat, p0, v0, a, 0.01)
    assert set(np.unique(fast)) >= {0, 1, 2, 3, 4}
    assert np.array_equal(fast, S._viable(_Separate(plat), p0, v0, a, 0.01))
    one = np.array([S._viable(plat, p0[i:i + 1], v0[i:i + 1], a[i:i + 1], 0.01)[0]
                    for i in range(p0.shape[0])])
    assert np.array_equal(one, fast)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       name=st.sampled_from(HEXAPODS + ("rpz-3dof", "ideal-6dof")),
       scale=st.sampled_from([0.0, 1e-12, 0.01, 0.3, 1.0]))
def test_one_states_braking_is_the_batchs(platforms, seed, name, scale):
    plat = platforms[name]
    amax = braking_limits(plat)
    rng = np.random.default_rng(seed)
    p = rng.normal(0.0, 0.1, (2, 6))
    v = rng.normal(0.0, 1.0, (2, 6)) * scale * plat.dof_mask
    v[1] = 0.0  # a second state at rest keeps the batch path (and pads nothing of the first)
    one = braking_samples(p[:1], v[:1], amax, 0.01)
    batch = braking_samples(p, v, amax, 0.01)
    for x, y in zip(one, batch, strict=True):
        assert x.shape[1] == y.shape[1]
        assert np.array_equal(x[0], y[0])
    a = rng.normal(0.0, 1.0, 6)
    path = braking_path(p[0], v[0], a, amax, 0.01)
    for x, first, y in zip(path, (p[0], v[0], a), one, strict=True):
        assert np.array_equal(x[0, 0], first) and np.array_equal(x[0, 1:], y[0])


def test_answer_check_follows_the_relinearised_rows():
    # the check's sparse product against the dense A after the actuator rows have moved
    plat = load_platform("hexapod")
    alg = MPCCueing(plat, 0.01, get_perception("reid-nahon"), {})
    from mpc_cueing.harness import simulate
    from mpc_cueing.vehicle import make_scenario

    simulate(alg, plat, make_scenario("lane-change", 0.01).slice(150, 190), alg.perception,
             preview="hold", progress=False)
    A = np.array(alg.constraint_matrix)
    assert np.any(A[alg.qp.groups["actuator_length"].start:, :alg.qp.nu] != 0)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.normal(0.0, 0.5, alg.qp.n)
        z = A @ x
        l = z - rng.uniform(-2e-2, 1e-2, z.size)
        u = z + rng.uniform(-2e-2, 1e-2, z.size)
        want = bool(max((l - z).max(), (z - u).max()) <= alg.ANSWER_TOL)
        assert alg._answer_check(x, l, u) == want
