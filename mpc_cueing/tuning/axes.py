"""Bounded parameter axes and the space they make, for the tuner.

A :class:`Bound` is one searched parameter on a linear, logarithmic or integer axis; a
:class:`ParameterSpace` maps dotted parameter keys to bounds and turns the optimiser's vector
into the nested parameter table an algorithm takes and back (:meth:`ParameterSpace.decode`,
:meth:`ParameterSpace.encode`); :func:`get_dotted` and :func:`set_dotted` address one nested
parameter by its dotted key. The declared spaces of the algorithms are in
:mod:`mpc_cueing.tuning.space`.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Bound", "ParameterSpace", "get_dotted", "set_dotted"]

_SCALES = ("lin", "log", "int")


@dataclass(frozen=True)
class Bound:
    """One searched parameter.

    Attributes
    ----------
    low, high : float
        Bounds in SI (``low < high``; ``low > 0`` on a ``log`` axis).
    scale : {"lin", "log", "int"}
        Search axis: linear, base-10 logarithmic, or integers.
    needs : tuple of str
        Platform DOFs of which at least one must exist for the parameter to matter (empty:
        always).
    off : float, optional
        A value outside ``[low, high]`` that switches the parameter off (``0`` = no limit);
        it sits at the top of the axis: it encodes to ``high`` and the top of the axis decodes
        to it, so that a start with the parameter off is searched from exactly itself. Meant
        for a limit whose ``high`` already binds nothing.
    """

    low: float
    high: float
    scale: str = "lin"
    needs: tuple[str, ...] = ()
    off: float | None = None

    def __post_init__(self) -> None:
        if self.scale not in _SCALES:
            raise ValueError(f"bound scale must be one of {_SCALES}, got {self.scale!r}")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"bound needs finite low < high, got ({self.low}, {self.high})")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"a log-scaled bound needs low > 0, got {self.low}")
        if self.off is not None and (not math.isfinite(self.off)
                                     or self.low <= self.off <= self.high):
            raise ValueError(f"a bound's off value must be finite and outside [{self.low}, "
                             f"{self.high}], got {self.off}")

    @classmethod
    def parse(cls, spec: Bound | Sequence[Any] | Mapping[str, Any]) -> Bound:
        """A bound from its written forms.

        Parameters
        ----------
        spec : Bound, sequence or mapping
            A Bound (returned as is), ``(low, high[, scale[, needs]])`` or a table with
            ``low``, ``high`` and optionally ``scale``, ``needs`` and ``off``.

        Returns
        -------
        Bound
            The bound, checked.

        Raises
        ------
        ValueError
            If the sequence has the wrong length or the bound is not valid (``low < high``,
            finite; ``low > 0`` on a log axis; a known scale).
        KeyError
            If a table lacks ``low`` or ``high``.
        """
        if isinstance(spec, Bound):
            return spec
        if isinstance(spec, Mapping):
            off = spec.get("off")
            return cls(float(spec["low"]), float(spec["high"]), str(spec.get("scale", "lin")),
                       tuple(spec.get("needs", ())), None if off is None else float(off))
        spec = tuple(spec)
        if not 2 <= len(spec) <= 4:
            raise ValueError(f"bound must be (low, high[, scale[, needs]]), got {spec!r}")
        scale = str(spec[2]) if len(spec) > 2 else "lin"
        needs = tuple(spec[3]) if len(spec) > 3 else ()
        return cls(float(spec[0]), float(spec[1]), scale, needs)

    @property
    def z_bounds(self) -> tuple[float, float]:
        """Bounds on the optimiser's axis."""
        if self.scale == "log":
            return math.log10(self.low), math.log10(self.high)
        return float(self.low), float(self.high)

    def to_z(self, value: float) -> float:
        """The optimiser coordinate of a parameter value.

        Parameters
        ----------
        value : float
            The parameter value, SI; clipped into the bounds first (the ``off`` value: the
            top of the axis).

        Returns
        -------
        float
            The coordinate (``log10`` of the value on a log axis).
        """
        if self.off is not None and float(value) == self.off:
            return self.z_bounds[1]
        v = min(max(float(value), self.low), self.high)
        return math.log10(v) if self.scale == "log" else v

    def from_z(self, z: float) -> float | int:
        """The parameter value of an optimiser coordinate.

        Parameters
        ----------
        z : float
            The coordinate; clipped into the bounds of the search axis first.

        Returns
        -------
        float or int
            The value, SI (rounded to an integer on an ``int`` axis; the ``off`` value at
            the top of the axis).
        """
        lo, hi = self.z_bounds
        z = min(max(float(z), lo), hi)
        if self.off is not None and z >= hi:
            return self.off
        if self.scale == "log":
            return min(max(10.0 ** z, self.low), self.high)
        if self.scale == "int":
            return int(round(z))
        return z


