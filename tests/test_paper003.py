"""seeds/003 reproduced: every claim row of ``paper003.claims(quick=True)`` holds, except the
known differences listed here (each with its reason in the row); the paper's false-cue count
and the saturating legs it runs on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.metrics import false_cue_events, false_cue_mask, paper_false_cues
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.base import PlatformError
from mpc_cueing.reproduce import Claim, paper003

#: Rows that do not hold, by the start of their claim text.
KNOWN = ("false perceived roll cues, with the canal read as in SEEDS.md",
         "perception reduces the false cues 'much', with the canal read as in SEEDS.md",
         "nearly all of the car's own pitch and roll rates")


@pytest.fixture(scope="module")
def rows(tmp_path_factory) -> list[Claim]:
    folder = tmp_path_factory.mktemp("fig003")
    out = paper003.claims(quick=True, figures=folder)
    out[0].details["_folder"] = str(folder)
    return out


def test_every_row_holds_or_says_why(rows: list[Claim]) -> None:
    assert len(rows) >= 9
    for r in rows:
        assert r.paper == "003" and r.method
        if r.claim.startswith(KNOWN):
            assert not r.holds and r.why, r.claim
        else:
            assert r.holds, (r.claim, r.paper_value, r.value, r.tolerance)
            assert not r.why, r.claim
    assert sum(r.claim.startswith(KNOWN) for r in rows) == len(KNOWN)


def test_false_cue_figure_written(rows: list[Claim]) -> None:
    from pathlib import Path

    fig = rows[0].figure
    assert fig.endswith(".png")
    path = Path(rows[0].details["_folder"]) / fig
    assert path.stat().st_size > 10_000


def test_the_saturating_rig_lags_instead_of_being_clamped(rows: list[Claim]) -> None:
    """On the rig whose legs saturate, legs do reach the motor speed, the safety layer never
    limits a speed (what it still limits is the raw command's acceleration), and the legs
    never run faster than the motors (within the tracking's few percent)."""
    d = rows[0].details
    assert d["saturated_fraction"] > 0.01
    assert d["max_leg_speed_m_s"] <= 0.032 * 1.06
    assert d["clamps_by_limit"]
    assert not [k for k in d["clamps_by_limit"] if "velocity" in k or "speed" in k]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=5, max_size=60),
       st.lists(st.floats(-3, 3), min_size=60, max_size=60), st.floats(0.1, 2.0))
def test_paper_count_is_the_union_of_the_toolkits_kinds(pv: list[float], ps: list[float],
                                                       thr: float) -> None:
    """The paper's count merges the toolkit's two kinds of false cue (sign reversals and cues
    the vehicle lacks) into one excursion each: never more than their sum, and zero exactly
    when the toolkit finds none."""
    a = np.resize(np.asarray(pv), 60)
    b = np.asarray(ps)
    n = paper_false_cues(a, b, thr, 0.01)
    sign, spurious = false_cue_events(a, b, thr, 0.01, min_event=0.0)
    assert n <= sign + spurious
    assert (n == 0) == (sign + spurious == 0)
    mask = false_cue_mask(a, b, thr)
    assert np.all(np.abs(b[mask]) > thr)


def test_paper_count_against_a_hand_count() -> None:
    t = np.arange(0, 10, 0.01)
    pv = np.zeros_like(t)
    ps = np.where((t > 1) & (t < 2), 1.0, 0.0) + np.where((t > 5) & (t < 5.03), -1.0, 0.0)
    assert paper_false_cues(pv, ps, 0.5, 0.01) == 2
    assert paper_false_cues(pv, ps, 0.5, 0.01, min_event=0.1) == 1
    assert paper_false_cues(ps, ps, 0.5, 0.01) == 0  # the vehicle has the same cue


def test_saturating_legs_option() -> None:
    p = load_platform("hexapod-scale")
    s = p.with_saturating_legs()
    assert s.servo["motor_speed"] == pytest.approx(0.032)
    np.testing.assert_allclose(s.max_velocity, 4 * p.max_velocity)
    np.testing.assert_allclose(s.limits.velocity, 4 * p.limits.velocity)
    np.testing.assert_allclose(s.limits.position, p.limits.position)
    assert p.servo.get("motor_speed", 0.0) == 0.0  # the preset is unchanged
    with pytest.raises(PlatformError, match="margin"):
        p.with_saturating_legs(margin=1.0)
    # the servo runs at the motor's speed, not the raised bound: a far target is approached
    # at 32 mm/s
    model = s.actuator_model("pid")
    state = s.neutral_state()
    from mpc_cueing.platforms.base import PlatformCommand

    target = np.array([0.0, 0.0, 0.04, 0.0, 0.0, 0.0])
    lengths = []
    for _ in range(50):
        safe, _ = s.project(PlatformCommand(target), state, 0.01)
        state = model.step(safe, 0.01)
        lengths.append(state.lengths.copy())
    speed = np.abs(np.diff(np.array(lengths), axis=0)).max() / 0.01
    assert 0.9 * 0.032 <= speed <= 1.06 * 0.032
