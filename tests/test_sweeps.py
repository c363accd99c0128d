"""The sweep engine (mpc_cueing.sweeps) on a real local Dask cluster: results in the items'
order, retries, a lost worker, and the same seeded tables and tuned parameters serially and
on two workers."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_cueing.bench.runner import (
    Case,
    Variant,
    failed_result,
    run_cases,
    searched_overrides,
    tuned_overrides,
)
from mpc_cueing.cueing.base import ConfigError
from mpc_cueing.sweeps import Engine, TaskFailure

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with Engine(workers=2, announce=False) as eng:
        yield eng


def test_results_keep_the_items_order_whatever_the_submission_order(cluster):
    items = [float(i) for i in range(20)]
    order = list(reversed(range(20)))
    out = cluster.map(math.sqrt, items, order=order, progress=False)
    assert out == [math.sqrt(x) for x in items]


def test_an_exception_is_retried_once_then_reported_and_the_others_go_on(cluster):
    seen: list[TaskFailure] = []
    out = cluster.map(math.sqrt, [4.0, -1.0, 9.0], progress=False,
                      on_failure=lambda f: seen.append(f) or "missing")
    assert out == [2.0, "missing", 3.0]
    assert len(seen) == 1 and seen[0].index == 1 and seen[0].attempts == 2
    assert seen[0].item == -1.0 and "ValueError" in seen[0].reason


def test_a_lost_worker_is_retried_once_then_reported(cluster):
    """os._exit kills the worker process (no exception travels back): the task is run once
    more on a restarted worker, then recorded; the cluster goes on working."""
    seen: list[TaskFailure] = []
    out = cluster.map(os._exit, [3], progress=False,
                      on_failure=lambda f: seen.append(f) or None)
    assert out == [None] and seen[0].attempts == 2
    assert seen[0].reason.startswith("worker lost")
    assert cluster.map(math.sqrt, [16.0, 25.0], progress=False) == [4.0, 5.0]


def test_a_failed_case_names_its_scenario_and_parameters():
    case = Case("rpz-3dof", Variant("mpc", "hold", (("horizon", 1.0),), "H=1"), "brake")
    r = failed_result(TaskFailure(0, case, "worker lost: its process died", 2))
    assert r.status == "error" and r.extra["missing"]
    assert "rpz-3dof / mpc (hold, H=1) / brake" in r.reason and "'horizon': 1.0" in r.reason


def test_serial_engine_retries_too():
    eng = Engine()
    assert not eng.distributed
    out = eng.map(math.sqrt, [1.0, -4.0], progress=False, on_failure=lambda f: f.attempts)
    assert out == [1.0, 2]


def test_bad_worker_counts_are_one_line_errors():
    with pytest.raises(ConfigError, match="--workers"):
        Engine(workers=0)


def test_without_distributed_the_options_get_one_line_and_exit_2(tmp_path):
    """distributed made unimportable in a fresh interpreter: --workers 2 is refused."""
    code = ("import sys; sys.modules['distributed'] = None\n"
            "from mpc_cueing.cli import main\n"
            f"sys.exit(main(['bench', '--smoke', '--workers', '2', '--output-dir', "
            f"{str(tmp_path)!r}]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "PYTHONPATH": os.getcwd()})
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "mpc-cueing[distributed]" in lines[0]


def _strip(metrics):
    # wall-clock measurements are the only values allowed to differ between runs
    return {k: v for k, v in metrics.items()
            if k not in ("solve_ms", "real_time_factor", "diagnostics")}


def test_bench_tables_are_the_same_serially_and_on_two_workers(cluster):
    cases = [Case("rpz-3dof", Variant(a, p), s, max_duration=3.0, keep_trace=False)
             for a, p in (("neutral", None), ("classical", None), ("mpc", "hold"))
             for s in ("brake", "lane-change")]
    serial = run_cases(cases, jobs=1, progress=False)
    parallel = run_cases(cases, progress=False, engine=cluster)
    assert [r.status for r in serial] == ["ok"] * len(cases)
    assert [r.case for r in parallel] == cases
    for a, b in zip(serial, parallel, strict=True):
        assert _strip(a.metrics) == _strip(b.metrics)
    from mpc_cueing.bench.fidelity import headline_table, summarize

    def table(results):
        # the headline table without its step-time column (a wall-clock measurement)
        lines = headline_table(summarize(results, "classical")).splitlines()
        return [ln.rsplit("|", 2)[0] for ln in lines]

    assert table(serial) == table(parallel)
    assert len(table(serial)) == 2 + 3


def test_tuned_mpc_parameters_are_the_same_serially_and_on_two_workers(cluster):
    from mpc_cueing.perception import get_perception
    from mpc_cueing.platforms import load_platform
    from mpc_cueing.signals import Trajectory
    from mpc_cueing.tuning import Evaluator, parameter_space, tune

    plat = load_platform("rpz-3dof")
    per = get_perception("reid-nahon")
    n = 60
    t = np.arange(n) * 0.01
    ref = np.zeros((n, 6))
    ref[:, 2] = 9.81
    ref[15:, 0] = 1.5
    traj = Trajectory.from_reference(t, ref, name="step")
    base = {"horizon": 0.4, "n_blocks": 4, "first_block": 0.05}
    ev = Evaluator("mpc", plat, [traj], per, preview="oracle", allow_clamps=True)
    defaults = ev.build(base).parameters
    space = parameter_space("mpc", plat.dofs, base=defaults).without(
        ["weights.perceived[1]", "weights.perceived[2]", "weights.perceived[4]",
         "weights.perceived[5]", "weights.acceleration"])
    kw = dict(seed=3, maxiter=1, popsize=5, start=defaults, defaults=defaults, progress=False)
    a = tune(ev, space, **kw)
    b = tune(ev, space, engine=cluster, **kw)
    assert a.parameters == b.parameters and a.objective == b.objective
    assert b.settings["workers"] == 2 and b.settings["failed_evaluations"] == []
    # what the benchmark would merge from this document if it were shipped: the searched
    # weights only, the horizon and the solver stay the MPC's own
    over = searched_overrides(b.to_document())
    assert set(over) == {"weights"}
    assert over["weights"]["perceived"] == list(b.parameters["weights"]["perceived"])
    assert over["weights"]["position"] == b.parameters["weights"]["position"]


def _leaves(table, where=""):
    for k, v in table.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{where}{k}.")
        else:
            yield f"{where}{k}", v


def test_every_shipped_mpc_table_is_what_the_mpc_and_the_benchmark_run_on_its_preset():
    from mpc_cueing.cueing import make_algorithm
    from mpc_cueing.platforms import load_platform
    from mpc_cueing.tuned.document import load_document
    from mpc_cueing.tuning.ship import tuned_folder
    from mpc_cueing.tuning.space import get_dotted

    files = sorted(tuned_folder().glob("*-mpc.json"))
    assert files, "no MPC table is shipped"
    for path in files:
        doc = load_document(path)
        plat = load_platform(doc["platform"])
        # the benchmark names the table it ran with, the MPC starts from it
        assert tuned_overrides("mpc", plat)[1] == path.name
        alg = make_algorithm("mpc", plat, 0.01, None)
        assert alg.tuned_table is not None and alg.tuned_table.name == path.name
        for key, value in _leaves(doc["parameters"]):
            assert get_dotted(alg.parameters, key) == value, (path.name, key)
    # the classical looks its own table up; the benchmark merges nothing for it
    assert tuned_overrides("classical", load_platform("hexapod")) == (None, None)


def test_tune_cli_mpc_on_two_workers(tmp_path):
    """``tune --algorithm mpc`` on a local cluster: the MPC's weight space, the engine, the
    export document the shipping writes (a tiny budget on one second of one scenario)."""
    from mpc_cueing.cli import main

    out = tmp_path / "mpc.json"
    rc = main(["tune", "--algorithm", "mpc", "--platform", "rpz-3dof", "--scenarios", "brake",
               "--duration", "1", "--maxiter", "1", "--popsize", "5", "--start-offsets", "",
               "--workers", "2", "--quiet", "--output", str(out)])
    doc = json.loads(out.read_text())
    assert rc == (0 if doc["tuning"]["feasible"] else 1)
    assert doc["algorithm"] == "mpc" and doc["tuning"]["workers"] == 2
    assert doc["tuning"]["failed_evaluations"] == []
    assert "weights.position" in doc["tuning"]["searched"]
    assert doc["tuning"]["nfev"] >= 10
    assert doc["platform_fingerprint"]


def test_bench_on_a_running_scheduler(cluster, tmp_path, capsys):
    """--scheduler ADDRESS: the command connects to a running cluster (here the fixture's
    local one, through its address) and leaves it running."""
    from mpc_cueing.cli import main

    address = cluster.cluster.scheduler_address
    out = tmp_path / "b"
    assert main(["bench", "--smoke", "--platform", "rpz-3dof", "--algorithm",
                 "neutral,classical", "--scenario", "brake", "--no-figures", "--quiet",
                 "--scheduler", address, "--output-dir", str(out)]) == 0
    doc = json.loads((out / "fidelity.json").read_text())
    assert address in doc["engine"] and doc["missing"] == []
    assert [r["status"] for r in doc["runs"]] == ["ok", "ok"]
    assert f"engine: Dask cluster at {address}" in capsys.readouterr().err
    assert cluster.map(math.sqrt, [9.0], progress=False) == [3.0]


@given(st.lists(st.floats(0.0, 1e6), max_size=12), st.randoms(use_true_random=False))
@settings(max_examples=25, deadline=None)
def test_serial_results_follow_the_items_for_any_submission_order(xs, rnd):
    order = list(range(len(xs)))
    rnd.shuffle(order)
    assert Engine().map(math.sqrt, xs, order=order, progress=False) == [math.sqrt(x)
                                                                         for x in xs]


@given(st.lists(st.floats(-10.0, 10.0), min_size=1, max_size=8), st.randoms(use_true_random=False))
@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_cluster_results_follow_the_items_and_failures_their_place(cluster, xs, rnd):
    """Negative items raise (twice): each failure sits at its own index, the rest are the
    serial values, whatever the submission order."""
    order = list(range(len(xs)))
    rnd.shuffle(order)
    out = cluster.map(math.sqrt, xs, order=order, progress=False,
                      on_failure=lambda f: ("failed", f.index))
    assert out == [math.sqrt(x) if x >= 0 else ("failed", i) for i, x in enumerate(xs)]


def _page_faults_of_fresh_arrays(n: int) -> int:
    """Minor page faults of ``n`` 1 MiB arrays allocated, written and freed in turn."""
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        a = np.ones(1 << 17)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def test_local_workers_start_without_dasks_malloc_trim_threshold(cluster):
    """Dask starts workers with MALLOC_TRIM_THRESHOLD_=65536, which makes every freed large
    array a fresh mapping (its pages fault again at the next allocation); the engine's
    workers reuse memory like a plain process: 400 arrays of 1 MiB (256 pages each) fault
    far fewer than 400 x 256 times."""
    import cloudpickle

    if os.environ.get("MALLOC_TRIM_THRESHOLD_"):
        pytest.skip("the user's environment sets MALLOC_TRIM_THRESHOLD_: the workers inherit it")
    assert cluster.map(os.getenv, ["MALLOC_TRIM_THRESHOLD_", "OPENBLAS_NUM_THREADS"],
                       progress=False) == [None, "1"]
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        faults = cluster.map(_page_faults_of_fresh_arrays, [400, 400], progress=False)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert max(faults) < 0.1 * 400 * 256, faults
