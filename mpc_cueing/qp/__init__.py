"""QP solver backends behind one small interface (:class:`QPSolver`).

One module per backend, each with its settings (a dataclass that checks itself) and the map
of its exit codes onto the normalised statuses of :data:`~mpc_cueing.qp.base.STATUSES`:

``daqp`` (:mod:`.daqp_qpif`)
    DAQP, a dual active-set method: exact, warm started from the last working set.
``osqp`` (:mod:`.osqp_qpif`)
    OSQP, ADMM on the sparse problem, optionally finished exactly by DAQP from its active
    set.
``piqp`` (:mod:`.piqp_qpif`)
    PIQP, a proximal interior point: the offline designs' solver and the exact reference.

``tests/test_qp_conformance.py`` runs the same problems through every installed backend.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from .base import OK_STATUSES, STATUSES, BackendSettings, QPResult, QPSolver, SparsePattern
from .daqp_qpif import DAQP_DEFAULTS, DAQPSettings, DAQPSolver
from .osqp_qpif import OSQP_DEFAULTS, OSQPSettings, OSQPSolver, osqp_inside
from .piqp_qpif import PIQP_DEFAULTS, PIQPSettings, PIQPSolver

__all__ = ["QPResult", "QPSolver", "SparsePattern", "BackendSettings", "STATUSES",
           "OK_STATUSES", "BACKENDS", "DEFAULTS", "make_backend", "installed_backends",
           "DAQPSolver", "OSQPSolver", "PIQPSolver", "DAQPSettings", "OSQPSettings",
           "PIQPSettings", "DAQP_DEFAULTS", "OSQP_DEFAULTS", "PIQP_DEFAULTS", "osqp_inside"]

#: The backends by name, and the Python package each needs.
BACKENDS: dict[str, tuple[type[QPSolver], str]] = {
    "daqp": (DAQPSolver, "daqp"), "osqp": (OSQPSolver, "osqp"), "piqp": (PIQPSolver, "piqp")}
#: Each backend's default settings, as tables.
DEFAULTS: dict[str, dict[str, Any]] = {"daqp": DAQP_DEFAULTS, "osqp": OSQP_DEFAULTS,
                                       "piqp": PIQP_DEFAULTS}


def installed_backends() -> list[str]:
    """The backends whose package can be imported here.

    Returns
    -------
    list of str
        Their names, in the order of :data:`BACKENDS`.
    """
    return [name for name, (_, pkg) in BACKENDS.items()
            if importlib.util.find_spec(pkg) is not None]


def make_backend(name: str, settings: Any = None) -> QPSolver:
    """A QP backend by name, with its settings over the defaults.

    Parameters
    ----------
    name : {"daqp", "osqp", "piqp"}
        The backend (a key of :data:`BACKENDS`).
    settings : mapping or BackendSettings, optional
        The backend's settings by name (some of them; the rest at their defaults).

    Returns
    -------
    QPSolver
        The backend, not set up yet.

    Raises
    ------
    ValueError
        For an unknown name or a bad setting (naming it).
    """
    try:
        cls = BACKENDS[name][0]
    except KeyError:
        raise ValueError(f"unknown QP backend {name!r}; expected one of "
                         f"{', '.join(BACKENDS)}") from None
    return cls(settings)
