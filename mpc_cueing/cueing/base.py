"""The interface every cueing algorithm offers to the harness, the tuner and the exporter."""

from __future__ import annotations

import copy
import json
import os
from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .._toml import tomllib
from ..perception.base import PerceptionModel
from ..platforms.base import Platform, PlatformCommand, PlatformState
from ..signals import Sample
from ..tuned import TunedLookup, find_tuned, platform_fingerprint

__all__ = ["CueingAlgorithm", "ConfigError", "merge_parameters", "read_config",
           "platform_fingerprint", "find_tuned", "TunedLookup", "check_config_platform"]


class ConfigError(ValueError):
    """A bad algorithm parameter or configuration file; the message names the key."""


def merge_parameters(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None,
                     where: str = "") -> dict[str, Any]:
    """``defaults`` updated by ``overrides``, recursively; an unknown key is an error.

    Parameters
    ----------
    defaults : mapping
        The full parameter table with its default values (nested tables allowed); not changed.
    overrides : mapping or None
        Values to change, a subset of the keys of ``defaults`` (nested the same way).
    where : str
        Dotted key of the table being merged, for error messages (``""`` at the top).

    Raises
    ------
    ConfigError
        Naming the dotted key (``x.hp_omega``) that the defaults do not have, or a table given
        where a value is expected (and the reverse).
    """
    out = copy.deepcopy(dict(defaults))
    for key, value in (overrides or {}).items():
        dotted = f"{where}.{key}" if where else str(key)
        if key not in out:
            if not out:
                raise ConfigError(f"unknown parameter {dotted!r}: "
                                  f"{'the table ' + repr(where) if where else 'this algorithm'}"
                                  " has no parameters")
            raise ConfigError(f"unknown parameter {dotted!r}; expected one of "
                              f"{', '.join(sorted(out))}")
        if isinstance(out[key], Mapping):
            if not isinstance(value, Mapping):
                raise ConfigError(f"parameter {dotted!r} is a table of "
                                  f"{', '.join(sorted(out[key]))}, got {value!r}")
            out[key] = merge_parameters(out[key], value, dotted)
        else:
            if isinstance(value, Mapping):
                raise ConfigError(f"parameter {dotted!r} is a value, got a table")
            out[key] = value
    return out


def read_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read an algorithm configuration: TOML, or the JSON/TOML written by the exporter.

    A document with a ``parameters`` table (an export) yields that table; otherwise the whole
    document is the parameter table.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.json`` file (read as JSON) or any other (read as TOML).

    Raises
    ------
    ConfigError
        If the file is missing, does not parse, or is not a table.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: no such configuration file")
    try:
        if path.suffix.lower() == ".json":
            doc = json.loads(path.read_text())
        else:
            doc = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not valid {path.suffix.lstrip('.').upper()}: {exc}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a table of parameters")
    return dict(doc.get("parameters", doc))


