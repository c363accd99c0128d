"""The execution engine of the sweeps (``mpc-cueing bench``, ``mpc-cueing tune``): in this
process, on a local Dask cluster, or on a running Dask cluster.

An :class:`Engine` maps a module-level function over independent work items and returns the
results **in the order of the items**, whatever the number of workers and the order in which
they finish: a seeded sweep gives the same tables (and the same tuned parameters, since the
tuner's differential evolution evaluates a whole generation before it updates) serially and on
any cluster.

- ``Engine()`` or ``Engine(workers=1)``: serial, in this process (no Dask needed).
- ``Engine(workers=N)``: a :class:`distributed.LocalCluster` of ``N`` worker processes with one
  thread each (BLAS pinned to one thread in the workers: the runs are many small matrix
  operations, and parallelism comes from the processes). The workers start without Dask's
  ``MALLOC_TRIM_THRESHOLD_=65536`` (:func:`worker_environ`).
- ``Engine(scheduler="tcp://host:8786")``: a running cluster (``dask scheduler`` and
  ``dask worker``, :class:`distributed.SSHCluster`, ``dask-jobqueue``...).

Dask's ``distributed`` is an optional dependency (``pip install "mpc-cueing[distributed]"``);
without it only the serial engine exists and asking for another is a one-line
:class:`~mpc_cueing.cueing.base.ConfigError`.

Failures: an item whose function raises, or whose worker process is lost (killed, out of
memory, ``os._exit``), is run once more; when it fails again it is recorded as a
:class:`TaskFailure` (its item and the reason) and the sweep goes on with the others: the
caller's ``on_failure`` turns it into a result that says what is missing.
"""

from __future__ import annotations

import importlib.util
import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

from .._threads import set_blas_threads, single_threaded_blas
from ..cueing.base import ConfigError

__all__ = ["Engine", "TaskFailure", "distributed_available", "MISSING_DISTRIBUTED",
           "LineProgress", "current_engine", "ATTEMPTS", "worker_environ",
           "local_cluster"]

#: Runs of an item before it is reported as failed (the first and one retry).
ATTEMPTS = 2

MISSING_DISTRIBUTED = ("--workers N (N > 1) and --scheduler need Dask's distributed scheduler, "
                       "which is not installed: pip install \"mpc-cueing[distributed]\"")

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: set by Dask in a worker's environment before it starts; dropped by :func:`worker_environ`
_TRIM_VAR = "MALLOC_TRIM_THRESHOLD_"


def worker_environ(dask_environ: dict[str, Any] | None) -> dict[str, Any]:
    """The environment a local cluster's worker processes start with.

    Dask's (``distributed.nanny.pre-spawn-environ``) with BLAS pinned to one thread and
    without ``MALLOC_TRIM_THRESHOLD_``. Dask sets that to 64 KiB so that workers holding
    large data frames give memory back to the system; setting it also switches off glibc's
    sliding mmap threshold, so that every array over 128 KiB a closed-loop run allocates and
    frees is a fresh mapping: tens of thousands of page faults per run and a run's CPU time
    longer than in a plain process. A sweep's tasks hold little memory.
    A threshold the user sets in the environment is still inherited by the workers.

    Parameters
    ----------
    dask_environ : dict or None
        Dask's configured pre-spawn environment.

    Returns
    -------
    dict
        Variable -> value, for ``distributed.nanny.pre-spawn-environ``.
    """
    env = {k: v for k, v in (dask_environ or {}).items() if k != _TRIM_VAR}
    env.update(dict.fromkeys(_THREAD_VARS, 1))
    return env


def local_cluster(workers: int) -> Any:
    """A :class:`distributed.LocalCluster` of ``workers`` processes of one thread, as the
    engine starts them.

    BLAS pinned to one thread and no ``MALLOC_TRIM_THRESHOLD_`` (:func:`worker_environ`);
    a lost worker fails its task at once (the engine retries it, once), and a worker holds
    only the task it runs, so that a dying task takes no other one with it. The dashboard
    is on any free port: several sweeps may run on one machine.

    Parameters
    ----------
    workers : int
        Worker processes, at least 1.

    Returns
    -------
    distributed.LocalCluster
        Running; the caller closes it.
    """
    import dask
    from distributed import LocalCluster

    spawn_env = worker_environ(dask.config.get("distributed.nanny.pre-spawn-environ",
                                               default=None))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": 1.0,
                          "distributed.nanny.pre-spawn-environ": spawn_env}):
        return LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                            env=dict.fromkeys(_THREAD_VARS, "1"), dashboard_address=":0",
                            silence_logs=logging.CRITICAL)


