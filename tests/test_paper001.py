"""seeds/001 eq. 3-5: design_filters against closed forms and simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from mpc_cueing.cueing.papers.rpz_washout import (
    LIMITS_001,
    TABLE_2,
    design_channel,
    design_filters,
)
from mpc_cueing.platforms import load_platform


def test_paper_numbers() -> None:
    d = design_filters()
    assert d.tilt_rate_limits == (math.radians(3.0), math.radians(3.6))
    assert d.heave_rate_limit == 1.0  # the actuators' speed
    assert d.heave.v_t is None  # Table 2 gives none
    assert d.heave.a_t == pytest.approx(0.0981)
    # closed form of the corner: r = v / W, k = W^2 / v
    w, v = math.radians(7.0), math.radians(3.6)
    assert d.tilt_pitch.scale == pytest.approx(w * w / v)
    assert d.tilt_pitch.omega_n * d.tilt_pitch.xi == pytest.approx(v / w)
    # heave: r = sqrt(a / W)
    assert d.heave.omega_n * d.heave.xi == pytest.approx(math.sqrt(0.0981 / 0.175))


def test_platform_limits_are_read() -> None:
    p = load_platform("rpz-3dof")
    a, b = design_filters(p), design_filters(LIMITS_001, TABLE_2)  # the preset is the paper's
    for name in ("tilt_roll", "tilt_pitch", "roll", "pitch", "heave"):
        ca, cb = getattr(a, name), getattr(b, name)
        assert ca.scale == pytest.approx(cb.scale, rel=1e-8)
        assert ca.omega_n == pytest.approx(cb.omega_n, rel=1e-8)
    assert a.heave_rate_limit == b.heave_rate_limit


@settings(max_examples=40, deadline=None)
@given(w=st.floats(0.01, 1.0), v=st.floats(0.005, 1.0), a=st.floats(0.005, 5.0),
       zeta=st.floats(1.05, 4.0))
def test_every_bound_is_met_and_two_bind(w: float, v: float, a: float, zeta: float) -> None:
    free = design_channel(w, v, a, zeta=zeta, k_max=1e9)
    c = design_channel(w, v, a, zeta=zeta)
    for d in (free, c):
        for name, (prod, bound) in d.products.items():
            assert prod <= bound * (1 + 1e-9), name
    assert len(free.binding) >= 2  # the corner
    if free.scale <= 1.0:
        assert c == free
    else:  # capped: unit scale, the fastest filter inside every bound (one binds)
        assert c.scale == 1.0 and len(c.binding) >= 1
        assert c.omega_n >= free.omega_n * (1 - 1e-12)


def test_first_product_is_the_impulse_peak() -> None:
    c = design_filters().tilt_roll
    w = c.omega_n
    t = np.linspace(0.0, 30.0 / w, 30001)
    _, y = signal.impulse(signal.lti([c.scale * w * w], [1.0, 2 * c.zeta * w, w * w]), T=t)
    assert np.max(y) == pytest.approx(c.scale * c.xi * w, rel=1e-5)


@pytest.mark.parametrize("kw,match", [
    ({"limits": {"yaw": 1.0}}, "unknown limit"), ({"thresholds": {"roll": 1.0}},
                                                  "unknown threshold"),
    ({"limits": {"z": -0.1}}, "z must be positive")])
def test_bad_inputs_name_the_key(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        design_filters(**kw)


def test_scale_is_capped_on_a_large_workspace() -> None:
    # the hexapod's 30 deg against 3 deg/s: the corner would amplify five times
    c = design_channel(math.radians(30.0), math.radians(3.0))
    assert c.scale == 1.0
    assert c.omega_n * c.xi == pytest.approx(math.sqrt(math.radians(3.0)))
    assert c.binding == ("velocity",)


def test_design_channel_needs_two_bounds() -> None:
    with pytest.raises(ValueError, match="at least two"):
        design_channel(0.1)
    with pytest.raises(ValueError, match="zeta"):
        design_channel(0.1, 0.1, zeta=1.0)