class CueingAlgorithm(ABC):
    """Maps vehicle motion to a platform command, one step at a time.

    Subclasses set :attr:`name`, :meth:`default_parameters` and :meth:`step`, and validate their
    parameters in :meth:`_configure` (reject bad values with :class:`ConfigError` naming the key).

    Parameters
    ----------
    platform : Platform
        The platform it drives; only its published limits, geometry and linearisation are used.
    dt : float
        Control step, s.
    perception : PerceptionModel, optional
        The perception model (the MPC optimises in its terms; filters ignore it).
    parameters : dict, optional
        Overrides of :meth:`default_parameters` (nested tables, SI units).

    Attributes
    ----------
    requires : tuple of str
        Optional trajectory columns the algorithm needs (``attitude``, ``beta``, ...).
    preview_samples : int
        How many samples of preview (current one included) it wants; 0 for none.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    requires: ClassVar[tuple[str, ...]] = ()
    preview_samples: int = 0

    def __init__(self, platform: Platform, dt: float = 0.01,
                 perception: PerceptionModel | None = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        if not dt > 0:
            raise ConfigError(f"{self.name}: dt must be positive, got {dt!r}")
        self.platform = platform
        self.dt = float(dt)
        self.perception = perception
        self._parameters = merge_parameters(self.default_parameters(), parameters)
        self._configure(self._parameters)

    @classmethod
    @abstractmethod
    def default_parameters(cls) -> dict[str, Any]:
        """The parameter table with its default values (SI)."""

    def _configure(self, parameters: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Validate ``parameters`` and build internal state (filters, QP...)."""

    @property
    def parameters(self) -> dict[str, Any]:
        """A copy of the parameter table, the plain dict the tuner changes and the exporter
        writes."""
        return copy.deepcopy(self._parameters)

    def reset(self, initial: Sample, state: PlatformState) -> None:  # noqa: B027
        """Start in trim on the first sample, from the platform's state.

        Parameters
        ----------
        initial : Sample
            The first reference sample.
        state : PlatformState
            The platform's state before the first step (normally at neutral).
        """

    @abstractmethod
    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        """One control step.

        Parameters
        ----------
        sample : Sample
            The current reference.
        preview : ndarray, shape (preview_samples, 6), or None
            Predicted reference rows from the current sample on (oracle, hold or decay; see
            :func:`mpc_cueing.harness.make_preview`), full specific force with gravity.
        state : PlatformState
            The achieved platform state after the previous step.
        """

    def set_preview_guessed(self, guessed: bool,  # noqa: B027 - optional hook
                            mode: str | None = None) -> None:
        """Say what the preview windows of the coming runs are: a real-time guess (``hold``,
        ``decay``, ``vehicle``, ``lap``: nothing a simulator knows of the future but a model's
        prediction) when ``guessed``, else the true future (``oracle``). The harness and the
        runtime call it before a run (the runtime again once its mode is chosen); an algorithm
        that weighs a guess differently from a known future overrides it
        (:class:`~mpc_cueing.cueing.mpc.MPCCueing`). Ignored by default.

        Parameters
        ----------
        guessed : bool
            Whether the windows are a prediction.
        mode : str, optional
            The preview mode the windows come from, when known.
        """

    def diagnostics(self) -> dict[str, Any]:
        """Counters for the metrics (fallbacks, iterations...); empty by default."""
        return {}

    def remaining_plan(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The rest of the plan made by the last :meth:`step`, for a runtime to follow blind
        when a later step overruns its budget; None (the default) for an algorithm that keeps
        no plan.

        Returns
        -------
        (accelerations, dofs) or None
            ``accelerations`` (N, m): a copy of the DOF accelerations still planned on the
            control grid, the next step's first (m/s^2 for translations, rad/s^2 for
            rotations); N is 0 once the plan is used up. ``dofs`` (m,): the pose indices
            (0..5: x, y, z, roll, pitch, yaw) of its columns.
        """
        return None

    def to_dict(self) -> dict[str, Any]:
        """``{"algorithm": name, "parameters": {...}}``."""
        return {"algorithm": self.name, "parameters": self.parameters}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], platform: Platform, dt: float = 0.01,
                  perception: PerceptionModel | None = None) -> CueingAlgorithm:
        """Inverse of :meth:`to_dict` (also accepts an export document).

        Parameters
        ----------
        d : mapping
            ``{"algorithm": name, "parameters": {...}}``; a missing ``algorithm`` means this
            class, missing ``parameters`` the defaults.
        platform : Platform
            The platform it drives.
        dt : float
            Control step, s.
        perception : PerceptionModel, optional
            The perception model (the MPC optimises in its terms; filters ignore it).

        Raises
        ------
        ConfigError
            If the document names another algorithm.
        """
        name = d.get("algorithm", cls.name)
        if name != cls.name:
            raise ConfigError(f"the document is for algorithm {name!r}, not {cls.name!r}")
        return cls(platform, dt, perception, d.get("parameters", {}))

    @classmethod
    def from_config(cls, path: str | os.PathLike[str], platform: Platform, dt: float = 0.01,
                    perception: PerceptionModel | None = None) -> CueingAlgorithm:
        """Build from a ``--config`` file (TOML or an export).

        Parameters
        ----------
        path : str or os.PathLike
            The configuration file (see :func:`read_config`).
        platform : Platform
            The platform it drives.
        dt : float
            Control step, s.
        perception : PerceptionModel, optional
            The perception model (the MPC optimises in its terms; filters ignore it).

        Raises
        ------
        ConfigError
            Prefixed by the file name.
        """
        try:
            return cls(platform, dt, perception, read_config(path))
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None


def check_config_platform(doc: Mapping[str, Any], platform: Platform, where: str) -> None:
    """Refuse an export document tuned for another platform than ``platform``.

    A document names its platform and (since the fingerprint exists) the platform's
    :func:`platform_fingerprint`; one without either (a plain parameter table) is accepted.

    Parameters
    ----------
    doc : mapping
        The export document (its ``platform`` and ``platform_fingerprint``).
    platform : Platform
        The platform it is about to be used on.
    where : str
        The document's file name, for the error message.

    Raises
    ------
    ConfigError
        Naming both platforms.
    """
    name = doc.get("platform")
    fp = doc.get("platform_fingerprint")
    if name is None and fp is None:
        return
    mine = platform_fingerprint(platform)
    if fp is not None and fp == mine:
        return
    if fp is None and name == platform.name:
        return
    if name == platform.name:
        other = f"another platform called {name!r} (its geometry or limits differ)"
    else:
        other = f"platform {name!r}"
    raise ConfigError(f"{where}: tuned for {other}, not for {platform.name!r} "
                      f"({platform.kind}); tune for this platform (mpc-cueing tune), or pass "
                      "--allow-other-platform to use the parameters anyway")