def distributed_available() -> bool:
    """Whether ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class TaskFailure:
    """An item that failed on every attempt.

    Attributes
    ----------
    index : int
        Its position in the mapped sequence.
    item : object
        The item itself (a benchmark case, a parameter vector...).
    reason : str
        The last attempt's exception, ``"worker lost: ..."`` when its process died.
    attempts : int
        Attempts made (:data:`ATTEMPTS` when the item ran out of them).
    """

    index: int
    item: Any
    reason: str
    attempts: int


class LineProgress:
    """A stand-in for a tqdm bar on a log file or a pipe: ``desc: k/N done, T s`` lines.

    At most one line every ``every`` seconds, and always the last, on stderr.

    Parameters
    ----------
    total : int
        Items the sweep has.
    desc : str
        Label at the start of each line.
    every : float
        Least time between two lines, s.
    """

    def __init__(self, total: int, desc: str, every: float = 10.0) -> None:
        self.total, self.desc, self.n, self.every = total, desc, 0, every
        self.t0 = self.last = time.perf_counter()

    def update(self, k: int = 1) -> None:
        """Count items done, and print a line if one is due.

        Parameters
        ----------
        k : int
            Items done since the last call.
        """
        self.n += k
        now = time.perf_counter()
        if now - self.last >= self.every or self.n >= self.total:
            self.last = now
            print(f"{self.desc}: {self.n}/{self.total} done, {now - self.t0:.0f} s",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        """Nothing to release (tqdm's interface); the last line was printed by ``update``."""


def _bar(total: int, desc: str, progress: bool | None) -> Any:
    """A tqdm bar (``progress`` True, or None on a terminal), :class:`LineProgress` (None and
    stderr not a terminal) or None (``progress`` False)."""
    if progress is False or total == 0:
        return None
    if progress or sys.stderr.isatty():
        return tqdm(total=total, desc=desc, unit="run", mininterval=0.5)
    return LineProgress(total, desc)


# ---------------------------------------------------------------------- in the worker
_PINNED = [False]


def _pin_blas() -> None:
    """One BLAS thread in this (worker) process, once."""
    if not _PINNED[0]:
        set_blas_threads(1)
        _PINNED[0] = True


def _run(fn: Callable[[Any], Any], item: Any) -> Any:
    """What a worker runs: ``fn(item)`` with BLAS on one thread."""
    _pin_blas()
    return fn(item)


def _run_with(fn: Callable[[Any, Any], Any], shared: Any, item: Any) -> Any:
    """``fn(shared, item)``, ``shared`` sent once per worker (scattered)."""
    _pin_blas()
    return fn(shared, item)


def _reason(exc: BaseException) -> str:
    name = type(exc).__name__
    if name == "KilledWorker":  # dask's message names the task key, not the work item
        return "worker lost: its process died while running it"
    return f"{name}: {exc}"


# ---------------------------------------------------------------------- the engine
_CURRENT: list[Engine] = []


def current_engine() -> Engine | None:
    """The innermost engine opened with ``with Engine(...)`` in this process (None outside):
    the sweeps a command starts (fidelity, OMCT, figures) share its cluster."""
    return _CURRENT[-1] if _CURRENT else None


class Engine:
    """Serial, local-cluster or remote-cluster execution of independent items.

    Use as a context manager (``with Engine(workers=2) as eng: eng.map(...)``); the cluster is
    started on entry and shut down on exit (a remote cluster is only disconnected from).

    Parameters
    ----------
    workers : int
        1: serial in this process; N > 1: a local cluster of N processes (one thread each).
        Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``) or a scheduler file
        (``*.json``).
    announce : bool
        Print the cluster and its dashboard address (when it has one) on stderr.

    Raises
    ------
    ConfigError
        If ``workers`` is not a whole number >= 1, ``scheduler`` is blank, or a cluster is
        asked for without Dask's ``distributed`` installed.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None,
                 announce: bool = True) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"--workers: expected a whole number >= 1, got {workers!r}")
        if scheduler is not None and not str(scheduler).strip():
            raise ConfigError("--scheduler: expected an address such as tcp://host:8786")
        self.workers = workers
        self.scheduler = scheduler
        self.announce = announce
        self.client: Any = None
        self.cluster: Any = None
        self.dashboard: str | None = None
        self.failures: list[TaskFailure] = []
        if self.distributed and not distributed_available():
            raise ConfigError(MISSING_DISTRIBUTED)

    @property
    def distributed(self) -> bool:
        """Whether the items go to a Dask cluster."""
        return self.scheduler is not None or self.workers > 1

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> Engine:
        self.start()
        _CURRENT.append(self)
        return self

    def __exit__(self, *exc: Any) -> None:
        if _CURRENT and _CURRENT[-1] is self:
            _CURRENT.pop()
        self.close()

    def start(self) -> None:
        """Start the local cluster or connect to the scheduler (nothing when serial)."""
        if not self.distributed or self.client is not None:
            return
        from distributed import Client

        if self.scheduler is not None:
            target = str(self.scheduler)
            try:
                if target.endswith(".json"):
                    self.client = Client(scheduler_file=target, timeout="20s")
                else:
                    self.client = Client(target, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"--scheduler {target}: cannot connect ({exc})") from None
        else:
            self.cluster = local_cluster(self.workers)
            self.client = Client(self.cluster)
        # without bokeh the scheduler's HTTP server runs but serves no dashboard
        services = self.client.scheduler_info().get("services", {})
        self.dashboard = (self.client.dashboard_link if "dashboard" in services
                          and importlib.util.find_spec("bokeh") is not None else None)
        if self.announce:
            print(f"engine: {self.description}", file=sys.stderr, flush=True)
            if self.dashboard:
                print(f"engine: dashboard {self.dashboard}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Shut the local cluster down (disconnect from a remote one)."""
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    @property
    def n_workers(self) -> int:
        """Worker processes (1 when serial; those connected now on a remote cluster)."""
        if self.client is None:
            return 1 if not self.distributed else self.workers
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    @property
    def description(self) -> str:
        """``serial``, ``local Dask cluster, 2 worker processes`` or ``Dask cluster at ...``."""
        if not self.distributed:
            return "serial (this process)"
        if self.scheduler is not None:
            return f"Dask cluster at {self.scheduler} ({self.n_workers} workers)"
        return f"local Dask cluster, {self.workers} worker processes of one thread"

    # ------------------------------------------------------------------ mapping
    def map(self, fn: Callable[..., Any], items: Sequence[Any], *, desc: str = "sweep",
            progress: bool | None = None, order: Sequence[int] | None = None,
            on_failure: Callable[[TaskFailure], Any] | None = None,
            shared: Any = None, use_shared: bool = False) -> list[Any]:
        """``[fn(item) for item in items]`` over the engine (``fn(shared, item)`` with
        ``use_shared``: ``shared`` is sent once to every worker).

        Parameters
        ----------
        fn : callable
            A module-level function (it is pickled by reference to the workers).
        items : sequence
            Picklable work items.
        desc : str
            Label of the progress bar or lines.
        progress : bool, optional
            True a tqdm bar, False nothing, None a bar on a terminal and a line every 10 s
            otherwise.
        order : sequence of int, optional
            Submission order (e.g. the longest first); the results keep the items' order.
        on_failure : callable, optional
            Maps a :class:`TaskFailure` to the result recorded in its place (default: the
            failure itself). Every failure is also appended to :attr:`failures`.
        shared : object, optional
            A picklable value passed to every call as ``fn(shared, item)`` when
            ``use_shared``; on a cluster it is scattered once to every worker instead of
            being sent with each item (a platform, a scenario set).
        use_shared : bool
            Call ``fn(shared, item)`` instead of ``fn(item)``.

        Returns
        -------
        list
            One result per item, in the items' order.

        Raises
        ------
        ValueError
            If ``order`` is not a permutation of the items' indices.
        """
        n = len(items)
        idx = list(order) if order is not None else list(range(n))
        if sorted(idx) != list(range(n)):
            raise ValueError("order must be a permutation of the items' indices")
        out: list[Any] = [None] * n
        bar = _bar(n, desc, progress)

        def fail(i: int, reason: str, attempts: int) -> None:
            f = TaskFailure(i, items[i], reason, attempts)
            self.failures.append(f)
            out[i] = on_failure(f) if on_failure is not None else f

        try:
            if not self.distributed or n == 0:
                # one BLAS thread as in the workers: the same sums in the same order, so the
                # same bits (a multi-threaded BLAS splits its reductions differently)
                with single_threaded_blas():
                    for i in idx:
                        for attempt in range(1, ATTEMPTS + 1):
                            try:
                                out[i] = fn(shared, items[i]) if use_shared else fn(items[i])
                                break
                            except Exception as exc:  # noqa: BLE001 - retried, then recorded
                                if attempt == ATTEMPTS:
                                    fail(i, _reason(exc), attempt)
                        if bar is not None:
                            bar.update(1)
                return out
            self._map_cluster(fn, items, idx, out, bar, fail, shared, use_shared)
            return out
        finally:
            if bar is not None:
                bar.close()

    def _map_cluster(self, fn: Callable[..., Any], items: Sequence[Any], idx: list[int],
                     out: list[Any], bar: Any, fail: Callable[[int, str, int], None],
                     shared: Any, use_shared: bool) -> None:
        from distributed import as_completed

        self.start()
        client = self.client
        token = f"{time.time_ns():x}"
        shared_f = client.scatter(shared, broadcast=True, hash=False) if use_shared else None

        def submit(i: int, attempt: int) -> Any:
            key = f"{getattr(fn, '__name__', 'task')}-{token}-{i}-{attempt}"
            if use_shared:
                return client.submit(_run_with, fn, shared_f, items[i], key=key, pure=False)
            return client.submit(_run, fn, items[i], key=key, pure=False)

        where: dict[str, tuple[int, int]] = {}
        futures = []
        for i in idx:
            fut = submit(i, 1)
            where[fut.key] = (i, 1)
            futures.append(fut)
        done = as_completed(futures)
        for fut in done:
            i, attempt = where.pop(fut.key)
            try:
                out[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - retried, then recorded
                if attempt < ATTEMPTS:
                    again = submit(i, attempt + 1)
                    where[again.key] = (i, attempt + 1)
                    done.add(again)
                    fut.release()
                    continue
                fail(i, _reason(exc), attempt)
            fut.release()
            if bar is not None:
                bar.update(1)
