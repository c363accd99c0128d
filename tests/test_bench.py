"""The benchmark engine: the quick suite runs and its table has every row; the OMCT sinusoid
fit against a known linear filter; the table writer; the speed yardsticks' bookkeeping."""

from __future__ import annotations

import json
import math
import re
import types

import numpy as np
import pytest
from scipy import signal

from mpc_cueing.bench.fidelity import SMOKE, plan
from mpc_cueing.bench.omct import (
    OMCT_FREQUENCIES,
    OmctCase,
    _timing,
    fit_sinusoid,
    run_omct_case,
    sine_input,
)
from mpc_cueing.bench.report import fmt, fmt_ratio, markdown_table
from mpc_cueing.bench.runner import Variant
from mpc_cueing.cli import main
from mpc_cueing.constants import G
from mpc_cueing.signals import Trajectory

DT = 0.01


# ---------------------------------------------------------------------- OMCT fit
def test_omct_frequencies_are_the_icao_grid():
    assert OMCT_FREQUENCIES.shape == (12,)
    assert OMCT_FREQUENCIES[0] == pytest.approx(0.1)
    assert OMCT_FREQUENCIES[-1] == pytest.approx(15.85, abs=5e-3)
    assert np.allclose(np.diff(np.log10(OMCT_FREQUENCIES)), 0.2)


def test_fit_of_a_pure_sinusoid_is_exact():
    t = np.arange(0, 20, DT)
    y = 0.7 * np.sin(1.3 * t + 0.4) + 0.2
    amp, ph, off, res = fit_sinusoid(t, y, 1.3)
    assert amp == pytest.approx(0.7, rel=1e-9)
    assert ph == pytest.approx(0.4, abs=1e-9)
    assert off == pytest.approx(0.2, abs=1e-9)
    assert res < 1e-9


@pytest.mark.parametrize("omega", [0.1, 0.631, 2.512, 15.85])
def test_fit_recovers_the_frequency_response_of_a_linear_filter(omega):
    # a 2nd-order high-pass with a lag, like a washout channel: s^2 / (s^2 + 2 z w s + w^2)
    wn, zeta = 1.5, 0.7
    sys_c = signal.lti([1.0, 0.0, 0.0], [1.0, 2 * zeta * wn, wn ** 2])
    n_settle, n_fit = _timing(omega, DT, 8.0, 0.5, 3.0)
    # settle long enough for this filter's own transient (time constant 1 / (zeta wn) ~ 1 s)
    n_settle = max(n_settle, int(30 / DT))
    t = np.arange(n_settle + n_fit) * DT
    u = 0.5 * np.sin(omega * t)
    _, y, _ = signal.lsim(sys_c, u, t)
    amp, ph, _, res = fit_sinusoid(t[n_settle:], y[n_settle:], omega)
    _, h = signal.freqresp(sys_c, [omega])
    assert amp / 0.5 == pytest.approx(abs(h[0]), rel=2e-3)
    dphi = (ph - np.angle(h[0]) + math.pi) % (2 * math.pi) - math.pi
    assert abs(dphi) < 2e-3 + omega * DT  # lsim's linear interpolation costs < half a sample
    assert res < 1e-2


def test_fit_window_is_an_integer_number_of_periods():
    for w in OMCT_FREQUENCIES:
        _, n_fit = _timing(float(w), DT, 8.0, 0.5, 3.0)
        periods = n_fit * DT * w / (2 * math.pi)
        assert abs(periods - round(periods)) < 0.02 * max(1, round(periods)) + w * DT
        assert n_fit * DT >= min(3.0, 2 * math.pi / w) - DT


def test_sine_input_is_rest_plus_the_sinusoid():
    tr = sine_input("pitch", 1.0, 0.1, DT, 500)
    assert np.allclose(tr.f, [0, 0, G])
    assert np.allclose(tr.omega[:, 1], 0.1 * np.sin(tr.t))
    assert np.allclose(tr.omega[:, [0, 2]], 0)


