"""Single-threaded BLAS while tuning: :mod:`mpc_cueing._threads` (kept under this name for the
tuner's imports)."""

from __future__ import annotations

from .._threads import set_blas_threads, single_threaded_blas

__all__ = ["single_threaded_blas", "set_blas_threads"]