def _parts(key: str) -> list[str | int]:
    """``"weights.perceived[2]"`` -> ``["weights", "perceived", 2]``."""
    out: list[str | int] = []
    for part in key.split("."):
        m = re.fullmatch(r"([^\[\]]+)((?:\[\d+\])*)", part)
        if not m:
            raise KeyError(f"bad parameter key {key!r}")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def get_dotted(params: Mapping[str, Any], key: str) -> Any:
    """A nested parameter by its dotted key: ``params["a"]["b"]`` for ``"a.b"``.

    Parameters
    ----------
    params : mapping
        Nested parameter tables.
    key : str
        Dotted key; ``"a.b[2]"`` indexes a list or tuple.

    Returns
    -------
    object
        The value.

    Raises
    ------
    KeyError
        If the key is absent or malformed, naming it.
    """
    node: Any = params
    for part in _parts(key):
        if isinstance(part, int):
            if not isinstance(node, (list, tuple)) or part >= len(node):
                raise KeyError(f"parameter {key!r} not found")
        elif not isinstance(node, Mapping) or part not in node:
            raise KeyError(f"parameter {key!r} not found")
        node = node[part]
    return node


def set_dotted(params: dict[str, Any], key: str, value: Any) -> None:
    """Set a nested parameter by its dotted key: ``params["a"]["b"] = value`` for ``"a.b"``.

    Missing tables are created; ``"a.b[2]"`` sets element 2 of a list, padding it with 0.0
    if shorter.

    Parameters
    ----------
    params : dict
        Nested parameter tables, changed in place.
    key : str
        Dotted key.
    value : object
        The value to set.

    Raises
    ------
    KeyError
        If the key is malformed, or it would set an element of a tuple.
    """
    parts = _parts(key)
    node: Any = params
    for part, nxt in zip(parts[:-1], parts[1:], strict=True):
        if isinstance(part, int):
            node = node[part]
        else:
            if part not in node:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if isinstance(node, tuple):
            raise KeyError(f"parameter {key!r}: cannot set an element of a tuple")
        while len(node) <= last:
            node.append(0.0)
    node[last] = value


