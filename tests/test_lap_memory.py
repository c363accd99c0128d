"""The lap memory (mpc_cueing.prediction.lap): the reference of earlier laps by distance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_cueing.harness import Previewer
from mpc_cueing.prediction.lap import LapMemory
from mpc_cueing.signals import Sample, Trajectory

DT = 0.01
L = 400.0  # lap length, m


def _laps(speeds: list[float], offset: float = 0.0) -> Trajectory:
    """Laps at constant speeds; the lateral force is a function of the lap distance alone."""
    t, s_all, v_all = [], [], []
    time, s = 0.0, 0.0
    for v in speeds:
        n = int(round(L / v / DT))
        for _ in range(n):
            t.append(time)
            s_all.append(s % L)
            v_all.append(v)
            time += DT
            s += v * DT
    t = np.asarray(t)
    ld = np.asarray(s_all)
    fy = 3.0 * np.sin(2 * np.pi * ld / L) + 1.5 * np.sin(6 * np.pi * ld / L) + offset
    f = np.column_stack([np.zeros_like(t), fy, np.full_like(t, 9.81)])
    return Trajectory(t, f, np.zeros((t.size, 3)), v_x=np.asarray(v_all), lap_distance=ld,
                      name="laps")


def test_first_lap_falls_back_then_memory_predicts_by_distance():
    tr = _laps([20.0, 22.0])
    n = 200
    mem = LapMemory(DT, n, blend_time=0.5)
    ref = tr.reference
    first = int(round(L / 20.0 / DT))
    errs, holds = [], []
    for k in range(tr.n - n):
        rows = mem.predict(tr.sample(k))
        np.testing.assert_allclose(rows[0], ref[k], atol=1e-12)
        if k < first:
            np.testing.assert_array_equal(rows, np.repeat(ref[k][None], n, axis=0))
            assert not mem.from_memory
        elif k > first + 10:
            assert mem.from_memory
            errs.append(np.max(np.abs(rows[:, 1] - ref[k:k + n, 1])))
            holds.append(np.max(np.abs(ref[k:k + n, 1] - ref[k, 1])))
    assert mem.laps == 1
    # the second lap is faster: by distance (and the pace ratio) the memory still fits
    assert np.max(errs) < 0.05 * np.max(holds)


def test_distance_from_speed_with_a_lap_length():
    tr = _laps([20.0, 20.0])
    tr2 = tr.replace(lap_distance=None)
    n = 100
    a, b = LapMemory(DT, n), LapMemory(DT, n, lap_length=L)
    for k in range(tr.n - n):
        ra, rb = a.predict(tr.sample(k)), b.predict(tr2.sample(k))
    assert b.laps == 1
    np.testing.assert_allclose(rb, ra, atol=0.05)
    with pytest.raises(KeyError, match="lap_distance"):
        LapMemory(DT, n).predict(tr2.sample(0))


def test_previewer_lap_mode_without_driver_inputs_uses_hold_first():
    tr = _laps([20.0, 21.0])
    pv = Previewer("lap", tr, 50)
    assert pv.effective == "lap"
    w = pv.window(0, tr.sample(0))
    np.testing.assert_array_equal(w, np.repeat(tr.reference[:1], 50, axis=0))


@settings(max_examples=25, deadline=None)
@given(st.floats(-2.0, 2.0), st.floats(0.1, 3.0), st.floats(15.0, 30.0))
def test_memory_starts_at_the_sample_and_blends_to_the_lap(offset, blend, v2):
    """Any offset of the current lap from the recorded one: row 0 is the sample, and the
    difference fades as exp(-t / blend_time)."""
    rec = _laps([20.0])
    mem = LapMemory(DT, 100, blend_time=blend)
    for k in range(rec.n):
        mem.predict(rec.sample(k))
    s = 123.0
    sample = Sample(k=0, t=0.0, f=np.array([0.0, offset, 9.81]), omega=np.zeros(3),
                    extras={"lap_distance": s, "v_x": v2})
    # the new lap starts (distance falls): the recorded lap is the memory
    mem.predict(Sample(k=0, t=0.0, f=np.array([0.0, 0.0, 9.81]), omega=np.zeros(3),
                       extras={"lap_distance": 0.0, "v_x": v2}))
    rows = mem.predict(sample)
    np.testing.assert_allclose(rows[0], sample.reference, atol=1e-12)
    assert np.all(np.isfinite(rows))
    # far ahead the recorded lap: its f_y at the distance reached
    mem_fy = 3.0 * np.sin(2 * np.pi * s / L) + 1.5 * np.sin(6 * np.pi * s / L)
    dev0 = offset - mem_fy
    w = np.exp(-DT * np.arange(100) / blend)
    s_ahead = s + v2 * DT * np.arange(100)
    lap_fy = 3.0 * np.sin(2 * np.pi * s_ahead / L) + 1.5 * np.sin(6 * np.pi * s_ahead / L)
    np.testing.assert_allclose(rows[:, 1], lap_fy + w * dev0, atol=0.02)
