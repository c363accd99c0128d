"""seeds/000: its own vestibular model, road superposition on the inverse model's strokes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from mpc_cueing.cueing import make_algorithm
from mpc_cueing.cueing.papers.human_centred import TABLE_II
from mpc_cueing.perception.vestibular import TABLE_II_000, reid_nahon
from mpc_cueing.platforms import load_platform
from mpc_cueing.platforms.vehicle4post import superpose_road
from mpc_cueing.reproduce.paper000 import _commands

DT = 0.01


def test_table_ii_model_is_the_printed_transfer_functions() -> None:
    m = reid_nahon(**TABLE_II_000)
    w = np.logspace(-2, 2, 50)
    h = m.frequency_response(w)
    _, hc = signal.freqs([5.3 * 30, 0, 0], np.polymul([5.3, 1], [30, 1]), worN=w)
    _, ho = signal.freqs([0.4 * 13.2, 0.4], [5.33, 1], worN=w)
    np.testing.assert_allclose(h[:, 4], hc, rtol=1e-9)
    np.testing.assert_allclose(h[:, 2], ho, rtol=1e-9)
    # the defaults are untouched (Reid & Nahon's T_s = 0.1 s)
    assert abs(reid_nahon().frequency_response([10.0])[0, 3]) == pytest.approx(0.707, abs=1e-3)


def test_human_centred_table_ii_follows_the_transfer_function() -> None:
    p = load_platform("vehicle-4post")
    t = np.arange(0, 20, DT)
    from mpc_cueing.signals import Trajectory

    pitch = 0.02 * np.sin(1.3 * t) * (1 - np.exp(-t))
    att = np.column_stack([np.zeros_like(t), pitch, np.zeros_like(t)])
    f = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    traj = Trajectory(t, f, np.zeros((t.size, 3)), attitude=att, heave=np.zeros_like(t))
    pose, vel, _ = _commands(make_algorithm("human-centred-000", p, DT, parameters=TABLE_II),
                             p, traj)
    _, y, _ = signal.lsim(signal.lti([5.3 * 30, 0, 0], np.polymul([5.3, 1], [30, 1])), pitch, t)
    assert np.max(np.abs(pose[:, 4] - y)) < 0.02 * np.max(np.abs(y))
    assert np.max(np.abs(vel[:, 4] - np.gradient(pose[:, 4], DT))) < 0.05 * np.max(
        np.abs(vel[:, 4]))


def test_road_superposed_moves_the_body_by_the_road() -> None:
    p = load_platform("vehicle-4post")
    t = np.arange(0, 8, DT)
    pose = np.zeros((t.size, 6))
    pose[:, 4] = 0.01 * np.sin(0.8 * t) ** 2
    inv = p.dynamic_strokes(t, pose)
    road = np.zeros((t.size, 4))
    road[:, :] = 0.02 * np.clip(t - 1.0, 0, 1)[:, None]  # the whole road rises by 2 cm
    both = superpose_road(inv, road)
    x_body = p.model.simulate(t, inv.strokes, inv.stroke_rates, inv.x0)
    x_both = p.model.simulate(t, both.strokes, both.stroke_rates, inv.x0)
    x_road = p.model.simulate(t, road, np.gradient(road, DT, axis=0))
    np.testing.assert_allclose(x_both, x_body + x_road, atol=1e-9)  # linear superposition
    assert x_road[-1, 0] == pytest.approx(0.02, abs=2e-4)  # statically the body rides 2 cm up
    with pytest.raises(ValueError, match="road must have shape"):
        superpose_road(inv, road[:, :3])