@dataclass
class ParameterSpace:
    """The searched parameters of one algorithm (a dict of dotted key -> :class:`Bound`) and the
    base parameters they are merged onto.

    Parameters
    ----------
    bounds : mapping of str to Bound or (low, high[, scale[, needs]])
        The searched keys, in search order.
    base : dict, optional
        Parameters not searched (nested, SI); the decoded ones override them.
    """

    bounds: dict[str, Bound]
    base: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.bounds = {str(k): Bound.parse(v) for k, v in dict(self.bounds).items()}
        if not self.bounds:
            raise ValueError("parameter space has no parameters to search")
        self.base = copy.deepcopy(dict(self.base))

    @property
    def keys(self) -> list[str]:
        """Dotted keys in search order."""
        return list(self.bounds)

    @property
    def dim(self) -> int:
        """Number of searched parameters."""
        return len(self.bounds)

    def scipy_bounds(self) -> list[tuple[float, float]]:
        """Bounds of the optimiser's vector, for :func:`scipy.optimize.differential_evolution`."""
        return [b.z_bounds for b in self.bounds.values()]

    def integrality(self) -> np.ndarray:
        """Boolean (dim,): which coordinates are integers."""
        return np.array([b.scale == "int" for b in self.bounds.values()])

    def decode(self, z: Sequence[float] | np.ndarray) -> dict[str, Any]:
        """The nested parameter table of an optimiser vector.

        Parameters
        ----------
        z : array_like, shape (dim,)
            Optimiser coordinates, in search order.

        Returns
        -------
        dict
            The base parameters with the decoded ones set (nested, SI).

        Raises
        ------
        ValueError
            If ``z`` does not have ``dim`` coordinates.
        """
        z = np.asarray(z, dtype=float).reshape(-1)
        if z.shape[0] != self.dim:
            raise ValueError(f"expected {self.dim} coordinates, got {z.shape[0]}")
        out = copy.deepcopy(self.base)
        for (key, b), zi in zip(self.bounds.items(), z, strict=True):
            set_dotted(out, key, b.from_z(zi))
        return out

    def encode(self, params: Mapping[str, Any]) -> np.ndarray:
        """The optimiser vector of a parameter table.

        Parameters
        ----------
        params : mapping
            Nested parameters (SI). A searched key it lacks takes the middle of its bound on
            the search axis; values are clipped into the bounds.

        Returns
        -------
        ndarray, shape (dim,)
            The coordinates, in search order.
        """
        z = []
        for key, b in self.bounds.items():
            try:
                v = get_dotted(params, key)
            except KeyError:
                lo, hi = b.z_bounds
                z.append(0.5 * (lo + hi))
                continue
            if np.ndim(v) != 0:
                raise ValueError(f"tuning: the start table's {key} is {v!r}, the search axis "
                                 f"is one number; search its entries ({key}[i]) or start "
                                 f"from a number")
            z.append(b.to_z(v))
        return np.array(z)

    def restrict(self, dofs: Iterable[str]) -> ParameterSpace:
        """The space without the keys that matter for none of a platform's DOFs.

        Parameters
        ----------
        dofs : iterable of str
            The platform's DOF names (``x``, ..., ``yaw``).

        Returns
        -------
        ParameterSpace
            The keys whose ``needs`` is empty or shares a DOF with ``dofs``.

        Raises
        ------
        ValueError
            If no key is left.
        """
        dofs = set(dofs)
        kept = {k: b for k, b in self.bounds.items() if not b.needs or dofs & set(b.needs)}
        return ParameterSpace(kept, self.base)

    def without(self, keys: Iterable[str]) -> ParameterSpace:
        """The space with some keys no longer searched.

        Parameters
        ----------
        keys : iterable of str
            Dotted keys, or prefixes ending in ``.`` (``tilt.``) for every key under them.

        Returns
        -------
        ParameterSpace
            The remaining keys, on the same base.

        Raises
        ------
        ValueError
            If no key is left.
        """
        keys = list(keys)

        def dropped(k: str) -> bool:
            return any(k == d or (d.endswith(".") and k.startswith(d)) for d in keys)

        return ParameterSpace({k: b for k, b in self.bounds.items() if not dropped(k)},
                              self.base)

    def only(self, keys: Iterable[str]) -> ParameterSpace:
        """The space reduced to some of its keys (a small budget's search), in their order.

        Parameters
        ----------
        keys : iterable of str
            Dotted keys, or prefixes ending in ``.`` (``hold.``) for every key under them;
            the reduced space searches them in the order given.

        Returns
        -------
        ParameterSpace
            The kept keys, on the same base.

        Raises
        ------
        ValueError
            If a key matches nothing in the space (naming it and what the space has).
        """
        kept: dict[str, Bound] = {}
        for d in keys:
            hits = [k for k in self.bounds if k == d or (d.endswith(".") and k.startswith(d))]
            if not hits:
                raise ValueError(f"searched key {d!r} is not in the space; expected one of "
                                 f"{', '.join(self.bounds)}")
            for k in hits:
                kept.setdefault(k, self.bounds[k])
        return ParameterSpace(kept, self.base)

    def narrowed(self, ranges: Mapping[str, tuple[float, float]]) -> ParameterSpace:
        """The space with some keys' ranges replaced (their axis, DOFs and off value kept).

        Parameters
        ----------
        ranges : mapping of str to (float, float)
            Dotted key -> ``(low, high)``, SI.

        Returns
        -------
        ParameterSpace
            The same keys and base, the given ranges.

        Raises
        ------
        ValueError
            If a key is not in the space, or a range is not a valid bound on its axis.
        """
        bounds = dict(self.bounds)
        for key, (lo, hi) in ranges.items():
            if key not in bounds:
                raise ValueError(f"bounds for {key!r}: not a searched key; expected one of "
                                 f"{', '.join(bounds)}")
            b = bounds[key]
            bounds[key] = Bound(float(lo), float(hi), b.scale, b.needs, b.off)
        return ParameterSpace(bounds, self.base)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for the export's tuning record)."""
        return {k: {"low": b.low, "high": b.high, "scale": b.scale,
                    **({} if b.off is None else {"off": b.off})}
                for k, b in self.bounds.items()}