def test_omct_case_on_the_motionless_platform_has_zero_gain():
    case = OmctCase("ideal-6dof", Variant("neutral"), "surge", 2.512, 1.0)
    rec = run_omct_case(case)
    assert rec["status"] == "ok", rec["reason"]
    assert rec["responses"]["surge"]["gain"] == pytest.approx(0.0, abs=1e-12)
    assert set(rec["responses"]) == {"surge", "surge->pitch"}


def test_omct_case_of_an_unknown_platform_is_recorded_not_raised():
    rec = run_omct_case(OmctCase("no-such-platform", Variant("neutral"), "yaw", 1.0, 0.1))
    assert rec["status"] in ("n/a", "error") and "no-such-platform" in rec["reason"]


# ---------------------------------------------------------------------- table writer
def test_markdown_table_layout_and_escaping():
    text = markdown_table(["algorithm", "score", "note"],
                          [["mpc (hold)", fmt(0.123456), "a|b"], ["neutral", fmt(None), ""]])
    lines = text.splitlines()
    assert lines[0] == "| algorithm | score | note |"
    assert lines[1] == "|:--|--:|--:|"
    assert lines[2] == "| mpc (hold) | 0.123 | a\\|b |"
    assert lines[3] == "| neutral | — |  |"
    assert text.endswith("\n")


def test_markdown_table_rejects_ragged_rows():
    with pytest.raises(ValueError, match="row 0 has 1 cells"):
        markdown_table(["a", "b"], [["only one"]])
    with pytest.raises(ValueError, match="alignments"):
        markdown_table(["a", "b"], [], align=["l"])


def test_number_formatting():
    assert fmt(3) == "3"
    assert fmt(0.0) == "0"
    assert fmt(float("nan")) == "—"
    assert fmt(1234.5678) == "1235"
    assert fmt(2.5e-6) == "2.50e-06"
    assert fmt(0.5, unit="s") == "0.500 s"
    assert fmt_ratio(0.625) == "0.62x" or fmt_ratio(0.625) == "0.63x"
    assert fmt_ratio(None) == "—"


# ---------------------------------------------------------------------- the suite
def _table_rows(md: str, platform: str) -> list[str]:
    """Row labels of the first table under ``## platform``."""
    sec = md.split(f"\n## {platform}\n", 1)[1]
    rows = []
    started = False
    for line in sec.splitlines():
        if line.startswith("|"):
            started = True
            cells = [c.strip() for c in line.strip("|").split("|")]
            if cells[0] not in ("algorithm",) and not set(cells[0]) <= set(":-"):
                rows.append(re.sub(r" \(partial\)$", "", cells[0]))
        elif started:
            break
    return rows


def _check_every_row(out, cases):
    md = (out / "fidelity.md").read_text()
    doc = json.loads((out / "fidelity.json").read_text())
    assert len(doc["runs"]) == len(cases)
    for p in {c.platform for c in cases}:
        rows = _table_rows(md, p)
        want = list(dict.fromkeys(c.variant.label for c in cases if c.platform == p))
        assert rows == want, (p, rows, want)
        assert (out / f"fidelity_{p}.md").exists()
    for run in doc["runs"]:
        assert run["status"] in ("ok", "n/a"), run["reason"]
    return md, doc


def test_quick_suite_runs_and_its_table_has_every_row(tmp_path, capsys):
    """The quick suite's rows and platforms on 3 s of each scenario (``--smoke``)."""
    out = tmp_path / "bench"
    assert main(["bench", "--smoke", "--workers", "2", "--quiet", "--output-dir", str(out)]) == 0
    cases, skipped = plan(SMOKE)
    assert cases, skipped
    md, doc = _check_every_row(out, cases)
    # the baseline's ratio to itself is 1 wherever it ran
    for plat in doc["summary"].values():
        base = plat["rows"].get("classical")
        if base and base["per_scenario"]:
            assert base["summary"]["ratio"] == pytest.approx(1.0)
    assert "## Headline" in md
    assert list((out / "figures").glob("perceived_*.png"))
    assert "| platform | algorithm |" in capsys.readouterr().out


