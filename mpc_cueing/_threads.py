"""One BLAS thread for the real-time path and the tuner.

The MPC's step and the tuner's runs are made of small matrix operations (a few hundred rows
at most); a multi-threaded BLAS spends more time waking its threads than computing, and on a
busy machine a woken thread that is not scheduled stalls the step past its deadline.
:func:`single_threaded_blas` limits every loaded BLAS (OpenBLAS, MKL, BLIS: through
``threadpoolctl``) to one thread inside a ``with`` block and restores the previous counts
after; :func:`pin_blas_threads` sets the limit for the rest of the process.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from threadpoolctl import threadpool_info, threadpool_limits

__all__ = ["single_threaded_blas", "set_blas_threads", "pin_blas_threads", "blas_threads"]


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Context: one BLAS thread inside, the previous counts restored after."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def blas_threads() -> list[int]:
    """The thread count of every loaded BLAS."""
    return [int(p["num_threads"]) for p in threadpool_info() if p.get("user_api") == "blas"]


def set_blas_threads(n: int) -> list[int]:
    """Set every loaded BLAS to ``n`` threads (for the rest of the process); returns the
    previous counts."""
    prev = blas_threads()
    threadpool_limits(limits=int(n), user_api="blas")
    return prev


def pin_blas_threads() -> None:
    """One BLAS thread for the rest of the process (the real-time path's setting)."""
    set_blas_threads(1)
