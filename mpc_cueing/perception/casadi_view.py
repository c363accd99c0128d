"""The vestibular model as CasADi expressions (:class:`CasadiModel`), the form
:meth:`mpc_cueing.perception.vestibular_model.VestibularModel.casadi_model` returns for an
optimiser's prediction model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .statespace import StateSpaceModel


@dataclass(frozen=True, eq=False)
class CasadiModel:
    """The vestibular model as CasADi expressions.

    Attributes
    ----------
    x : casadi.SX, shape (n, 1)
        State symbol (names in ``state_names``).
    u : casadi.SX, shape (m, 1)
        Input symbol: deviation from rest of the channels ``input_names`` (SI).
    rhs : casadi.SX
        ``A x + B u``: ``xdot`` (continuous) or ``x_next`` (discrete).
    y : casadi.SX
        ``C x + D u``, perceived deviation (SI).
    function : casadi.Function
        ``function(x, u) -> (xdot, y)`` (continuous) or ``(x_next, y)`` (discrete), named
        ``"vestibular"``, with input names ``x, u``; callable on SX, MX or DM.
    state_space : StateSpaceModel
        The numpy matrices the expressions were built from.
    """

    x: Any
    u: Any
    rhs: Any
    y: Any
    function: Any
    state_space: StateSpaceModel

    @property
    def kind(self) -> str:
        """``"continuous"`` or ``"discrete"``."""
        return self.state_space.kind

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the entries of ``x``."""
        return self.state_space.state_names

    @property
    def input_names(self) -> tuple[str, ...]:
        """Channel names of the entries of ``u``."""
        return self.state_space.input_names

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the entries of ``y`` (``perc_<channel>``)."""
        return self.state_space.output_names