def test_user_telemetry_runs_the_same_comparison(tmp_path):
    """``--input FILE.csv`` on a short synthetic log: every row of the table, figures, JSON."""
    t = np.arange(0, 6, DT)
    f = np.column_stack([1.5 * np.tanh(t - 2) * np.exp(-0.2 * t), 0.8 * np.sin(1.2 * t),
                         G + 0.1 * np.sin(5 * t)])
    om = np.column_stack([0.02 * np.sin(2 * t), 0.01 * np.sin(t), 0.05 * np.sin(0.7 * t)])
    csv = tmp_path / "my log.csv"
    Trajectory(t, f, om).to_csv(csv)
    out = tmp_path / "res"
    args = ["bench", "--input", str(csv), "--platform", "ideal-6dof,hexapod",
            "--algorithm", "neutral", "--algorithm", "classical", "--workers", "1", "--quiet",
            "--output-dir", str(out)]
    assert main(args) == 0
    from mpc_cueing.bench.fidelity import QUICK, FidelitySuite

    suite = FidelitySuite(platforms=["ideal-6dof", "hexapod"],
                          algorithms=["neutral", "classical"], previews=QUICK.previews,
                          input_path=str(csv))
    cases, _ = plan(suite)
    assert {c.scenario for c in cases} == {"my log"}
    md, doc = _check_every_row(out, cases)
    assert (out / "machine.json").exists()
    assert doc["machine"]["cores"] >= 1


def test_merge_keeps_an_earlier_run_for_the_cases_not_rerun(tmp_path, capsys):
    """Rerun one platform of a report: the other platform's runs come from the earlier
    fidelity.json, unchanged, and the rerun platform's are this run's."""
    csv = tmp_path / "log.csv"
    t = np.arange(0, 4, DT)
    Trajectory(t, np.column_stack([np.sin(t), 0 * t, G + 0 * t]), np.zeros((t.size, 3))).to_csv(
        csv)
    first, second = tmp_path / "first", tmp_path / "second"
    base = ["bench", "--input", str(csv), "--quiet", "--no-figures"]
    assert main(base + ["--platform", "ideal-6dof,rpz-3dof", "--algorithm", "neutral,classical",
                        "--output-dir", str(first)]) == 0
    old = json.loads((first / "fidelity.json").read_text())
    assert main(base + ["--platform", "rpz-3dof", "--algorithm", "classical",
                        "--merge", str(first / "fidelity.json"),
                        "--output-dir", str(second)]) == 0
    new = json.loads((second / "fidelity.json").read_text())
    key = lambda r: (r["case"]["platform"], r["case"]["variant"], r["case"]["scenario"])  # noqa: E731
    # the earlier report's order: its rows and scenarios stay where they were
    assert list(map(key, new["runs"])) == list(map(key, old["runs"]))
    by_old, by_new = ({key(r): r for r in d["runs"]} for d in (old, new))
    for k, r in by_new.items():
        kept = k[0] == "ideal-6dof" or k[1] == "neutral"
        assert (r["wall_s"] == by_old[k]["wall_s"]) == kept, k  # kept: the earlier record
        assert r["metrics"]["score"] == pytest.approx(by_old[k]["metrics"]["score"], rel=1e-9)
    assert set(new["summary"]) == {"ideal-6dof", "rpz-3dof"}
    assert "kept from an earlier run" in (second / "fidelity.md").read_text()
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text('{"runs": 3}')
    assert main(base + ["--merge", str(bad), "--output-dir", str(tmp_path / "x")]) == 2
    assert "bad.json" in capsys.readouterr().err


def test_unknown_names_are_reported_not_fatal(tmp_path):
    csv = tmp_path / "x.csv"
    Trajectory.at_rest(1.0).to_csv(csv)
    out = tmp_path / "o"
    assert main(["bench", "--input", str(csv), "--platform", "ideal-6dof,warp-drive",
                 "--algorithm", "neutral,telepathy", "--quiet", "--no-figures",
                 "--output-dir", str(out)]) == 0
    md = (out / "fidelity.md").read_text()
    assert "warp-drive" in md and "telepathy" in md


def test_bad_preview_mode_is_a_user_error(tmp_path, capsys):
    assert main(["bench", "--preview", "clairvoyant", "--output-dir", str(tmp_path)]) == 2
    assert "clairvoyant" in capsys.readouterr().err


