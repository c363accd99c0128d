"""The checks the MPC's settings groups make of their values, and the groups' shared base.

Every group of :mod:`~mpc_cueing.cueing.mpc.settings` is a frozen dataclass deriving from
:class:`SettingsGroup`, which keeps its sequence fields as tuples, converts it to and from its
parameter table and runs its checks when it is made. A bad value raises a one-line
:class:`~mpc_cueing.cueing.base.ConfigError` naming the dotted parameter and what was
expected.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..base import ConfigError

__all__ = ["SIX_ONES", "SettingsGroup", "is_number", "is_int", "number", "numbers",
           "six_weights", "per_channel", "positive", "plain"]

#: Six unit weights, one per perceived channel (f_x, f_y, f_z, omega_x, omega_y, omega_z).
SIX_ONES = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def is_number(v: Any) -> bool:
    """Whether ``v`` is an int or a float (a bool is not).

    Parameters
    ----------
    v : object
        The value.
    """
    return not isinstance(v, bool) and isinstance(v, (int, float))


def is_int(v: Any) -> bool:
    """Whether ``v`` is an int (a bool is not).

    Parameters
    ----------
    v : object
        The value.
    """
    return isinstance(v, int) and not isinstance(v, bool)


def number(value: Any, key: str) -> float:
    """A scalar setting as a float, or a one-line error naming it.

    Parameters
    ----------
    value : object
        The value given.
    key : str
        Its dotted parameter name, for the error message.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Naming ``key`` when the value is not a single number (None, a list, a string that
        is not one).
    """
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"mpc: {key} must be a number, got {value!r}") from None


def numbers(value: Any, key: str, what: str) -> np.ndarray:
    """A number or a sequence of numbers as a float array, or a one-line error naming it.

    Parameters
    ----------
    value : object
        The value given.
    key : str
        Its dotted parameter name, for the error message.
    what : str
        What was expected, for the error message.

    Returns
    -------
    ndarray

    Raises
    ------
    ConfigError
        Naming ``key`` when the value is not numeric (a string, None, nested lists).
    """
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"mpc: {key} must be {what}, got {value!r}") from None


def six_weights(value: Any, key: str) -> None:
    """Check six non-negative finite weights.

    Parameters
    ----------
    value : sequence of 6 floats
        The weights.
    key : str
        Their dotted parameter name, for the error message.

    Raises
    ------
    ConfigError
        Naming ``key`` when they are not six non-negative numbers.
    """
    v = numbers(value, key, "6 non-negative numbers")
    if v.shape != (6,) or np.any(v < 0) or not np.all(np.isfinite(v)):
        raise ConfigError(f"mpc: {key} must be 6 non-negative numbers")


def per_channel(value: Any, key: str, positive: bool = False) -> np.ndarray:
    """A time per perceived channel, checked.

    Parameters
    ----------
    value : float or sequence of 6 floats
        The time, s: a number or six (one per perceived channel).
    key : str
        Its dotted parameter name, for the error message.
    positive : bool
        Whether it must be > 0 (else >= 0, with 0 meaning none).

    Returns
    -------
    ndarray, shape () or (6,)

    Raises
    ------
    ConfigError
        Naming ``key`` when the value is not finite, of the wrong shape or sign.
    """
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    ok = v is not None and v.shape in ((), (6,)) and bool(np.all(np.isfinite(v)))
    ok = ok and bool(np.all(v > 0) if positive else np.all(v >= 0))
    if not ok:
        need = "positive (s)" if positive else ">= 0 s (0 = none)"
        raise ConfigError(f"mpc: {key} must be {need}, a number or six (one per perceived "
                          f"channel), got {value!r}")
    assert v is not None
    return v


def positive(value: Any, key: str) -> float:
    """A positive finite number, checked.

    Parameters
    ----------
    value : float
        The value.
    key : str
        Its dotted parameter name, for the error message.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Naming ``key`` when the value is not a number, or not positive and finite.
    """
    v = number(value, key)
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"mpc: {key} must be positive, got {value!r}")
    return v


def plain(value: Any) -> Any:
    """A field's value as the parameter table holds it (tuples as lists, tables copied).

    Parameters
    ----------
    value : object
        The field's value.
    """
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, Mapping):
        return copy.deepcopy(dict(value))
    return value


class SettingsGroup:
    """Shared conversion of a settings group to and from its parameter table: a sequence
    field is kept as a tuple (the group is immutable), given back as a list."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                object.__setattr__(self, f.name, tuple(v.tolist()))
            elif isinstance(v, list):
                object.__setattr__(self, f.name, tuple(v))
        self._validate()

    def _validate(self) -> None:
        """Raise :class:`ConfigError` naming the parameter of a bad value."""

    def to_dict(self) -> dict[str, Any]:
        """The group as its parameter table.

        Returns
        -------
        dict
            One entry per field, sequences as lists.
        """
        return {f.name: plain(getattr(self, f.name))
                for f in dataclasses.fields(self)}  # type: ignore[arg-type]