# ---------------------------------------------------------------------- speed bookkeeping
def test_yardsticks_replay_the_recorded_qps(monkeypatch):
    from mpc_cueing.bench import speed, speed_yardsticks
    from mpc_cueing.cueing.mpc import MPCCueing
    from mpc_cueing.harness import simulate
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import IdealPlatform

    plat = IdealPlatform()
    per = get_perception("reid-nahon")
    alg = MPCCueing(plat, DT, per, speed.horizon_parameters(0.4))
    # under a held preview the controller may use a second solver with its own weights;
    # ``solver("hold")`` is the one the step calls then (the base one when there is none)
    solver = alg.solver("hold")
    qp = alg.qp if solver is alg.solver("preview") else alg.qp_hold
    # the recorder passes each call on to the solver's own methods, and the step's calls of
    # those methods are routed to the recorder
    own = types.SimpleNamespace(name=getattr(solver, "name", ""),
                                settings=getattr(solver, "settings", {}), setup=solver.setup,
                                update=solver.update,
                                warm_start=solver.warm_start, solve=solver.solve)
    rec = speed.QPRecorder(own, qp.P, alg.constraint_matrix, start=10, count=12)
    for method in ("update", "warm_start", "solve"):
        monkeypatch.setattr(solver, method, getattr(rec, method))
    t = np.arange(0, 0.5, DT)
    f = np.column_stack([np.sin(3 * t), 0 * t, G + 0 * t])
    res = simulate(alg, plat, Trajectory(t, f, np.zeros((t.size, 3))), per, preview="hold")
    assert res.violations == []
    assert len(rec.records) == 12
    real_have = speed_yardsticks._have
    monkeypatch.setattr(speed_yardsticks, "_have",
                        lambda pkg: "cvxpy not installed (test)" if pkg == "cvxpy"
                        else real_have(pkg))
    y = speed.run_yardsticks(alg, rec, ["osqp (replay)", "piqp", "cvxpy osqp"])
    assert y["n_qps"] == 11
    assert y["routes"]["osqp (in-run)"]["ratio"]["median"] == 1.0
    for name in ("osqp (replay)", "piqp"):
        r = y["routes"][name]
        assert r["status"] == "ok", r
        assert r["ratio"]["median"] > 0 and r["n_qps"] == 11
        assert r["first_move_error"]["max"] < 0.02  # within 2 % of the acceleration limit
    assert y["routes"]["cvxpy osqp"]["status"] == "skipped"
    assert "not installed" in y["routes"]["cvxpy osqp"]["reason"]


def test_full_runs_every_suite_unless_told_otherwise():
    import argparse

    from mpc_cueing.cli.bench import suites_to_run

    def ns(**kw):
        base = dict(full=False, omct=False, speed=False, no_fidelity=False, no_omct=False,
                    no_speed=False)
        return argparse.Namespace(**{**base, **kw})

    assert suites_to_run(ns()) == (False, False)
    assert suites_to_run(ns(full=True)) == (True, True)
    assert suites_to_run(ns(full=True, no_omct=True)) == (False, True)
    assert suites_to_run(ns(full=True, no_omct=True, no_speed=True)) == (False, False)
    assert suites_to_run(ns(full=True, speed=True)) == (False, True)
    assert suites_to_run(ns(omct=True)) == (True, False)


def test_option_lists_and_the_omct_selection():
    from mpc_cueing.bench.fidelity import QUICK
    from mpc_cueing.bench.omct import OmctConfig
    from mpc_cueing.bench.runner import OFFLINE
    from mpc_cueing.cli.bench import split_names

    assert split_names(["a,b", " c ", "d,"]) == ["a", "b", "c", "d"]
    assert split_names(None) is None
    cfg = OmctConfig.for_suite(QUICK)
    assert "neutral" not in cfg.algorithms and OFFLINE not in cfg.algorithms
    assert cfg.previews == ["hold"]
    cases = cfg.cases()
    n_var = len({c.variant for c in cases})
    assert len(cases) == len(cfg.platforms) * n_var * 6 * 12
